//! Numerics used by several parts of the model, each in one place: the direct sparse solver
//! ([`linsolve`]), interpolation ([`interp`]) and Anderson acceleration ([`anderson`]).

pub mod anderson;
pub mod interp;
pub mod linsolve;
