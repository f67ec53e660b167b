//! # PistonGap core: the lubricating gap between piston and bore
//!
//! Physics and numerics of one piston of a swash-plate axial piston machine, following
//! `physics.md` (the clean restatement of Mizell 2018, *A Study of the Piston Cylinder
//! Interface of Axial Piston Machines*). This crate knows nothing of FMI: the FMU crate
//! `pistongap-fmi` is a thin shell over [`PistonGapModel`].
//!
//! Grouped by concept (see `ARCHITECTURE.md` for the data flow of one time step):
//! - [`motion`]: kinematics, external loads, contact, the force balance of the piston;
//! - [`film`]: film thickness, the Reynolds equation with its cavitation strategies, the
//!   multigrid solver, and the forces, leakage and losses of the film;
//! - [`solids`]: finite elements, influence matrices, meshers, and the pressure–deformation
//!   coupling;
//! - [`thermal`]: the film's energy equation and conduction in the solids; [`hd`]: the
//!   high-definition model's patches and half-space deformation;
//! - [`fluid`]: oil properties to 1 GPa; [`grid`]: the unwrapped gap and its topology;
//!   [`numerics`]: the direct solver, interpolation, Anderson acceleration;
//! - [`circuit`]: the pump's high-pressure line, load and relief valve; [`hydraulics`]: the
//!   orifice law and a lumped volume's step;
//! - [`model`]: [`PistonGapModel`], the state and the time stepping; [`fields`]: the gap's
//!   fields as VTK files for ParaView.

pub mod circuit;
pub mod error;
pub mod fields;
pub mod film;
pub mod fluid;
pub mod grid;
pub mod hd;
pub mod hydraulics;
pub mod map;
pub mod model;
pub mod motion;
pub mod numerics;
pub mod params;
pub mod sensors;
pub mod solids;
pub mod thermal;

pub use error::{ModelError, Number, ParamError};
pub use model::{Inputs, Outputs, PistonGapModel};
pub use params::Parameters;

/// Four generalised forces or velocities of the piston axis: x_K and y_K components at the
/// DC end of the gap, then x_K and y_K at the case end (physics.md §2).
pub type Vec4 = nalgebra::Vector4<f64>;
