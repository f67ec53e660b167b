//! The Swift–Stieber (Reynolds) cavitation condition `p >= p_cav` (physics.md §4), solved as
//! the linear complementarity problem
//! `A p - b = lambda >= 0, p - p_cav >= 0, lambda (p - p_cav) = 0`
//! by a primal–dual active-set method. Every iteration is an exact solve of the system with
//! the active cells fixed (sparse Cholesky, or multigrid to its tolerance), so the free
//! boundary is found exactly, not by a clamp after the fact. The active set of the previous
//! solve is the start of the next; with multigrid and no previous set, projected (monotone)
//! multigrid cycles find the first one.

use crate::error::ModelError;
use crate::film::Film;
use crate::film::assembly::{CellProperties, Operator, Transient};
use crate::film::cavitation::{Cavitation, SolveStats, SolverTotals};
use crate::film::multigrid::{FivePoint, Multigrid, Stop};
use crate::grid::{GapGrid, Topology};
use crate::numerics::isa::with_best;
use crate::numerics::linsolve::SparseSpd;

/// How the linear systems of a pressure solve are solved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PressureSolver {
    /// Sparse Cholesky factorisation (`faer`): exact to round-off; the reference.
    Direct,
    /// Multigrid-preconditioned conjugate gradients ([`crate::film::multigrid`]) until `stop`,
    /// warm-started from the pressure passed in; cycles visiting each coarser level `gamma`
    /// times (1: V, 2: W).
    Multigrid { stop: Stop, gamma: usize },
}

/// Cycles after which a multigrid solve gives up and the direct solver takes over.
const MAX_CYCLES: usize = 60;

/// Most projected cycles of a cold start (they stop when the cavitated set repeats).
const PROJECTED_CYCLES: usize = 30;

/// Tolerance of the multigrid solves while the cavitation boundary is still moving.
const PDAS_LOOSE_TOL: f64 = 3e-5;

const NONE: usize = usize::MAX;

/// The floor's solver: the factorisation (or multigrid hierarchy) of the last active set, and
/// that set.
#[derive(Debug)]
pub struct Floor {
    topology: Topology,
    method: PressureSolver,
    /// The sparse Cholesky factorisation: the direct solver's, or multigrid's fallback, made
    /// when it is first needed (its analysis is most of a multigrid instance's own memory).
    direct: Option<Box<Direct>>,
    mg: Option<Multigrid>,
    /// No active set from a previous solve yet (see [`Cavitation::forget_active_set`]).
    cold: bool,
    /// Active (cavitated) cells of the last solve, and the set the factorisation holds.
    active: Vec<bool>,
    factored_active: Option<Vec<bool>>,
    reduced_rhs: Vec<f64>,
    /// Scratch of the solves: the multiplier `A p` of the active-set updates.
    multiplier: Vec<f64>,
    /// The next factorisation builds the multigrid hierarchy anew (the projected cycles need
    /// the hierarchy of the operator they solve).
    fresh_hierarchy: bool,
    /// The contraction per cycle the next hierarchy's error estimate starts from (see
    /// [`Cavitation::start_from`]).
    contraction: Option<f64>,
}

/// The five-point operator's sparse Cholesky factorisation: the pattern's analysis, the
/// positions of each cell's entries in its value array, and the values of the last set.
#[derive(Debug)]
struct Direct {
    spd: SparseSpd,
    /// Positions in the value array: diagonal, east neighbour, north neighbour (`NONE` if
    /// none), per cell.
    pos_diag: Vec<usize>,
    pos_east: Vec<usize>,
    pos_north: Vec<usize>,
    values: Vec<f64>,
}

impl Direct {
    fn new(topology: &Topology) -> Result<Self, ModelError> {
        let n = topology.len();
        let mut entries = Vec::with_capacity(3 * n);
        for k in 0..n {
            entries.push((k, k));
            let e = topology.east(k);
            entries.push((k.max(e), k.min(e)));
            if let Some(kn) = topology.north(k) {
                entries.push((kn, k));
            }
        }
        let spd = SparseSpd::new(n, &entries).map_err(ModelError::LinearSolver)?;
        Ok(Self {
            pos_diag: (0..n).map(|k| spd.position(k, k)).collect(),
            pos_east: (0..n).map(|k| spd.position(k, topology.east(k))).collect(),
            pos_north: (0..n)
                .map(|k| topology.north(k).map_or(NONE, |kn| spd.position(kn, k)))
                .collect(),
            values: vec![0.0; spd.nnz()],
            spd,
        })
    }

    /// Factorises the operator with the `active` cells taken out (identity rows).
    fn factorize(
        &mut self,
        topology: &Topology,
        op: &Operator,
        active: &[bool],
    ) -> Result<(), ModelError> {
        self.values.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..topology.len() {
            if active[k] {
                self.values[self.pos_diag[k]] = 1.0;
                continue;
            }
            self.values[self.pos_diag[k]] = op.diagonal(k);
            if !active[topology.east(k)] {
                self.values[self.pos_east[k]] = -op.c_east[k];
            }
            if let Some(kn) = topology.north(k)
                && !active[kn]
            {
                self.values[self.pos_north[k]] = -op.c_north[k];
            }
        }
        self.spd
            .factorize(&self.values)
            .map_err(ModelError::LinearSolver)
    }
}

impl Floor {
    pub fn new(grid: &GapGrid, method: PressureSolver) -> Result<Self, ModelError> {
        let topology = grid.topology();
        let n = topology.len();
        // The direct solver's analysis up front (a pattern it cannot analyse is an error of
        // the set-up); multigrid's fallback makes it when it first falls back.
        let direct = match method {
            PressureSolver::Direct => Some(Box::new(Direct::new(&topology)?)),
            PressureSolver::Multigrid { .. } => None,
        };
        Ok(Self {
            topology,
            method,
            direct,
            mg: None,
            cold: true,
            active: vec![false; n],
            factored_active: None,
            reduced_rhs: vec![0.0; n],
            multiplier: vec![0.0; n],
            fresh_hierarchy: false,
            contraction: None,
        })
    }

    fn factorize(&mut self, op: &Operator, totals: &mut SolverTotals) -> Result<(), ModelError> {
        match self.method {
            PressureSolver::Direct => self.factorize_direct(op)?,
            PressureSolver::Multigrid { gamma, .. } => {
                let spare = self.mg.as_mut().and_then(Multigrid::take_spare);
                let a = self.reduced_operator_into(op, spare);
                let fresh = std::mem::replace(&mut self.fresh_hierarchy, false);
                let mg = match self.mg.as_mut() {
                    Some(mg) if fresh => mg.rebuild(a).map(|()| mg),
                    Some(mg) => mg.update(a).map(|()| mg),
                    None => Multigrid::new(a).map(|mg| self.mg.insert(mg)),
                }
                .map_err(ModelError::LinearSolver)?;
                mg.gamma = gamma;
                if let Some(q) = self.contraction.take() {
                    mg.set_contraction(q);
                }
            }
        }
        self.factored_active = Some(self.active.clone());
        totals.factorizations += 1;
        Ok(())
    }

    /// The factorisation of the current active set, made if stale; `true` if it was made.
    fn ensure_factorized(
        &mut self,
        op: &Operator,
        totals: &mut SolverTotals,
    ) -> Result<bool, ModelError> {
        if self.factored_active.as_deref() == Some(&self.active[..]) {
            return Ok(false);
        }
        self.factorize(op, totals)?;
        Ok(true)
    }

    /// The operator with the active cells taken out (identity rows; their couplings move to
    /// the neighbours' diagonal, as the floor value moves to their right-hand side).
    pub fn reduced_operator(&self, op: &Operator) -> FivePoint {
        self.reduced_operator_into(op, None)
    }

    /// [`Self::reduced_operator`] written into the storage of `spare` (an operator of the
    /// same grid no longer needed), if given.
    fn reduced_operator_into(&self, op: &Operator, spare: Option<FivePoint>) -> FivePoint {
        let Topology { nx, ny } = self.topology;
        let mut a = match spare {
            Some(a) if (a.nx, a.ny) == (nx, ny) => a,
            _ => FivePoint::empty(nx, ny, op.aspect),
        };
        a.aspect = op.aspect;
        with_best!(self.reduced_operator_body(op, &mut a));
        a
    }

    #[inline(always)]
    fn reduced_operator_body(&self, op: &Operator, a: &mut FivePoint) {
        let topo = self.topology;
        let Topology { nx, ny } = topo;
        a.fixed.copy_from_slice(&self.active);
        // The faces between free cells and the storage; the ends' conductances on the end
        // rows.
        a.boundary.copy_from_slice(&op.c_storage);
        for (b, c) in a.boundary[..nx].iter_mut().zip(&op.c_dc) {
            *b += c;
        }
        for (b, c) in a.boundary[(ny - 1) * nx..].iter_mut().zip(&op.c_case) {
            *b += c;
        }
        let open = |fixed_a: bool, fixed_b: bool, c: f64| if fixed_a || fixed_b { 0.0 } else { c };
        for j in 0..ny {
            let row = j * nx..(j + 1) * nx;
            let (fixed, c, east) = (
                &self.active[row.clone()],
                &op.c_east[row.clone()],
                &mut a.east[row],
            );
            // The faces inside the row, then the periodic one from its last cell to its first.
            for i in 0..nx - 1 {
                east[i] = open(fixed[i], fixed[i + 1], c[i]);
            }
            east[nx - 1] = open(fixed[nx - 1], fixed[topo.east_column(nx - 1)], c[nx - 1]);
        }
        let (below, above) = (&self.active[..(ny - 1) * nx], &self.active[nx..]);
        for (k, n) in a.north[..(ny - 1) * nx].iter_mut().enumerate() {
            *n = open(below[k], above[k], op.c_north[k]);
        }
        a.north[(ny - 1) * nx..].fill(0.0);
        // A face between a free and a fixed cell goes to the free cell's diagonal.
        self.faces_to_fixed(op, |m, c| a.boundary[m] += c);
        for (b, &fixed) in a.boundary.iter_mut().zip(&self.active) {
            if fixed {
                *b = 0.0;
            }
        }
    }

    /// The direct factorisation of the current active set (made the first time).
    fn factorize_direct(&mut self, op: &Operator) -> Result<(), ModelError> {
        let direct = match &mut self.direct {
            Some(direct) => direct,
            empty => empty.insert(Box::new(Direct::new(&self.topology)?)),
        };
        direct.factorize(&self.topology, op, &self.active)
    }

    /// The stop of the final solves (`Residual(0)` with the direct solver: exact).
    fn final_stop(&self) -> Stop {
        match self.method {
            PressureSolver::Direct => Stop::Residual(0.0),
            PressureSolver::Multigrid { stop, .. } => stop,
        }
    }

    /// No active set to start from: projected (monotone) multigrid cycles on the full
    /// operator find the free boundary, the active-set iterations then converge on it.
    fn projected_start(
        &mut self,
        op: &Operator,
        b: &[f64],
        p_cav: f64,
        p: &mut [f64],
        stats: &mut SolveStats,
        totals: &mut SolverTotals,
    ) -> Result<(), ModelError> {
        self.active.iter_mut().for_each(|a| *a = false);
        self.fresh_hierarchy = true;
        let built = self.factorize(op, totals);
        self.fresh_hierarchy = false;
        built?;
        stats.factorizations += 1;
        let mg = self.mg.as_mut().expect("multigrid built by factorize");
        let mut previous = self.active.clone();
        for _ in 0..PROJECTED_CYCLES {
            stats.work_units += mg.projected_cycles(b, p_cav, p, 1);
            stats.cycles += 1;
            for (a, pk) in self.active.iter_mut().zip(p.iter()) {
                *a = *pk <= p_cav;
            }
            if self.active == previous {
                break;
            }
            previous.copy_from_slice(&self.active);
        }
        Ok(())
    }

    /// Switches the cells whose complementarity `p` and the multiplier `lambda = A p` (of
    /// the full right-hand side `b`) violate; `true` if any changed.
    ///
    /// The tolerance lies far below any physical pressure or flow but above the linear
    /// solver's error, so that neither round-off nor an iterative solve's residual can make a
    /// cell at the free boundary flip back and forth.
    #[allow(clippy::too_many_arguments)]
    fn update_active_set(
        &mut self,
        op: &Operator,
        b: &[f64],
        p: &[f64],
        lambda: &[f64],
        p_cav: f64,
        inner_tol: f64,
        final_tol: f64,
    ) -> bool {
        let cond = op.conditions();
        let p_scale = cond.p_dc.abs().max(cond.p_case.abs()).max(1e5);
        let accuracy = 10.0 * inner_tol.max(1e-11);
        let tol_p = accuracy * p_scale;
        let tol_l = 1e-12 * b.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
        let mut changed = false;
        for k in 0..self.topology.len() {
            let now = if self.active[k] {
                // The cell's own tolerance (its diagonal) only where the common one does not
                // already keep it: it is never the smaller.
                let excess = lambda[k] - b[k];
                excess > -tol_l
                    || (final_tol > 0.0 && excess > -(accuracy * p_scale * op.diagonal(k)))
            } else {
                p[k] < p_cav - tol_p
            };
            changed |= now != self.active[k];
            self.active[k] = now;
        }
        changed
    }

    /// The right-hand side of the system with the active cells held at `p_cav`.
    pub fn reduced_rhs_into(
        &self,
        op: &Operator,
        b: &[f64],
        p_cav: f64,
        floor: bool,
        out: &mut [f64],
    ) {
        with_best!(self.reduced_rhs_into_body(op, b, p_cav, floor, out))
    }

    #[inline(always)]
    fn reduced_rhs_into_body(
        &self,
        op: &Operator,
        b: &[f64],
        p_cav: f64,
        floor: bool,
        out: &mut [f64],
    ) {
        for ((o, &bk), &active) in out.iter_mut().zip(b).zip(&self.active) {
            *o = if active { p_cav } else { bk };
        }
        if !floor {
            return;
        }
        // Each fixed cell's coupling moved over to its free neighbours.
        self.faces_to_fixed(op, |m, c| out[m] += c * p_cav);
    }

    /// Calls `f(m, c)` for every face between a free cell `m` and a fixed (cavitated) one,
    /// `c` its conductance: a walk around the fixed cells only, a small share of the grid.
    fn faces_to_fixed(&self, op: &Operator, mut f: impl FnMut(usize, f64)) {
        let topo = self.topology;
        let Topology { nx, ny } = topo;
        for (k, _) in self.active.iter().enumerate().filter(|(_, a)| **a) {
            let (i, j) = (k % nx, k / nx);
            let (east, west) = (j * nx + topo.east_column(i), j * nx + topo.west_column(i));
            let mut faces = [
                (east, op.c_east[k]),
                (west, op.c_east[west]),
                (k, 0.0),
                (k, 0.0),
            ];
            if j + 1 < ny {
                faces[2] = (k + nx, op.c_north[k]);
            }
            if j > 0 {
                faces[3] = (k - nx, op.c_north[k - nx]);
            }
            for (m, c) in faces {
                if !self.active[m] {
                    f(m, c);
                }
            }
        }
    }

    /// One linear solve of the reduced system (active cells fixed) into `p`, which holds the
    /// warm start on entry.
    fn linear_solve(
        &mut self,
        op: &Operator,
        rb: &[f64],
        p: &mut [f64],
        stats: &mut SolveStats,
        totals: &mut SolverTotals,
        stop: Stop,
    ) -> Result<(), ModelError> {
        if let (PressureSolver::Multigrid { .. }, Some(mg)) = (self.method, self.mg.as_mut()) {
            for ((pk, &active), &fixed) in p.iter_mut().zip(&self.active).zip(rb) {
                let keep = !active && pk.is_finite();
                *pk = if keep { *pk } else { fixed };
            }
            let mg_stats = mg.solve(rb, p, stop, MAX_CYCLES);
            if stats.iterations <= 1 && stats.cycles == 0 {
                stats.initial_residual = mg_stats.initial_residual;
            }
            stats.cycles += mg_stats.iterations;
            stats.work_units += mg_stats.work_units;
            totals.cycles += mg_stats.iterations;
            totals.work_units += mg_stats.work_units;
            if mg_stats.converged {
                stats.relative_residual = stats.relative_residual.max(mg_stats.relative_residual);
                return Ok(());
            }
            // Not converged (a film far outside what the smoother was designed for): the
            // exact solve instead, counted.
            totals.fallbacks += 1;
            self.factorize_direct(op)?;
            stats.factorizations += 1;
        } else if self.direct.is_none() {
            self.factorize_direct(op)?;
        }
        let direct = self
            .direct
            .as_mut()
            .expect("factorised with the active set or above");
        p.copy_from_slice(rb);
        direct.spd.solve_in_place(p);
        Ok(())
    }
}

impl Cavitation for Floor {
    fn prepare(
        &mut self,
        _op: &mut Operator,
        _grid: &GapGrid,
        _film: &Film,
        _props: &CellProperties,
        _transient: Option<Transient>,
    ) {
        self.factored_active = None;
    }

    fn solve(
        &mut self,
        op: &Operator,
        b: &[f64],
        p: &mut [f64],
        update_active: bool,
        totals: &mut SolverTotals,
    ) -> Result<SolveStats, ModelError> {
        let cond = op.conditions();
        let mut stats = SolveStats::default();
        // Taken for the solve (an error on the way leaves a new one to the next).
        let mut lambda = std::mem::take(&mut self.multiplier);
        lambda.resize(self.topology.len(), 0.0);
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
            self.projected_start(op, b, p_cav, p, &mut stats, totals)?;
        }
        self.cold = false;
        loop {
            stats.iterations += 1;
            if self.ensure_factorized(op, totals)? {
                stats.factorizations += 1;
            }
            // Reduced right-hand side: active cells fixed at p_cav, their coupling moved over.
            let p_cav = cond.p_cav.unwrap_or(0.0);
            let mut rb = std::mem::take(&mut self.reduced_rhs);
            self.reduced_rhs_into(op, b, p_cav, cond.p_cav.is_some(), &mut rb);
            let inner_tol = inner_stop.tol();
            let solved = self.linear_solve(op, &rb, p, &mut stats, totals, inner_stop);
            self.reduced_rhs = rb;
            solved?;
            totals.solves += 1;
            let Some(p_cav) = cond.p_cav.filter(|_| update_active) else {
                break;
            };
            op.apply(p, &mut lambda);
            if !self.update_active_set(op, b, p, &lambda, p_cav, inner_tol, final_tol) {
                if inner_stop != final_stop {
                    // The free boundary has settled with loose solves: converge on it.
                    inner_stop = final_stop;
                    continue;
                }
                break;
            }
            let most = self.topology.active_set_iterations();
            if stats.iterations >= most {
                return Err(ModelError::LinearSolver(format!(
                    "cavitation active set did not settle in {most} iterations"
                )));
            }
        }
        stats.cavitated = self.active.iter().filter(|a| **a).count();
        self.multiplier = lambda;
        Ok(stats)
    }

    fn squeeze_response(
        &mut self,
        op: &Operator,
        q: usize,
        out: &mut [f64],
        totals: &mut SolverTotals,
    ) -> Result<SolveStats, ModelError> {
        let mut stats = SolveStats::default();
        if self.ensure_factorized(op, totals)? {
            stats.factorizations += 1;
        }
        let mut rb = std::mem::take(&mut self.reduced_rhs);
        for (k, r) in rb.iter_mut().enumerate() {
            *r = if self.active[k] {
                0.0
            } else {
                op.b_squeeze[q][k]
            };
        }
        out.iter_mut().for_each(|v| *v = 0.0);
        let solved = self.linear_solve(op, &rb, out, &mut stats, totals, self.final_stop());
        self.reduced_rhs = rb;
        solved?;
        totals.solves += 1;
        stats.iterations = 1;
        Ok(stats)
    }

    fn active_set(&self) -> &[bool] {
        &self.active
    }

    fn set_active_set(&mut self, active: &[bool]) {
        self.active.copy_from_slice(active);
        self.cold = false;
    }

    fn forget_active_set(&mut self) {
        self.active.iter_mut().for_each(|a| *a = false);
        self.cold = true;
    }

    /// Multigrid does; the direct solver's active-set iteration starts from the cavitated
    /// cells alone.
    fn starts_from_the_pressure(&self) -> bool {
        matches!(self.method, PressureSolver::Multigrid { .. })
    }

    /// Multigrid's measured contraction per cycle (its error estimate's start), or the one
    /// given to start from if no hierarchy has taken it yet.
    fn memory(&self) -> Option<f64> {
        self.contraction
            .or_else(|| self.mg.as_ref().map(Multigrid::contraction))
    }

    /// The next factorisation builds the hierarchy anew (an older one kept as the
    /// preconditioner would make the next solves depend on the operators before), and the
    /// error estimate starts from `memory`.
    fn start_from(&mut self, memory: Option<f64>) {
        self.factored_active = None;
        self.fresh_hierarchy = true;
        self.contraction = memory;
    }
}
