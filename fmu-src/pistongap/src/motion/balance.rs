//! The force balance of the piston (physics.md §10): find the axis velocities `e_dot` (the
//! squeeze velocities at the gap ends) for which
//! `F_fluid(e_dot) + F_ext + F_c = 0`.
//!
//! Two solvers ([`BalanceSolver`]):
//! - **Newton** with a finite-difference Jacobian (Pelosi; perturbation `delta_v`), and a
//!   backtracking line search on `|dF|` so that the kink where contact or cavitation begins
//!   does not throw it off. The fluid force is piecewise linear in `e_dot` (linear for a fixed
//!   set of cavitated cells), so a Jacobian column is the residual at the pressure
//!   `p + delta_v dp/de_dot_q`, with `dp/de_dot_q` the solver's squeeze response for the
//!   cavitated cells of the current iterate held fixed: the exact derivative of the current
//!   piece (a semismooth Newton step), one linear solve per column and no new free boundary.
//!   Where that piece carries no force (every cell on the cavitation floor: a centred piston
//!   between equal pressures) the Jacobian is singular; the iteration then takes one
//!   line-search step, which leaves the piece.
//! - **Line search** (Mizell, thesis 6.4–6.6): along the net force `dF / |dF|` (the fluid's
//!   squeeze force opposes `e_dot`, so this direction lowers `|dF|`; the thesis writes it with
//!   the opposite sign convention), the velocity change that minimises `|dF|`, then a new
//!   direction. Each line takes a secant of `dF` from a probe at `delta_v` and one or two
//!   trial points: `|dF|` of an affine `dF` is minimised exactly by the secant step.
//!
//! Converged when `|dF| <= tol * max(|F_ext|, 1 N)` (4-vector norms). Every evaluation is one
//! pressure solve with the operator of the current film.

use crate::Vec4;
use crate::error::ModelError;
use crate::film::Film;
use crate::film::forces::{self, GapResult};
use crate::film::reynolds::{CellProperties, FlowConditions, ReynoldsSolver, SolveStats};
use crate::grid::GapGrid;
use crate::motion::contact::ContactLaw;
use crate::motion::loads::ExternalLoads;
use crate::params::BalanceSolver;

/// The correction force in the balance.
#[derive(Debug, Clone, Copy)]
pub enum BalanceContact<'a> {
    /// The linear method's stress of the end-of-step film, over the step `dt` (s): it depends
    /// on the axis velocities.
    Implicit { law: &'a ContactLaw, dt: f64 },
    /// A force fixed during the balance (iterative method: the force of its stress field;
    /// velocity method: none), with its cells in contact.
    Given(Vec4, usize),
}

/// One instant's balance problem. The external loads depend on the gap friction (through
/// the swash-plate reaction), so they are a function of it.
pub struct BalanceProblem<'a> {
    pub grid: &'a GapGrid,
    pub film: &'a Film,
    pub props: &'a CellProperties,
    pub cond: &'a FlowConditions,
    /// Piston spin, rad/s.
    pub omega_k: f64,
    pub contact: BalanceContact<'a>,
    pub loads: &'a dyn Fn(f64) -> ExternalLoads,
}

/// Settings of the balance solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    pub solver: BalanceSolver,
    pub tol: f64,
    /// Newton steps, or line-search directions.
    pub max_iter: usize,
    pub delta_v: f64,
}

/// The balanced state of one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Balance {
    pub e_dot: Vec4,
    pub gap: GapResult,
    pub loads: ExternalLoads,
    pub contact_force: Vec4,
    pub contact_cells: usize,
    /// `|dF| / max(|F_ext|, 1 N)` at the solution.
    pub residual: f64,
    pub converged: bool,
    pub iterations: usize,
    pub pressure_solves: usize,
    /// The first pressure solve, warm-started from the previous balance.
    pub first_solve: SolveStats,
}

struct Evaluation {
    /// The pressure solve behind it (default when the pressure was given).
    solve: SolveStats,
    residual: Vec4,
    gap: GapResult,
    loads: ExternalLoads,
    contact: Vec4,
    contact_cells: usize,
}

/// One residual: a pressure solve (the cavitation boundary found anew), the gap integrals,
/// the loads and the contact.
fn evaluate(
    problem: &BalanceProblem,
    solver: &mut ReynoldsSolver,
    e_dot: &Vec4,
    p: &mut [f64],
) -> Result<Evaluation, ModelError> {
    let stats = solver.solve(e_dot, p)?;
    let mut ev = evaluate_at(problem, solver, e_dot, p)?;
    ev.solve = stats;
    Ok(ev)
}

/// The residual for a given pressure field.
fn evaluate_at(
    problem: &BalanceProblem,
    solver: &ReynoldsSolver,
    e_dot: &Vec4,
    p: &[f64],
) -> Result<Evaluation, ModelError> {
    let gap = forces::evaluate(
        problem.grid,
        problem.film,
        problem.props,
        problem.cond,
        problem.omega_k,
        solver,
        p,
    );
    let loads = (problem.loads)(gap.friction_force);
    let (contact, contact_cells) = match problem.contact {
        BalanceContact::Implicit { law, dt } => law.force(problem.grid, problem.film, e_dot, dt),
        BalanceContact::Given(f, cells) => (f, cells),
    };
    Ok(Evaluation {
        solve: SolveStats::default(),
        residual: gap.fluid_force() + loads.vector() + contact,
        gap,
        loads,
        contact,
        contact_cells,
    })
}

/// Solves the balance from the guess `e_dot`; `p` holds the pressure of the result.
pub fn solve(
    problem: &BalanceProblem,
    solver: &mut ReynoldsSolver,
    settings: &NewtonSettings,
    e_dot: Vec4,
    p: &mut [f64],
) -> Result<Balance, ModelError> {
    let cur = evaluate(problem, solver, &e_dot, p)?;
    let mut it = Iteration {
        problem,
        solver,
        settings,
        work: p.to_vec(),
        response: vec![0.0; p.len()],
        solves: 1,
        x: e_dot,
        cur,
        p,
    };
    let first_solve = it.cur.solve;
    let mut iterations = 0;
    let mut converged = it.converged();
    while !converged && iterations < settings.max_iter {
        iterations += 1;
        let moved = match settings.solver {
            BalanceSolver::Newton => it.newton_step()? || it.line_search_step()?,
            BalanceSolver::LineSearch => it.line_search_step()?,
        };
        if !moved {
            break;
        }
        converged = it.converged();
    }
    if it.x.iter().any(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite("squeeze velocities"));
    }
    let residual = it.cur.residual.norm() / it.scale();
    let (x, solves, cur) = (it.x, it.solves, it.cur);
    Ok(Balance {
        e_dot: x,
        gap: cur.gap,
        loads: cur.loads,
        contact_force: cur.contact,
        contact_cells: cur.contact_cells,
        residual,
        converged,
        iterations,
        pressure_solves: solves,
        first_solve,
    })
}

/// The iterate of a balance: velocities, their evaluation, and the pressure behind it.
struct Iteration<'p, 'a, 's> {
    problem: &'p BalanceProblem<'a>,
    solver: &'s mut ReynoldsSolver,
    settings: &'p NewtonSettings,
    x: Vec4,
    cur: Evaluation,
    /// The pressure of `cur`.
    p: &'p mut [f64],
    /// Scratch pressure of a trial point, and a squeeze response.
    work: Vec<f64>,
    response: Vec<f64>,
    solves: usize,
}

impl Iteration<'_, '_, '_> {
    /// The residual's scale: the external load, at least 1 N.
    fn scale(&self) -> f64 {
        self.cur.loads.vector().norm().max(1.0)
    }

    fn converged(&self) -> bool {
        self.cur.residual.norm() <= self.settings.tol * self.scale()
    }

    /// The residual at `x` (a pressure solve from the current pressure, into `work`).
    fn trial(&mut self, x: &Vec4) -> Result<Evaluation, ModelError> {
        self.work.copy_from_slice(self.p);
        self.solves += 1;
        evaluate(self.problem, self.solver, x, &mut self.work)
    }

    /// Makes the trial point in `work` the iterate.
    fn accept(&mut self, x: Vec4, ev: Evaluation) {
        self.x = x;
        self.cur = ev;
        self.p.copy_from_slice(&self.work);
    }

    /// One Newton step with backtracking; `false` if the Jacobian is singular or no step
    /// along it lowers `|dF|`.
    fn newton_step(&mut self) -> Result<bool, ModelError> {
        let delta_v = self.settings.delta_v;
        let mut jac = nalgebra::Matrix4::<f64>::zeros();
        for q in 0..4 {
            let mut xq = self.x;
            xq[q] += delta_v;
            self.solver.squeeze_response(q, &mut self.response)?;
            for ((w, pk), rk) in self.work.iter_mut().zip(self.p.iter()).zip(&self.response) {
                *w = pk + delta_v * rk;
            }
            let ev = evaluate_at(self.problem, self.solver, &xq, &self.work)?;
            self.solves += 1;
            jac.set_column(q, &((ev.residual - self.cur.residual) / delta_v));
        }
        let Some(step) = jac.lu().solve(&(-self.cur.residual)) else {
            return Ok(false);
        };
        let r0 = self.cur.residual.norm();
        let mut t = 1.0;
        while t >= 1e-3 {
            let xt = self.x + step * t;
            let ev = self.trial(&xt)?;
            if ev.residual.norm() < (1.0 - 1e-4 * t) * r0 {
                self.accept(xt, ev);
                return Ok(true);
            }
            t *= 0.5;
        }
        Ok(false)
    }

    /// One line of Mizell's method: along `d = dF/|dF|`, a probe at `delta_v` gives the
    /// secant of `dF`; its minimiser of `|dF|` is tried (halved until `|dF|` falls, grown
    /// fourfold while the secant has no slope). `false` if no point lowers `|dF|`.
    fn line_search_step(&mut self) -> Result<bool, ModelError> {
        let r0 = self.cur.residual;
        let d = r0 / r0.norm();
        let probe = self.settings.delta_v;
        let x1 = self.x + d * probe;
        let ev1 = self.trial(&x1)?;
        let slope = (ev1.residual - r0) / probe;
        let s2 = slope.norm_squared();
        let mut t = if s2 > 0.0 { -r0.dot(&slope) / s2 } else { 0.0 };
        if !(t.is_finite() && t > probe) {
            // No useful slope: the probe is the best guess of the scale; look further out.
            if ev1.residual.norm() < r0.norm() {
                self.accept(x1, ev1);
                return Ok(true);
            }
            t = 4.0 * probe;
        }
        for _ in 0..20 {
            let xt = self.x + d * t;
            let ev = self.trial(&xt)?;
            if ev.residual.norm() < r0.norm() {
                self.accept(xt, ev);
                return Ok(true);
            }
            t *= if s2 > 0.0 { 0.5 } else { 4.0 };
            if t <= probe {
                // The probe itself was tried first.
                break;
            }
        }
        if ev1.residual.norm() < r0.norm() {
            // Recompute the probe into `work` (the trials overwrote it).
            let ev = self.trial(&x1)?;
            self.accept(x1, ev);
            return Ok(true);
        }
        Ok(false)
    }
}
