//! Mass-conserving cavitation (Jakobsson–Floberg–Olsson) as a linear complementarity problem
//! (physics.md §4): a cavitation strategy ([`MassConserving`], chosen by
//! [`crate::film::reynolds::ReynoldsSolver::mass_conserving`]) and its steady use ([`solve_steady`]).
//!
//! Unknowns per cell: the pressure `p >= p_cav` and the void fraction `r >= 0` (the film fills
//! `1 - r` of the gap), with `(p - p_cav) r = 0`. The mass flux through a face is the
//! Poiseuille flux of `p` plus the Couette flux `(U/2) rho h (1 - r_upwind)`. In the full film
//! (`r = 0`) the cell equation is the Reynolds equation of [`crate::film::assembly`]; in a cavitated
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
//! does. The multigrid of [`crate::film::multigrid`] is for symmetric operators and is not used here.

use crate::Vec4;
use crate::error::ModelError;
use crate::film::Film;
use crate::film::assembly::{CellProperties, FlowConditions, Operator, ReynoldsTerms, Transient};
use crate::film::cavitation::{Cavitation, SolveStats, SolverTotals};
use crate::grid::{GapGrid, Topology};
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
    let mut op = Operator::new(grid.topology());
    op.assemble(grid, film, props, cond, &ReynoldsTerms::default(), None);
    let mut solver = MassConserving::new(grid)?;
    solver.prepare(&mut op, grid, film, props, None);
    let mut b = vec![0.0; grid.len()];
    op.rhs_for(&Vec4::zeros(), &mut b);
    let mut p = vec![cond.p_case; grid.len()];
    let stats = solver.solve(&op, &b, &mut p, true, &mut SolverTotals::default())?;
    let (dc, case) = op.end_mass_flows(&p, |k| solver.film_fraction(k));
    Ok(JfoSolution {
        void: solver.void.clone(),
        p,
        mass_in_dc: dc.iter().sum(),
        mass_out_case: case.iter().sum(),
        iterations: stats.iterations,
    })
}

/// Mass-conserving cavitation: the five-point pattern with its LU analysis, the
/// factorisation of the current cell states, the cell states and the void fractions.
#[derive(Debug)]
pub struct MassConserving {
    topology: Topology,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    symbolic: SymbolicLu<usize>,
    lu: Option<Lu<usize, f64>>,
    values: Vec<f64>,
    /// Storage of the void, `rho h dA / dt` per cell (0 in a steady solve), kg/s.
    c_void: Vec<f64>,
    /// Void fraction at the start of the step, and of the last solve.
    void_prev: Vec<f64>,
    void: Vec<f64>,
    /// Cavitated cells of the last solve, and the set the factorisation holds.
    active: Vec<bool>,
    factored_active: Option<Vec<bool>>,
    /// Cavitated cells that ran dry (`r = 1`, no oil left), a subset of the active cells; and
    /// the set the factorisation holds.
    dry: Vec<bool>,
    factored_dry: Vec<bool>,
    scratch: Vec<f64>,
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

impl MassConserving {
    pub fn new(grid: &GapGrid) -> Result<Self, ModelError> {
        let topology = grid.topology();
        let n = topology.len();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(5 * n);
        col_ptr.push(0);
        for c in 0..n {
            let mut rows = vec![c, topology.east(c), topology.west(c)];
            rows.extend(topology.south(c));
            rows.extend(topology.north(c));
            rows.sort_unstable();
            rows.dedup();
            row_idx.extend_from_slice(&rows);
            col_ptr.push(row_idx.len());
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic = SymbolicLu::try_new(pattern)
            .map_err(|e| ModelError::LinearSolver(format!("sparse LU analysis: {e:?}")))?;
        Ok(Self {
            topology,
            values: vec![0.0; row_idx.len()],
            col_ptr,
            row_idx,
            symbolic,
            lu: None,
            c_void: vec![0.0; n],
            void_prev: vec![0.0; n],
            void: vec![0.0; n],
            active: vec![false; n],
            factored_active: None,
            dry: vec![false; n],
            factored_dry: vec![false; n],
            scratch: vec![0.0; n],
        })
    }

    fn add(&mut self, row: usize, col: usize, v: f64) {
        let range = self.col_ptr[col]..self.col_ptr[col + 1];
        let at = self.row_idx[range.clone()]
            .binary_search(&row)
            .expect("entry in the five-point pattern");
        self.values[range.start + at] += v;
    }

    /// The four faces of cell `k`: east, west, north (or the case end), south (or the DC end).
    fn cell_faces(&self, op: &Operator, k: usize) -> [CellFace; 4] {
        let topo = self.topology;
        let (east, west) = (topo.east(k), topo.west(k));
        let upwind = |f: f64, from: Option<usize>, to: Option<usize>| {
            if f >= 0.0 { from } else { to }
        };
        // The Couette flows of this cell's own wedge term (a collapsed cell sees its own film
        // on every face), so that the void's terms are consistent with its row.
        let [fe, fw, f_north, f_south] = op.couette_faces[k];
        let north = topo.north(k);
        let c_north = north.map_or(0.0, |_| op.c_north[k]);
        let south = topo.south(k);
        let c_south = south.map_or(0.0, |ks| op.c_north[ks]);
        [
            CellFace {
                neighbour: Some(east),
                conductance: op.c_east[k],
                couette: fe,
                sign: 1.0,
                upwind: upwind(fe, Some(k), Some(east)),
            },
            CellFace {
                neighbour: Some(west),
                conductance: op.c_east[west],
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
    fn row(&self, op: &Operator, k: usize, mut add: impl FnMut(usize, f64)) {
        if self.active[k] {
            add(k, -self.c_void[k]);
        } else {
            add(k, op.diagonal(k));
        }
        for face in self.cell_faces(op, k) {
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
    fn factorize(&mut self, op: &Operator, totals: &mut SolverTotals) -> Result<(), ModelError> {
        self.values.iter_mut().for_each(|v| *v = 0.0);
        let n = self.topology.len();
        for k in 0..n {
            if self.dry[k] {
                self.add(k, k, 1.0);
                continue;
            }
            let mut entries = [(0, 0.0); 9];
            let mut len = 0;
            self.row(op, k, |col, v| {
                entries[len] = (col, v);
                len += 1;
            });
            for &(col, v) in &entries[..len] {
                self.add(k, col, v);
            }
        }
        let pattern =
            SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
        let a = SparseColMatRef::new(pattern, &self.values);
        self.lu = Some(
            Lu::try_new_with_symbolic(self.symbolic.clone(), a)
                .map_err(|e| ModelError::LinearSolver(format!("sparse LU: {e:?}")))?,
        );
        self.factored_active = Some(self.active.clone());
        self.factored_dry.clone_from(&self.dry);
        totals.factorizations += 1;
        Ok(())
    }

    /// The right-hand side of the current cell states for the full right-hand side `b`:
    /// cavitated cells at `p_cav` (their pressure terms moved over), dry cells at `r = 1`.
    fn rhs(&self, op: &Operator, b: &[f64], p_cav: f64, out: &mut [f64]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = if self.dry[k] {
                1.0
            } else {
                self.rhs_cell(op, b, p_cav, k)
            };
        }
    }

    /// The right-hand side of the mass equation of cell `k` (full or cavitated).
    fn rhs_cell(&self, op: &Operator, b: &[f64], p_cav: f64, k: usize) -> f64 {
        let mut rhs = b[k];
        if self.active[k] {
            rhs -= op.diagonal(k) * p_cav;
        }
        for face in self.cell_faces(op, k) {
            if let Some(nb) = face.neighbour
                && self.active[nb]
            {
                rhs += face.conductance * p_cav;
            }
        }
        rhs
    }

    /// One linear solve with the factorisation of the current states (made if stale).
    fn linear_solve(
        &mut self,
        op: &Operator,
        rhs: &mut [f64],
        stats: &mut SolveStats,
        totals: &mut SolverTotals,
    ) -> Result<(), ModelError> {
        let stale = self.factored_active.as_deref() != Some(&self.active[..])
            || self.factored_dry != self.dry
            || self.lu.is_none();
        if stale {
            stats.factorizations += 1;
            self.factorize(op, totals)?;
        }
        let n = rhs.len();
        let lu = self.lu.as_ref().expect("factorised");
        lu.solve_in_place(MatMut::from_column_major_slice_mut(rhs, n, 1));
        totals.solves += 1;
        Ok(())
    }

    /// Switches the cell states that the solution `x` violates; `true` if any changed.
    fn update_states(
        &mut self,
        op: &Operator,
        b: &[f64],
        x: &[f64],
        p_cav: f64,
        p_scale: f64,
    ) -> bool {
        let n = x.len();
        let (mut to_full, mut to_cavitated, mut to_dry, mut to_wet) =
            (vec![], vec![], vec![], vec![]);
        for k in 0..n {
            if !self.active[k] {
                if x[k] < p_cav - 1e-10 * p_scale {
                    to_cavitated.push(k);
                }
            } else if !self.dry[k] {
                if x[k] < -1e-12 {
                    to_full.push(k);
                } else if x[k] > 1.0 + 1e-12 {
                    to_dry.push(k);
                }
            } else {
                // A dry cell takes oil again when its mass equation, with the others as they
                // are, gives r < 1: the equation as a cavitated cell, a_kk r + rest = rhs.
                let (mut diag, mut rest) = (0.0, 0.0);
                self.row(op, k, |col, v| {
                    if col == k {
                        diag += v
                    } else {
                        rest += v * x[col]
                    }
                });
                let rhs = self.rhs_cell(op, b, p_cav, k);
                if diag != 0.0 && (rhs - rest) / diag < 1.0 - 1e-12 {
                    to_wet.push(k);
                }
            }
        }
        // The free boundary between full and cavitated film first; the dry cells, which are
        // rare, once it has settled (switching both at once can cycle).
        if !(to_cavitated.is_empty() && to_full.is_empty()) {
            for &k in &to_cavitated {
                self.active[k] = true;
            }
            for &k in &to_full {
                self.active[k] = false;
                self.dry[k] = false;
            }
            true
        } else {
            for &k in &to_dry {
                self.dry[k] = true;
            }
            for &k in &to_wet {
                self.dry[k] = false;
            }
            !(to_dry.is_empty() && to_wet.is_empty())
        }
    }
}

impl Cavitation for MassConserving {
    /// The void's storage and the void at the start of the step, for a new instant; the
    /// squeeze acts on the film fraction at the start of the step and the void's storage
    /// `-rho h (r - r_prev) dA / dt` on the rest (together the exact change of the content
    /// over the step when `h - h_prev` is the squeeze times the step).
    fn prepare(
        &mut self,
        op: &mut Operator,
        grid: &GapGrid,
        film: &Film,
        props: &CellProperties,
        transient: Option<Transient>,
    ) {
        let area = grid.dx() * grid.dy();
        let n = grid.len();
        let h_min = op.conditions().h_min;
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
        self.factored_active = None;
        for k in 0..n {
            let fraction = 1.0 - self.void_prev[k];
            op.b_squeeze.iter_mut().for_each(|b| b[k] *= fraction);
            op.b0[k] -= self.c_void[k] * self.void_prev[k];
        }
    }

    /// The mass-conserving complementarity solve (see the module documentation); `p` gets
    /// `p_cav` in the cavitated cells, [`Cavitation::void_fraction`] their void.
    ///
    /// Three states per cell: full (`p >= p_cav` unknown), cavitated (`0 <= r <= 1` unknown)
    /// and dry (`r = 1`: the squeeze of the axis velocities opens the film faster than oil
    /// arrives, so the explicit film fraction of the squeeze would empty it below zero; the
    /// cell's mass equation is dropped and the deficit counted in
    /// [`Cavitation::dry_cells`]).
    fn solve(
        &mut self,
        op: &Operator,
        b: &[f64],
        p: &mut [f64],
        update_active: bool,
        totals: &mut SolverTotals,
    ) -> Result<SolveStats, ModelError> {
        let cond = op.conditions();
        let n = self.topology.len();
        let p_cav = cond.p_cav.unwrap_or(0.0);
        if cond.p_cav.is_none() {
            self.active.iter_mut().for_each(|a| *a = false);
        }
        for (d, a) in self.dry.iter_mut().zip(&self.active) {
            *d &= *a;
        }
        let p_scale = cond.p_dc.abs().max(cond.p_case.abs()).max(1e5);
        let mut stats = SolveStats::default();
        let mut x = std::mem::take(&mut self.scratch);
        let result = loop {
            stats.iterations += 1;
            self.rhs(op, b, p_cav, &mut x);
            if let Err(e) = self.linear_solve(op, &mut x, &mut stats, totals) {
                break Err(e);
            }
            if !update_active || cond.p_cav.is_none() {
                break Ok(());
            }
            if !self.update_states(op, b, &x, p_cav, p_scale) {
                break Ok(());
            }
            let most = self.topology.active_set_iterations();
            if stats.iterations >= most {
                break Err(ModelError::LinearSolver(format!(
                    "mass-conserving active set did not settle in {most} iterations"
                )));
            }
        };
        if result.is_ok() {
            for k in 0..n {
                (p[k], self.void[k]) = if self.active[k] {
                    (p_cav, x[k])
                } else {
                    (x[k], 0.0)
                };
            }
        }
        self.scratch = x;
        result?;
        stats.cavitated = self.active.iter().filter(|a| **a).count();
        Ok(stats)
    }

    /// The pressure response to a unit axis velocity with the cell states held (the void of
    /// the cavitated cells takes up the squeeze there; their pressure stays).
    fn squeeze_response(
        &mut self,
        op: &Operator,
        q: usize,
        out: &mut [f64],
        totals: &mut SolverTotals,
    ) -> Result<SolveStats, ModelError> {
        let mut stats = SolveStats::default();
        for (k, o) in out.iter_mut().enumerate() {
            *o = if self.dry[k] { 0.0 } else { op.b_squeeze[q][k] };
        }
        self.linear_solve(op, out, &mut stats, totals)?;
        for (o, &a) in out.iter_mut().zip(&self.active) {
            if a {
                *o = 0.0;
            }
        }
        stats.iterations = 1;
        Ok(stats)
    }

    fn active_set(&self) -> &[bool] {
        &self.active
    }

    fn set_active_set(&mut self, active: &[bool]) {
        self.active.copy_from_slice(active);
    }

    fn forget_active_set(&mut self) {
        self.active.iter_mut().for_each(|a| *a = false);
    }

    fn film_fraction(&self, k: usize) -> f64 {
        1.0 - self.void[k]
    }

    fn void_fraction(&self) -> Option<&[f64]> {
        Some(&self.void)
    }

    fn dry_cells(&self) -> usize {
        self.dry.iter().filter(|d| **d).count()
    }
}
