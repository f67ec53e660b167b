//! The elastic bodies around the gap (physics.md §7): finite elements ([`fe`]), the
//! influence matrices of tubes ([`influence`]) and of meshed bodies ([`mesh_influence`]), the
//! program's own mesh of the block sector ([`block_mesh`]), and the coupling of the film
//! pressure with both bodies' deformation ([`coupling`]).

pub mod block_mesh;
pub mod cache;
pub mod contact;
pub mod coupling;
pub mod fe;
pub mod influence;
pub mod mesh_influence;
