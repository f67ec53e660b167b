//! The film of a patch on a refined grid (physics.md §11, thesis §5.1): the Reynolds equation
//! in the patch's box with its border pressures from the standard solution, the surfaces
//! deformed by the half-space under the pressure the refined film adds (5.2), and the
//! vertical offset of the ch. 5 patch analysis.
//!
//! The box is refined uniformly to its finest level (a simplification of the adaptive
//! levels of [`crate::hd::levels`], whose composite multilevel solve is still to come): cells
//! of `hx × hy`, the film `h = h0 + offset + w`, `h0` the unsaturated film of the standard
//! grid interpolated onto the cells, `w` the half-space's closing of the gap under
//! `p - p_std`. Finite volumes as on the standard grid (harmonic conductances
//! `rho h³ / (12 mu)`, central Couette fluxes `rho h U`, the film's squeeze as a source), the
//! cavitation floor, the oil's viscosity and density at each cell's pressure inside the solve
//! (not lagged).
//!
//! With the half-space the pressure and the deformation are solved together by Newton's
//! method, the influence coefficients the exact `dh/dp` (up to [`COUPLED_CELLS`] cells: it
//! is dense). Projected Gauss–Seidel with the deformation lagged and under-relaxed, the rigid
//! film's solver and the fallback beyond, does not settle where the refined film carries a
//! large load: after 200 000 sweeps the pressure still changes by 1e-5 to 1e-4 of its largest
//! value per sweep. Every film says whether it settled.
//!
//! A cell whose film closes (`h <= 0`) collapses the patch: the solve reports it.

use std::cell::RefCell;

use faer::MatMut;
use faer::prelude::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMat, Triplet};
use nalgebra::{DMatrix, DVector};

use crate::fluid::Fluid;
use crate::hd::halfspace::CellKernel;

/// A patch's box on its finest cells and what the standard solution gives it.
pub struct PatchProblem<'a> {
    pub nx: usize,
    pub ny: usize,
    pub hx: f64,
    pub hy: f64,
    /// The unsaturated film per cell, m (row-major, `i + j nx`).
    pub h0: &'a [f64],
    /// The film's rate per cell (the squeeze), m/s.
    pub dh_dt: &'a [f64],
    /// Mean velocity of the two surfaces across `x` and along `y`, m/s.
    pub u: (f64, f64),
    /// Border pressures, Pa: along the south (`j = 0`) and north edges (`nx` each), the west
    /// (`i = 0`) and east edges (`ny` each).
    pub south: &'a [f64],
    pub north: &'a [f64],
    pub west: &'a [f64],
    pub east: &'a [f64],
    pub fluid: &'a Fluid,
    /// The oil's temperature, K.
    pub temperature: f64,
    pub p_cav: f64,
    /// The half-space of both surfaces and the pressure (fluid and contact) the standard
    /// surfaces already carry, per cell: `None` keeps the surfaces rigid.
    pub elastic: Option<(&'a CellKernel, &'a [f64])>,
}

/// A patch's refined film.
#[derive(Debug, Clone, PartialEq)]
pub struct PatchFilm {
    pub p: Vec<f64>,
    pub h: Vec<f64>,
    /// The load the film carries above the cavitation pressure, `sum (p - p_cav) hx hy`, N.
    pub load: f64,
    /// Sweeps (Gauss–Seidel) or Newton iterations done, and whether the pressure settled.
    pub sweeps: usize,
    pub converged: bool,
    /// A cell's film closed.
    pub collapsed: bool,
    /// The vertical offset of the film, m.
    pub offset: f64,
}

/// A patch's refined film, solved at a vertical offset: the uniform grid's
/// ([`PatchProblem`]) or the adaptive composite grid's
/// ([`crate::hd::composite::CompositeProblem`]).
pub trait RefinedFilm {
    /// The film at vertical `offset` (m), from the pressure `start`.
    fn solve(&self, offset: f64, start: &[f64]) -> PatchFilm;
    /// Whether the solve is the coupled Newton one (which settles where the relaxation does
    /// not).
    fn coupled(&self) -> bool;

    /// The ch. 5 patch analysis: the offset lowered from `offset_start` by `offset_step`
    /// until the film carries `required` (N) or collapses, the last step then halved
    /// `BISECTIONS` times towards the collapse. Where the film collapses at the
    /// start already (the surfaces spring back as the refined film takes over the standard
    /// pressure and contact stress they carried), the offset is first raised until it does
    /// not. Returns the share of the required load carried at the best offset (1 when
    /// carried; 0 when no offset keeps the film open) and that film.
    fn support(
        &self,
        required: f64,
        offset_start: f64,
        offset_step: f64,
        start: &[f64],
    ) -> (f64, PatchFilm) {
        let mut offset = offset_start;
        let mut last = self.solve(offset, start);
        // The coupled solve settles where the relaxation does not; where it does not settle
        // at the start either, a thicker film (less coupling) is the way in.
        for _ in 0..RAISES {
            if !last.collapsed && (last.converged || !self.coupled()) {
                break;
            }
            offset += 4.0 * offset_step;
            last = self.solve(offset, start);
        }
        if last.collapsed {
            return (0.0, last);
        }
        let mut best = last.clone();
        let mut closed = None;
        // Each solve starts from the last settled pressure.
        let mut warm = last.p.clone();
        for _ in 0..10_000 {
            if last.load >= required {
                break;
            }
            offset -= offset_step;
            let next = self.solve(offset, &warm);
            if next.converged {
                warm.clone_from(&next.p);
            }
            if next.collapsed {
                closed = Some(offset);
                break;
            }
            if next.better_than(&best) {
                best = next.clone();
            }
            last = next;
        }
        // Between the last open film and the first collapsed one, the step halved: the
        // largest load carried before the surfaces meet, to `offset_step / 2^BISECTIONS` in
        // the offset (without it the share depends on where the steps happen to fall).
        if let Some(mut closed) = closed {
            let mut open = last.offset;
            for _ in 0..BISECTIONS {
                let middle = 0.5 * (open + closed);
                let film = self.solve(middle, &warm);
                if film.collapsed {
                    closed = middle;
                    continue;
                }
                open = middle;
                if film.converged {
                    warm.clone_from(&film.p);
                }
                if film.better_than(&best) {
                    best = film.clone();
                }
                last = film;
                if last.load >= required {
                    break;
                }
            }
        }
        ((best.load / required).min(1.0), best)
    }
}

impl RefinedFilm for PatchProblem<'_> {
    fn solve(&self, offset: f64, start: &[f64]) -> PatchFilm {
        PatchProblem::solve(self, offset, start)
    }

    fn coupled(&self) -> bool {
        PatchProblem::coupled(self)
    }
}

/// A cell's conductance `rho h³ / (12 mu)`, `rho h` and `rho dh/dt` at pressure `p` and film
/// `h` (rate `dh_dt`), the oil's properties at that pressure and `temperature`.
pub(crate) fn cell_state(
    fluid: &Fluid,
    temperature: f64,
    p: f64,
    h: f64,
    dh_dt: f64,
) -> (f64, f64, f64) {
    let s = fluid.state(p, temperature);
    (s.rho * h.powi(3) / (12.0 * s.mu), s.rho * h, s.rho * dh_dt)
}

/// Per cell of a refined film: conductance `rho h³ / (12 mu)`, `rho h` and `rho dh/dt`.
pub(crate) struct CellFields {
    pub cond: Vec<f64>,
    pub rho_h: Vec<f64>,
    pub squeeze: Vec<f64>,
}

impl CellFields {
    /// `cell(k, p_k, h_k)` of every cell.
    pub(crate) fn of(
        p: &[f64],
        h: &[f64],
        cell: impl Fn(usize, f64, f64) -> (f64, f64, f64),
    ) -> Self {
        let n = p.len();
        let mut f = Self {
            cond: vec![0.0; n],
            rho_h: vec![0.0; n],
            squeeze: vec![0.0; n],
        };
        for k in 0..n {
            (f.cond[k], f.rho_h[k], f.squeeze[k]) = cell(k, p[k], h[k]);
        }
        f
    }
}

/// Newton's step for the residual `r` of a refined film's coupled solve
/// ([`newton_on_the_floor`]; pressures in units of `p_unit`): each cell's scaled flux balance
/// `flux(k, p, fields)`, its local derivatives by differences — perturbing cell `m` moves the
/// balance of the cells `stencil(m, into)` puts into `into` through its pressure and through
/// its film (`cell`
/// gives its properties) —, the film's response to the pressure the half-space's
/// `coefficient(m, l) = dh_m / dp_l` (none for rigid surfaces), and a cavitated cell's row
/// `p = p_cav`. `None` where the Jacobian is singular.
#[allow(clippy::too_many_arguments)]
pub(crate) fn newton_step_by_differences(
    p: &[f64],
    h: &[f64],
    r: &[f64],
    (p_unit, p_cav): (f64, f64),
    cell: impl Fn(usize, f64, f64) -> (f64, f64, f64),
    stencil: impl Fn(usize, &mut Vec<usize>),
    flux: impl Fn(usize, &[f64], &CellFields) -> f64,
    coefficient: Option<&dyn Fn(usize, usize) -> f64>,
    keep: Option<&mut dyn FnMut(KeptJacobian)>,
) -> Option<Vec<f64>> {
    let n = p.len();
    let mut f = CellFields::of(p, h, &cell);
    let base: Vec<f64> = (0..n).map(|k| flux(k, p, &f)).collect();
    let cavitated: Vec<bool> = (0..n).map(|k| (p[k] - p_cav) / p_unit <= base[k]).collect();
    // The local derivatives `(row, column, value)`, and each row's response to the films.
    let mut local: Vec<(usize, usize, f64)> = Vec::with_capacity(6 * n);
    let mut d_h: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    let mut p_t = p.to_vec();
    let mut neighbours = Vec::new();
    for m in 0..n {
        let saved = (f.cond[m], f.rho_h[m], f.squeeze[m]);
        stencil(m, &mut neighbours);
        let dp = 1e-7 * p_unit;
        p_t[m] = p[m] + dp;
        (f.cond[m], f.rho_h[m], f.squeeze[m]) = cell(m, p_t[m], h[m]);
        for &k in &neighbours {
            if !cavitated[k] {
                local.push((k, m, (flux(k, &p_t, &f) - base[k]) / dp * p_unit));
            }
        }
        p_t[m] = p[m];
        if coefficient.is_some() {
            let dh = 1e-7 * h[m];
            (f.cond[m], f.rho_h[m], f.squeeze[m]) = cell(m, p[m], h[m] + dh);
            for &k in &neighbours {
                d_h[k].push((m, (flux(k, p, &f) - base[k]) / dh));
            }
        }
        (f.cond[m], f.rho_h[m], f.squeeze[m]) = saved;
    }
    local.extend((0..n).filter(|&k| cavitated[k]).map(|k| (k, k, 1.0)));
    let rhs: Vec<f64> = r.iter().map(|v| -v).collect();
    let step = match coefficient {
        // Rigid surfaces: the Jacobian has the stencil's sparsity.
        None => {
            let lu = sparse_lu(n, &local)?;
            let step = lu_solve(&lu, &rhs)?;
            if let Some(keep) = keep {
                keep(KeptJacobian { lu });
            }
            step
        }
        Some(coefficient) => {
            let mut jac = DMatrix::<f64>::zeros(n, n);
            for &(k, m, v) in &local {
                jac[(k, m)] += v;
            }
            for k in (0..n).filter(|&k| !cavitated[k]) {
                for &(m, d) in &d_h[k] {
                    for l in 0..n {
                        jac[(k, l)] += d * coefficient(m, l) * p_unit;
                    }
                }
            }
            let step = jac.lu().solve(&DVector::from_column_slice(&rhs))?;
            step.iter().copied().collect()
        }
    };
    Some(step.iter().map(|s| s * p_unit).collect())
}

/// How many sparsity patterns [`symbolic_lu`] keeps the analysis of, per thread.
const KEPT_PATTERNS: usize = 8;

/// A sparsity pattern (column pointers, row indices) and its symbolic LU analysis.
type KeptAnalysis = (Vec<usize>, Vec<usize>, SymbolicLu<usize>);

thread_local! {
    /// The symbolic LU analyses (fill-reducing ordering and elimination structure) of the
    /// last sparsity patterns solved on this thread, newest first. A refined box keeps its
    /// leaves over a balance and most of its cavitated leaves from one solve to the next, so
    /// its Jacobians repeat a few patterns; the analysis depends on the pattern alone, so a
    /// kept one gives the same factors to the bit as a new one.
    static SYMBOLIC: RefCell<Vec<KeptAnalysis>> = const { RefCell::new(Vec::new()) };
}

/// The symbolic LU analysis of `a`'s sparsity pattern: kept from an earlier matrix of the
/// same pattern on this thread, or made (and kept).
fn symbolic_lu(a: &SparseColMat<usize, f64>) -> Option<SymbolicLu<usize>> {
    let pattern = a.symbolic();
    let (col_ptr, row_idx) = (pattern.col_ptr(), pattern.row_idx());
    SYMBOLIC.with_borrow_mut(|kept| {
        let found = kept
            .iter()
            .position(|(c, r, _)| c.as_slice() == col_ptr && r.as_slice() == row_idx);
        let entry = match found {
            Some(i) => kept.remove(i),
            None => (
                col_ptr.to_vec(),
                row_idx.to_vec(),
                SymbolicLu::try_new(pattern).ok()?,
            ),
        };
        let symbolic = entry.2.clone();
        kept.insert(0, entry);
        kept.truncate(KEPT_PATTERNS);
        Some(symbolic)
    })
}

/// The sparse LU of the `n × n` matrix of `(row, column, value)` entries (repeated ones
/// summed), by `faer` (its symbolic analysis kept per pattern, [`symbolic_lu`]); `None`
/// where it is singular.
fn sparse_lu(n: usize, entries: &[(usize, usize, f64)]) -> Option<Lu<usize, f64>> {
    let triplets: Vec<Triplet<usize, usize, f64>> = entries
        .iter()
        .map(|&(row, col, val)| Triplet::new(row, col, val))
        .collect();
    let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets).ok()?;
    Lu::try_new_with_symbolic(symbolic_lu(&a)?, a.as_ref()).ok()
}

/// `x` of `A x = b` by `A`'s LU; `None` if it is not finite.
fn lu_solve(lu: &Lu<usize, f64>, b: &[f64]) -> Option<Vec<f64>> {
    let mut x = b.to_vec();
    lu.solve_in_place(MatMut::from_column_major_slice_mut(&mut x, b.len(), 1));
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// A rigid film's Newton Jacobian of one solve ([`newton_step_by_differences`]), its LU kept
/// for the chord steps of the next ones.
pub(crate) struct KeptJacobian {
    lu: Lu<usize, f64>,
}

impl KeptJacobian {
    /// The step `-J⁻¹ r` of the kept Jacobian `J` for the residual `r` (of its cells) of a
    /// solve whose rows are scaled as `J`'s were. Whatever cells are on the floor now: the
    /// row of a cell that reached or left the floor since is wrong in `J`, and the caller's
    /// test of the step (it must quarter the sum of squares) catches a step that such rows
    /// spoil.
    pub(crate) fn step(&self, r: &[f64]) -> Option<Vec<f64>> {
        let rhs: Vec<f64> = r.iter().map(|v| -v).collect();
        lu_solve(&self.lu, &rhs)
    }
}

impl PatchFilm {
    /// Ranks the films of an offset search: a settled film before an unsettled one, then the
    /// larger load.
    fn better_than(&self, other: &PatchFilm) -> bool {
        (self.converged, self.load) > (other.converged, other.load)
    }
}

/// Gauss–Seidel settings: most sweeps, the relative change of the largest pressure that
/// counts as settled, the over-relaxation, and how often (sweeps) the deformation is updated
/// and by how much of its change.
const MAX_SWEEPS: usize = 200_000;
const SETTLED: f64 = 1e-10;
const OVER_RELAXATION: f64 = 1.6;
const DEFORMATION_EVERY: usize = 20;
const DEFORMATION_RELAXATION: f64 = 0.3;

impl PatchProblem<'_> {
    /// The refined film at vertical `offset` (m), from the pressure `start` (the standard
    /// pressure interpolated, or the last offset's): with the half-space and at most
    /// [`COUPLED_CELLS`] cells by the coupled Newton solve, else by Gauss–Seidel.
    pub fn solve(&self, offset: f64, start: &[f64]) -> PatchFilm {
        match self.elastic {
            Some((kernel, p_std)) if self.coupled() => {
                self.solve_coupled(offset, start, kernel, p_std)
            }
            _ => self.relax(offset, start),
        }
    }

    /// Whether [`Self::solve`] takes the coupled Newton solve (with the half-space, at most
    /// [`COUPLED_CELLS`] cells).
    pub fn coupled(&self) -> bool {
        self.elastic.is_some() && self.nx * self.ny <= COUPLED_CELLS
    }

    /// Projected Gauss–Seidel with the deformation lagged and under-relaxed. With the
    /// half-space it does not settle where the film carries a large share of the contact
    /// (the pressure and the deformation keep trading: after the most sweeps the pressure
    /// still changes by 1e-5 to 1e-4 per sweep); the result then says so (`converged`).
    fn relax(&self, offset: f64, start: &[f64]) -> PatchFilm {
        let (nx, ny) = (self.nx, self.ny);
        let n = nx * ny;
        let mut p = start.to_vec();
        let mut w = vec![0.0; n];
        let mut h: Vec<f64> = self.h0.iter().map(|h| h + offset).collect();
        let (mut sweeps, mut converged) = (0, false);
        let mut cond = vec![0.0; n];
        let mut rho_h = vec![0.0; n];
        let mut squeeze = vec![0.0; n];
        // With the half-space, settled only once an update of the deformation moved it by
        // less than a millionth of the film.
        let mut deformation_settled = self.elastic.is_none();
        let film_scale = self.h0.iter().fold(0.0f64, |m, &x| m.max(x.abs()));
        while sweeps < MAX_SWEEPS {
            sweeps += 1;
            if h.iter().any(|&h| h <= 0.0) {
                return self.film(p, h, offset, sweeps, (false, true));
            }
            for k in 0..n {
                (cond[k], rho_h[k], squeeze[k]) = self.cell(k, p[k], h[k]);
            }
            let mut largest_change = 0.0f64;
            for j in 0..ny {
                for i in 0..nx {
                    let k = i + j * nx;
                    let (diag, rhs) = self.row(i, j, &p, &cond, &rho_h, squeeze[k]);
                    let target = (rhs / diag).max(self.p_cav);
                    let next = (p[k] + OVER_RELAXATION * (target - p[k])).max(self.p_cav);
                    largest_change = largest_change.max((next - p[k]).abs());
                    p[k] = next;
                }
            }
            let scale = p.iter().fold(1.0f64, |m, &x| m.max(x.abs()));
            if let Some((kernel, p_std)) = self.elastic
                && sweeps.is_multiple_of(DEFORMATION_EVERY)
            {
                let load: Vec<f64> = p.iter().zip(p_std).map(|(a, b)| a - b).collect();
                let target = kernel.apply(&load);
                let mut moved = 0.0f64;
                for k in 0..n {
                    let dw = DEFORMATION_RELAXATION * (target[k] - w[k]);
                    w[k] += dw;
                    moved = moved.max(dw.abs());
                    h[k] = self.h0[k] + offset + w[k];
                }
                deformation_settled = moved <= 1e-6 * film_scale;
            }
            if largest_change <= SETTLED * scale && deformation_settled {
                converged = true;
                break;
            }
        }
        let collapsed = h.iter().any(|&h| h <= 0.0);
        self.film(p, h, offset, sweeps, (converged && !collapsed, collapsed))
    }

    /// The diagonal and the rest of cell `(i, j)`'s equation: `diag p_k = rhs`.
    /// `squeeze`: the cell's `rho dh/dt`.
    fn row(
        &self,
        i: usize,
        j: usize,
        p: &[f64],
        cond: &[f64],
        rho_h: &[f64],
        squeeze: f64,
    ) -> (f64, f64) {
        let (nx, ny) = (self.nx, self.ny);
        let k = i + j * nx;
        let harmonic = |a: f64, b: f64| {
            if a + b > 0.0 {
                2.0 * a * b / (a + b)
            } else {
                0.0
            }
        };
        let (ax, ay) = (1.0 / (self.hx * self.hx), 1.0 / (self.hy * self.hy));
        let (mut diag, mut rhs) = (0.0, 0.0);
        // Each face: its conductance, the neighbour's pressure (or the border's, half a cell
        // away) and the Couette flux through it.
        let mut face = |g: f64, p_nb: f64, weight: f64| {
            diag += g * weight;
            rhs += g * weight * p_nb;
        };
        let (ux, uy) = self.u;
        // x faces
        let (flux_w, flux_e);
        if i > 0 {
            face(harmonic(cond[k], cond[k - 1]), p[k - 1], ax);
            flux_w = ux * 0.5 * (rho_h[k] + rho_h[k - 1]);
        } else {
            face(cond[k], self.west[j], 2.0 * ax);
            flux_w = ux * rho_h[k];
        }
        if i + 1 < nx {
            face(harmonic(cond[k], cond[k + 1]), p[k + 1], ax);
            flux_e = ux * 0.5 * (rho_h[k] + rho_h[k + 1]);
        } else {
            face(cond[k], self.east[j], 2.0 * ax);
            flux_e = ux * rho_h[k];
        }
        let (flux_s, flux_n);
        if j > 0 {
            face(harmonic(cond[k], cond[k - nx]), p[k - nx], ay);
            flux_s = uy * 0.5 * (rho_h[k] + rho_h[k - nx]);
        } else {
            face(cond[k], self.south[i], 2.0 * ay);
            flux_s = uy * rho_h[k];
        }
        if j + 1 < ny {
            face(harmonic(cond[k], cond[k + nx]), p[k + nx], ay);
            flux_n = uy * 0.5 * (rho_h[k] + rho_h[k + nx]);
        } else {
            face(cond[k], self.north[i], 2.0 * ay);
            flux_n = uy * rho_h[k];
        }
        // div(cond grad p) = div(rho h U) + d(rho h)/dt, the density's rate left out (the
        // film's squeeze at the cell's density).
        let source = (flux_e - flux_w) / self.hx + (flux_n - flux_s) / self.hy + squeeze;
        (diag, rhs - source)
    }

    fn film(
        &self,
        p: Vec<f64>,
        h: Vec<f64>,
        offset: f64,
        sweeps: usize,
        (converged, collapsed): (bool, bool),
    ) -> PatchFilm {
        let load = p
            .iter()
            .map(|&p| (p - self.p_cav) * self.hx * self.hy)
            .sum();
        PatchFilm {
            p,
            h,
            load,
            sweeps,
            converged,
            collapsed,
            offset,
        }
    }
}

/// Most cells of a patch's box that the coupled Newton solve takes (it is dense: its cost
/// grows as the cube of the cells; beyond, Gauss–Seidel).
pub const COUPLED_CELLS: usize = 1600;
/// Newton iterations at most, and the largest scaled residual that counts as solved.
const NEWTON_ITERATIONS: usize = 60;
const NEWTON_TOLERANCE: f64 = 1e-9;

/// Newton's method on pressures above the floor `p_cav` whose film `film_of(p)` follows them
/// (the refined films' coupled solve): from `(p, h)`, the step `step(p, h, r, fresh)` for the
/// residual `r = residual(p, h)`, projected on the floor (a cavitated cell's row asks for
/// `p = p_cav`, and a step short of it must not leave the pressure below) and halved until it
/// keeps the film open and lowers the sum of squares (Newton's step descends on it), until
/// the largest residual is below [`NEWTON_TOLERANCE`]. Unless `fresh`, `step` may answer with
/// the step of a Jacobian kept from an earlier iterate or solve (saying so): that step is
/// taken whole if it brings the sum of squares below a quarter, else the iterate asks for a
/// fresh one (the chord method with Shamanskii's refresh). Returns the last iterate, the
/// iterations, and whether it converged and whether the film collapsed (no step kept it open).
pub(crate) fn newton_on_the_floor(
    mut p: Vec<f64>,
    mut h: Vec<f64>,
    p_cav: f64,
    film_of: impl Fn(&[f64]) -> Vec<f64>,
    residual: impl Fn(&[f64], &[f64]) -> Vec<f64>,
    step: impl Fn(&[f64], &[f64], &[f64], bool) -> Option<(Vec<f64>, bool)>,
) -> (Vec<f64>, Vec<f64>, usize, (bool, bool)) {
    let norm = |r: &[f64]| r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let merit = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let projected = |p: &[f64], d: &[f64], t: f64| -> Vec<f64> {
        p.iter()
            .zip(d)
            .map(|(p, d)| (p + t * d).max(p_cav))
            .collect()
    };
    let mut r = residual(&p, &h);
    let mut iterations = 0;
    let mut fresh = false;
    while norm(&r) > NEWTON_TOLERANCE {
        if iterations == NEWTON_ITERATIONS {
            return (p, h, iterations, (false, false));
        }
        iterations += 1;
        let Some((d, kept)) = step(&p, &h, &r, fresh) else {
            return (p, h, iterations, (false, false));
        };
        if kept {
            let trial = projected(&p, &d, 1.0);
            let h_trial = film_of(&trial);
            if h_trial.iter().all(|&h| h > 0.0) {
                let r_trial = residual(&trial, &h_trial);
                if merit(&r_trial) < 0.25 * merit(&r) {
                    (p, h, r) = (trial, h_trial, r_trial);
                    continue;
                }
            }
            fresh = true;
            continue;
        }
        fresh = false;
        let mut t = 1.0;
        let mut open = false;
        loop {
            let trial = projected(&p, &d, t);
            let h_trial = film_of(&trial);
            if h_trial.iter().all(|&h| h > 0.0) {
                open = true;
                let r_trial = residual(&trial, &h_trial);
                if merit(&r_trial) < merit(&r) {
                    (p, h, r) = (trial, h_trial, r_trial);
                    break;
                }
            }
            t *= 0.5;
            if t < 1e-6 {
                // No step lowers the residual: the surfaces meet if none kept the film open,
                // else the solve is stuck.
                return (p, h, iterations, (false, !open));
            }
        }
    }
    (p, h, iterations, (true, false))
}

impl PatchProblem<'_> {
    /// Newton's method on the cell pressures with the film `h0 + offset + w(p - p_std)`, the
    /// half-space's influence coefficients the exact `dh/dp` (the line contact's method,
    /// [`crate::hd::line_contact`]): per cell the flux balance where the film is full and
    /// `p = p_cav` where it cavitates (a semi-smooth `min` row), the local derivatives by
    /// differences, a backtracking line search that keeps the film open. A film that no step
    /// keeps open has collapsed.
    fn solve_coupled(
        &self,
        offset: f64,
        start: &[f64],
        kernel: &CellKernel,
        p_std: &[f64],
    ) -> PatchFilm {
        let n = self.nx * self.ny;
        let p_unit = start
            .iter()
            .fold(1e5f64, |m, &p| m.max((p - self.p_cav).abs()));
        let film_of = |p: &[f64]| -> Vec<f64> {
            let load: Vec<f64> = p.iter().zip(p_std).map(|(a, b)| a - b).collect();
            let w = kernel.apply(&load);
            self.h0
                .iter()
                .zip(&w)
                .map(|(h0, w)| h0 + offset + w)
                .collect()
        };
        let p: Vec<f64> = start.iter().map(|&p| p.max(self.p_cav)).collect();
        let h = film_of(&p);
        if h.iter().any(|&h| h.is_nan() || h <= 0.0) {
            return self.film(p, h, offset, 0, (false, true));
        }
        // The scale of each cell's flux residual: its conductance on the starting film.
        let cell = |k: usize, p: f64, h: f64| self.cell(k, p, h);
        let scale: Vec<f64> = {
            let f = CellFields::of(&p, &h, cell);
            (0..n)
                .map(|k| {
                    self.row(k % self.nx, k / self.nx, &p, &f.cond, &f.rho_h, 0.0)
                        .0
                })
                .map(|d| d.max(f64::MIN_POSITIVE) * p_unit)
                .collect()
        };
        let residual = |p: &[f64], h: &[f64]| -> Vec<f64> {
            let f = CellFields::of(p, h, cell);
            (0..n)
                .map(|k| {
                    let (diag, rhs) =
                        self.row(k % self.nx, k / self.nx, p, &f.cond, &f.rho_h, f.squeeze[k]);
                    ((p[k] - self.p_cav) / p_unit).min((diag * p[k] - rhs) / scale[k])
                })
                .collect()
        };
        let step = |p: &[f64], h: &[f64], r: &[f64], _fresh: bool| {
            self.newton_step(p, h, r, &scale, p_unit, kernel)
                .map(|d| (d, false))
        };
        let (p, h, iterations, status) =
            newton_on_the_floor(p, h, self.p_cav, film_of, residual, step);
        self.film(p, h, offset, iterations, status)
    }

    /// Cell `k`'s conductance `rho h³ / (12 mu)`, `rho h` and `rho dh/dt` at pressure `p`
    /// and film `h`, the oil's properties at that pressure.
    fn cell(&self, k: usize, p: f64, h: f64) -> (f64, f64, f64) {
        cell_state(self.fluid, self.temperature, p, h, self.dh_dt[k])
    }

    /// Newton's step for the residual `r` (scaled as in [`Self::solve_coupled`]).
    fn newton_step(
        &self,
        p: &[f64],
        h: &[f64],
        r: &[f64],
        scale: &[f64],
        p_unit: f64,
        kernel: &CellKernel,
    ) -> Option<Vec<f64>> {
        let (nx, ny) = (self.nx, self.ny);
        let stencil = |k: usize, s: &mut Vec<usize>| {
            let (i, j) = (k % nx, k / nx);
            s.clear();
            s.push(k);
            if i > 0 {
                s.push(k - 1);
            }
            if i + 1 < nx {
                s.push(k + 1);
            }
            if j > 0 {
                s.push(k - nx);
            }
            if j + 1 < ny {
                s.push(k + nx);
            }
        };
        let flux = |k: usize, p: &[f64], f: &CellFields| {
            let (diag, rhs) = self.row(k % nx, k / nx, p, &f.cond, &f.rho_h, f.squeeze[k]);
            (diag * p[k] - rhs) / scale[k]
        };
        let coefficient =
            |m: usize, l: usize| kernel.coefficient((m % nx, m / nx), (l % nx, l / nx));
        let cell = |k: usize, p: f64, h: f64| self.cell(k, p, h);
        newton_step_by_differences(
            p,
            h,
            r,
            (p_unit, self.p_cav),
            cell,
            stencil,
            flux,
            Some(&coefficient),
            None,
        )
    }
}

/// Most raises of the starting offset (each four lowering steps), and halvings of the last
/// step before the film collapses.
const RAISES: usize = 200;
const BISECTIONS: usize = 6;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{FluidModel, FluidParams};

    fn oil() -> Fluid {
        Fluid::new(FluidParams {
            model: FluidModel::Constant,
            ..FluidParams::default()
        })
    }

    /// A plane slider across `x` (film from `h1` to `h2`), its borders along `y` at the
    /// long bearing's pressure: the solution is the long bearing's everywhere.
    fn slider(nx: usize, h1: f64, h2: f64, l: f64, u: f64, fluid: &Fluid) -> (Vec<f64>, Vec<f64>) {
        let ny = 4;
        let hx = l / nx as f64;
        let film = |x: f64| h1 + (h2 - h1) * x / l;
        let mu = fluid.state(1e5, 318.15).mu;
        // Long bearing: p = 6 mu U / s [1/h1 - 1/h + h_m/2 (1/h² - 1/h1²)], s = dh/dx,
        // h_m = 2 h1 h2 / (h1 + h2) (U the sliding speed, twice the mean).
        let s = (h2 - h1) / l;
        let hm = 2.0 * h1 * h2 / (h1 + h2);
        let exact = |x: f64| {
            let h = film(x);
            6.0 * mu * u / s * (1.0 / h1 - 1.0 / h + 0.5 * hm * (1.0 / (h * h) - 1.0 / (h1 * h1)))
        };
        let h0: Vec<f64> = (0..nx * ny)
            .map(|k| film((k % nx) as f64 * hx + 0.5 * hx))
            .collect();
        let border: Vec<f64> = (0..nx).map(|i| exact((i as f64 + 0.5) * hx)).collect();
        let dh_dt = vec![0.0; nx * ny];
        let zeros = vec![0.0; ny];
        let problem = PatchProblem {
            nx,
            ny,
            hx,
            hy: hx,
            h0: &h0,
            dh_dt: &dh_dt,
            u: (0.5 * u, 0.0),
            south: &border,
            north: &border,
            west: &zeros,
            east: &zeros,
            fluid,
            temperature: 318.15,
            p_cav: -1e12,
            elastic: None,
        };
        let film = problem.solve(0.0, &vec![0.0; nx * ny]);
        assert!(film.converged && !film.collapsed);
        let row: Vec<f64> = film.p[nx..2 * nx].to_vec();
        (row, border)
    }

    #[test]
    fn a_plane_slider_is_the_long_bearing_to_second_order() {
        let fluid = oil();
        let error = |nx: usize| {
            let (p, exact) = slider(nx, 2e-6, 1e-6, 1e-3, 10.0, &fluid);
            let peak = exact.iter().fold(0.0f64, |m, &x| m.max(x));
            p.iter()
                .zip(&exact)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                / peak
        };
        let (coarse, fine) = (error(16), error(32));
        eprintln!("plane slider: largest error {coarse:.2e} (16 cells), {fine:.2e} (32)");
        assert!(fine < 1e-2, "{fine}");
        assert!(coarse / fine > 3.0, "order: {}", (coarse / fine).log2());
    }

    /// A pad of `n × n` cells of 1 mm square between walls at the case pressure: a film
    /// converging across `x` from `h1` to `h2`, the surface sliding at `u` (rigid or with the
    /// half-space of steel on bronze).
    fn pad(n: usize, h1: f64, h2: f64, u: f64, fluid: &Fluid, f: impl FnOnce(&PatchProblem)) {
        let l = 1e-3;
        let hx = l / n as f64;
        let h0: Vec<f64> = (0..n * n)
            .map(|k| h1 + (h2 - h1) * ((k % n) as f64 + 0.5) / n as f64)
            .collect();
        let dh_dt = vec![0.0; n * n];
        let walls = vec![1e5; n];
        let problem = PatchProblem {
            nx: n,
            ny: n,
            hx,
            hy: hx,
            h0: &h0,
            dh_dt: &dh_dt,
            u: (0.5 * u, 0.0),
            south: &walls,
            north: &walls,
            west: &walls,
            east: &walls,
            fluid,
            temperature: 318.15,
            p_cav: 0.2e5,
            elastic: None,
        };
        f(&problem)
    }

    #[test]
    fn the_elastic_film_opens_where_it_carries_pressure_and_is_consistent() {
        use crate::hd::halfspace::{CellKernel, HalfSpace};
        let fluid = oil();
        let n = 16;
        pad(n, 2e-6, 1e-6, 10.0, &fluid, |rigid| {
            let start = vec![1e5; n * n];
            let stiff = rigid.solve(0.0, &start);
            let kernel = CellKernel::new(
                &HalfSpace::two_bodies(210e9, 0.27, 130e9, 0.32),
                n,
                n,
                rigid.hx,
                rigid.hy,
            );
            let p_std = vec![1e5; n * n];
            let elastic = PatchProblem {
                elastic: Some((&kernel, &p_std)),
                ..*rigid
            };
            let soft = elastic.solve(0.0, &stiff.p);
            assert!(
                stiff.converged && soft.converged,
                "{} {}",
                stiff.sweeps,
                soft.sweeps
            );
            // The fixed point: the film is the rigid one opened by the half-space's closing
            // under the pressure it carries.
            let load: Vec<f64> = soft.p.iter().map(|p| p - 1e5).collect();
            let w = kernel.apply(&load);
            let peak_w = w.iter().fold(0.0f64, |m, &x| m.max(x));
            for (k, (h, (h0, w))) in soft.h.iter().zip(rigid.h0.iter().zip(&w)).enumerate() {
                assert!((h - h0 - w).abs() < 1e-3 * peak_w, "{k}");
            }
            // Pressed apart, the surfaces carry less than rigid ones at the same offset.
            eprintln!(
                "pad: rigid load {:.2} N, elastic {:.2} N, largest opening {:.1} nm",
                stiff.load,
                soft.load,
                peak_w * 1e9
            );
            assert!(peak_w > 1e-9 && soft.load < stiff.load);
            // The coupled Newton solve (the default here) and the relaxation find the same
            // film where the relaxation settles; Newton's is the fixed point to round-off.
            let relaxed = elastic.relax(0.0, &stiff.p);
            assert!(relaxed.converged);
            eprintln!(
                "pad: Newton {:.6} N in {} iterations, relaxation {:.6} N in {} sweeps ({:.1e})",
                soft.load,
                soft.sweeps,
                relaxed.load,
                relaxed.sweeps,
                soft.load / relaxed.load - 1.0
            );
            assert!((soft.load / relaxed.load - 1.0).abs() < 1e-7);
            for (k, (h, (h0, w))) in soft.h.iter().zip(rigid.h0.iter().zip(&w)).enumerate() {
                assert!((h - h0 - w).abs() < 1e-9 * peak_w, "{k}");
            }
        });
    }

    #[test]
    fn the_offset_is_lowered_until_the_film_carries_the_load_or_collapses() {
        let fluid = oil();
        let n = 12;
        pad(n, 2e-6, 1e-6, 10.0, &fluid, |problem| {
            let start = vec![1e5; n * n];
            let free = problem.solve(0.0, &start).load;
            // Twice the load at the start: carried at a lower offset.
            let (share, film) = problem.support(2.0 * free, 0.0, 0.05e-6, &start);
            assert_eq!(share, 1.0);
            assert!(film.load >= 2.0 * free && !film.collapsed);
            // A rigid film's load grows without bound as it closes (`p ~ 1/h²`): the last
            // step halved towards the collapse carries even a millionfold load, at a film of
            // nanometres, and the film returned is open.
            let (share, film) = problem.support(1e6 * free, 0.0, 0.05e-6, &start);
            let smallest = film.h.iter().fold(f64::MAX, |m, &h| m.min(h));
            eprintln!(
                "offset search: {share:.2e} of a millionfold load, smallest film {:.4} um",
                smallest * 1e6
            );
            assert!(share == 1.0 && !film.collapsed);
            assert!(smallest > 0.0 && smallest < 0.01e-6);
            // With a step that jumps from an open film straight into contact, the halving
            // finds the film within `step / 2^BISECTIONS` of it (the rigid film closes by
            // the offset's change).
            let step = 1.5e-6;
            let (share, film) = problem.support(1e6 * free, 0.0, step, &start);
            let smallest = film.h.iter().fold(f64::MAX, |m, &h| m.min(h));
            assert!(share > 0.0 && !film.collapsed);
            assert!(smallest > 0.0 && smallest <= 1.001 * step / 2f64.powi(BISECTIONS as i32));
        });
    }
}
