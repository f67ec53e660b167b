//! The high-definition model (physics.md §11, thesis ch. 5–6): where the standard grid lets
//! the film collapse, patches of the film resolved on refined levels, with the half-space
//! deformation of the pressure they add.
//!
//! What is here so far: [`patch`] finds the patches (the cells with correction stress, grown
//! over the thin film around them) and [`halfspace`] is the elastic half-space of both
//! surfaces under uniform pressure on rectangles (Love), with the factor of the thesis' (5.1)
//! settled against the exact solution. [`levels`] refines a patch, [`solve`] solves its film on
//! uniformly refined cells and [`composite`] on the adaptive levels' leaves,
//! [`analysis`] is the thesis' ch. 5 patch study, and [`line_contact`] checks the ingredients
//! at GPa pressures on a smooth EHL line contact.

pub mod analysis;
pub mod composite;
pub mod halfspace;
pub mod integrated;
pub mod levels;
pub mod line_contact;
pub mod patch;
pub mod solve;
