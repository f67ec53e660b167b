//! Fluid properties (physics.md §5): constant, or Roelands viscosity with Dowson–Higginson
//! density and a thermal term. Pressures are absolute in Pa (gauge `p - 1 atm` in the
//! correlations, clamped to `[0, 1 GPa]`, their range of validity), temperatures in K.

use crate::params::{FluidModel, FluidParams};

/// Atmospheric pressure, the zero of the gauge pressure in the correlations, Pa.
pub const P_ATM: f64 = 1.01325e5;
/// Upper end of the correlations' validity, Pa: above it properties are held at their
/// values at this pressure (a rigid film can compute contact pressures of several GPa, where
/// Roelands' viscosity would overflow).
pub const P_MAX_CORRELATION: f64 = 1e9;
/// Roelands' reference pressure, Pa.
const ROELANDS_P0: f64 = 1.96133e8;

/// Properties of the oil at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidState {
    /// Dynamic viscosity, Pa·s.
    pub mu: f64,
    /// Density, kg/m³.
    pub rho: f64,
    /// Bulk modulus `rho / (drho/dp)`, Pa.
    pub bulk_modulus: f64,
}

/// Evaluates the selected fluid model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fluid {
    params: FluidParams,
}

impl Fluid {
    pub fn new(params: FluidParams) -> Self {
        Self { params }
    }

    pub fn is_constant(&self) -> bool {
        self.params.model == FluidModel::Constant
    }

    /// Properties at absolute pressure `p` (Pa) and temperature `t` (K).
    pub fn state(&self, p: f64, t: f64) -> FluidState {
        let f = &self.params;
        match f.model {
            FluidModel::Constant => FluidState {
                mu: f.mu_const,
                rho: f.rho_const,
                bulk_modulus: f.k_const,
            },
            FluidModel::RoelandsDowsonHigginson => {
                let pg = (p - P_ATM).clamp(0.0, P_MAX_CORRELATION);
                let mu =
                    roelands_viscosity(f.roelands_g0, f.roelands_s0, f.roelands_z, pg, t - 273.15);
                let (ratio, dratio_dp) = dowson_higginson(pg);
                let rho = f.rho0 * ratio + f.c_rho_t * (t - f.t_ref);
                FluidState {
                    mu,
                    rho,
                    bulk_modulus: rho / (f.rho0 * dratio_dp),
                }
            }
        }
    }
}

/// Roelands (thesis 5.3): `log10(1000 mu) = G0 (1 + p/p0)^Z (1 + T/135)^(-S0) - 1.2`, with
/// `p` gauge in Pa and `T` in °C; returns `mu` in Pa·s.
pub fn roelands_viscosity(g0: f64, s0: f64, z: f64, p_gauge: f64, t_celsius: f64) -> f64 {
    let exponent =
        g0 * (1.0 + p_gauge / ROELANDS_P0).powf(z) * (1.0 + t_celsius / 135.0).powf(-s0) - 1.2;
    1e-3 * 10f64.powf(exponent)
}

/// Roelands' `G0` that gives viscosity `mu0` (Pa·s) at ambient pressure and `T` (°C).
pub fn roelands_g0_for(mu0: f64, s0: f64, t_celsius: f64) -> f64 {
    ((1000.0 * mu0).log10() + 1.2) * (1.0 + t_celsius / 135.0).powf(s0)
}

/// Dowson–Higginson density ratio `rho/rho0 = 1 + 0.6e-9 p / (1 + 1.7e-9 p)` (gauge `p` in Pa)
/// and its derivative with respect to `p`.
pub fn dowson_higginson(p_gauge: f64) -> (f64, f64) {
    let d = 1.0 + 1.7e-9 * p_gauge;
    (1.0 + 0.6e-9 * p_gauge / d, 0.6e-9 / (d * d))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// validation.md: mu0 = 0.04 Pa·s, isothermal Roelands with Z = 0.60789.
    #[test]
    fn roelands_matches_validation_table() {
        let t = 40.0;
        let g0 = roelands_g0_for(0.04, 1.2, t);
        for (p_mpa, ratio) in [
            (10.0, 1.219),
            (50.0, 2.599),
            (100.0, 6.275),
            (200.0, 31.19),
            (500.0, 1779.0),
            (1000.0, 4.061e5),
        ] {
            let mu = roelands_viscosity(g0, 1.2, 0.60789, p_mpa * 1e6, t);
            let r = mu / 0.04;
            assert!(
                (r / ratio - 1.0).abs() < 2e-3,
                "p = {p_mpa} MPa: {r} vs {ratio}"
            );
        }
    }

    #[test]
    fn reference_oil_is_iso_vg_32() {
        let nu40 = roelands_viscosity(3.6, 1.2, 0.6, 0.0, 40.0) / 870.0;
        let nu100 = roelands_viscosity(3.6, 1.2, 0.6, 0.0, 100.0) / 870.0;
        assert!(
            (nu40 * 1e6 - 32.0).abs() < 2.0,
            "nu40 = {} mm²/s",
            nu40 * 1e6
        );
        assert!(
            (nu100 * 1e6 - 5.4).abs() < 0.5,
            "nu100 = {} mm²/s",
            nu100 * 1e6
        );
    }

    #[test]
    fn dowson_higginson_matches_validation_table() {
        for (p_mpa, ratio) in [
            (10.0, 1.00590),
            (50.0, 1.02765),
            (100.0, 1.05128),
            (200.0, 1.08955),
            (500.0, 1.16216),
            (1000.0, 1.22222),
        ] {
            let (r, _) = dowson_higginson(p_mpa * 1e6);
            assert!((r - ratio).abs() < 1e-5, "p = {p_mpa} MPa: {r} vs {ratio}");
        }
    }

    #[test]
    fn bulk_modulus_is_consistent_with_density() {
        let fluid = Fluid::new(FluidParams {
            model: FluidModel::RoelandsDowsonHigginson,
            ..Default::default()
        });
        let (p, t, dp) = (30e6, 320.0, 1e3);
        let s = fluid.state(p, t);
        let drho = (fluid.state(p + dp, t).rho - fluid.state(p - dp, t).rho) / (2.0 * dp);
        assert!((s.bulk_modulus - s.rho / drho).abs() < 1e-6 * s.bulk_modulus);
    }
}
