//! Swash-plate kinematics and the gap's axial extent (physics.md §1).
//!
//! Axial positions `zeta` are measured along the bore from the block's top face (case side)
//! into the block (towards the chamber). The bushing spans `[l_e, l_e + l_F]`; the piston's
//! gap surface spans `[zeta_flat - l_KG, zeta_flat - l_ch]`, where the flat end sits at
//! `zeta_flat = length_B - length_canal_B - l_Z0 + s_K`. The gap is their overlap.

use crate::params::Geometry;
use serde::{Deserialize, Serialize};

/// Axial motion of the piston into the bore, measured from ODC.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PistonMotion {
    /// Stroke `s_K = R_B tan(beta) (1 - cos phi)`, m.
    pub stroke: f64,
    /// Stroke velocity `v_K` (positive into the bore), m/s.
    pub velocity: f64,
    /// Stroke acceleration `a_K` (positive into the bore), m/s².
    pub acceleration: f64,
}

/// Piston motion at shaft angle `phi` (rad, 0 = ODC), speed `omega` (rad/s) and swash angle
/// `beta` (rad). Speed and swash angle are held constant over an internal step (the FMU's
/// inputs are piecewise constant), so their rates do not enter.
pub fn piston_motion(geometry: &Geometry, phi: f64, omega: f64, beta: f64) -> PistonMotion {
    let k = geometry.r_b() * beta.tan();
    let (sin, cos) = phi.sin_cos();
    PistonMotion {
        stroke: k * (1.0 - cos),
        velocity: k * omega * sin,
        acceleration: k * omega * omega * cos,
    }
}

/// Where the gap is along the bore, for one piston position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GapExtent {
    /// DC end of the gap, m from the block top face.
    pub zeta_dc: f64,
    /// Case end of the gap, m from the block top face.
    pub zeta_case: f64,
    /// Position of the piston's flat end, m from the block top face.
    pub zeta_flat: f64,
}

impl GapExtent {
    pub fn new(geometry: &Geometry, stroke: f64) -> Self {
        let g = geometry;
        let zeta_flat = g.length_b - g.length_canal_b - g.l_z0 + stroke;
        Self {
            zeta_dc: (g.l_e + g.l_f).min(zeta_flat - g.l_ch),
            zeta_case: g.l_e.max(zeta_flat - g.l_kg),
            zeta_flat,
        }
    }

    /// Gap length `l_gap`, m.
    pub fn length(&self) -> f64 {
        self.zeta_dc - self.zeta_case
    }

    /// Axial coordinate `y` of the fluid grid (from the DC end) of bore position `zeta`.
    pub fn y_of(&self, zeta: f64) -> f64 {
        self.zeta_dc - zeta
    }

    /// Ball-joint centre, m from the block top face (negative: outside the block).
    pub fn zeta_ball(&self, geometry: &Geometry) -> f64 {
        self.zeta_flat - geometry.l_k
    }
}

/// Shortest and longest gap over a revolution at swash angle `beta_max`, m.
pub fn gap_length_range(geometry: &Geometry, beta_max: f64) -> (f64, f64) {
    let full_stroke = 2.0 * geometry.r_b() * beta_max.tan();
    let a = GapExtent::new(geometry, 0.0).length();
    let b = GapExtent::new(geometry, full_stroke).length();
    (a.min(b), a.max(b))
}

/// The ideal valve plate of reference-pump.md: chamber pressure `p_lp` over the suction stroke
/// (180..360°), `p_hp` over the displacement stroke (0..180°), with linear transitions of
/// `transition` (rad) centred at ODC and IDC. `phi` in rad, any range. (The examples' Python
/// twin is `example-systems/pistongap_sim.py`.)
pub fn ideal_valve_plate(phi: f64, p_lp: f64, p_hp: f64, transition: f64) -> f64 {
    let d = phi.rem_euclid(std::f64::consts::TAU);
    let ramp = |x: f64| ((x + 0.5 * transition) / transition).clamp(0.0, 1.0);
    let pi = std::f64::consts::PI;
    p_lp + (p_hp - p_lp) * (ramp(d) - ramp(d - pi) + ramp(d - 2.0 * pi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_pump_gap_shrinks_from_full_bushing_to_about_27_mm() {
        let g = Geometry::default();
        let beta = 14f64.to_radians();
        let at = |phi_deg: f64| {
            let m = piston_motion(&g, phi_deg.to_radians(), 1.0, beta);
            GapExtent::new(&g, m.stroke).length()
        };
        assert!((at(0.0) - 34.1e-3).abs() < 1e-12);
        assert!(
            (at(180.0) - 27.11e-3).abs() < 0.01e-3,
            "IDC gap {}",
            at(180.0)
        );
        // The case end of the gap surface enters the bushing near 109.5° and leaves near 250.5°.
        assert!((at(109.0) - 34.1e-3).abs() < 1e-12);
        assert!(at(110.0) < 34.1e-3);
        assert!((at(251.0) - 34.1e-3).abs() < 1e-12);
    }

    #[test]
    fn stroke_velocity_is_the_derivative_of_stroke() {
        let g = Geometry::default();
        let (omega, beta, phi) = (261.8, 0.2, 1.1);
        let dphi = 1e-6;
        let s = |p| piston_motion(&g, p, omega, beta).stroke;
        let v_num = (s(phi + dphi) - s(phi - dphi)) / (2.0 * dphi) * omega;
        let m = piston_motion(&g, phi, omega, beta);
        assert!((m.velocity - v_num).abs() < 1e-6 * m.velocity.abs());
        let v = |p| piston_motion(&g, p, omega, beta).velocity;
        let a_num = (v(phi + dphi) - v(phi - dphi)) / (2.0 * dphi) * omega;
        assert!((m.acceleration - a_num).abs() < 1e-5 * m.acceleration.abs());
    }

    #[test]
    fn valve_plate_ramps_around_the_dead_centres() {
        let p =
            |deg: f64| ideal_valve_plate(deg.to_radians(), 1e5, 320e5, 20f64.to_radians()) / 1e5;
        for (deg, bar) in [
            (0.0, 160.5),
            (10.0, 320.0),
            (90.0, 320.0),
            (175.0, 240.25),
            (180.0, 160.5),
            (190.0, 1.0),
            (270.0, 1.0),
            (355.0, 80.75),
            (720.0, 160.5),
        ] {
            assert!((p(deg) - bar).abs() < 1e-9, "{deg}°: {} bar", p(deg));
        }
    }
}
