//! The cavitation condition of the Reynolds equation, as a strategy behind one interface
//! ([`Cavitation`]): the Swift–Stieber floor `p >= p_cav` ([`crate::film::floor`]), or
//! mass-conserving JFO cavitation with the void fraction as a second unknown
//! ([`crate::film::mass_conserving`]). Both are complementarity problems solved by a
//! primal–dual active set on the [`Operator`] of the current film; both keep the cavitated
//! cells of the last solve to start the next.

use crate::error::ModelError;
use crate::film::Film;
use crate::film::assembly::{CellProperties, Operator, Transient};
use crate::grid::GapGrid;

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

/// Work done by a solver since it was made. With multigrid, a "factorisation" is the set-up
/// of the hierarchy (Galerkin products) for a new operator or active set.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SolverTotals {
    pub factorizations: usize,
    pub solves: usize,
    pub cycles: usize,
    pub work_units: f64,
    /// Multigrid solves that did not reach the tolerance and were redone by the direct solver.
    pub fallbacks: usize,
}

/// A cavitation strategy: solves the assembled equation with its cavitation condition.
pub trait Cavitation: std::fmt::Debug {
    /// A new film was assembled into `op`: forget its factorisation, and add the strategy's
    /// own terms (the void's storage of mass-conserving cavitation).
    fn prepare(
        &mut self,
        op: &mut Operator,
        grid: &GapGrid,
        film: &Film,
        props: &CellProperties,
        transient: Option<Transient>,
    );

    /// Solves for the pressure `p` (Pa, per cell; the warm start on entry) with the full
    /// right-hand side `b` (for the axis velocities of the solve). With `update_active` the
    /// free boundary is found anew; without it the cavitated cells of the last solve are held.
    fn solve(
        &mut self,
        op: &Operator,
        b: &[f64],
        p: &mut [f64],
        update_active: bool,
        totals: &mut SolverTotals,
    ) -> Result<SolveStats, ModelError>;

    /// The pressure response to a unit axis velocity `e_dot_q`, with the cavitated cells of
    /// the last solve held: the derivative of the current piece of the solution.
    fn squeeze_response(
        &mut self,
        op: &Operator,
        q: usize,
        out: &mut [f64],
        totals: &mut SolverTotals,
    ) -> Result<SolveStats, ModelError>;

    /// Cells cavitated in the last solve.
    fn active_set(&self) -> &[bool];

    /// Sets the cavitated cells the next solve starts from.
    fn set_active_set(&mut self, active: &[bool]);

    /// Forgets the cavitated cells: the next solve finds the free boundary anew.
    fn forget_active_set(&mut self);

    /// Whether a solve starts from the pressure it is given (an iterative solver), rather
    /// than giving the same solution from any start.
    fn starts_from_the_pressure(&self) -> bool {
        false
    }

    /// What the solver learned from earlier solves and carries into the next ones beyond
    /// the cavitated cells, as a number (`None`: nothing).
    fn memory(&self) -> Option<f64> {
        None
    }

    /// Starts afresh from `memory` (what [`Self::memory`] gave): the next solves depend
    /// only on it, the cavitated cells and their own input, not on the solves before.
    fn start_from(&mut self, _memory: Option<f64>) {}

    /// The film fraction `1 - r` of cell `k` (1 where the film is full).
    fn film_fraction(&self, _k: usize) -> f64 {
        1.0
    }

    /// Void fraction per cell of the last solve (`None` without a void unknown).
    fn void_fraction(&self) -> Option<&[f64]> {
        None
    }

    /// Cells of the last solve that ran dry (mass equation dropped).
    fn dry_cells(&self) -> usize {
        0
    }
}
