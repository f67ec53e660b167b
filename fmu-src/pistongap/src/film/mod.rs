//! The lubricating film (physics.md §3, §4, §9): its thickness on the grid fixed to the bore,
//! the pressure that builds up in it, and what it delivers.
//!
//! - [`thickness`]: the film `h` of the piston axis and the fields added to it (deformation,
//!   features fixed to the piston); [`profile`]: measured surface profiles of piston and bore.
//! - [`reynolds`]: the Reynolds equation by finite volumes. [`assembly`] discretises it term
//!   by term into an [`assembly::Operator`]; the cavitation condition is a strategy behind
//!   [`cavitation::Cavitation`]: the Swift–Stieber floor ([`floor`]) or mass-conserving JFO
//!   cavitation ([`mass_conserving`]).
//! - [`multigrid`]: the iterative linear solver of the floor's systems.
//! - [`forces`]: fluid force, friction, leakage and power loss from a solved film.

pub mod assembly;
pub mod cavitation;
pub mod floor;
pub mod forces;
pub mod mass_conserving;
pub mod multigrid;
pub mod profile;
pub mod reynolds;
pub mod thickness;

pub use thickness::{Film, PistonAxis};
