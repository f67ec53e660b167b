//! Heat (physics.md §6): the energy equation of the film ([`film`]), steady conduction in
//! a solid ([`conduction`]).

pub mod conduction;
pub mod film;
