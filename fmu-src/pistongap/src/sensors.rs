//! Pressure sensors behind a capillary hole in the bore, as on the EHD test rig (thesis §7.1,
//! physics.md §12): what such a sensor shows is not the film pressure at its hole.
//!
//! The film around the hole is the land of a radial hydrostatic bearing, from the hole's
//! radius `R_i` to `R_o`; to raise the pressure `p_s` of the sensor's volume `V_s` oil must flow
//! in through that land (7.1–7.3), so the sensor follows the film pressure `p_g` with a lag
//! (7.4):
//!
//! ```text
//! tau dp_s/dt + p_s = p_g,    tau = 6 V_s mu ln(R_o / R_i) / (K pi h^3)
//! ```
//!
//! `h`, `mu` and `K` are the film's at the hole (bilinear between the cell centres; `K` from the
//! cell's density and compressibility, so an incompressible oil gives `tau = 0`). Over an
//! internal step the equation is integrated exactly with the values at the step's end:
//! `p_s <- p_g + (p_s - p_g) exp(-dt / tau)`, stable for any `tau`. Decisions, named: the
//! film at the hole is taken no thinner than `h_min` (the contact floor; a penetrating film
//! would give an infinite lag); the sensor's flow is not taken from the film (the thesis
//! computes the sensors from the simulated film the same way); where the piston has left
//! the hole, the hole sees the chamber (towards the chamber end of the bushing) or the case
//! (towards its case end, and beyond it) and follows it at once.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::grid::GapGrid;
use crate::numerics::interp::bilinear_periodic;

/// Sensors along the bore.
pub const SENSORS: usize = 3;

/// Where the sensors sit and what they are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
    /// Each hole's axial position, m from the bushing's chamber end.
    pub z: [f64; SENSORS],
    /// Each hole's angle in the bore's frame (from the x axis of `e_DC_x` towards y), rad.
    pub angle: [f64; SENSORS],
    /// The sensor's volume behind the hole `V_s`, m³.
    pub volume: f64,
    /// The hole's radius `R_i`, m.
    pub r_hole: f64,
    /// The outer radius of the land around the hole that feeds it, `R_o`, m.
    pub r_land: f64,
}

impl SensorParams {
    /// Holes at a quarter, half and three quarters of a bushing of length `l_f`, 120° apart.
    /// The rig's 0.3 mm hole; the land (three hole radii) and the volume (10 mm³, a small
    /// piezoresistive cell) are assumptions (the thesis' Table 7.2 is not in the text).
    pub fn reference(l_f: f64) -> Self {
        Self {
            z: [0.25, 0.5, 0.75].map(|s| s * l_f),
            angle: [0.0, 120.0, 240.0].map(f64::to_radians),
            volume: 10e-9,
            r_hole: 0.15e-3,
            r_land: 0.45e-3,
        }
    }

    /// `6 V_s ln(R_o / R_i) / pi`: the lag `tau` is this times `mu / (K h^3)`.
    fn lag_factor(&self) -> f64 {
        6.0 * self.volume * (self.r_land / self.r_hole).ln() / PI
    }
}

/// What the film shows a sensor's hole at an instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtHole {
    /// The film pressure there, Pa.
    pub p: f64,
    /// The sensor's time constant there, s (0: it follows at once).
    pub tau: f64,
}

/// The film at the holes: the cell fields of `grid` (pressure, film, viscosity, density and
/// its derivative by pressure), the gap's DC end `offset` m from the bushing's chamber end,
/// the chamber and case pressures for holes the gap does not cover.
pub struct FilmAtHoles<'a> {
    pub grid: &'a GapGrid,
    pub p: &'a [f64],
    pub h: &'a [f64],
    pub mu: &'a [f64],
    pub rho: &'a [f64],
    pub drho_dp: &'a [f64],
    pub offset: f64,
    pub h_min: f64,
    pub p_dc: f64,
    pub p_case: f64,
}

impl FilmAtHoles<'_> {
    /// What hole `k` of `s` sees.
    pub fn at(&self, s: &SensorParams, k: usize) -> AtHole {
        let g = self.grid;
        let y = s.z[k] - self.offset;
        if y < 0.0 {
            return AtHole {
                p: self.p_dc,
                tau: 0.0,
            };
        }
        if y > g.length {
            return AtHole {
                p: self.p_case,
                tau: 0.0,
            };
        }
        let x = s.angle[k].rem_euclid(std::f64::consts::TAU) / g.dtheta() - 0.5;
        let w = bilinear_periodic(x, y / g.dy() - 0.5, g.n_circ, g.n_axial);
        let mean = |f: &[f64]| w.iter().map(|&(c, a)| a * f[c]).sum::<f64>();
        let h = mean(self.h).max(self.h_min);
        // mu / K = mu drho_dp / rho.
        let mu_over_k = mean(self.mu) * mean(self.drho_dp) / mean(self.rho);
        AtHole {
            p: mean(self.p),
            tau: s.lag_factor() * mu_over_k / h.powi(3),
        }
    }
}

/// The sensors' pressures `p_s` one internal step `dt` on, towards what the holes see at its
/// end (`dt` infinite: settled at it; 0: unchanged, but for holes that follow at once).
pub fn advance(p_s: &mut [f64; SENSORS], holes: [AtHole; SENSORS], dt: f64) {
    for (p, hole) in p_s.iter_mut().zip(holes) {
        let decay = if hole.tau > 0.0 {
            (-dt / hole.tau).exp()
        } else {
            0.0
        };
        *p = hole.p + (*p - hole.p) * decay;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cell fields of a uniform film of `h` at pressure `p` (viscosity 0.03 Pa s, bulk
    /// modulus 1.6 GPa).
    fn uniform(grid: &GapGrid, h: f64, p: f64) -> [Vec<f64>; 5] {
        let n = grid.len();
        [
            vec![p; n],
            vec![h; n],
            vec![0.03; n],
            vec![870.0; n],
            vec![870.0 / 1.6e9; n],
        ]
    }

    /// `fields` seen by the holes, the gap's DC end `offset` m into the bushing; chamber at
    /// 300 bar, case at 1 bar.
    fn seen<'a>(grid: &'a GapGrid, fields: &'a [Vec<f64>; 5], offset: f64) -> FilmAtHoles<'a> {
        let [p, h, mu, rho, drho_dp] = fields;
        FilmAtHoles {
            grid,
            p,
            h,
            mu,
            rho,
            drho_dp,
            offset,
            h_min: 0.1e-6,
            p_dc: 300e5,
            p_case: 1e5,
        }
    }

    #[test]
    fn the_lag_is_the_hydrostatic_land_s_and_a_step_is_followed_exponentially() {
        let grid = GapGrid::new(36, 20, 9.5e-3, 30e-3);
        let s = SensorParams::reference(30e-3);
        let fields = uniform(&grid, 10e-6, 200e5);
        let film = seen(&grid, &fields, 0.0);
        // (7.4) by hand: 6 V mu ln(R_o/R_i) / (K pi h^3).
        let tau = 6.0 * 10e-9 * 0.03 * 3f64.ln() / (1.6e9 * PI * 1e-15);
        let holes = [0, 1, 2].map(|k| film.at(&s, k));
        for hole in holes {
            assert!((hole.p - 200e5).abs() < 1e-6, "{hole:?}");
            assert!(
                (hole.tau / tau - 1.0).abs() < 1e-12,
                "{} vs {tau}",
                hole.tau
            );
        }
        // From 1 bar, many small steps and one long one reach 1 - e^-1 of the step at t = tau.
        let mut fine = [1e5; SENSORS];
        for _ in 0..1000 {
            advance(&mut fine, holes, tau / 1000.0);
        }
        let mut one = [1e5; SENSORS];
        advance(&mut one, holes, tau);
        let expected = 200e5 + (1e5 - 200e5) * (-1f64).exp();
        assert!((fine[0] - expected).abs() < 1e-6 * 200e5, "{}", fine[0]);
        assert!((one[0] - expected).abs() < 1e-6 * 200e5, "{}", one[0]);
        // A film half as thick lags eight times as long.
        let thin = vec![5e-6; grid.len()];
        let film_thin = FilmAtHoles { h: &thin, ..film };
        assert!((film_thin.at(&s, 0).tau / tau - 8.0).abs() < 1e-9);
    }

    #[test]
    fn holes_the_gap_does_not_cover_see_the_chamber_or_the_case_at_once() {
        let grid = GapGrid::new(36, 20, 9.5e-3, 20e-3);
        let s = SensorParams::reference(30e-3);
        let fields = uniform(&grid, 10e-6, 200e5);
        // The gap starts 10 mm into the bushing and is 20 mm long: the first hole (7.5 mm)
        // sees the chamber; moved past its case end, the last (22.5 mm) sees the case.
        let film = seen(&grid, &fields, 10e-3);
        assert_eq!(film.at(&s, 0), AtHole { p: 300e5, tau: 0.0 });
        assert!(film.at(&s, 1).tau > 0.0);
        let behind = FilmAtHoles {
            offset: 0.0,
            grid: &GapGrid::new(36, 20, 9.5e-3, 15e-3),
            ..film
        };
        assert_eq!(behind.at(&s, 2), AtHole { p: 1e5, tau: 0.0 });
        let mut p_s = [50e5; SENSORS];
        advance(&mut p_s, [0, 1, 2].map(|k| film.at(&s, k)), 1e-9);
        assert_eq!(p_s[0], 300e5);
        assert!(
            p_s[1] < 51e5,
            "a 10 µm film lets the sensor follow slowly: {}",
            p_s[1]
        );
    }
}
