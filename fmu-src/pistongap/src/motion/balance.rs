//! The force balance of the piston (physics.md §10): find the axis velocities `e_dot` (the
//! squeeze velocities at the gap ends) for which
//! `F_fluid(e_dot) + F_ext + F_c(e + e_dot dt) = 0`.
//!
//! Newton's method with a finite-difference Jacobian (Pelosi; perturbation `delta_v`), and a
//! backtracking line search on `|dF|` so that the kink where contact or cavitation begins
//! does not throw it off. The fluid force is piecewise linear in `e_dot` (linear for a fixed
//! set of cavitated cells), so a Jacobian column is the residual at the pressure
//! `p + delta_v dp/de_dot_q`, with `dp/de_dot_q` the solver's squeeze response for the
//! cavitated cells of the current iterate held fixed: the exact derivative of the current
//! piece (a semismooth Newton step), one linear solve per column and no new free boundary.
//! Converged when `|dF| <= tol * max(|F_ext|, 1 N)` (4-vector norms). Every other evaluation
//! is one pressure solve with the operator of the current film.

use crate::Vec4;
use crate::error::ModelError;
use crate::film::Film;
use crate::film::forces::{self, GapResult};
use crate::film::reynolds::{CellProperties, FlowConditions, ReynoldsSolver, SolveStats};
use crate::grid::GapGrid;
use crate::motion::contact::ContactLaw;
use crate::motion::loads::ExternalLoads;

/// One instant's balance problem. The external loads depend on the gap friction (through
/// the swash-plate reaction), so they are a function of it.
pub struct BalanceProblem<'a> {
    pub grid: &'a GapGrid,
    pub film: &'a Film,
    pub props: &'a CellProperties,
    pub cond: &'a FlowConditions,
    /// Piston spin, rad/s.
    pub omega_k: f64,
    pub contact: &'a ContactLaw,
    /// Time step over which the contact film is predicted, s.
    pub dt: f64,
    pub loads: &'a dyn Fn(f64) -> ExternalLoads,
}

/// Settings of the Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    pub tol: f64,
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
    let (contact, contact_cells) =
        problem
            .contact
            .force(problem.grid, problem.film, e_dot, problem.dt);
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
    let mut work = p.to_vec();
    let mut solves = 1;
    let mut x = e_dot;
    let mut cur = evaluate(problem, solver, &x, p)?;
    let first_solve = cur.solve;
    let mut response = vec![0.0; p.len()];
    let scale = |ev: &Evaluation| ev.loads.vector().norm().max(1.0);
    let mut iterations = 0;
    let mut converged = cur.residual.norm() <= settings.tol * scale(&cur);
    while !converged && iterations < settings.max_iter {
        iterations += 1;
        let mut jac = nalgebra::Matrix4::<f64>::zeros();
        for q in 0..4 {
            let mut xq = x;
            xq[q] += settings.delta_v;
            solver.squeeze_response(q, &mut response)?;
            for ((w, pk), rk) in work.iter_mut().zip(p.iter()).zip(&response) {
                *w = pk + settings.delta_v * rk;
            }
            let ev = evaluate_at(problem, solver, &xq, &work)?;
            solves += 1;
            jac.set_column(q, &((ev.residual - cur.residual) / settings.delta_v));
        }
        let Some(step) = jac.lu().solve(&(-cur.residual)) else {
            break;
        };
        let mut t = 1.0;
        let accepted = loop {
            let xt = x + step * t;
            work.copy_from_slice(p);
            let ev = evaluate(problem, solver, &xt, &mut work)?;
            solves += 1;
            if ev.residual.norm() < (1.0 - 1e-4 * t) * cur.residual.norm() {
                break Some((xt, ev));
            }
            t *= 0.5;
            if t < 1e-3 {
                break None;
            }
        };
        let Some((xt, ev)) = accepted else { break };
        x = xt;
        cur = ev;
        p.copy_from_slice(&work);
        converged = cur.residual.norm() <= settings.tol * scale(&cur);
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(ModelError::NonFinite("squeeze velocities"));
    }
    let residual = cur.residual.norm() / scale(&cur);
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
