//! Film-collapse prevention: the correction (contact) stress (physics.md §10, thesis 2.2–2.6,
//! 3.8–3.9).
//!
//! `sigma = C (h_min - h)` where `h <= h_min`, `C = s 2 E' / R_K` (2.3, with the scale `s` of
//! [`crate::params::ContactParams`]). The three methods ([`CorrectionMethod`]) differ in where
//! the stress acts:
//! - *linear*: the stress of the end-of-step film `h + dt dh/dt`, which depends on the unknown
//!   axis velocities, inside the force balance ([`ContactLaw::force`]);
//! - *velocity*: the stress of the balanced film, after the balance, as an extra displacement
//!   of the axis in the next step ([`ContactLaw::velocity_correction`], 2.6);
//! - *iterative*: the stress field that keeps the deformed film off the surfaces, solved
//!   exactly inside the pressure–deformation loop ([`crate::solids::contact`], the limit of
//!   the thesis' update by `C (h_min - h)`), which loads the solids and enters the balance as
//!   a given force ([`ContactLaw::force_of_stress`]).

use crate::Vec4;
use crate::film::Film;
use crate::grid::GapGrid;
use crate::params::{ContactParams, CorrectionMethod};

/// The axis velocities of the next internal step as a function of a balance's velocities
/// `e_dot`: `scale e_dot + offset` (Euler's step: `e_dot`; Adams–Bashforth's:
/// `(1 + r/2) e_dot - r/2 v_prev`). The linear correction's end-of-step film is the film that
/// step reaches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisStep {
    pub scale: f64,
    pub offset: Vec4,
}

impl Default for AxisStep {
    /// Euler's step: the balance's velocities themselves.
    fn default() -> Self {
        Self {
            scale: 1.0,
            offset: Vec4::zeros(),
        }
    }
}

impl AxisStep {
    /// The step's velocities for the balance's `e_dot`.
    pub fn velocity(&self, e_dot: &Vec4) -> Vec4 {
        e_dot * self.scale + self.offset
    }
}

/// The correction-stress law of one piston–bore pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    /// Minimum film (roughness), m.
    pub h_min: f64,
    /// Stiffness `C`, Pa/m.
    pub stiffness: f64,
    pub method: CorrectionMethod,
    /// Iterative method: the allowed shortfall of the deformed film below `h_min`, m.
    pub tol: f64,
}

impl ContactLaw {
    /// The law of `h_min`, the equivalent modulus `E'` (2.4) and the piston radius.
    pub fn new(h_min: f64, e_equivalent: f64, r_k: f64, params: &ContactParams) -> Self {
        Self {
            h_min,
            stiffness: params.stiffness_scale * 2.0 * e_equivalent / r_k,
            method: params.method,
            tol: params.tol,
        }
    }

    /// The correction stress at a film `h`, Pa (0 where `h >= h_min`).
    pub fn stress(&self, h: f64) -> f64 {
        if h < self.h_min {
            self.stiffness * (self.h_min - h)
        } else {
            0.0
        }
    }

    /// Correction force 4-vector for the film `h + dt dh/dt`, with `dh/dt` the rigid squeeze
    /// of axis velocities `e_dot` (the step's, [`AxisStep::velocity`]; `dt = 0`: the film as
    /// it is). Also returns the number of cells in contact.
    pub fn force(&self, grid: &GapGrid, film: &Film, e_dot: &Vec4, dt: f64) -> (Vec4, usize) {
        // A step closes no film by more than `dt sum |e_dot_q|` (every weight is at most 1):
        // thicker cells carry no stress (with a margin for round-off).
        let reach = dt.abs() * e_dot.iter().map(|v| v.abs()).sum::<f64>();
        let open = self.h_min + 1.001 * reach;
        let h = &film.h.values;
        let mut cells = 0;
        let f = integrate_where(
            grid,
            |k| h[k] < open,
            |k, w| {
                let sigma = self.end_of_step_stress(h[k], &w, e_dot, dt);
                cells += usize::from(sigma > 0.0);
                sigma
            },
        );
        (f, cells)
    }

    /// The correction stress of a cell of film `h` and reduction weights `w` at the end of a
    /// step `dt` at the axis velocities `e_dot` (the rigid squeeze `dh/dt = -sum e_dot_q w_q`),
    /// Pa.
    pub fn end_of_step_stress(&self, h: f64, w: &[f64; 4], e_dot: &Vec4, dt: f64) -> f64 {
        let dh_dt = -(0..4).map(|q| e_dot[q] * w[q]).sum::<f64>();
        self.stress(h + dt * dh_dt)
    }

    /// The force 4-vector of a given stress field `sigma` (Pa per cell), and its cells in
    /// contact.
    pub fn force_of_stress(grid: &GapGrid, sigma: &[f64]) -> (Vec4, usize) {
        let f = integrate(grid, |k, _| sigma[k]);
        (f, sigma.iter().filter(|&&s| s > 0.0).count())
    }

    /// Pelosi's velocity correction (2.6), as the velocity of the axis ends to add to `e_dot`
    /// over a step `dt`: it moves them by `F_c dt² / (2 m_K)` more (half the piston's mass at
    /// each end).
    pub fn velocity_correction(f_c: &Vec4, m_k: f64, dt: f64) -> Vec4 {
        f_c * (dt / (2.0 * m_k))
    }
}

/// `F_q = -sum_k sigma_k w_q(k) A` over the cells (2.5): the stress pushes the piston away from
/// the wall, against the eccentricity that closes the film.
fn integrate(grid: &GapGrid, sigma: impl FnMut(usize, [f64; 4]) -> f64) -> Vec4 {
    integrate_where(grid, |_| true, sigma)
}

/// [`integrate`] over the cells where `candidate` holds (the others carry no stress).
fn integrate_where(
    grid: &GapGrid,
    candidate: impl Fn(usize) -> bool,
    mut sigma: impl FnMut(usize, [f64; 4]) -> f64,
) -> Vec4 {
    let area = grid.cell_area();
    let trig = grid.column_trig();
    let mut f = Vec4::zeros();
    for j in 0..grid.n_axial {
        for (i, &column) in trig.iter().enumerate() {
            let k = grid.index(i, j);
            if !candidate(k) {
                continue;
            }
            let w = grid.weights(column, j);
            let s = sigma(k, w);
            if s > 0.0 {
                for q in 0..4 {
                    f[q] -= s * w[q] * area;
                }
            }
        }
    }
    f
}
