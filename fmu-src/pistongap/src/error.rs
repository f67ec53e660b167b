//! Errors the model reports to its caller. Every message names the quantity and the value.

use std::fmt;

/// A parameter or input outside its valid range.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    /// Name of the variable, as the FMU and `reference-pump.md` spell it.
    pub name: &'static str,
    pub value: f64,
    pub reason: String,
}

impl ParamError {
    pub fn new(name: &'static str, value: f64, reason: impl Into<String>) -> Self {
        Self {
            name,
            value,
            reason: reason.into(),
        }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} = {} is not allowed: {}",
            self.name,
            Number(self.value),
            self.reason
        )
    }
}

/// A number as messages show it: as Rust prints it, in exponent form when that would run to
/// more than about 16 digits (Rust never uses an exponent itself: -1e-300 has 300 zeros).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Number(pub f64);

impl fmt::Display for Number {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        if v != 0.0 && v.is_finite() && !(1e-5..1e16).contains(&v.abs()) {
            write!(f, "{v:e}")
        } else {
            write!(f, "{v}")
        }
    }
}

impl std::error::Error for ParamError {}

/// What can go wrong while the model runs.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// A parameter or input is invalid; the state is unchanged.
    Param(ParamError),
    /// The solid model could not be built (mesh, factorisation, cache).
    Deformation(String),
    /// The linear algebra failed (a singular or indefinite system: a bug or a degenerate grid).
    LinearSolver(String),
    /// The solution contains a non-finite number; the state is unchanged.
    NonFinite(&'static str),
    /// Writing the fields failed (the folder, the disk).
    Output(String),
    /// A state handed to the model does not fit it (grid, non-finite or impossible values).
    InvalidState(String),
    /// The map mode's map is missing, or the operating point lies outside it; the state is
    /// unchanged.
    Map(String),
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::Param(e) => e.fmt(f),
            ModelError::LinearSolver(m) => write!(f, "pressure solver failed: {m}"),
            ModelError::Deformation(m) => write!(f, "solid model failed: {m}"),
            ModelError::NonFinite(what) => write!(f, "non-finite value in {what}"),
            ModelError::Output(m) => write!(f, "field output failed: {m}"),
            ModelError::InvalidState(m) => write!(f, "invalid state: {m}"),
            ModelError::Map(m) => write!(f, "map mode: {m}"),
        }
    }
}

impl std::error::Error for ModelError {}

impl From<ParamError> for ModelError {
    fn from(e: ParamError) -> Self {
        ModelError::Param(e)
    }
}
