//! Numerics used by several parts of the model, each in one place: the direct sparse solver
//! ([`linsolve`]), interpolation ([`interp`]), Anderson acceleration ([`anderson`]) and the
//! hierarchical low-rank form of dense influence matrices ([`hmatrix`]).

pub mod anderson;
pub mod hmatrix;
pub mod interp;
pub mod linsolve;
