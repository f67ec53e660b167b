//! # The PistonGap FMU
//!
//! A thin FMI 2.0 co-simulation shell over the `pistongap` crate. [`instance`] holds the
//! call-sequence state machine and the mapping of variables onto the model; [`fmi2`] exports
//! the C functions; [`vars`] is generated from `modelDescription/variables.toml`, the source
//! of modelDescription.xml too. There is no global mutable state: every instance owns its
//! model, so many pistons run in one process.

mod ffi;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod vars;
