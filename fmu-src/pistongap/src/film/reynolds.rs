//! Pressure build-up: the Reynolds equation (physics.md §4) on the unwrapped gap
//! ([`GapGrid`]), periodic in `x`, with `p = p_dc` at `y = 0` and `p = p_case` at
//! `y = length`, and a cavitation condition.
//!
//! [`ReynoldsSolver`] joins the two halves: the equation assembled term by term
//! ([`crate::film::assembly`]) and the cavitation strategy that solves it
//! ([`crate::film::cavitation`]): the Swift–Stieber floor ([`crate::film::floor`], each linear
//! system by the direct or the multigrid solver, [`PressureSolver`]) or mass-conserving JFO
//! cavitation ([`crate::film::mass_conserving`]).

use crate::Vec4;
use crate::error::ModelError;
use crate::film::Film;
use crate::film::assembly::Operator;
pub use crate::film::assembly::{
    CellProperties, FaceFlows, FlowConditions, ReynoldsTerms, Transient,
};
use crate::film::cavitation::Cavitation;
pub use crate::film::cavitation::{SolveStats, SolverTotals};
use crate::film::floor::Floor;
pub use crate::film::floor::PressureSolver;
use crate::film::mass_conserving::MassConserving;
use crate::film::multigrid::FivePoint;
use crate::grid::GapGrid;

/// The cavitation strategy of a solver.
#[derive(Debug)]
enum Strategy {
    Floor(Box<Floor>),
    MassConserving(Box<MassConserving>),
}

impl Strategy {
    fn get(&self) -> &dyn Cavitation {
        match self {
            Strategy::Floor(s) => s.as_ref(),
            Strategy::MassConserving(s) => s.as_ref(),
        }
    }

    fn get_mut(&mut self) -> &mut dyn Cavitation {
        match self {
            Strategy::Floor(s) => s.as_mut(),
            Strategy::MassConserving(s) => s.as_mut(),
        }
    }
}

/// Finite-volume Reynolds solver on one grid size. It keeps the assembled operator of the
/// current film, and its cavitation strategy with the factorisation of the last active set
/// and that set.
#[derive(Debug)]
pub struct ReynoldsSolver {
    op: Operator,
    strategy: Strategy,
    rhs: Vec<f64>,
    /// Work counters since construction.
    pub totals: SolverTotals,
}

impl ReynoldsSolver {
    /// A solver with the Swift–Stieber cavitation floor, its linear systems solved by `method`.
    pub fn new(grid: &GapGrid, method: PressureSolver) -> Result<Self, ModelError> {
        Ok(Self::with(
            grid,
            Strategy::Floor(Box::new(Floor::new(grid, method)?)),
        ))
    }

    /// A solver with mass-conserving (JFO) cavitation instead of the Swift–Stieber floor:
    /// sparse LU on the non-symmetric system, the void fraction in [`Self::void_fraction`].
    pub fn mass_conserving(grid: &GapGrid) -> Result<Self, ModelError> {
        Ok(Self::with(
            grid,
            Strategy::MassConserving(Box::new(MassConserving::new(grid)?)),
        ))
    }

    fn with(grid: &GapGrid, strategy: Strategy) -> Self {
        Self {
            op: Operator::new(grid.topology()),
            strategy,
            rhs: vec![0.0; grid.len()],
            totals: SolverTotals::default(),
        }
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
        self.op.assemble(grid, film, props, cond, terms, transient);
        self.strategy
            .get_mut()
            .prepare(&mut self.op, grid, film, props, transient);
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

    fn solve_with(
        &mut self,
        e_dot: &Vec4,
        p: &mut [f64],
        update_active: bool,
    ) -> Result<SolveStats, ModelError> {
        let mut b = std::mem::take(&mut self.rhs);
        self.op.rhs_for(e_dot, &mut b);
        let result =
            self.strategy
                .get_mut()
                .solve(&self.op, &b, p, update_active, &mut self.totals);
        self.rhs = b;
        let stats = result?;
        if p.iter().any(|x| !x.is_finite()) {
            return Err(ModelError::NonFinite("film pressure"));
        }
        Ok(stats)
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
        self.strategy
            .get_mut()
            .squeeze_response(&self.op, q, out, &mut self.totals)
    }

    /// Mass flows along +y through the DC-end and case-end faces of each column, kg/s, for
    /// a pressure field `p` solved with the current operator.
    pub fn end_mass_flows(&self, p: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let strategy = self.strategy.get();
        self.op.end_mass_flows(p, |k| strategy.film_fraction(k))
    }

    /// The mass flows through every face for a pressure field `p` solved with the current
    /// operator.
    pub fn face_flows(&self, p: &[f64]) -> FaceFlows {
        let strategy = self.strategy.get();
        self.op.face_flows(p, |k| strategy.film_fraction(k))
    }

    /// Volume flows through the two ends (DC end entering, case end leaving), m³/s.
    pub fn end_volume_flows(&self, p: &[f64]) -> (f64, f64) {
        let (dc, case) = self.end_mass_flows(p);
        let q_dc = dc.iter().zip(&self.op.rho_dc).map(|(m, r)| m / r).sum();
        let q_case = case.iter().zip(&self.op.rho_case).map(|(m, r)| m / r).sum();
        (q_dc, q_case)
    }

    /// Relative residual of `p` over the non-cavitated cells
    /// ([`crate::film::multigrid::scaled_residual`]: each row scaled by its diagonal).
    pub fn relative_residual(&self, e_dot: &Vec4, p: &[f64]) -> f64 {
        let n = self.op.topology.len();
        let mut b = vec![0.0; n];
        self.op.rhs_for(e_dot, &mut b);
        let mut r = vec![0.0; n];
        self.op.apply(p, &mut r);
        let diag: Vec<f64> = (0..n).map(|k| self.op.diagonal(k)).collect();
        let active = self.active_set();
        for k in 0..n {
            r[k] = if active[k] { 0.0 } else { b[k] - r[k] };
        }
        crate::film::multigrid::scaled_residual(&diag, &b, &r, p)
    }

    /// The linear system of the last active set for axis velocities `e_dot`: the operator with
    /// the cavitated cells as identity rows, and its right-hand side (benchmarks and tests
    /// of other linear solvers). The floor's system only.
    pub fn reduced_system(&self, e_dot: &Vec4) -> (FivePoint, Vec<f64>) {
        let Strategy::Floor(floor) = &self.strategy else {
            panic!("reduced_system: the floor's system only");
        };
        let cond = self.op.conditions();
        let n = self.op.topology.len();
        let mut b = vec![0.0; n];
        self.op.rhs_for(e_dot, &mut b);
        let mut rb = vec![0.0; n];
        floor.reduced_rhs_into(
            &self.op,
            &b,
            cond.p_cav.unwrap_or(0.0),
            cond.p_cav.is_some(),
            &mut rb,
        );
        (floor.reduced_operator(&self.op), rb)
    }

    /// Cells at the cavitation floor in the last solve.
    pub fn active_set(&self) -> &[bool] {
        self.strategy.get().active_set()
    }

    /// Sets the cavitated cells the next solve starts from (a restored state's, or any
    /// other history).
    pub fn set_active_set(&mut self, active: &[bool]) {
        self.strategy.get_mut().set_active_set(active);
    }

    /// Whether its solves start from the pressure they are given (multigrid), rather than
    /// giving the same solution from any start (see [`Cavitation::starts_from_the_pressure`]).
    pub fn starts_from_the_pressure(&self) -> bool {
        self.strategy.get().starts_from_the_pressure()
    }

    /// What the solver carries from earlier solves into the next ones beyond the cavitated
    /// cells (see [`Cavitation::memory`]): part of the model's state.
    pub fn memory(&self) -> Option<f64> {
        self.strategy.get().memory()
    }

    /// Starts afresh from `memory`: the next solves depend only on it, the cavitated cells
    /// and their own input (so that a restored state continues bit for bit).
    pub fn start_from(&mut self, memory: Option<f64>) {
        self.strategy.get_mut().start_from(memory);
    }

    /// Forgets the cavitated cells: the next solve finds the free boundary anew (with
    /// multigrid, by projected cycles first).
    pub fn forget_active_set(&mut self) {
        self.strategy.get_mut().forget_active_set();
    }

    /// Void fraction per cell of the last solve (mass-conserving cavitation only).
    pub fn void_fraction(&self) -> Option<&[f64]> {
        self.strategy.get().void_fraction()
    }

    /// Cells of the last solve that ran dry (mass-conserving cavitation; 0 with the floor).
    pub fn dry_cells(&self) -> usize {
        self.strategy.get().dry_cells()
    }

    /// The film fraction `1 - r` of cell `k` (1 with the Swift–Stieber floor).
    pub fn film_fraction(&self, k: usize) -> f64 {
        self.strategy.get().film_fraction(k)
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
