//! Mass-conserving cavitation (Jakobsson–Floberg–Olsson) as a linear complementarity problem
//! (physics.md §4; issue 3): the mode of the time-stepping solver
//! ([`ReynoldsSolver::mass_conserving`]) and its steady use ([`solve_steady`]).
//!
//! Unknowns per cell: the pressure `p >= p_cav` and the void fraction `r >= 0` (the film fills
//! `1 - r` of the gap), with `(p - p_cav) r = 0`. The mass flux through a face is the
//! Poiseuille flux of `p` plus the Couette flux `(U/2) rho h (1 - r_upwind)`. In the full film
//! (`r = 0`) the cell equation is the Reynolds equation of [`crate::reynolds`]; in a cavitated
//! cell (`p = p_cav`) it transports the partial film. Every cell conserves mass, so the film
//! ruptures and reforms without losing or creating oil — unlike the Swift–Stieber floor, where
//! the cavitated cells' equations are dropped.
//!
//! In time (backward Euler over the internal step, the film `h` of the new instant): in a
//! cavitated cell the content `rho h (1 - r)` changes by exactly what flows in, with the film's
//! actual change from `h_prev` (the film of the previous instant); the inflow into a cavitated
//! cell is never negative and its Couette outflow carries its own `1 - r`, so `0 <= r <= 1`
//! holds without a bound. In a full cell the squeeze is that of the axis velocities (the
//! unknowns of the force balance), and a void left from the previous step is filled:
//! `-rho h_prev r_prev dA / dt`. The two agree when `h - h_prev = dt dh/dt`, and then the
//! discrete mass balance of every step closes to round-off (tested). Simplifications, named:
//! the density is that of the lagged properties (constant over the step); the translational
//! and EHD squeeze terms act on the whole film, not on its fraction; the previous film and void
//! are taken at the same cell indices although the grid stretches with the gap length (as the
//! compressibility term's previous pressure).
//!
//! Solved by a primal–dual active set: for a guess of the cavitated cells the system is linear
//! (non-symmetric because of the upwinding) and solved by `faer`'s sparse LU (the five-point
//! pattern analysed once); cells that violate `p >= p_cav` or `r >= 0` switch, until none
//! does. The multigrid of [`crate::multigrid`] is for symmetric operators and is not used here.

use crate::Vec4;
use crate::error::ModelError;
use crate::film::Film;
use crate::grid::GapGrid;
use crate::reynolds::Transient;
use crate::reynolds::{CellProperties, FlowConditions, PressureSolver, ReynoldsSolver, SolveStats};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, prelude::Solve};

/// A steady mass-conserving solution.
#[derive(Debug, Clone, PartialEq)]
pub struct JfoSolution {
    /// Pressure, Pa.
    pub p: Vec<f64>,
    /// Void fraction (0 in the full film).
    pub void: Vec<f64>,
    /// Mass flows along +y through the DC-end and case-end faces, kg/s (summed over columns).
    pub mass_in_dc: f64,
    pub mass_out_case: f64,
    /// Active-set iterations.
    pub iterations: usize,
}

/// Solves the steady JFO problem for a film (no squeeze), with `cond.p_cav` as the cavitation
/// pressure (required): the time-stepping solver without history.
pub fn solve_steady(
    grid: &GapGrid,
    film: &Film,
    props: &CellProperties,
    cond: &FlowConditions,
) -> Result<JfoSolution, ModelError> {
    if cond.p_cav.is_none() {
        return Err(ModelError::LinearSolver(
            "the mass-conserving model needs p_cav".into(),
        ));
    }
    let mut solver = ReynoldsSolver::mass_conserving(grid)?;
    solver.prepare(grid, film, props, cond);
    let mut p = vec![cond.p_case; grid.len()];
    let stats = solver.solve(&Vec4::zeros(), &mut p)?;
    let (dc, case) = solver.end_mass_flows(&p);
    Ok(JfoSolution {
        void: solver.void_fraction().expect("mass-conserving").to_vec(),
        p,
        mass_in_dc: dc.iter().sum(),
        mass_out_case: case.iter().sum(),
        iterations: stats.iterations,
    })
}

/// The mass-conserving system of a [`ReynoldsSolver`]: the five-point pattern with its LU
/// analysis, the factorisation of the current cell states, and the void fractions.
#[derive(Debug)]
pub struct Jfo {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    symbolic: SymbolicLu<usize>,
    lu: Option<Lu<usize, f64>>,
    values: Vec<f64>,
    /// Storage of the void, `rho h dA / dt` per cell (0 in a steady solve), kg/s.
    pub(crate) c_void: Vec<f64>,
    /// Void fraction at the start of the step, and of the last solve.
    pub(crate) void_prev: Vec<f64>,
    pub(crate) void: Vec<f64>,
    /// Cavitated cells that ran dry (`r = 1`, no oil left), a subset of the active cells; and
    /// the set the factorisation holds.
    dry: Vec<bool>,
    factored_dry: Vec<bool>,
}

/// One face of a cell: the neighbour across it (`None` at a gap end), its conductance, its
/// Couette mass flow along the grid axis, the sign of that flow as an outflow of the cell,
/// and the upwind cell (`None`: the full film beyond the gap end).
struct CellFace {
    neighbour: Option<usize>,
    conductance: f64,
    couette: f64,
    sign: f64,
    upwind: Option<usize>,
}

impl Jfo {
    fn new(nx: usize, ny: usize) -> Result<Self, ModelError> {
        let n = nx * ny;
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(5 * n);
        col_ptr.push(0);
        for c in 0..n {
            let (i, j) = (c % nx, c / nx);
            let mut rows = vec![c, j * nx + (i + 1) % nx, j * nx + (i + nx - 1) % nx];
            if j > 0 {
                rows.push(c - nx);
            }
            if j + 1 < ny {
                rows.push(c + nx);
            }
            rows.sort_unstable();
            rows.dedup();
            row_idx.extend_from_slice(&rows);
            col_ptr.push(row_idx.len());
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic = SymbolicLu::try_new(pattern)
            .map_err(|e| ModelError::LinearSolver(format!("sparse LU analysis: {e:?}")))?;
        Ok(Self {
            values: vec![0.0; row_idx.len()],
            col_ptr,
            row_idx,
            symbolic,
            lu: None,
            c_void: vec![0.0; n],
            void_prev: vec![0.0; n],
            void: vec![0.0; n],
            dry: vec![false; n],
            factored_dry: vec![false; n],
        })
    }

    /// The void's storage and the void at the start of the step, for a new instant.
    pub(crate) fn prepare(
        &mut self,
        grid: &GapGrid,
        film: &Film,
        props: &CellProperties,
        h_min: f64,
        transient: Option<Transient>,
    ) {
        let area = grid.dx() * grid.dy();
        let n = grid.len();
        for k in 0..n {
            (self.c_void[k], self.void_prev[k]) = match transient {
                Some(t) => (
                    props.rho[k] * film.h.values[k].max(h_min) * area / t.dt,
                    if t.void_prev.len() == n {
                        t.void_prev[k]
                    } else {
                        0.0
                    },
                ),
                None => (0.0, 0.0),
            };
        }
        self.lu = None;
    }

    fn add(&mut self, row: usize, col: usize, v: f64) {
        let range = self.col_ptr[col]..self.col_ptr[col + 1];
        let at = self.row_idx[range.clone()]
            .binary_search(&row)
            .expect("entry in the five-point pattern");
        self.values[range.start + at] += v;
    }
}

impl ReynoldsSolver {
    /// A solver with mass-conserving (JFO) cavitation instead of the Swift–Stieber floor:
    /// sparse LU on the non-symmetric system, the void fraction in [`Self::void_fraction`].
    pub fn mass_conserving(grid: &GapGrid) -> Result<Self, ModelError> {
        let mut solver = Self::new(grid, PressureSolver::Direct)?;
        solver.jfo = Some(Jfo::new(grid.n_circ, grid.n_axial)?);
        Ok(solver)
    }

    /// Void fraction per cell of the last solve (mass-conserving cavitation only).
    pub fn void_fraction(&self) -> Option<&[f64]> {
        self.jfo.as_ref().map(|j| &j.void[..])
    }

    /// Cells of the last solve that ran dry (mass-conserving cavitation; 0 with the floor).
    pub fn dry_cells(&self) -> usize {
        self.jfo
            .as_ref()
            .map_or(0, |j| j.dry.iter().filter(|d| **d).count())
    }

    /// The film fraction `1 - r` of cell `k` (1 with the Swift–Stieber floor).
    pub fn film_fraction(&self, k: usize) -> f64 {
        self.jfo.as_ref().map_or(1.0, |j| 1.0 - j.void[k])
    }

    /// The four faces of cell `k`: east, west, north (or the case end), south (or the DC end).
    fn cell_faces(&self, k: usize) -> [CellFace; 4] {
        let (nx, ny) = (self.nx, self.ny);
        let (i, j) = (k % nx, k / nx);
        let east = j * nx + (i + 1) % nx;
        let west = j * nx + (i + nx - 1) % nx;
        let upwind = |f: f64, from: Option<usize>, to: Option<usize>| {
            if f >= 0.0 { from } else { to }
        };
        // The Couette flows of this cell's own wedge term (a collapsed cell sees its own film
        // on every face), so that the void's terms are consistent with its row.
        let [fe, fw, f_north, f_south] = self.couette_faces[k];
        let (north, c_north) = if j + 1 < ny {
            (Some(k + nx), self.c_north[k])
        } else {
            (None, 0.0)
        };
        let (south, c_south) = if j > 0 {
            (Some(k - nx), self.c_north[k - nx])
        } else {
            (None, 0.0)
        };
        [
            CellFace {
                neighbour: Some(east),
                conductance: self.c_east[k],
                couette: fe,
                sign: 1.0,
                upwind: upwind(fe, Some(k), Some(east)),
            },
            CellFace {
                neighbour: Some(west),
                conductance: self.c_east[west],
                couette: fw,
                sign: -1.0,
                upwind: upwind(fw, Some(west), Some(k)),
            },
            CellFace {
                neighbour: north,
                conductance: c_north,
                couette: f_north,
                sign: 1.0,
                upwind: upwind(f_north, Some(k), north),
            },
            CellFace {
                neighbour: south,
                conductance: c_south,
                couette: f_south,
                sign: -1.0,
                upwind: upwind(f_south, south, Some(k)),
            },
        ]
    }

    /// The mass equation of cell `k` for the current cell states: its coefficients
    /// `(column, value)` (`p` of full cells, `r` of cavitated ones), passed to `add`.
    fn jfo_row(&self, jfo: &Jfo, k: usize, mut add: impl FnMut(usize, f64)) {
        if self.active[k] {
            add(k, -jfo.c_void[k]);
        } else {
            add(k, self.diagonal(k));
        }
        for face in self.cell_faces(k) {
            if let Some(nb) = face.neighbour
                && !self.active[nb]
            {
                add(nb, -face.conductance);
            }
            // The Couette flow carries 1 - r of the upwind film: -sign F r_up.
            if let Some(up) = face.upwind
                && self.active[up]
            {
                add(up, -face.sign * face.couette);
            }
        }
    }

    /// Assembles and factorises the system of the current cell states: unknown `p` in the
    /// full film, `r` in the cavitated cells, `r = 1` in the dry ones.
    fn factorize_jfo(&mut self, jfo: &mut Jfo) -> Result<(), ModelError> {
        jfo.values.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..self.nx * self.ny {
            if jfo.dry[k] {
                jfo.add(k, k, 1.0);
                continue;
            }
            let mut entries = [(0, 0.0); 9];
            let mut len = 0;
            self.jfo_row(jfo, k, |col, v| {
                entries[len] = (col, v);
                len += 1;
            });
            for &(col, v) in &entries[..len] {
                jfo.add(k, col, v);
            }
        }
        let n = self.nx * self.ny;
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &jfo.col_ptr, None, &jfo.row_idx);
        let a = SparseColMatRef::new(pattern, &jfo.values);
        jfo.lu = Some(
            Lu::try_new_with_symbolic(jfo.symbolic.clone(), a)
                .map_err(|e| ModelError::LinearSolver(format!("sparse LU: {e:?}")))?,
        );
        self.factored_active = Some(self.active.clone());
        jfo.factored_dry.clone_from(&jfo.dry);
        self.total_factorizations += 1;
        Ok(())
    }

    /// The right-hand side of the current cell states for the full right-hand side `b`:
    /// cavitated cells at `p_cav` (their pressure terms moved over), dry cells at `r = 1`.
    fn jfo_rhs(&self, b: &[f64], p_cav: f64, out: &mut [f64]) {
        let jfo = self.jfo.as_ref().expect("mass-conserving solver");
        for (k, o) in out.iter_mut().enumerate() {
            *o = if jfo.dry[k] {
                1.0
            } else {
                self.jfo_rhs_cell(b, p_cav, k)
            };
        }
    }

    /// The right-hand side of the mass equation of cell `k` (full or cavitated).
    fn jfo_rhs_cell(&self, b: &[f64], p_cav: f64, k: usize) -> f64 {
        let mut rhs = b[k];
        if self.active[k] {
            rhs -= self.diagonal(k) * p_cav;
        }
        for face in self.cell_faces(k) {
            if let Some(nb) = face.neighbour
                && self.active[nb]
            {
                rhs += face.conductance * p_cav;
            }
        }
        rhs
    }

    /// One linear solve with the factorisation of the current states (made if stale).
    fn jfo_linear_solve(
        &mut self,
        rhs: &mut [f64],
        stats: &mut SolveStats,
    ) -> Result<(), ModelError> {
        let mut jfo = self.jfo.take().expect("mass-conserving solver");
        let stale = self.factored_active.as_deref() != Some(&self.active[..])
            || jfo.factored_dry != jfo.dry
            || jfo.lu.is_none();
        let result = if stale {
            stats.factorizations += 1;
            self.factorize_jfo(&mut jfo)
        } else {
            Ok(())
        };
        if result.is_ok() {
            let n = rhs.len();
            let lu = jfo.lu.as_ref().expect("factorised");
            lu.solve_in_place(MatMut::from_column_major_slice_mut(rhs, n, 1));
            self.total_solves += 1;
        }
        self.jfo = Some(jfo);
        result
    }

    /// The mass-conserving complementarity solve (see the module documentation); `p` gets
    /// `p_cav` in the cavitated cells, [`Self::void_fraction`] their void.
    ///
    /// Three states per cell: full (`p >= p_cav` unknown), cavitated (`0 <= r <= 1` unknown)
    /// and dry (`r = 1`: the squeeze of the axis velocities opens the film faster than oil
    /// arrives, so the explicit film fraction of the squeeze would empty it below zero; the
    /// cell's mass equation is dropped and the deficit counted in [`Self::dry_cells`]).
    pub(crate) fn solve_mass_conserving(
        &mut self,
        e_dot: &Vec4,
        p: &mut [f64],
        update_active: bool,
    ) -> Result<SolveStats, ModelError> {
        let cond = self.conditions.expect("prepare before solve");
        let n = self.nx * self.ny;
        let mut b = std::mem::take(&mut self.rhs);
        self.rhs_for(e_dot, &mut b);
        let p_cav = cond.p_cav.unwrap_or(0.0);
        if cond.p_cav.is_none() {
            self.active.iter_mut().for_each(|a| *a = false);
        }
        {
            let jfo = self.jfo.as_mut().expect("mass-conserving solver");
            for (d, a) in jfo.dry.iter_mut().zip(&self.active) {
                *d &= *a;
            }
        }
        let p_scale = cond.p_dc.abs().max(cond.p_case.abs()).max(1e5);
        let mut stats = SolveStats::default();
        let mut x = std::mem::take(&mut self.reduced_rhs);
        let result = loop {
            stats.iterations += 1;
            self.jfo_rhs(&b, p_cav, &mut x);
            if let Err(e) = self.jfo_linear_solve(&mut x, &mut stats) {
                break Err(e);
            }
            if !update_active || cond.p_cav.is_none() {
                break Ok(());
            }
            let changed = self.update_states(&b, &x, p_cav, p_scale);
            if !changed {
                break Ok(());
            }
            if stats.iterations >= 200 {
                break Err(ModelError::LinearSolver(
                    "mass-conserving active set did not settle in 200 iterations".into(),
                ));
            }
        };
        self.rhs = b;
        if result.is_ok() {
            let jfo = self.jfo.as_mut().expect("mass-conserving solver");
            for k in 0..n {
                (p[k], jfo.void[k]) = if self.active[k] {
                    (p_cav, x[k])
                } else {
                    (x[k], 0.0)
                };
            }
        }
        self.reduced_rhs = x;
        result?;
        stats.cavitated = self.active.iter().filter(|a| **a).count();
        if p.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::NonFinite("film pressure"));
        }
        Ok(stats)
    }

    /// Switches the cell states that the solution `x` violates; `true` if any changed.
    fn update_states(&mut self, b: &[f64], x: &[f64], p_cav: f64, p_scale: f64) -> bool {
        let mut jfo = self.jfo.take().expect("mass-conserving solver");
        let n = x.len();
        let (mut to_full, mut to_cavitated, mut to_dry, mut to_wet) =
            (vec![], vec![], vec![], vec![]);
        for k in 0..n {
            if !self.active[k] {
                if x[k] < p_cav - 1e-10 * p_scale {
                    to_cavitated.push(k);
                }
            } else if !jfo.dry[k] {
                if x[k] < -1e-12 {
                    to_full.push(k);
                } else if x[k] > 1.0 + 1e-12 {
                    to_dry.push(k);
                }
            } else {
                // A dry cell takes oil again when its mass equation, with the others as they
                // are, gives r < 1: the equation as a cavitated cell, a_kk r + rest = rhs.
                let (mut diag, mut rest) = (0.0, 0.0);
                self.jfo_row(&jfo, k, |col, v| {
                    if col == k {
                        diag += v
                    } else {
                        rest += v * x[col]
                    }
                });
                let rhs = self.jfo_rhs_cell(b, p_cav, k);
                if diag != 0.0 && (rhs - rest) / diag < 1.0 - 1e-12 {
                    to_wet.push(k);
                }
            }
        }
        // The free boundary between full and cavitated film first; the dry cells, which are
        // rare, once it has settled (switching both at once can cycle).
        let changed = if !(to_cavitated.is_empty() && to_full.is_empty()) {
            for &k in &to_cavitated {
                self.active[k] = true;
            }
            for &k in &to_full {
                self.active[k] = false;
                jfo.dry[k] = false;
            }
            true
        } else {
            for &k in &to_dry {
                jfo.dry[k] = true;
            }
            for &k in &to_wet {
                jfo.dry[k] = false;
            }
            !(to_dry.is_empty() && to_wet.is_empty())
        };
        self.jfo = Some(jfo);
        changed
    }

    /// The pressure response to a unit axis velocity with the cell states held (the void of
    /// the cavitated cells takes up the squeeze there; their pressure stays).
    pub(crate) fn squeeze_response_mass_conserving(
        &mut self,
        q: usize,
        out: &mut [f64],
    ) -> Result<SolveStats, ModelError> {
        let mut stats = SolveStats::default();
        {
            let jfo = self.jfo.as_ref().expect("mass-conserving solver");
            for (k, o) in out.iter_mut().enumerate() {
                *o = if jfo.dry[k] {
                    0.0
                } else {
                    self.b_squeeze[q][k]
                };
            }
        }
        self.jfo_linear_solve(out, &mut stats)?;
        for (o, &a) in out.iter_mut().zip(&self.active) {
            if a {
                *o = 0.0;
            }
        }
        stats.iterations = 1;
        Ok(stats)
    }
}
