//! A smooth elastohydrodynamic line contact: a cylinder on a flat, rolling, fully flooded,
//! isothermal (physics.md §11; thesis §2.3). It checks the HD model's ingredients where the
//! film carries GPa pressures: the oil's viscosity and density at the local pressure inside
//! the solve (Roelands, Dowson–Higginson), the half-space of [`crate::hd::halfspace`] and a
//! solve that couples the two, against the published film thickness of such contacts
//! ([`Groups::pan_hamrock`]).
//!
//! The contact: reduced radius `R`, load `w` per unit length, mean surface velocity `u_m`
//! along `+x`. The gap `h(x) = h0 + x²/(2R) + v(x)`, `v` the opening of both surfaces under
//! the film pressure. The half-space is [`CellKernel`] on one row of cells made long across
//! the rolling direction (`STRIP_LENGTH` Hertz half-widths): in its middle Love's rectangles
//! give the plane-strain deflection `-(4 / (pi E')) ∫ p ln|x - s| ds` up to a constant, which
//! `h0` takes up. Reynolds by finite volumes on uniform cells, conductances `rho h³ / (12 mu)`
//! averaged arithmetically at the faces, the Couette flux `rho h u_m` upwind (first or second
//! order), ambient pressure at both ends, the cavitation floor (`p >= p_ambient`, the Reynolds
//! outlet condition) as a complementarity condition.
//!
//! The solve is Newton's method on the coupled system — cell pressures and `h0`, with the
//! load balance as the last equation — with the Jacobian of the deformation taken exactly
//! (the influence coefficients are `dh/dp`) and the local part by differences, a semi-smooth
//! `min(p, residual)` row per cell for the floor, and a backtracking line search: the coupled
//! solve that the HD patches need at GPa pressures, where the viscosity grows by orders of
//! magnitude across a few cells. (The patch solver of [`crate::hd::solve`] relaxes point by
//! point with the deformation lagged, the scheme that the EHL literature finds to stall
//! there; it is not tried on this contact.) Dense: the cost grows as the cube of the cells
//! (0.1 s at 300 cells, several seconds at 1200).

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};

use crate::fluid::{Fluid, P_ATM};
use crate::hd::halfspace::{CellKernel, HalfSpace};
use crate::params::{FluidModel, FluidParams};

/// Length of the loaded strip across the rolling direction, in Hertz half-widths: long
/// enough that the deflection's shape over the domain is the plane-strain one (the
/// difference falls as the square of the ratio).
const STRIP_LENGTH: f64 = 2e4;
/// Newton iterations at most, and the largest scaled residual that counts as solved.
const MAX_ITERATIONS: usize = 200;
const TOLERANCE: f64 = 1e-9;

/// How the Couette flux at a face takes the film of the cells upstream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Upwind {
    /// The upstream cell's `rho h`.
    First,
    /// Extrapolated linearly from the two upstream cells (second order; the first interior
    /// face and the ends first order).
    Second,
}

/// The contact and its discretisation.
#[derive(Debug, Clone)]
pub struct LineContact {
    /// Reduced radius of curvature `R`, m.
    pub radius: f64,
    /// Load per unit length `w`, N/m.
    pub load: f64,
    /// Mean velocity of the two surfaces `u_m = (u_1 + u_2) / 2`, m/s.
    pub speed: f64,
    pub half_space: HalfSpace,
    pub fluid: Fluid,
    /// Temperature of the oil, K.
    pub temperature: f64,
    /// Cells across the domain.
    pub cells: usize,
    /// Ends of the domain, m (inlet negative; the centre of the contact at 0): some Hertz
    /// half-widths (see [`LineContact::steel_reference`]), or some `sqrt(2 R h)` where the
    /// bodies hardly deform.
    pub inlet: f64,
    pub outlet: f64,
    pub upwind: Upwind,
}

/// The solved contact.
#[derive(Debug, Clone)]
pub struct LineFilm {
    /// Cell centres, m.
    pub x: Vec<f64>,
    /// Pressure above ambient, Pa.
    pub p: Vec<f64>,
    /// Film, m.
    pub h: Vec<f64>,
    /// Film at the centre of the Hertz contact (`x = 0`) and its smallest value, m.
    pub h_central: f64,
    pub h_min: f64,
    /// Largest pressure above ambient, Pa.
    pub p_max: f64,
    pub iterations: usize,
    /// Largest scaled residual at the end.
    pub residual: f64,
}

/// The state Newton's method works on: pressures and `h0` in the units of [`Discrete`].
struct Unknowns {
    pressure: Vec<f64>,
    h0: f64,
}

impl LineContact {
    /// The validation case: steel on steel (210 GPa, 0.3), reduced radius 10 mm, 2 m/s mean
    /// velocity, the reference oil by Roelands and Dowson–Higginson at 50 °C (its density
    /// referred to that temperature, so that its pressure dependence is Dowson–Higginson's),
    /// loaded to the Hertz pressure `p_hertz` (Pa), the domain from -10 to 1.5 Hertz
    /// half-widths on `cells` cells, second-order upwind. (The inlet of -4.5 half-widths
    /// common for heavy loads starves these contacts: at 0.3 GPa the central film comes out
    /// 4 % thinner; from -10 to -20 it changes by 0.4 %, by less than 0.1 % from 0.5 GPa up.)
    pub fn steel_reference(p_hertz: f64, cells: usize) -> Self {
        let t = 323.15;
        let fluid = Fluid::new(FluidParams {
            model: FluidModel::RoelandsDowsonHigginson,
            t_ref: t,
            ..FluidParams::default()
        });
        let half_space = HalfSpace::two_bodies(210e9, 0.3, 210e9, 0.3);
        let radius = 0.01;
        let e_reduced = 2.0 / (PI * half_space.compliance);
        // p_H = b E' / (4 R), w = pi b p_H / 2.
        let b = 4.0 * radius * p_hertz / e_reduced;
        Self {
            radius,
            load: PI * b * p_hertz / 2.0,
            speed: 2.0,
            half_space,
            fluid,
            temperature: t,
            cells,
            inlet: -10.0 * b,
            outlet: 1.5 * b,
            upwind: Upwind::Second,
        }
    }

    /// The oil's pressure–viscosity coefficient `d ln mu / dp` at ambient pressure, 1/Pa.
    pub fn pressure_viscosity(&self) -> f64 {
        let ln_mu = |p: f64| self.fluid.state(P_ATM + p, self.temperature).mu.ln();
        (ln_mu(1e3) - ln_mu(0.0)) / 1e3
    }

    /// Hamrock's dimensionless groups of this contact.
    pub fn groups(&self) -> Groups {
        let e = self.reduced_modulus();
        let mu0 = self.fluid.state(P_ATM, self.temperature).mu;
        Groups {
            load: self.load / (e * self.radius),
            speed: mu0 * self.speed / (e * self.radius),
            material: self.pressure_viscosity() * e,
        }
    }

    /// Hamrock's reduced modulus `E' = 2 / sum (1 - nu²) / E`, Pa.
    pub fn reduced_modulus(&self) -> f64 {
        2.0 / (PI * self.half_space.compliance)
    }

    /// Hertz half-width `b = sqrt(8 w R / (pi E'))`, m, and pressure `p_H = 2 w / (pi b)`, Pa.
    pub fn hertz(&self) -> (f64, f64) {
        let b = (8.0 * self.load * self.radius / (PI * self.reduced_modulus())).sqrt();
        (b, 2.0 * self.load / (PI * b))
    }

    fn check(&self) -> Result<(), String> {
        let positive = [
            ("radius", self.radius),
            ("load", self.load),
            ("speed", self.speed),
            ("temperature", self.temperature),
            ("compliance", self.half_space.compliance),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "line contact: {name} = {v} must be positive and finite"
                ));
            }
        }
        if self.cells < 16 {
            return Err(format!(
                "line contact: cells = {} (at least 16)",
                self.cells
            ));
        }
        let (b, _) = self.hertz();
        if !(self.inlet < -b && self.outlet > b) {
            return Err(format!(
                "line contact: the domain [{:e}, {:e}] m must contain the Hertz contact \
                 (half-width {b:e} m)",
                self.inlet, self.outlet
            ));
        }
        Ok(())
    }

    /// Martin's film of the rigid cylinder in an isoviscous oil, `4.9 mu0 u_m R / w`, m
    /// (the smallest film, with the Reynolds outlet condition).
    pub fn martin(&self) -> f64 {
        let mu0 = self.fluid.state(P_ATM, self.temperature).mu;
        4.9 * mu0 * self.speed * self.radius / self.load
    }

    /// Solves the contact from a semi-elliptic pressure (the dry Hertz pressure where the
    /// bodies deform).
    pub fn solve(&self) -> Result<LineFilm, String> {
        self.check()?;
        let discrete = Discrete::new(self);
        let mut z = discrete.start();
        let mut phi = discrete
            .residual(&z)
            .ok_or("line contact: start film closed")?;
        let mut iterations = 0;
        while norm(&phi) > TOLERANCE {
            if iterations == MAX_ITERATIONS {
                return Err(format!(
                    "line contact: not converged in {MAX_ITERATIONS} Newton iterations \
                     (residual {:.2e})",
                    norm(&phi)
                ));
            }
            iterations += 1;
            let step = discrete.newton_step(&z, &phi)?;
            // Backtracking: the full step unless it closes the film or raises the sum of
            // squares of the residual (on which Newton's step descends).
            let mut t = 1.0;
            loop {
                let trial = Unknowns {
                    pressure: z
                        .pressure
                        .iter()
                        .zip(&step)
                        .map(|(p, d)| p + t * d)
                        .collect(),
                    h0: z.h0 + t * step[discrete.n],
                };
                if let Some(r) = discrete.residual(&trial)
                    && merit(&r) < merit(&phi)
                {
                    (z, phi) = (trial, r);
                    break;
                }
                t *= 0.5;
                if t < 1e-6 {
                    return Err("line contact: the line search found no descent".into());
                }
            }
        }
        Ok(discrete.film(&z, iterations, norm(&phi)))
    }
}

/// The discretised contact in its units.
struct Discrete<'a> {
    c: &'a LineContact,
    n: usize,
    /// Cell width, m; centres, m.
    dx: f64,
    x: Vec<f64>,
    /// The contact's length: the Hertz half-width `b`, or the hydrodynamic `sqrt(2 R h)`
    /// of Martin's film where that is longer, m.
    length: f64,
    /// Units of the pressure (`2 w / (pi length)`, the Hertz pressure where the bodies
    /// deform), Pa, and of the film (`b² / R` or Martin's film, the larger), m.
    p_unit: f64,
    h_unit: f64,
    /// The half-space's cells: their coefficients are `dh_m / dp_k` (m/Pa).
    kernel: CellKernel,
    /// Scale of each cell's flux residual: the conductance of its faces with the ambient
    /// oil and the rigid gap, so that the floor's `min` compares like with like where the
    /// film cavitates (near ambient pressure), kg/(s m Pa).
    scale: Vec<f64>,
}

impl<'a> Discrete<'a> {
    fn new(c: &'a LineContact) -> Self {
        let n = c.cells;
        let (b, _) = c.hertz();
        let martin = c.martin();
        let length = b.max((2.0 * c.radius * martin).sqrt());
        let dx = (c.outlet - c.inlet) / n as f64;
        let x: Vec<f64> = (0..n).map(|i| c.inlet + (i as f64 + 0.5) * dx).collect();
        let kernel = CellKernel::new(&c.half_space, n, 1, dx, STRIP_LENGTH * length);
        let ambient = c.fluid.state(P_ATM, c.temperature);
        let h_unit = (b * b / c.radius).max(martin);
        let scale = x
            .iter()
            .map(|&x| {
                let h = x * x / (2.0 * c.radius) + h_unit;
                2.0 * ambient.rho * h.powi(3) / (12.0 * ambient.mu * dx)
            })
            .collect();
        Self {
            c,
            n,
            dx,
            x,
            length,
            p_unit: 2.0 * c.load / (PI * length),
            h_unit,
            kernel,
            scale,
        }
    }

    /// The semi-elliptic pressure over the contact's length, and `h0` that leaves the film
    /// at its centre at Martin's film of the rigid cylinder in isoviscous oil.
    fn start(&self) -> Unknowns {
        let pressure: Vec<f64> = self
            .x
            .iter()
            .map(|&x| (1.0 - (x / self.length).powi(2)).max(0.0).sqrt())
            .collect();
        let film = self.film_of(&pressure, 0.0);
        let centre = film[self.centre_cell()];
        Unknowns {
            pressure,
            h0: (self.c.martin() - centre) / self.h_unit,
        }
    }

    fn centre_cell(&self) -> usize {
        ((-self.c.inlet / self.dx) as usize).min(self.n - 1)
    }

    /// `h0 + x²/(2R) + v(x)` for pressures and `h0` in their units, m.
    fn film_of(&self, pressure: &[f64], h0: f64) -> Vec<f64> {
        let p: Vec<f64> = pressure.iter().map(|p| p * self.p_unit).collect();
        let v = self.kernel.apply(&p);
        self.x
            .iter()
            .zip(&v)
            .map(|(x, v)| h0 * self.h_unit + x * x / (2.0 * self.c.radius) + v)
            .collect()
    }

    /// The residual: per cell `min(P, F / (scale p_unit))` (the flux balance `F` where the
    /// film is full, `P = 0` where it cavitates), then the load balance. `None` when the
    /// film closes.
    fn residual(&self, z: &Unknowns) -> Option<Vec<f64>> {
        let h = self.film_of(&z.pressure, z.h0);
        if h.iter().any(|&h| h.is_nan() || h <= 0.0) {
            return None;
        }
        let p = self.absolute(&z.pressure);
        let mut r: Vec<f64> = (0..self.n)
            .map(|i| {
                let f = self.flux_balance(i, &p, &h) / (self.scale[i] * self.p_unit);
                z.pressure[i].min(f)
            })
            .collect();
        r.push(self.load_balance(&z.pressure));
        Some(r)
    }

    fn absolute(&self, pressure: &[f64]) -> Vec<f64> {
        pressure.iter().map(|p| P_ATM + p * self.p_unit).collect()
    }

    fn load_balance(&self, pressure: &[f64]) -> f64 {
        pressure.iter().sum::<f64>() * self.p_unit * self.dx / self.c.load - 1.0
    }

    /// The mass leaving cell `i` through its faces, kg/(s m): depends on the pressure and
    /// film of cells `i - 2 ..= i + 1`.
    fn flux_balance(&self, i: usize, p: &[f64], h: &[f64]) -> f64 {
        let n = self.n;
        let state = |k: usize| self.c.fluid.state(p[k], self.c.temperature);
        let cell = |k: usize| {
            let s = state(k);
            (s.rho * h[k].powi(3) / (12.0 * s.mu), s.rho * h[k])
        };
        let (eps_i, mass_i) = cell(i);
        let west = (i > 0).then(|| cell(i - 1));
        let west2 = (i > 1).then(|| cell(i - 2)).map(|c| c.1);
        let east = (i + 1 < n).then(|| cell(i + 1)).map(|c| c.0);
        let u = self.c.speed;
        // Couette flux through the east face (upstream: this cell) and the west face.
        let upwind = |near: f64, far: Option<f64>| match (self.c.upwind, far) {
            (Upwind::Second, Some(far)) => 1.5 * near - 0.5 * far,
            _ => near,
        };
        let couette_east = u * upwind(mass_i, west.map(|c| c.1));
        let couette_west = u * west.map_or(mass_i, |(_, m)| upwind(m, west2));
        let poiseuille_east = match east {
            Some(eps_e) => -0.5 * (eps_i + eps_e) * (p[i + 1] - p[i]) / self.dx,
            None => -eps_i * (P_ATM - p[i]) / (0.5 * self.dx),
        };
        let poiseuille_west = match west {
            Some((eps_w, _)) => -0.5 * (eps_i + eps_w) * (p[i] - p[i - 1]) / self.dx,
            None => -eps_i * (p[i] - P_ATM) / (0.5 * self.dx),
        };
        (couette_east + poiseuille_east) - (couette_west + poiseuille_west)
    }

    /// Newton's step for the residual `phi` at `z`.
    fn newton_step(&self, z: &Unknowns, phi: &[f64]) -> Result<Vec<f64>, String> {
        let n = self.n;
        let h = self.film_of(&z.pressure, z.h0);
        let p = self.absolute(&z.pressure);
        let mut jac = DMatrix::<f64>::zeros(n + 1, n + 1);
        for i in 0..n {
            let unit = self.scale[i] * self.p_unit;
            let f = self.flux_balance(i, &p, &h) / unit;
            if z.pressure[i] <= f {
                // The floor holds this cell: `P = 0`.
                jac[(i, i)] = 1.0;
                continue;
            }
            // Local derivatives by differences over the stencil, per unit of P and per metre.
            let (mut p_t, mut h_t) = (p.clone(), h.clone());
            let stencil = i.saturating_sub(2)..(i + 2).min(n);
            let mut d_film = [(0usize, 0.0f64); 4];
            for (slot, m) in stencil.clone().enumerate() {
                let dp = 1e-7 * self.p_unit;
                p_t[m] += dp;
                let dfp = (self.flux_balance(i, &p_t, &h) / unit - f) / dp * self.p_unit;
                p_t[m] = p[m];
                jac[(i, m)] += dfp;
                let dh = 1e-7 * h[m];
                h_t[m] += dh;
                d_film[slot] = (m, (self.flux_balance(i, &p, &h_t) / unit - f) / dh);
                h_t[m] = h[m];
            }
            // Through the film: `dh_m / dP_k` is the half-space's coefficient times `p_unit`,
            // `dh_m / dh0 = h_unit`.
            for &(m, dfh) in d_film.iter().take(stencil.len()) {
                for k in 0..n {
                    jac[(i, k)] += dfh * self.kernel.coefficient((m, 0), (k, 0)) * self.p_unit;
                }
                jac[(i, n)] += dfh * self.h_unit;
            }
        }
        for k in 0..n {
            jac[(n, k)] = self.p_unit * self.dx / self.c.load;
        }
        let rhs = DVector::from_iterator(n + 1, phi.iter().map(|r| -r));
        let step = jac
            .lu()
            .solve(&rhs)
            .ok_or("line contact: singular Newton matrix")?;
        Ok(step.iter().copied().collect())
    }

    fn film(&self, z: &Unknowns, iterations: usize, residual: f64) -> LineFilm {
        let h = self.film_of(&z.pressure, z.h0);
        let p: Vec<f64> = z.pressure.iter().map(|p| p * self.p_unit).collect();
        // The centre between the two cells about x = 0.
        let right = self
            .x
            .iter()
            .position(|&x| x >= 0.0)
            .unwrap_or(self.n - 1)
            .max(1);
        let (x0, x1) = (self.x[right - 1], self.x[right]);
        let h_central = h[right - 1] + (h[right] - h[right - 1]) * (0.0 - x0) / (x1 - x0);
        LineFilm {
            h_central,
            h_min: h.iter().copied().fold(f64::INFINITY, f64::min),
            p_max: p.iter().copied().fold(0.0, f64::max),
            x: self.x.clone(),
            p,
            h,
            iterations,
            residual,
        }
    }
}

fn norm(r: &[f64]) -> f64 {
    r.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

fn merit(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// Hamrock's dimensionless groups of a line contact: load `W = w / (E' R)`, speed
/// `U = mu0 u_m / (E' R)` (mean surface velocity), material `G = alpha E'`, with Hamrock's
/// `E'` and the oil's pressure–viscosity coefficient at ambient pressure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Groups {
    pub load: f64,
    pub speed: f64,
    pub material: f64,
}

impl Groups {
    /// Pan and Hamrock's fits to their numerical line contacts (isothermal, Roelands and
    /// Dowson–Higginson; ASME J. Tribol. 111, 1989), central and smallest film over `R`:
    /// `2.922 W^-0.166 U^0.692 G^0.470`, `1.714 W^-0.128 U^0.694 G^0.568`.
    pub fn pan_hamrock(&self) -> (f64, f64) {
        let (w, u, g) = (self.load, self.speed, self.material);
        (
            2.922 * w.powf(-0.166) * u.powf(0.692) * g.powf(0.470),
            1.714 * w.powf(-0.128) * u.powf(0.694) * g.powf(0.568),
        )
    }

    /// Dowson and Higginson's smallest film over `R` (as revised by Dowson, 1968; Hamrock's
    /// form), `2.65 U^0.70 G^0.54 W^-0.13`.
    pub fn dowson_higginson_min(&self) -> f64 {
        2.65 * self.speed.powf(0.70) * self.material.powf(0.54) * self.load.powf(-0.13)
    }

    /// Moes' load and material parameters `M = W (2U)^-1/2`, `L = G (2U)^1/4` (he takes
    /// the sum of the surface velocities).
    pub fn moes(&self) -> (f64, f64) {
        let u_sum = 2.0 * self.speed;
        (self.load / u_sum.sqrt(), self.material * u_sum.powf(0.25))
    }
}

#[cfg(test)]
mod tests;
