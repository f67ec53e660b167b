//! External loads on the piston (physics.md §2, thesis Fig. 2.1), reduced to the 4-vector at
//! the gap ends.
//!
//! Axial balance (positive out of the bore): `F_SK cos(beta) = F_DK + F_TK + m_K a_K`, with the
//! stroke acceleration `a_K` positive into the bore as in [`crate::motion::kinematics`]. (physics.md
//! writes the inertia as `F_aK = -m_K a_K` for an acceleration counted out of the bore; it is
//! the same force.) The swash-plate reaction's side component `F_SK sin(beta)` has a fixed
//! direction in the housing (towards ODC): in the piston frame it is
//! `(cos phi, -sin phi) F_SK sin(beta)` (radial, tangential), acting at the ball centre.
//! The centrifugal force `m_K omega² R_B` acts radially at the centre of mass; the slipper
//! friction `F_TG = mu omega R_B A_slipper / h_G` acts against the rotation at the slipper
//! running face. Radial inertia of the piston's micro-motion is neglected (quasi-static
//! balance, as in the thesis).

use crate::Vec4;
use crate::motion::kinematics::{GapExtent, PistonMotion};
use crate::params::Geometry;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The operating point that loads the piston during one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadCase {
    /// Shaft angle, rad.
    pub phi: f64,
    /// Shaft speed, rad/s.
    pub omega: f64,
    /// Swash angle, rad.
    pub beta: f64,
    /// Chamber pressure (absolute), Pa.
    pub p_dc: f64,
    /// Case pressure (absolute), Pa.
    pub p_case: f64,
    pub motion: PistonMotion,
    pub extent: GapExtent,
    /// Slipper friction coefficient `mu A_slipper / h_G`, N·s/m (0 switches it off).
    pub slipper_drag: f64,
}

/// The external loads of one instant, each in N.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ExternalLoads {
    /// Chamber pressure on the piston's flat end (net of case pressure), out of the bore.
    pub f_dk: f64,
    /// Inertia term `m_K a_K` of the axial balance.
    pub f_ak: f64,
    /// Swash-plate reaction, normal to the plate.
    pub f_sk: f64,
    /// Centrifugal force, radially outward.
    pub f_wk: f64,
    /// Slipper friction, against the rotation.
    pub f_tg: f64,
    /// Total radial force in the piston frame (x_K, y_K).
    pub radial: [f64; 2],
    /// Everything reduced to the gap ends.
    pub vector: [f64; 4],
}

impl ExternalLoads {
    pub fn vector(&self) -> Vec4 {
        Vec4::from(self.vector)
    }
}

/// Splits a radial force `(fx, fy)` at axial position `zeta` onto the two gap ends.
pub fn reduce_point_force(extent: &GapExtent, zeta: f64, fx: f64, fy: f64) -> Vec4 {
    let s = extent.y_of(zeta) / extent.length();
    Vec4::new(fx * (1.0 - s), fy * (1.0 - s), fx * s, fy * s)
}

/// External loads for a load case, given the current gap friction force `f_tk` (N, positive
/// out of the bore).
pub fn external_loads(geometry: &Geometry, case: &LoadCase, f_tk: f64) -> ExternalLoads {
    let g = geometry;
    let area_k = PI * g.d_k * g.d_k / 4.0;
    let f_dk = (case.p_dc - case.p_case) * area_k;
    let f_ak = g.m_k * case.motion.acceleration;
    let f_sk = (f_dk + f_tk + f_ak) / case.beta.cos();
    let side = f_sk * case.beta.sin();
    let (sin, cos) = case.phi.sin_cos();
    let f_wk = g.m_k * case.omega * case.omega * g.r_b();
    let f_tg = case.slipper_drag * case.omega * g.r_b();
    let ball = case.extent.zeta_ball(g);
    let v = reduce_point_force(&case.extent, ball, side * cos, -side * sin)
        + reduce_point_force(&case.extent, ball + g.l_sk, f_wk, 0.0)
        + reduce_point_force(&case.extent, ball - g.l_g, 0.0, -f_tg);
    ExternalLoads {
        f_dk,
        f_ak,
        f_sk,
        f_wk,
        f_tg,
        radial: [side * cos + f_wk, -side * sin - f_tg],
        vector: v.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::kinematics::piston_motion;

    #[test]
    fn reduction_keeps_force_and_moment() {
        let g = Geometry::default();
        let extent = GapExtent::new(&g, 5e-3);
        let zeta = extent.zeta_ball(&g);
        let v = reduce_point_force(&extent, zeta, 100.0, -40.0);
        // Force.
        assert!((v[0] + v[2] - 100.0).abs() < 1e-9 && (v[1] + v[3] + 40.0).abs() < 1e-9);
        // Moment about the DC end: case-end share times the gap length.
        let arm = extent.y_of(zeta);
        assert!((v[2] * extent.length() - 100.0 * arm).abs() < 1e-9);
    }

    #[test]
    fn side_load_is_the_swash_reaction_at_320_bar() {
        let g = Geometry::default();
        let beta = 14f64.to_radians();
        let phi = 90f64.to_radians();
        let motion = piston_motion(&g, phi, 0.0, beta);
        let case = LoadCase {
            phi,
            omega: 0.0,
            beta,
            p_dc: 321e5,
            p_case: 1e5,
            motion,
            extent: GapExtent::new(&g, motion.stroke),
            slipper_drag: 0.0,
        };
        let loads = external_loads(&g, &case, 0.0);
        let f_dk = 320e5 * PI * g.d_k * g.d_k / 4.0;
        assert!((loads.f_dk - f_dk).abs() < 1e-6);
        // At 90° the side load is purely tangential, against the rotation: F_DK tan(beta).
        assert!(loads.radial[0].abs() < 1e-9 * f_dk);
        assert!((loads.radial[1] + f_dk * beta.tan()).abs() < 1e-6 * f_dk);
    }
}
