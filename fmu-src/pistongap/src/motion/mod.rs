//! The piston's motion (physics.md §1, §2, §10): the swash-plate [`kinematics`], the external
//! [`loads`] reduced to the gap ends, the correction stress of a collapsing film
//! ([`contact`]), the force [`balance`] that finds the axis velocities, and the displacement
//! [`chamber`] whose pressure the valve plate and the leakage build up.

pub mod balance;
pub mod chamber;
pub mod contact;
pub mod kinematics;
pub mod loads;
