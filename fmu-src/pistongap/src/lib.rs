//! # PistonGap core: the lubricating gap between piston and bore
//!
//! Physics and numerics of one piston of a swash-plate axial piston machine, following
//! `physics.md` (the clean restatement of Mizell 2018, *A Study of the Piston Cylinder
//! Interface of Axial Piston Machines*). This crate knows nothing of FMI: the FMU crate
//! `pistongap-fmi` is a thin shell over [`PistonGapModel`].
//!
//! One time step (see `ARCHITECTURE.md`): the [`kinematics`] give stroke, speed and the
//! current gap extent; [`film`] builds the film on the [`grid`] fixed to the bore; [`loads`]
//! reduces the external loads to the 4-vector at the gap ends; [`balance`] finds the squeeze
//! velocities of the piston axis for which fluid ([`reynolds`]), external and correction
//! ([`contact`]) forces balance; [`gap`] integrates friction, leakage and power loss; the
//! [`model`] advances the piston axis explicitly and keeps the running means.

pub mod anderson;
pub mod balance;
pub mod block_mesh;
pub mod contact;
pub mod error;
pub mod fe;
pub mod film;
pub mod fluid;
pub mod gap;
pub mod grid;
pub mod influence;
pub mod kinematics;
pub mod linsolve;
pub mod loads;
pub mod mass_conserving;
pub mod mesh_influence;
pub mod model;
pub mod multigrid;
pub mod params;
pub mod reynolds;

pub use error::{ModelError, ParamError};
pub use model::{Inputs, Outputs, PistonGapModel};
pub use params::Parameters;

/// Four generalised forces or velocities of the piston axis: x_K and y_K components at the
/// DC end of the gap, then x_K and y_K at the case end (physics.md §2).
pub type Vec4 = nalgebra::Vector4<f64>;
