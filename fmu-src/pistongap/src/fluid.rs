//! Fluid properties (physics.md §5): constant; Roelands viscosity with Dowson–Higginson
//! density and a thermal term; or a (p, T) table ([`OilTable`]) that blends smoothly into
//! Roelands and Dowson–Higginson above its highest pressure (the thesis' empirical fit to
//! measured data up to 137.8 MPa, valid to 1 GPa through the blend). Pressures are absolute
//! in Pa (gauge `p - 1 atm` in the correlations, clamped to `[0, 1 GPa]`, their range of
//! validity), temperatures in K.

use crate::numerics::interp::monotone_hermite;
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
#[derive(Debug, Clone, PartialEq)]
pub struct Fluid {
    params: FluidParams,
    table: OilTable,
}

impl Fluid {
    /// The model of `params`; the tabulated model uses [`OilTable::reference_oil`].
    pub fn new(params: FluidParams) -> Self {
        Self {
            table: OilTable::reference_oil(&params),
            params,
        }
    }

    /// The tabulated model with a table of one's own (measured data).
    pub fn with_table(params: FluidParams, table: OilTable) -> Self {
        Self { params, table }
    }

    /// The temperatures the tabulated model's table covers, K (`None` for the other models,
    /// whose correlations hold at any temperature).
    pub fn table_temperatures(&self) -> Option<(f64, f64)> {
        (self.params.model == FluidModel::Tabulated).then(|| self.table.temperatures())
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
            FluidModel::RoelandsDowsonHigginson => correlations(f, p, t),
            FluidModel::Tabulated => self.table.state(f, p, t),
        }
    }

    /// The viscosity at absolute pressure `p` (Pa) and temperature `t` (K), Pa·s, and the
    /// slope of its logarithm in the temperature, 1/K: in closed form for the correlations,
    /// zero for the constant oil, a difference over 0.01 K for a table (whose interpolation
    /// has kinks at its temperatures).
    pub fn viscosity_and_log_slope(&self, p: f64, t: f64) -> (f64, f64) {
        const DT: f64 = 0.01;
        let f = &self.params;
        match f.model {
            FluidModel::Constant => (f.mu_const, 0.0),
            FluidModel::RoelandsDowsonHigginson => {
                let pg = (p - P_ATM).clamp(0.0, P_MAX_CORRELATION);
                let t_c = t - 273.15;
                let (g0, s0, z) = (f.roelands_g0, f.roelands_s0, f.roelands_z);
                let factor = roelands_factor(s0, z, pg, t_c);
                let mu = roelands_of_factor(g0, factor);
                // d ln mu / dT = ln 10 G0 d(factor)/dT, d ln(factor)/dT = -S0 / (135 + T).
                let slope = -std::f64::consts::LN_10 * g0 * factor * s0 / (135.0 + t_c);
                (mu, slope)
            }
            FluidModel::Tabulated => {
                let (a, b) = (self.state(p, t).mu, self.state(p, t + DT).mu);
                (a, (b / a).ln() / DT)
            }
        }
    }
}

/// Roelands and Dowson–Higginson at absolute `p` (Pa), `t` (K).
pub(crate) fn correlations(f: &FluidParams, p: f64, t: f64) -> FluidState {
    let pg = (p - P_ATM).clamp(0.0, P_MAX_CORRELATION);
    let mu = roelands_viscosity(f.roelands_g0, f.roelands_s0, f.roelands_z, pg, t - 273.15);
    let (ratio, dratio_dp) = dowson_higginson(pg);
    let rho = f.rho0 * ratio + f.c_rho_t * (t - f.t_ref);
    // Outside the range the slope at the clamp is reported, so that the bulk modulus stays
    // finite and continuous.
    FluidState {
        mu,
        rho,
        bulk_modulus: rho / (f.rho0 * dratio_dp),
    }
}

/// Oil properties on a (p, T) grid: `ln mu` and `rho` by monotone cubic Hermite
/// interpolation in `p` (Fritsch–Carlson slopes, so the bulk modulus `rho / (drho/dp)` is
/// continuous) and linear interpolation in `T`; held at the edge values outside the table's
/// temperatures and below its lowest pressure. Above `blend_start` the values turn smoothly
/// (a C¹ smoothstep in `p` up to the table's highest pressure) into Roelands and
/// Dowson–Higginson scaled to match the table there, which carry them to 1 GPa.
#[derive(Debug, Clone, PartialEq)]
pub struct OilTable {
    /// Absolute pressures, Pa, increasing.
    pub p: Vec<f64>,
    /// Temperatures, K, increasing.
    pub t: Vec<f64>,
    /// Viscosity, Pa·s, and density, kg/m³, at `(p[i], t[j])`, index `i * t.len() + j`.
    pub mu: Vec<f64>,
    pub rho: Vec<f64>,
    /// Where the blend into the correlations begins, Pa (below the highest table pressure).
    pub blend_start: f64,
}

/// The viscosities a film can be solved with, Pa·s: beyond them the film's flow coefficients
/// `h³/(12 mu)` of neighbouring cells differ by more than the solver's precision.
pub const MU_RANGE: (f64, f64) = (1e-5, 1e12);

/// The largest viscosity at ambient pressure a liquid lubricant has, Pa·s (oils: 1e-3 … 1).
pub const MU_AMBIENT_MAX: f64 = 10.0;

/// Highest pressure of the thesis' measured oil data, Pa (absolute).
pub const TABLE_P_MAX: f64 = 137.8e6 + P_ATM;

impl OilTable {
    /// Checks and builds a table.
    pub fn new(
        p: Vec<f64>,
        t: Vec<f64>,
        mu: Vec<f64>,
        rho: Vec<f64>,
        blend_start: f64,
    ) -> Result<Self, String> {
        let n = p.len() * t.len();
        if p.len() < 3 || t.is_empty() || mu.len() != n || rho.len() != n {
            return Err(format!(
                "oil table: {} pressures (at least 3), {} temperatures, {} viscosities and {} densities (need {n})",
                p.len(),
                t.len(),
                mu.len(),
                rho.len()
            ));
        }
        let increasing = |v: &[f64]| v.windows(2).all(|w| w[1] > w[0]);
        if !increasing(&p) || !increasing(&t) {
            return Err("oil table: pressures and temperatures must increase".into());
        }
        if let Some(bad) = mu
            .iter()
            .chain(&rho)
            .find(|v| !(v.is_finite() && **v > 0.0))
        {
            return Err(format!(
                "oil table: property {bad} is not finite and positive"
            ));
        }
        let p_max = *p.last().expect("checked");
        if !(blend_start > p[0] && blend_start < p_max) {
            return Err(format!(
                "oil table: blend_start = {blend_start} Pa must lie inside ({}, {p_max}) Pa",
                p[0]
            ));
        }
        Ok(Self {
            p,
            t,
            mu,
            rho,
            blend_start,
        })
    }

    /// A table from CSV text: a header `p_Pa,T_K,mu_Pa_s,rho_kg_m3`, then one row per point
    /// of a full grid of pressures (absolute) and temperatures, in any order (`#` starts a
    /// comment line). The blend into the correlations starts at 80 % of the pressure range.
    pub fn from_csv(text: &str) -> Result<Self, String> {
        let mut lines = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'));
        let header: Vec<&str> = lines
            .next()
            .ok_or("oil table: empty file")?
            .split(',')
            .map(str::trim)
            .collect();
        if header != ["p_Pa", "T_K", "mu_Pa_s", "rho_kg_m3"] {
            return Err(format!(
                "oil table: the header must be p_Pa,T_K,mu_Pa_s,rho_kg_m3, not {}",
                header.join(",")
            ));
        }
        let mut rows = Vec::new();
        for (n, line) in lines.enumerate() {
            let v: Result<Vec<f64>, _> = line.split(',').map(|x| x.trim().parse::<f64>()).collect();
            match v {
                Ok(v) if v.len() == 4 && v.iter().all(|x| x.is_finite()) => {
                    rows.push([v[0], v[1], v[2], v[3]])
                }
                Ok(v) if v.len() == 4 => {
                    return Err(format!(
                        "oil table: row {} has a value that is not a finite number: {line}",
                        n + 1
                    ));
                }
                _ => {
                    return Err(format!(
                        "oil table: row {} is not four numbers: {line}",
                        n + 1
                    ));
                }
            }
        }
        let axis = |k: usize| {
            let mut a: Vec<f64> = rows.iter().map(|r| r[k]).collect();
            a.sort_by(f64::total_cmp);
            a.dedup();
            a
        };
        let (p, t) = (axis(0), axis(1));
        let (mut mu, mut rho) = (
            vec![f64::NAN; p.len() * t.len()],
            vec![f64::NAN; p.len() * t.len()],
        );
        for r in &rows {
            let i = p.partition_point(|&x| x < r[0]);
            let j = t.partition_point(|&x| x < r[1]);
            let k = i * t.len() + j;
            if !mu[k].is_nan() {
                return Err(format!(
                    "oil table: p = {} Pa, T = {} K appears twice",
                    r[0], r[1]
                ));
            }
            (mu[k], rho[k]) = (r[2], r[3]);
        }
        if let Some(k) = mu.iter().position(|v| v.is_nan()) {
            return Err(format!(
                "oil table: no row for p = {} Pa, T = {} K (the rows must fill a grid)",
                p[k / t.len()],
                t[k % t.len()]
            ));
        }
        let nt = t.len();
        for (k, &m) in mu.iter().enumerate() {
            if !(MU_RANGE.0..=MU_RANGE.1).contains(&m) {
                return Err(format!(
                    "oil table: viscosity {m:e} Pa·s at p = {} Pa, T = {} K is outside {:e} … {:e} Pa·s",
                    p[k / nt],
                    t[k % nt],
                    MU_RANGE.0,
                    MU_RANGE.1
                ));
            }
        }
        for k in nt..rho.len() {
            if rho[k] < rho[k - nt] {
                return Err(format!(
                    "oil table: the density must not fall with pressure (a negative bulk modulus), \
                     but at T = {} K it is {} kg/m³ at p = {} Pa and {} kg/m³ at p = {} Pa",
                    t[k % nt],
                    rho[k - nt],
                    p[k / nt - 1],
                    rho[k],
                    p[k / nt]
                ));
            }
        }
        let blend_start = match (p.first(), p.last()) {
            (Some(lo), Some(hi)) => hi - 0.2 * (hi - lo),
            _ => 0.0,
        };
        Self::new(p, t, mu, rho, blend_start)
    }

    /// The table's temperatures, K: lowest and highest.
    pub fn temperatures(&self) -> (f64, f64) {
        (self.t[0], *self.t.last().expect("non-empty"))
    }

    /// The default table: the reference oil's correlations sampled at 0 … 137.8 MPa (gauge)
    /// and 0 … 150 °C. There are no measured data in this repository; a table of measured data
    /// goes in through [`Fluid::with_table`].
    pub fn reference_oil(f: &FluidParams) -> Self {
        let p: Vec<f64> = (0..=26)
            .map(|i| P_ATM + (TABLE_P_MAX - P_ATM) * i as f64 / 26.0)
            .collect();
        let t: Vec<f64> = (0..=15).map(|j| 273.15 + 10.0 * j as f64).collect();
        let mut mu = Vec::with_capacity(p.len() * t.len());
        let mut rho = Vec::with_capacity(p.len() * t.len());
        for &pi in &p {
            for &tj in &t {
                let s = correlations(f, pi, tj);
                mu.push(s.mu);
                rho.push(s.rho);
            }
        }
        let blend_start = TABLE_P_MAX - 0.2 * (TABLE_P_MAX - P_ATM);
        Self::new(p, t, mu, rho, blend_start).expect("the reference table is valid")
    }

    /// `(ln mu, rho, drho/dp)` from the table at `p` within its pressures, `t` anywhere.
    fn interpolate(&self, p: f64, t: f64) -> (f64, f64, f64) {
        let nt = self.t.len();
        let tc = t.clamp(self.t[0], *self.t.last().expect("non-empty"));
        let j = self.t.partition_point(|&x| x <= tc).clamp(1, nt.max(2) - 1) - 1;
        let (j1, wt) = if nt == 1 {
            (0, 0.0)
        } else {
            (j + 1, (tc - self.t[j]) / (self.t[j + 1] - self.t[j]))
        };
        let at = |field: &[f64], log: bool| {
            let column = |jj: usize| {
                move |i: usize| {
                    let v = field[i * nt + jj];
                    if log { v.ln() } else { v }
                }
            };
            let (v0, d0) = monotone_hermite(&self.p, column(j), p);
            let (v1, d1) = monotone_hermite(&self.p, column(j1), p);
            (v0 + wt * (v1 - v0), d0 + wt * (d1 - d0))
        };
        let (ln_mu, _) = at(&self.mu, true);
        let (rho, drho) = at(&self.rho, false);
        (ln_mu, rho, drho)
    }

    fn state(&self, f: &FluidParams, p: f64, t: f64) -> FluidState {
        let (p_lo, p_hi) = (self.p[0], *self.p.last().expect("non-empty"));
        let pc = p.max(p_lo);
        // The correlations scaled to the table's values at its highest pressure.
        let scaled = |pp: f64| {
            let (ln_mu_top, rho_top, _) = self.interpolate(p_hi, t);
            let (top, here) = (correlations(f, p_hi, t), correlations(f, pp, t));
            let ln_mu = ln_mu_top + here.mu.ln() - top.mu.ln();
            let k = rho_top / top.rho;
            (ln_mu, k * here.rho, k * here.rho / here.bulk_modulus)
        };
        let (ln_mu, rho, drho) = if pc >= p_hi {
            scaled(pc)
        } else if pc > self.blend_start {
            let (a, b) = (self.interpolate(pc, t), scaled(pc));
            let width = p_hi - self.blend_start;
            let s = (pc - self.blend_start) / width;
            let (w, dw) = (s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s) / width);
            (
                a.0 + w * (b.0 - a.0),
                a.1 + w * (b.1 - a.1),
                a.2 + w * (b.2 - a.2) + dw * (b.1 - a.1),
            )
        } else {
            self.interpolate(pc, t)
        };
        let drho = if p < p_lo {
            self.interpolate(p_lo, t).2
        } else {
            drho
        };
        FluidState {
            mu: ln_mu.exp(),
            rho,
            bulk_modulus: rho / drho,
        }
    }
}

/// Roelands (thesis 5.3): `log10(1000 mu) = G0 (1 + p/p0)^Z (1 + T/135)^(-S0) - 1.2`, with
/// `p` gauge in Pa and `T` in °C; returns `mu` in Pa·s.
pub fn roelands_viscosity(g0: f64, s0: f64, z: f64, p_gauge: f64, t_celsius: f64) -> f64 {
    roelands_of_factor(g0, roelands_factor(s0, z, p_gauge, t_celsius))
}

/// Roelands' `mu = 1e-3 · 10^(G0 factor - 1.2)` Pa·s of its pressure–temperature factor.
fn roelands_of_factor(g0: f64, factor: f64) -> f64 {
    1e-3 * ((g0 * factor - 1.2) * std::f64::consts::LN_10).exp()
}

/// Roelands' `(1 + p/p0)^Z (1 + T/135)^(-S0)`: the powers as exponentials of logarithms, the
/// same to round-off at half the cost of three `powf` (the viscosity of every cell at every
/// balance).
fn roelands_factor(s0: f64, z: f64, p_gauge: f64, t_celsius: f64) -> f64 {
    (z * (p_gauge / ROELANDS_P0).ln_1p() - s0 * (t_celsius / 135.0).ln_1p()).exp()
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
    fn the_viscositys_temperature_slope_is_the_derivative_of_its_logarithm() {
        let fluid = Fluid::new(FluidParams {
            model: FluidModel::RoelandsDowsonHigginson,
            ..FluidParams::default()
        });
        for p in [1e5, 320e5, 5e8, 1e9, 2e9] {
            for t in [300.0, 330.0, 400.0] {
                let (mu, slope) = fluid.viscosity_and_log_slope(p, t);
                assert_eq!(mu, fluid.state(p, t).mu);
                // Central difference of ln mu: error of order the third derivative times dT².
                let dt = 1e-3;
                let central =
                    (fluid.state(p, t + dt).mu.ln() - fluid.state(p, t - dt).mu.ln()) / (2.0 * dt);
                assert!(
                    (slope / central - 1.0).abs() < 1e-6,
                    "p {p:e}, T {t}: {slope:e} against {central:e}"
                );
            }
        }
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

    /// A table of a function that is not the correlation: Barus viscosity with an Arrhenius
    /// temperature factor, and a linear-compressibility density.
    fn barus_mu(p: f64, t: f64) -> f64 {
        0.03 * (2e-8 * (p - P_ATM)).exp() * (1800.0 * (1.0 / t - 1.0 / 323.15)).exp()
    }

    fn linear_rho(p: f64, t: f64) -> f64 {
        870.0 * (1.0 + (p - P_ATM) / 1.8e9) - 0.6 * (t - 288.15)
    }

    fn barus_table() -> OilTable {
        let p: Vec<f64> = (0..=40)
            .map(|i| P_ATM + 137.8e6 * i as f64 / 40.0)
            .collect();
        let t: Vec<f64> = (0..=10).map(|j| 283.15 + 10.0 * j as f64).collect();
        let (mut mu, mut rho) = (Vec::new(), Vec::new());
        for &pi in &p {
            for &tj in &t {
                mu.push(barus_mu(pi, tj));
                rho.push(linear_rho(pi, tj));
            }
        }
        OilTable::new(p, t, mu, rho, 110e6).unwrap()
    }

    #[test]
    fn table_interpolates_between_its_nodes() {
        let f = FluidParams::default();
        let table = barus_table();
        let mut worst: f64 = 0.0;
        for (pi, tj) in [
            (7.3e6, 300.0),
            (55.5e6, 333.3),
            (101.0e6, 351.7),
            (33e6, 290.2),
        ] {
            let s = table.state(&f, pi, tj);
            // Linear in T between nodes 10 K apart: ln mu errs by up to (1800 / T²) (dT)² / 8.
            worst = worst.max((s.mu / barus_mu(pi, tj) - 1.0).abs());
            assert!(
                (s.rho / linear_rho(pi, tj) - 1.0).abs() < 1e-9,
                "rho at {pi} {tj}"
            );
            let k = linear_rho(pi, tj) * 1.8e9 / 870.0;
            assert!((s.bulk_modulus / k - 1.0).abs() < 1e-6, "K at {pi} {tj}");
        }
        assert!(worst < 4e-3, "viscosity error {worst}");
    }

    /// Above the table the properties blend smoothly into Roelands and Dowson–Higginson:
    /// continuous value and slope (the Barus table's slopes differ from the correlations'),
    /// the correlations' growth to 1 GPa, and a bulk modulus consistent with the density.
    #[test]
    fn table_blends_smoothly_into_the_correlations_to_1_gpa() {
        let f = FluidParams {
            model: FluidModel::Tabulated,
            ..FluidParams::default()
        };
        let table = barus_table();
        let fluid = Fluid::with_table(f, table.clone());
        let t = 323.15;
        let ln_mu = |p: f64| fluid.state(p, t).mu.ln();
        let rho = |p: f64| fluid.state(p, t).rho;
        let p_top = *table.p.last().unwrap();
        for p0 in [table.blend_start, p_top, 0.5 * (table.blend_start + p_top)] {
            let d = 1e3;
            let fields: [&dyn Fn(f64) -> f64; 2] = [&ln_mu, &rho];
            for g in fields {
                let (left, right) = ((g(p0) - g(p0 - d)) / d, (g(p0 + d) - g(p0)) / d);
                assert!(
                    (left - right).abs() < 1e-3 * left.abs(),
                    "slope jump at {p0}: {left} {right}"
                );
            }
        }
        // The two sides differ enough for the blend to matter.
        let corr = |p: f64| correlations(&f, p, t);
        let slope_corr = (corr(p_top + 1e3).mu.ln() - corr(p_top).mu.ln()) / 1e3;
        assert!((slope_corr / 2e-8 - 1.0).abs() > 0.1);
        // Above the table: the correlations' growth.
        let top = fluid.state(p_top, t);
        let gpa = fluid.state(1e9 + P_ATM, t);
        let expected = corr(1e9 + P_ATM).mu / corr(p_top).mu;
        assert!((gpa.mu / top.mu / expected - 1.0).abs() < 1e-9);
        assert!(gpa.mu.is_finite() && gpa.rho > top.rho);
        // Bulk modulus = rho / (drho/dp) by central differences, across the whole range.
        for p in [5e6, 60e6, 112e6, 125e6, 137e6, 300e6, 900e6] {
            let d = 1e3;
            let k_fd = rho(p) / ((rho(p + d) - rho(p - d)) / (2.0 * d));
            let k = fluid.state(p, t).bulk_modulus;
            assert!((k / k_fd - 1.0).abs() < 1e-4, "K at {p}: {k} vs {k_fd}");
        }
        // The default table is the reference oil: it matches the correlations inside.
        let reference = Fluid::new(f);
        assert!((reference.state(50e6, t).mu / corr(50e6).mu - 1.0).abs() < 1e-3);
    }
}

#[cfg(test)]
mod csv_tests {
    use super::*;

    /// The reference table written as CSV (rows shuffled) and read back gives the same oil.
    #[test]
    fn a_table_survives_a_round_trip_through_csv() {
        let f = FluidParams {
            model: FluidModel::Tabulated,
            ..FluidParams::default()
        };
        let table = OilTable::reference_oil(&f);
        let nt = table.t.len();
        let mut rows: Vec<String> = (0..table.p.len() * nt)
            .map(|k| {
                let (i, j) = (k / nt, k % nt);
                format!(
                    "{},{},{},{}",
                    table.p[i], table.t[j], table.mu[k], table.rho[k]
                )
            })
            .collect();
        rows.reverse();
        let text = format!(
            "# reference oil\np_Pa,T_K,mu_Pa_s,rho_kg_m3\n{}\n",
            rows.join("\n")
        );
        let back = OilTable::from_csv(&text).unwrap();
        assert_eq!(back, table);
        let missing = text
            .lines()
            .take(text.lines().count() - 1)
            .collect::<Vec<_>>()
            .join("\n");
        let err = OilTable::from_csv(&missing).unwrap_err();
        assert!(err.contains("no row for"), "{err}");
        let err = OilTable::from_csv("p,T,mu,rho\n1,2,3,4").unwrap_err();
        assert!(err.contains("header"), "{err}");
    }
}
