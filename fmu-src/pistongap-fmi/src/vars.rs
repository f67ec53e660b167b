//! The FMUs' variables, generated at build time from `modelDescription/variables.toml` (the
//! PistonGap FMU, this module) and `modelDescription/circuit.toml` (the circuit FMU,
//! [`circuit`]), the same sources as their modelDescription.xml, so the two cannot drift.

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

/// One variable as modelDescription.xml declares it; `V` the model's variable enum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VarInfoOf<V> {
    pub var: V,
    pub name: &'static str,
    pub vr: u32,
    pub kind: Kind,
    pub causality: Causality,
    pub variability: Variability,
    pub start: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

/// A mutable view of one parameter or input, whatever its Rust type.
pub enum Slot<'a> {
    Real(&'a mut f64),
    Count(&'a mut usize),
    Bool(&'a mut bool),
    Enum(&'a mut dyn EnumSlot),
}

/// A Rust enum that is an FMI Enumeration: its item values (generated from the
/// enumeration's items).
pub trait EnumSlot {
    fn get(&self) -> i32;
    /// Takes an item's value; `false` (and unchanged) for a value of no item.
    fn set(&mut self, value: i32) -> bool;
}

impl Slot<'_> {
    /// The value as FMI carries it in a double.
    pub fn value(&self) -> f64 {
        match self {
            Slot::Real(x) => **x,
            Slot::Count(n) => **n as f64,
            Slot::Bool(b) => f64::from(u8::from(**b)),
            Slot::Enum(e) => f64::from(e.get()),
        }
    }

    /// Stores a value already checked against the variable's range; `false` if an
    /// Enumeration has no item of that value.
    pub fn assign(self, v: f64) -> bool {
        match self {
            Slot::Real(x) => *x = v,
            Slot::Count(n) => *n = v as usize,
            Slot::Bool(b) => *b = v != 0.0,
            Slot::Enum(e) => return e.set(v as i32),
        }
        true
    }
}

/// A PistonGap variable.
pub type VarInfo = VarInfoOf<Var>;

include!(concat!(env!("OUT_DIR"), "/variables.rs"));

/// The circuit FMU's variables.
pub mod circuit {
    #![allow(clippy::approx_constant)]
    use super::{Causality, EnumSlot, Kind, Slot, Variability};

    /// A circuit variable.
    pub type VarInfo = super::VarInfoOf<Var>;

    include!(concat!(env!("OUT_DIR"), "/circuit_variables.rs"));
}
