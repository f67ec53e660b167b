//! Pressure build-up: the Reynolds equation by finite volumes (physics.md §4).
//!
//! ```text
//! div( rho h³/(12 mu) grad p ) = (u/2) d(rho h)/dx + (v/2) d(rho h)/dy + rho dh/dt
//! ```
//!
//! on the unwrapped gap ([`GapGrid`]), periodic in `x`, with `p = p_dc` at `y = 0` and
//! `p = p_case` at `y = length`. `(u, v)` is the piston surface velocity along the grid axes;
//! the bore is at rest. `dh/dt` is the rigid squeeze of the piston axis velocities `e_dot`
//! (physics.md §3–4): `dh/dt = -sum_k e_dot_k w_k(x, y)` with the reduction weights `w_k` of
//! [`GapGrid::reduction_weights`].
//!
//! Discretisation: cell-centred finite volumes; face conductances `rho h³/(12 mu)` are
//! harmonic means of the two cells (half a cell of the adjacent cell's conductance at the
//! ends); the Couette (wedge) fluxes use `rho h` at the face (film sampled at the face,
//! density averaged), i.e. a central scheme. Properties are given per cell and held fixed
//! during a solve, so the system is linear and symmetric positive definite.
//!
//! Cells with `h < h_min` are collapsed (thesis 3.3): they are computed with `h = h_min`, and
//! the gradient terms of `h` (wedge and squeeze) vanish there; the correction stress of
//! [`crate::contact`] acts instead.
//!
//! Cavitation: `p >= p_cav` is the Swift–Stieber (Reynolds) condition, solved as the linear
//! complementarity problem `A p - b = lambda >= 0, p - p_cav >= 0, lambda (p - p_cav) = 0`
//! by a primal–dual active-set method. Every iteration is an exact solve of the system with
//! the active cells fixed (sparse Cholesky, or multigrid to its tolerance), so the free
//! boundary is found exactly, not by a clamp after the fact. The active set of the previous
//! solve is the start of the next; with multigrid and no previous set, projected (monotone)
//! multigrid cycles find the first one.
//!
//! Beyond the rigid squeeze, each behind a switch of [`ReynoldsTerms`]: the compressibility
//! term `h drho/dt` (backward difference of the pressure over the step, [`Transient`]), the
//! translational squeeze `-rho U · grad h_K` of features fixed to the piston
//! ([`Film::moving`]), and the EHD squeeze `rho dh_el/dt` ([`Film::rate`]). The density inside
//! the flux and wedge terms is that of the properties given (lagged by the model).
//!
//! Each linear system is solved by the sparse Cholesky factorisation or by multigrid
//! ([`PressureSolver`]).
//!
//! Mass-conserving (JFO) cavitation instead of the floor: [`ReynoldsSolver::mass_conserving`]
//! (the system in [`crate::mass_conserving`]). Not yet here (issue 3): Shang's form (6.1).

use crate::Vec4;
use crate::error::ModelError;
use crate::film::Film;
use crate::grid::GapGrid;
use crate::linsolve::SparseSpd;
use crate::multigrid::{FivePoint, Multigrid, Stop};
pub use crate::params::ReynoldsTerms;

/// How the linear systems of a pressure solve are solved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PressureSolver {
    /// Sparse Cholesky factorisation (`faer`): exact to round-off; the reference.
    Direct,
    /// Multigrid-preconditioned conjugate gradients ([`crate::multigrid`]) until `stop`,
    /// warm-started from the pressure passed in; cycles visiting each coarser level `gamma`
    /// times (1: V, 2: W).
    Multigrid { stop: Stop, gamma: usize },
}

/// Fluid properties per cell, held constant during one pressure solve.
#[derive(Debug, Clone, PartialEq)]
pub struct CellProperties {
    /// Dynamic viscosity, Pa·s.
    pub mu: Vec<f64>,
    /// Density, kg/m³.
    pub rho: Vec<f64>,
    /// Compressibility `drho/dp = rho / K`, kg/(m³ Pa) (0: incompressible).
    pub drho_dp: Vec<f64>,
}

impl CellProperties {
    /// Incompressible fluid of uniform properties.
    pub fn uniform(grid: &GapGrid, mu: f64, rho: f64) -> Self {
        Self::uniform_compressible(grid, mu, rho, f64::INFINITY)
    }

    /// Uniform properties with bulk modulus `k`, Pa.
    pub fn uniform_compressible(grid: &GapGrid, mu: f64, rho: f64, k: f64) -> Self {
        Self {
            mu: vec![mu; grid.len()],
            rho: vec![rho; grid.len()],
            drho_dp: vec![rho / k; grid.len()],
        }
    }
}

/// The time derivative of the density, by a backward difference over the step that led to
/// this instant: `h drho/dt = h (drho/dp) (p - p_prev) / dt`. Implicit in `p`, it adds
/// `h (drho/dp) / dt` per unit area to the diagonal (the operator stays symmetric positive
/// definite) and `h (drho/dp) p_prev / dt` to the right-hand side.
#[derive(Debug, Clone, Copy)]
pub struct Transient<'a> {
    /// The step, s.
    pub dt: f64,
    /// The pressure at the start of the step, Pa, per cell.
    pub p_prev: &'a [f64],
    /// The void fraction at the start of the step, per cell (mass-conserving cavitation;
    /// empty: a full film).
    pub void_prev: &'a [f64],
}

/// What the pressure equation needs besides the film.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowConditions {
    /// Piston surface velocity along the grid's `x` (circumferential), m/s.
    pub u: f64,
    /// Piston surface velocity along the grid's `y` (DC end → case end), m/s.
    pub v: f64,
    /// Pressure at the DC end (`y = 0`), Pa.
    pub p_dc: f64,
    /// Pressure at the case end (`y = length`), Pa.
    pub p_case: f64,
    /// Minimum film: cells below it are collapsed, m.
    pub h_min: f64,
    /// Width of the transition from the collapsed to the open form, in `h_min` above `h_min`
    /// (0: the thesis' sharp switch at `h_min`; see
    /// [`crate::params::DeformationParams::collapse_band`]).
    pub collapse_band: f64,
    /// Cavitation floor, Pa; `None` lets the pressure fall freely (validation only).
    pub p_cav: Option<f64>,
}

/// Counters of one solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolveStats {
    /// Active-set iterations (each one linear solve).
    pub iterations: usize,
    /// Numeric factorisations done.
    pub factorizations: usize,
    /// Cells at the cavitation floor.
    pub cavitated: usize,
    /// Multigrid cycles and work units (fine-grid relaxation sweeps), over all iterations.
    pub cycles: usize,
    pub work_units: f64,
    /// Largest relative residual of the linear solves (0 for the direct solver's exact ones).
    pub relative_residual: f64,
    /// Relative residual of the warm start of the first linear solve (multigrid).
    pub initial_residual: f64,
}

/// Finite-volume Reynolds solver on one grid size. It keeps the assembled operator of the
/// current film, the factorisation of its last active set, and that active set.
#[derive(Debug)]
pub struct ReynoldsSolver {
    pub(crate) nx: usize,
    pub(crate) ny: usize,
    method: PressureSolver,
    /// Cell aspect `dx / dy` of the prepared grid (chooses the multigrid's line direction).
    aspect: f64,
    spd: SparseSpd,
    mg: Option<Multigrid>,
    /// No active set from a previous solve yet (see [`Self::forget_active_set`]).
    cold: bool,
    /// Positions in the value array: diagonal, east neighbour, north neighbour (usize::MAX if
    /// none), per cell.
    pos_diag: Vec<usize>,
    pos_east: Vec<usize>,
    pos_north: Vec<usize>,
    /// Conductances (mass flow per pressure difference) of each cell's east and north faces,
    /// and of the boundary half cells at the DC (`y = 0`) and case ends.
    pub(crate) c_east: Vec<f64>,
    pub(crate) c_north: Vec<f64>,
    pub(crate) c_dc: Vec<f64>,
    pub(crate) c_case: Vec<f64>,
    /// Storage `h (drho/dp) dA / dt` of each cell (compressibility), kg/(s Pa).
    pub(crate) c_storage: Vec<f64>,
    /// Couette mass flows through the end faces along +y, kg/s.
    pub(crate) couette_dc: Vec<f64>,
    pub(crate) couette_case: Vec<f64>,
    /// The Couette mass flows of each cell's wedge term through its east, west, north and
    /// south faces (along +x, +x, +y, +y), kg/s: `wedge = east - west + north - south`.
    pub(crate) couette_faces: Vec<[f64; 4]>,
    /// Mass-conserving cavitation (JFO): its system and void fractions; `None` for the
    /// Swift–Stieber floor.
    pub(crate) jfo: Option<crate::mass_conserving::Jfo>,
    /// Density at the end faces, kg/m³.
    rho_dc: Vec<f64>,
    rho_case: Vec<f64>,
    /// Right-hand side without squeeze, and the squeeze part per unit of each `e_dot_k`.
    pub(crate) b0: Vec<f64>,
    pub(crate) b_squeeze: [Vec<f64>; 4],
    pub(crate) conditions: Option<FlowConditions>,
    /// Active (cavitated) cells of the last solve, and the set the factorisation holds.
    pub(crate) active: Vec<bool>,
    pub(crate) factored_active: Option<Vec<bool>>,
    values: Vec<f64>,
    pub(crate) rhs: Vec<f64>,
    pub(crate) reduced_rhs: Vec<f64>,
    /// Work counters since construction. With multigrid, a "factorisation" is the set-up of
    /// the hierarchy (Galerkin products) for a new operator or active set.
    pub total_factorizations: usize,
    pub total_solves: usize,
    pub total_cycles: usize,
    pub total_work_units: f64,
    /// Multigrid solves that did not reach the tolerance and were redone by the direct solver.
    pub total_fallbacks: usize,
}

const NONE: usize = usize::MAX;

/// Cycles after which a multigrid solve gives up and the direct solver takes over.
const MAX_CYCLES: usize = 60;

/// Most projected cycles of a cold start (they stop when the cavitated set repeats).
const PROJECTED_CYCLES: usize = 30;

/// Tolerance of the multigrid solves while the cavitation boundary is still moving.
const PDAS_LOOSE_TOL: f64 = 3e-5;

impl ReynoldsSolver {
    pub fn new(grid: &GapGrid, method: PressureSolver) -> Result<Self, ModelError> {
        let (nx, ny) = (grid.n_circ, grid.n_axial);
        let n = nx * ny;
        let mut entries = Vec::with_capacity(3 * n);
        for j in 0..ny {
            for i in 0..nx {
                let k = grid.index(i, j);
                entries.push((k, k));
                let e = grid.index(grid.east(i), j);
                entries.push((k.max(e), k.min(e)));
                if j + 1 < ny {
                    entries.push((k + nx, k));
                }
            }
        }
        let spd = SparseSpd::new(n, &entries).map_err(ModelError::LinearSolver)?;
        let mut pos_diag = vec![0; n];
        let mut pos_east = vec![0; n];
        let mut pos_north = vec![NONE; n];
        for j in 0..ny {
            for i in 0..nx {
                let k = grid.index(i, j);
                pos_diag[k] = spd.position(k, k);
                pos_east[k] = spd.position(k, grid.index(grid.east(i), j));
                if j + 1 < ny {
                    pos_north[k] = spd.position(k + nx, k);
                }
            }
        }
        let values = vec![0.0; spd.nnz()];
        Ok(Self {
            nx,
            ny,
            method,
            aspect: grid.dx() / grid.dy(),
            spd,
            mg: None,
            cold: true,
            pos_diag,
            pos_east,
            pos_north,
            c_east: vec![0.0; n],
            c_north: vec![0.0; n],
            c_dc: vec![0.0; nx],
            c_case: vec![0.0; nx],
            c_storage: vec![0.0; n],
            couette_dc: vec![0.0; nx],
            couette_case: vec![0.0; nx],
            couette_faces: vec![[0.0; 4]; n],
            jfo: None,
            rho_dc: vec![0.0; nx],
            rho_case: vec![0.0; nx],
            b0: vec![0.0; n],
            b_squeeze: std::array::from_fn(|_| vec![0.0; n]),
            conditions: None,
            active: vec![false; n],
            factored_active: None,
            values,
            rhs: vec![0.0; n],
            reduced_rhs: vec![0.0; n],
            total_factorizations: 0,
            total_solves: 0,
            total_cycles: 0,
            total_work_units: 0.0,
            total_fallbacks: 0,
        })
    }

    /// Non-zeros of the operator's lower triangle and of its Cholesky factor.
    pub fn nnz(&self) -> (usize, usize) {
        (self.spd.nnz(), self.spd.factor_nnz())
    }

    /// Assembles the operator and right-hand sides for a film, properties and conditions:
    /// the steady equation with every term the film carries (see [`Self::prepare_with`]).
    pub fn prepare(
        &mut self,
        grid: &GapGrid,
        film: &Film,
        props: &CellProperties,
        cond: &FlowConditions,
    ) {
        self.prepare_with(grid, film, props, cond, &ReynoldsTerms::default(), None);
    }

    /// Assembles the operator and right-hand sides with the `terms` switched on, and the
    /// compressibility term if `transient` gives the previous pressure and the step.
    pub fn prepare_with(
        &mut self,
        grid: &GapGrid,
        film: &Film,
        props: &CellProperties,
        cond: &FlowConditions,
        terms: &ReynoldsTerms,
        transient: Option<Transient>,
    ) {
        assert_eq!(
            (grid.n_circ, grid.n_axial),
            (self.nx, self.ny),
            "grid size changed"
        );
        let (nx, ny) = (self.nx, self.ny);
        let (dx, dy) = (grid.dx(), grid.dy());
        let h_min = cond.h_min;
        let hc = |k: usize| film.h.values[k].max(h_min);
        // A cell-centred field at fractional cell coordinates: Catmull–Rom cubic in both
        // directions (periodic around, the end rows repeated beyond the ends), so that its
        // slope at a cell centre is the central difference, as in the gradient form.
        let sample = |v: &[f64], x: f64, y: f64| {
            let weights = |t: f64| {
                let (t2, t3) = (t * t, t * t * t);
                [
                    0.5 * (-t3 + 2.0 * t2 - t),
                    0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
                    0.5 * (-3.0 * t3 + 4.0 * t2 + t),
                    0.5 * (t3 - t2),
                ]
            };
            let (fx, fy) = (x.floor(), y.floor());
            let (wx, wy) = (weights(x - fx), weights(y - fy));
            let mut sum = 0.0;
            for (dj, wj) in wy.iter().enumerate() {
                let j = (fy as isize + dj as isize - 1).clamp(0, ny as isize - 1) as usize;
                for (di, wi) in wx.iter().enumerate() {
                    let i = (fx as isize + di as isize - 1).rem_euclid(nx as isize) as usize;
                    sum += wi * wj * v[j * nx + i];
                }
            }
            sum
        };
        let conductance = |k: usize| props.rho[k] * hc(k).powi(3) / (12.0 * props.mu[k]);
        let harmonic = |a: f64, b: f64| 2.0 * a * b / (a + b);
        let area = dx * dy;

        for j in 0..ny {
            for i in 0..nx {
                let k = grid.index(i, j);
                let ke = grid.index(grid.east(i), j);
                self.c_east[k] = harmonic(conductance(k), conductance(ke)) * dy / dx;
                self.c_north[k] = if j + 1 < ny {
                    harmonic(conductance(k), conductance(k + nx)) * dx / dy
                } else {
                    0.0
                };
            }
        }
        for i in 0..nx {
            let (k0, k1) = (grid.index(i, 0), grid.index(i, ny - 1));
            self.c_dc[i] = conductance(k0) * dx / (0.5 * dy);
            self.c_case[i] = conductance(k1) * dx / (0.5 * dy);
            self.rho_dc[i] = props.rho[k0];
            self.rho_case[i] = props.rho[k1];
            self.couette_dc[i] = props.rho[k0] * film.h_north[i].max(h_min) * 0.5 * cond.v * dx;
            self.couette_case[i] =
                props.rho[k1] * film.h_north[ny * nx + i].max(h_min) * 0.5 * cond.v * dx;
        }

        // Right-hand side: b = boundary terms - (wedge + squeeze) integrated over the cell.
        let trig = grid.column_trig();
        for j in 0..ny {
            for (i, &column) in trig.iter().enumerate() {
                let k = grid.index(i, j);
                let kw = grid.index(if i == 0 { nx - 1 } else { i - 1 }, j);
                let ke = grid.index(grid.east(i), j);
                // Share of the open-film form: 0 collapsed (thesis 3.3), 1 open, blended
                // linearly over `collapse_band * h_min` above `h_min`.
                let band = cond.collapse_band * h_min;
                let open = if band > 0.0 {
                    ((film.h.values[k] - h_min) / band).clamp(0.0, 1.0)
                } else if film.h.values[k] < h_min {
                    0.0
                } else {
                    1.0
                };
                let rho_e = 0.5 * (props.rho[k] + props.rho[ke]);
                let rho_w = 0.5 * (props.rho[k] + props.rho[kw]);
                let rho_n = if j + 1 < ny {
                    0.5 * (props.rho[k] + props.rho[k + nx])
                } else {
                    props.rho[k]
                };
                let rho_s = if j > 0 {
                    0.5 * (props.rho[k] + props.rho[k - nx])
                } else {
                    props.rho[k]
                };
                // Collapsed: the gradient terms of h vanish (all faces at the cell's h).
                let blend = |face: f64| hc(k) + open * (face.max(h_min) - hc(k));
                let (h_e, h_w, h_n, h_s) = (
                    blend(film.h_east[k]),
                    blend(film.h_east[kw]),
                    blend(film.h_north[(j + 1) * nx + i]),
                    blend(film.h_north[j * nx + i]),
                );
                let faces = [
                    0.5 * cond.u * dy * rho_e * h_e,
                    0.5 * cond.u * dy * rho_w * h_w,
                    0.5 * cond.v * dx * rho_n * h_n,
                    0.5 * cond.v * dx * rho_s * h_s,
                ];
                self.couette_faces[k] = faces;
                let wedge = faces[0] - faces[1] + faces[2] - faces[3];
                let mut b = -wedge;
                if open > 0.0 {
                    // Film changes at a grid point other than the axis motion: features fixed
                    // to the piston sliding past (rho dh/dt = -rho U · grad h_K) and the
                    // elastic deformation rate.
                    if let (true, Some(m)) = (terms.translational_squeeze, &film.moving) {
                        b += open
                            * props.rho[k]
                            * match transient {
                                // Shang: -(h_K now - h_K a step ago) / dt, where a step ago the
                                // feature now at x was at x - U dt: h_K(x + U dt) now.
                                Some(t) if terms.shang_form => {
                                    let upstream = sample(
                                        &m.h.values,
                                        i as f64 + cond.u * t.dt / dx,
                                        j as f64 + cond.v * t.dt / dy,
                                    );
                                    (upstream - m.h.values[k]) / t.dt * area
                                }
                                _ => {
                                    let dhk_x = m.h_east[k] - m.h_east[kw];
                                    let dhk_y = m.h_north[(j + 1) * nx + i] - m.h_north[j * nx + i];
                                    cond.u * dy * dhk_x + cond.v * dx * dhk_y
                                }
                            };
                    }
                    if let (true, Some(rate)) = (terms.ehd_squeeze, &film.rate) {
                        b -= open * props.rho[k] * rate[k] * area;
                    }
                }
                self.c_storage[k] = match transient {
                    Some(t) if terms.compressibility => hc(k) * props.drho_dp[k] * area / t.dt,
                    _ => 0.0,
                };
                if let Some(t) = transient {
                    b += self.c_storage[k] * t.p_prev[k];
                }
                if j == 0 {
                    b += self.c_dc[i] * cond.p_dc;
                }
                if j + 1 == ny {
                    b += self.c_case[i] * cond.p_case;
                }
                self.b0[k] = b;
                let w = grid.weights(column, j);
                for (q, wq) in w.iter().enumerate() {
                    // -rho dh/dt dA with dh/dt = -sum e_dot_q w_q.
                    self.b_squeeze[q][k] = open * props.rho[k] * wq * area;
                }
            }
        }
        if let Some(jfo) = self.jfo.as_mut() {
            // The film content is rho h (1 - r): the squeeze acts on the film fraction at the
            // start of the step and the void's storage -rho h (r - r_prev) dA / dt on the rest
            // (together the exact change of the content over the step when h - h_prev is the
            // squeeze times the step).
            jfo.prepare(grid, film, props, h_min, transient);
            for k in 0..nx * ny {
                let fraction = 1.0 - jfo.void_prev[k];
                self.b_squeeze.iter_mut().for_each(|b| b[k] *= fraction);
                self.b0[k] -= jfo.c_void[k] * jfo.void_prev[k];
            }
        }
        self.conditions = Some(*cond);
        self.aspect = dx / dy;
        self.factored_active = None;
    }

    /// Diagonal of the full operator at cell `k` = (i, j).
    pub(crate) fn diagonal(&self, k: usize) -> f64 {
        let (i, j) = (k % self.nx, k / self.nx);
        let west = if i == 0 { k + self.nx - 1 } else { k - 1 };
        let mut d = self.c_storage[k] + self.c_east[k] + self.c_east[west];
        if j + 1 < self.ny {
            d += self.c_north[k];
        } else {
            d += self.c_case[i];
        }
        if j > 0 {
            d += self.c_north[k - self.nx];
        } else {
            d += self.c_dc[i];
        }
        d
    }

    /// `out = A p` with the full operator (no active set).
    fn apply(&self, p: &[f64], out: &mut [f64]) {
        let (nx, ny) = (self.nx, self.ny);
        for k in 0..nx * ny {
            out[k] = self.diagonal(k) * p[k];
        }
        for j in 0..ny {
            for i in 0..nx {
                let k = j * nx + i;
                let ke = j * nx + if i + 1 == nx { 0 } else { i + 1 };
                out[k] -= self.c_east[k] * p[ke];
                out[ke] -= self.c_east[k] * p[k];
                if j + 1 < ny {
                    out[k] -= self.c_north[k] * p[k + nx];
                    out[k + nx] -= self.c_north[k] * p[k];
                }
            }
        }
    }

    fn factorize(&mut self) -> Result<(), ModelError> {
        match self.method {
            PressureSolver::Direct => self.factorize_direct()?,
            PressureSolver::Multigrid { gamma, .. } => {
                let a = self.reduced_operator();
                let mg = match self.mg.as_mut() {
                    Some(mg) => mg.rebuild(a).map(|()| mg),
                    None => Multigrid::new(a).map(|mg| self.mg.insert(mg)),
                }
                .map_err(ModelError::LinearSolver)?;
                mg.gamma = gamma;
            }
        }
        self.factored_active = Some(self.active.clone());
        self.total_factorizations += 1;
        Ok(())
    }

    /// The operator with the active cells taken out (identity rows; their couplings move to
    /// the neighbours' diagonal, as the floor value moves to their right-hand side).
    fn reduced_operator(&self) -> FivePoint {
        let (nx, ny) = (self.nx, self.ny);
        let n = nx * ny;
        let mut a = FivePoint::empty(nx, ny, self.aspect);
        a.fixed.copy_from_slice(&self.active);
        for k in 0..n {
            let (i, j) = (k % nx, k / nx);
            a.boundary[k] += self.c_storage[k];
            if j == 0 {
                a.boundary[k] += self.c_dc[i];
            }
            if j + 1 == ny {
                a.boundary[k] += self.c_case[i];
            }
            let east = if i + 1 == nx { k + 1 - nx } else { k + 1 };
            let face = |other: usize, c: f64, slot: &mut f64, boundary: &mut Vec<f64>| match (
                self.active[k],
                self.active[other],
            ) {
                (false, false) => *slot = c,
                (false, true) => boundary[k] += c,
                (true, false) => boundary[other] += c,
                (true, true) => {}
            };
            face(east, self.c_east[k], &mut a.east[k], &mut a.boundary);
            if j + 1 < ny {
                face(k + nx, self.c_north[k], &mut a.north[k], &mut a.boundary);
            }
        }
        for k in 0..n {
            if self.active[k] {
                a.boundary[k] = 0.0;
            }
        }
        a
    }

    fn factorize_direct(&mut self) -> Result<(), ModelError> {
        let n = self.nx * self.ny;
        self.values.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..n {
            if self.active[k] {
                self.values[self.pos_diag[k]] = 1.0;
                continue;
            }
            self.values[self.pos_diag[k]] = self.diagonal(k);
            let (i, j) = (k % self.nx, k / self.nx);
            let ke = j * self.nx + if i + 1 == self.nx { 0 } else { i + 1 };
            if !self.active[ke] {
                self.values[self.pos_east[k]] = -self.c_east[k];
            }
            if j + 1 < self.ny && !self.active[k + self.nx] {
                self.values[self.pos_north[k]] = -self.c_north[k];
            }
        }
        self.spd
            .factorize(&self.values)
            .map_err(ModelError::LinearSolver)
    }

    /// The right-hand side for axis velocities `e_dot`.
    pub(crate) fn rhs_for(&self, e_dot: &Vec4, out: &mut [f64]) {
        out.copy_from_slice(&self.b0);
        for q in 0..4 {
            if e_dot[q] != 0.0 {
                for (o, b) in out.iter_mut().zip(&self.b_squeeze[q]) {
                    *o += e_dot[q] * b;
                }
            }
        }
    }

    /// The stop of the final solves (`Residual(0)` with the direct solver: exact).
    fn final_stop(&self) -> Stop {
        match self.method {
            PressureSolver::Direct => Stop::Residual(0.0),
            PressureSolver::Multigrid { stop, .. } => stop,
        }
    }

    /// Solves for the pressure `p` (Pa, per cell) with axis velocities `e_dot` (m/s).
    pub fn solve(&mut self, e_dot: &Vec4, p: &mut [f64]) -> Result<SolveStats, ModelError> {
        self.solve_with(e_dot, p, true)
    }

    /// Solves with the cavitated cells of the last solve held fixed: the current piece of the
    /// (piecewise linear) complementarity solution, without looking for a new free boundary
    /// (with the direct solver: one triangular solve, no factorisation).
    pub fn solve_linearized(
        &mut self,
        e_dot: &Vec4,
        p: &mut [f64],
    ) -> Result<SolveStats, ModelError> {
        self.solve_with(e_dot, p, false)
    }

    /// The pressure response to a unit axis velocity `e_dot_q`, m/s, with the cavitated
    /// cells of the last solve held: `p(e_dot + t e_q) = p(e_dot) + t * response` on the
    /// current piece of the complementarity solution. The force balance's Jacobian is built
    /// from these four responses; solving for them directly (rather than differencing two
    /// pressure fields) keeps them accurate with an iterative solver, whose error would
    /// otherwise swamp a small perturbation.
    pub fn squeeze_response(
        &mut self,
        q: usize,
        out: &mut [f64],
    ) -> Result<SolveStats, ModelError> {
        if self.jfo.is_some() {
            return self.squeeze_response_mass_conserving(q, out);
        }
        let mut stats = SolveStats::default();
        if self.factored_active.as_deref() != Some(&self.active[..]) {
            self.factorize()?;
            stats.factorizations += 1;
        }
        let mut rb = std::mem::take(&mut self.reduced_rhs);
        for (k, r) in rb.iter_mut().enumerate() {
            *r = if self.active[k] {
                0.0
            } else {
                self.b_squeeze[q][k]
            };
        }
        out.iter_mut().for_each(|v| *v = 0.0);
        let solved = self.linear_solve(&rb, out, &mut stats, self.final_stop());
        self.reduced_rhs = rb;
        solved?;
        self.total_solves += 1;
        stats.iterations = 1;
        Ok(stats)
    }

    fn solve_with(
        &mut self,
        e_dot: &Vec4,
        p: &mut [f64],
        update_active: bool,
    ) -> Result<SolveStats, ModelError> {
        if self.jfo.is_some() {
            return self.solve_mass_conserving(e_dot, p, update_active);
        }
        let cond = self.conditions.expect("prepare before solve");
        let n = self.nx * self.ny;
        let mut b = std::mem::take(&mut self.rhs);
        self.rhs_for(e_dot, &mut b);
        let mut stats = SolveStats::default();
        let mut lambda = vec![0.0; n];
        if cond.p_cav.is_none() {
            self.active.iter_mut().for_each(|a| *a = false);
        }
        // With multigrid, the active-set iterations before the free boundary settles are
        // solved only to a loose tolerance (inexact semismooth Newton), the last one fully.
        let final_stop = self.final_stop();
        let final_tol = final_stop.tol();
        let loose = update_active && cond.p_cav.is_some() && final_tol < PDAS_LOOSE_TOL;
        let mut inner_stop = if loose {
            Stop::Residual(PDAS_LOOSE_TOL)
        } else {
            final_stop
        };
        if let (true, true, Some(p_cav), PressureSolver::Multigrid { .. }) =
            (self.cold, update_active, cond.p_cav, self.method)
        {
            // No active set to start from: projected (monotone) multigrid cycles on the full
            // operator find the free boundary, the active-set iterations then converge on it.
            self.active.iter_mut().for_each(|a| *a = false);
            if let Err(e) = self.factorize() {
                self.rhs = b;
                return Err(e);
            }
            stats.factorizations += 1;
            let mg = self.mg.as_mut().expect("multigrid built by factorize");
            let mut previous = self.active.clone();
            for _ in 0..PROJECTED_CYCLES {
                stats.work_units += mg.projected_cycles(&b, p_cav, p, 1);
                stats.cycles += 1;
                for (a, pk) in self.active.iter_mut().zip(p.iter()) {
                    *a = *pk <= p_cav;
                }
                if self.active == previous {
                    break;
                }
                previous.copy_from_slice(&self.active);
            }
        }
        self.cold = false;
        let result = loop {
            stats.iterations += 1;
            if self.factored_active.as_deref() != Some(&self.active[..]) {
                if let Err(e) = self.factorize() {
                    break Err(e);
                }
                stats.factorizations += 1;
            }
            // Reduced right-hand side: active cells fixed at p_cav, their coupling moved over.
            let p_cav = cond.p_cav.unwrap_or(0.0);
            let mut rb = std::mem::take(&mut self.reduced_rhs);
            self.reduced_rhs_into(&b, p_cav, cond.p_cav.is_some(), &mut rb);
            let inner_tol = inner_stop.tol();
            let solved = self.linear_solve(&rb, p, &mut stats, inner_stop);
            self.reduced_rhs = rb;
            if let Err(e) = solved {
                break Err(e);
            }
            self.total_solves += 1;
            let Some(p_cav) = cond.p_cav.filter(|_| update_active) else {
                break Ok(());
            };
            self.apply(p, &mut lambda);
            // Complementarity with a tolerance far below any physical pressure or flow but
            // above the linear solver's error, so that neither round-off nor an iterative
            // solve's residual can make a cell at the free boundary flip back and forth.
            let p_scale = cond.p_dc.abs().max(cond.p_case.abs()).max(1e5);
            let accuracy = 10.0 * inner_tol.max(1e-11);
            let tol_p = accuracy * p_scale;
            let tol_l = 1e-12 * b.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
            let mut changed = false;
            for k in 0..n {
                let now = if self.active[k] {
                    let tol_k = if final_tol > 0.0 {
                        tol_l.max(accuracy * p_scale * self.diagonal(k))
                    } else {
                        tol_l
                    };
                    lambda[k] - b[k] > -tol_k
                } else {
                    p[k] < p_cav - tol_p
                };
                changed |= now != self.active[k];
                self.active[k] = now;
            }
            if !changed {
                if inner_stop != final_stop {
                    // The free boundary has settled with loose solves: converge on it.
                    inner_stop = final_stop;
                    continue;
                }
                break Ok(());
            }
            if stats.iterations >= 200 {
                break Err(ModelError::LinearSolver(
                    "cavitation active set did not settle in 200 iterations".into(),
                ));
            }
        };
        self.rhs = b;
        result?;
        stats.cavitated = self.active.iter().filter(|a| **a).count();
        if p.iter().any(|x| !x.is_finite()) {
            return Err(ModelError::NonFinite("film pressure"));
        }
        Ok(stats)
    }

    /// The right-hand side of the system with the active cells held at `p_cav`.
    fn reduced_rhs_into(&self, b: &[f64], p_cav: f64, floor: bool, out: &mut [f64]) {
        let (nx, ny) = (self.nx, self.ny);
        for (k, o) in out.iter_mut().enumerate() {
            if self.active[k] {
                *o = p_cav;
                continue;
            }
            *o = b[k];
            if !floor {
                continue;
            }
            let (i, j) = (k % nx, k / nx);
            let west = if i == 0 { k + nx - 1 } else { k - 1 };
            let east = if i + 1 == nx { k + 1 - nx } else { k + 1 };
            let mut coupling = 0.0;
            if self.active[east] {
                coupling += self.c_east[k];
            }
            if self.active[west] {
                coupling += self.c_east[west];
            }
            if j + 1 < ny && self.active[k + nx] {
                coupling += self.c_north[k];
            }
            if j > 0 && self.active[k - nx] {
                coupling += self.c_north[k - nx];
            }
            *o += coupling * p_cav;
        }
    }

    /// One linear solve of the reduced system (active cells fixed) into `p`, which holds the
    /// warm start on entry.
    fn linear_solve(
        &mut self,
        rb: &[f64],
        p: &mut [f64],
        stats: &mut SolveStats,
        stop: Stop,
    ) -> Result<(), ModelError> {
        if let (PressureSolver::Multigrid { .. }, Some(mg)) = (self.method, self.mg.as_mut()) {
            for (k, pk) in p.iter_mut().enumerate() {
                if self.active[k] || !pk.is_finite() {
                    *pk = rb[k];
                }
            }
            let mg_stats = mg.solve(rb, p, stop, MAX_CYCLES);
            if stats.iterations <= 1 && stats.cycles == 0 {
                stats.initial_residual = mg_stats.initial_residual;
            }
            stats.cycles += mg_stats.iterations;
            stats.work_units += mg_stats.work_units;
            self.total_cycles += mg_stats.iterations;
            self.total_work_units += mg_stats.work_units;
            if mg_stats.converged {
                stats.relative_residual = stats.relative_residual.max(mg_stats.relative_residual);
                return Ok(());
            }
            // Not converged (a film far outside what the smoother was designed for): the
            // exact solve instead, counted.
            self.total_fallbacks += 1;
            self.factorize_direct()?;
            stats.factorizations += 1;
        }
        p.copy_from_slice(rb);
        self.spd.solve_in_place(p);
        Ok(())
    }

    /// Mass flows along +y through the DC-end and case-end faces of each column, kg/s, for
    /// a pressure field `p` solved with the current operator.
    pub fn end_mass_flows(&self, p: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let cond = self.conditions.expect("prepare before end_mass_flows");
        let top = (self.ny - 1) * self.nx;
        // With mass-conserving cavitation the Couette flow leaving the gap carries the film
        // fraction of its cell; what enters from beyond an end is full film.
        let fraction =
            |f: f64, k: usize, leaving: bool| f * if leaving { self.film_fraction(k) } else { 1.0 };
        let dc = (0..self.nx)
            .map(|i| {
                let f = self.couette_dc[i];
                self.c_dc[i] * (cond.p_dc - p[i]) + fraction(f, i, f < 0.0)
            })
            .collect();
        let case = (0..self.nx)
            .map(|i| {
                let f = self.couette_case[i];
                self.c_case[i] * (p[top + i] - cond.p_case) + fraction(f, top + i, f > 0.0)
            })
            .collect();
        (dc, case)
    }

    /// Volume flows through the two ends (DC end entering, case end leaving), m³/s.
    pub fn end_volume_flows(&self, p: &[f64]) -> (f64, f64) {
        let (dc, case) = self.end_mass_flows(p);
        let q_dc = dc.iter().zip(&self.rho_dc).map(|(m, r)| m / r).sum();
        let q_case = case.iter().zip(&self.rho_case).map(|(m, r)| m / r).sum();
        (q_dc, q_case)
    }

    /// Relative residual of `p` over the non-cavitated cells
    /// ([`crate::multigrid::scaled_residual`]: each row scaled by its diagonal).
    pub fn relative_residual(&self, e_dot: &Vec4, p: &[f64]) -> f64 {
        let n = self.nx * self.ny;
        let mut b = vec![0.0; n];
        self.rhs_for(e_dot, &mut b);
        let mut r = vec![0.0; n];
        self.apply(p, &mut r);
        let diag: Vec<f64> = (0..n).map(|k| self.diagonal(k)).collect();
        for k in 0..n {
            r[k] = if self.active[k] { 0.0 } else { b[k] - r[k] };
        }
        crate::multigrid::scaled_residual(&diag, &b, &r, p)
    }

    /// The linear system of the last active set for axis velocities `e_dot`: the operator with
    /// the cavitated cells as identity rows, and its right-hand side (benchmarks and tests
    /// of other linear solvers).
    pub fn reduced_system(&self, e_dot: &Vec4) -> (FivePoint, Vec<f64>) {
        let cond = self.conditions.expect("prepare before reduced_system");
        let n = self.nx * self.ny;
        let mut b = vec![0.0; n];
        self.rhs_for(e_dot, &mut b);
        let mut rb = vec![0.0; n];
        self.reduced_rhs_into(&b, cond.p_cav.unwrap_or(0.0), cond.p_cav.is_some(), &mut rb);
        (self.reduced_operator(), rb)
    }

    /// Cells at the cavitation floor in the last solve.
    pub fn active_set(&self) -> &[bool] {
        &self.active
    }

    /// Sets the cavitated cells the next solve starts from (a restored state's, or any
    /// other history).
    pub fn set_active_set(&mut self, active: &[bool]) {
        self.active.copy_from_slice(active);
        self.cold = false;
    }

    /// Forgets the cavitated cells: the next solve finds the free boundary anew (with
    /// multigrid, by projected cycles first).
    pub fn forget_active_set(&mut self) {
        self.active.iter_mut().for_each(|a| *a = false);
        self.cold = true;
    }
}

/// The benchmarks' and tests' reference state of one pressure solve: an eccentric, tilted
/// piston (20 µm clearance, eccentricities up to 18 µm scaled by `1 + shift`) in a 34.1 mm gap
/// at 320 bar, spinning and sliding, cavitating on the unloaded side; constant oil.
pub fn reference_state(
    nx: usize,
    ny: usize,
    shift: f64,
) -> (GapGrid, Film, CellProperties, FlowConditions) {
    let grid = GapGrid::new(nx, ny, 9.732e-3, 34.1e-3);
    let e = Vec4::new(-6e-6, 17e-6, 4e-6, -18e-6) * (1.0 + shift);
    let film = Film::rigid(&grid, 20e-6, &e);
    let props = CellProperties::uniform(&grid, 0.0185, 871.0);
    let cond = FlowConditions {
        u: 2.55,
        v: -2.0,
        p_dc: 321e5,
        p_case: 1e5,
        h_min: 1e-7,
        collapse_band: 0.0,
        p_cav: Some(0.2e5),
    };
    (grid, film, props, cond)
}
