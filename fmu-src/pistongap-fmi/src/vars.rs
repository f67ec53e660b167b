//! The FMU's variables, generated at build time from `modelDescription/variables.toml` (the
//! same source as modelDescription.xml, so the two cannot drift).

// Start values like 1.5707963267948966 (90°) are data, not approximations of a constant.
#![allow(clippy::approx_constant)]

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
    Enumeration,
    String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Independent,
    Input,
    Output,
    Parameter,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// One variable as modelDescription.xml declares it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VarInfo {
    pub var: Var,
    pub name: &'static str,
    pub vr: u32,
    pub kind: Kind,
    pub causality: Causality,
    pub variability: Variability,
    pub start: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

include!(concat!(env!("OUT_DIR"), "/variables.rs"));
