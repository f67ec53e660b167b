//! # The PistonGap FMU
//!
//! A thin FMI 2.0 and 3.0 co-simulation shell over the `pistongap` crate. [`machine`] is the
//! generic call-sequence state machine; [`instance`] binds the model to it; [`fmi2`] and
//! [`fmi3`] export the C functions; [`vars`] is generated from
//! `modelDescription/variables.toml` (value references, the model binding, enumeration
//! values), the source of modelDescription.xml too. There is no global mutable state: every instance owns its
//! model, so many pistons run in one process.

pub mod circuit;
mod ffi;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod machine;
pub mod shell;
pub mod vars;
