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
//! The Newton solver may keep its Jacobian from one balance to the next
//! ([`NewtonSettings::reuse_jacobian`]): the kept one, updated after every step by Broyden's
//! rank-one formula, gives the first steps of the next balance; a step along it that does not
//! halve `|dF|` is not taken, and the Jacobian is built anew. Between two internal steps the
//! film changes little, so most balances need one pressure solve per step instead of five.
//! With a kept Jacobian a balance takes one step along it even when its guess is already
//! within the tolerance (if the step lowers `|dF|`): otherwise the velocities stick at the
//! last balance's until the residual reaches the tolerance, and lag the motion.
//!
//! With the integrated HD model ([`BalanceProblem::refinement`]) every evaluation's pressure
//! is the refined one in the thin film's boxes. A Newton Jacobian's column is then the
//! standard grid's squeeze response as above with the boxes solved at `e_dot + delta_v` in
//! it (the refined boxes respond to the axis velocities otherwise than the standard grid's
//! squeeze response says), and a trial's solve starts from the standard pressure of the
//! iterate, not from the boxes' pressure in it. The standard solve is exact only to its
//! tolerance: from starts that differ in the boxes' cells, two solves at the same velocities
//! give residuals up to 1e-4 of the load apart, as much as a column's change over
//! `delta_v`, so that columns made of full solves would mislead Newton's step.
//!
//! Converged when `|dF| <= tol * max(|F_ext|, 1 N)` (4-vector norms). Every evaluation is one
//! pressure solve with the operator of the current film. A trial point's solve starts from
//! the current pressure moved along the film's response to the axis velocities
//! ([`PressureResponse`]: the Jacobian's squeeze responses where one was built, Broyden-updated
//! by every trial since), so that it begins close to its solution.

use crate::Vec4;
use crate::error::ModelError;
use crate::film::Film;
use crate::film::forces::{self, GapResult};
use crate::film::reynolds::{CellProperties, FlowConditions, ReynoldsSolver, SolveStats};
use crate::grid::GapGrid;
use crate::hd::integrated::{RefinedSummary, Refinement};
use crate::motion::contact::{AxisStep, ContactLaw};
use crate::motion::loads::ExternalLoads;
use crate::params::BalanceSolver;

/// The correction force in the balance.
#[derive(Debug, Clone, Copy)]
pub enum BalanceContact<'a> {
    /// The linear method's stress of the end-of-step film, over the step `dt` (s) that moves
    /// the axis as `step` says: it depends on the axis velocities.
    Implicit {
        law: &'a ContactLaw,
        dt: f64,
        step: AxisStep,
    },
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
    /// The integrated HD model: the refined pressure of the thin film's boxes replaces the
    /// standard one there at every evaluation.
    pub refinement: Option<&'a Refinement<'a>>,
}

/// Settings of the balance solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    pub solver: BalanceSolver,
    pub tol: f64,
    /// Newton steps, or line-search directions.
    pub max_iter: usize,
    pub delta_v: f64,
    /// Newton: start from the Jacobian the last balance left (Broyden-updated), and build
    /// one only where its step does not halve `|dF|`.
    pub reuse_jacobian: bool,
}

/// The Jacobian `d(dF)/d(e_dot)` a balance leaves for the next one, N s/m.
pub type Jacobian = nalgebra::Matrix4<f64>;

/// How the film pressure responds to the axis velocities, `dp/de_dot` (Pa s/m, a column of
/// cells per velocity), kept from one balance to the next: the squeeze responses of the last
/// Jacobian built, updated after every trial solve by Broyden's rank-one formula (the least
/// change that maps the trial's velocity step onto the pressure change it caused, a new
/// cavitation boundary included). It only starts the iterative pressure solves (a step
/// along it is where a trial's solve begins): the solutions do not depend on it, beyond the
/// solver's tolerance. Part of the FMU state, so that a restored state continues bit for
/// bit. Empty before the first Jacobian, and with a direct pressure solver (whose solution
/// does not depend on its start).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PressureResponse {
    /// The four columns one after the other.
    columns: Vec<f64>,
}

impl PressureResponse {
    /// Whether it fits a grid of `n` cells: empty, or four finite columns of `n`.
    pub fn fits(&self, n: usize) -> bool {
        (self.columns.is_empty() || self.columns.len() == 4 * n)
            && self.columns.iter().all(|v| v.is_finite())
    }

    /// Sets column `q` to the exact response `r` (starting the columns where there were none).
    fn set_column(&mut self, q: usize, r: &[f64]) {
        let n = r.len();
        if self.columns.len() != 4 * n {
            self.columns.clear();
            self.columns.resize(4 * n, 0.0);
        }
        self.columns[q * n..(q + 1) * n].copy_from_slice(r);
    }

    /// `p += R s`, where there are columns for `p`'s cells.
    fn predict(&self, s: &Vec4, p: &mut [f64]) {
        let n = p.len();
        if self.columns.len() != 4 * n {
            return;
        }
        for (q, column) in self.columns.chunks_exact(n).enumerate() {
            for (pk, rk) in p.iter_mut().zip(column) {
                *pk += s[q] * rk;
            }
        }
    }

    /// Broyden's update after the velocity step `s` moved the pressure from `from` to `to`.
    fn learn(&mut self, s: &Vec4, from: &[f64], to: &[f64]) {
        let (n, s2) = (from.len(), s.norm_squared());
        if self.columns.len() != 4 * n || s2 <= 0.0 {
            return;
        }
        let w = s / s2;
        let (c0, rest) = self.columns.split_at_mut(n);
        let (c1, rest) = rest.split_at_mut(n);
        let (c2, c3) = rest.split_at_mut(n);
        for k in 0..n {
            let predicted = c0[k] * s[0] + c1[k] * s[1] + c2[k] * s[2] + c3[k] * s[3];
            let miss = to[k] - from[k] - predicted;
            c0[k] += miss * w[0];
            c1[k] += miss * w[1];
            c2[k] += miss * w[2];
            c3[k] += miss * w[3];
        }
    }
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
    /// The Newton Jacobian at the end (built or updated here, or the one given, unchanged),
    /// if any: the start of the next balance with `reuse_jacobian`.
    pub jacobian: Option<Jacobian>,
    /// Jacobians built from squeeze responses in this balance.
    pub jacobians_built: usize,
    /// With the integrated HD model: what its refinement did at the solution.
    pub refined: Option<RefinedSummary>,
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

/// One residual: a pressure solve (the cavitation boundary found anew), the refined boxes'
/// pressure in it, the gap integrals, the loads and the contact. `standard` takes the
/// standard grid's pressure before the boxes replace theirs (with the integrated HD model).
fn evaluate(
    problem: &BalanceProblem,
    solver: &mut ReynoldsSolver,
    e_dot: &Vec4,
    p: &mut [f64],
    standard: &mut Vec<f64>,
) -> Result<Evaluation, ModelError> {
    let stats = solver.solve(e_dot, p)?;
    let mut ev = evaluate_refined(problem, solver, e_dot, p, standard)?;
    ev.solve = stats;
    Ok(ev)
}

/// The residual for a given standard pressure `p`: the refined boxes' pressure in it (with
/// the integrated HD model; `standard` then keeps `p` as given), the gap integrals, the loads
/// and the contact.
fn evaluate_refined(
    problem: &BalanceProblem,
    solver: &ReynoldsSolver,
    e_dot: &Vec4,
    p: &mut [f64],
    standard: &mut Vec<f64>,
) -> Result<Evaluation, ModelError> {
    if let Some(refinement) = problem.refinement {
        standard.clear();
        standard.extend_from_slice(p);
        refinement.apply(e_dot, p);
    }
    evaluate_at(problem, solver, e_dot, p)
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
        BalanceContact::Implicit { law, dt, step } => {
            law.force(problem.grid, problem.film, &step.velocity(e_dot), dt)
        }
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
/// `jacobian` is the last balance's (used with `settings.reuse_jacobian`); `response` starts
/// the trial solves and learns from them.
pub fn solve(
    problem: &BalanceProblem,
    solver: &mut ReynoldsSolver,
    settings: &NewtonSettings,
    e_dot: Vec4,
    p: &mut [f64],
    jacobian: Option<Jacobian>,
    response: &mut PressureResponse,
) -> Result<Balance, ModelError> {
    let mut standard = Vec::new();
    let cur = evaluate(problem, solver, &e_dot, p, &mut standard)?;
    // A direct solve does not depend on where it starts.
    let model = solver.starts_from_the_pressure().then_some(response);
    let mut it = Iteration {
        problem,
        solver,
        settings,
        work: p.to_vec(),
        standard,
        work_standard: Vec::new(),
        response: vec![0.0; p.len()],
        model,
        solves: 1,
        x: e_dot,
        cur,
        p,
        jacobian: jacobian.filter(|_| settings.reuse_jacobian),
        built: 0,
    };
    let first_solve = it.cur.solve;
    let mut iterations = 0;
    if it.converged() {
        // A kept Jacobian takes one step even where the guess is within tolerance: the
        // velocities would otherwise stay at the last balance's until the residual leaves the
        // tolerance, lagging the motion by up to that tolerance at every step.
        it.polish()?;
    }
    let mut converged = it.converged();
    while !converged && iterations < settings.max_iter {
        iterations += 1;
        let moved = match settings.solver {
            BalanceSolver::Newton => {
                it.kept_jacobian_step()? || it.newton_step()? || it.line_search_step()?
            }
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
    let (x, solves, cur, jacobian, jacobians_built) =
        (it.x, it.solves, it.cur, it.jacobian, it.built);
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
        jacobian,
        jacobians_built,
        refined: problem.refinement.map(Refinement::summary),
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
    /// With the integrated HD model, the standard grid's pressure of `cur` and of the trial
    /// in `work` (before the refined boxes replaced theirs): where the trials' solves start
    /// and what the pressure's response learns from, so that an evaluation depends on its
    /// velocities and not on the boxes' pressure of the iterate it started from (empty
    /// without it).
    standard: Vec<f64>,
    work_standard: Vec<f64>,
    response: Vec<f64>,
    /// The pressure's response to the velocities: where a trial's solve starts (with an
    /// iterative pressure solver).
    model: Option<&'p mut PressureResponse>,
    solves: usize,
    /// The Newton Jacobian kept (reused across balances, Broyden-updated), and how many were
    /// built in this balance.
    jacobian: Option<Jacobian>,
    built: usize,
}

impl Iteration<'_, '_, '_> {
    /// The residual's scale: the external load, at least 1 N.
    fn scale(&self) -> f64 {
        self.cur.loads.vector().norm().max(1.0)
    }

    fn converged(&self) -> bool {
        self.cur.residual.norm() <= self.settings.tol * self.scale()
    }

    /// The residual at `x` (a pressure solve from the current pressure moved along the
    /// response, into `work`; the response then learns from it).
    fn trial(&mut self, x: &Vec4) -> Result<Evaluation, ModelError> {
        let step = x - self.x;
        let start = if self.problem.refinement.is_some() {
            &self.standard
        } else {
            &*self.p
        };
        self.work.copy_from_slice(start);
        if let Some(model) = &self.model {
            model.predict(&step, &mut self.work);
        }
        self.solves += 1;
        let ev = evaluate(
            self.problem,
            self.solver,
            x,
            &mut self.work,
            &mut self.work_standard,
        )?;
        if let Some(model) = self.model.as_deref_mut() {
            let (from, to) = if self.problem.refinement.is_some() {
                (self.standard.as_slice(), self.work_standard.as_slice())
            } else {
                (&*self.p, self.work.as_slice())
            };
            model.learn(&step, from, to);
        }
        Ok(ev)
    }

    /// Makes the trial point in `work` the iterate.
    fn accept(&mut self, x: Vec4, ev: Evaluation) {
        self.x = x;
        self.cur = ev;
        self.p.copy_from_slice(&self.work);
        std::mem::swap(&mut self.standard, &mut self.work_standard);
    }

    /// One step along the kept Jacobian, taken only if it halves `|dF|`. `false` (and the
    /// Jacobian dropped, so that the next Newton step builds one) otherwise.
    fn kept_jacobian_step(&mut self) -> Result<bool, ModelError> {
        let moved = self.step_along_kept(0.5)?;
        if !moved {
            self.jacobian = None;
        }
        Ok(moved)
    }

    /// One step along the kept Jacobian from a point already within tolerance, taken if it
    /// lowers `|dF|`.
    fn polish(&mut self) -> Result<(), ModelError> {
        self.step_along_kept(1.0).map(|_| ())
    }

    /// The step along the kept Jacobian, taken if it brings `|dF|` below `factor` times the
    /// current one; the Jacobian is then updated by Broyden's formula. `false` without a
    /// Jacobian, with a singular one (dropped), or when the step does not lower `|dF|` enough.
    fn step_along_kept(&mut self, factor: f64) -> Result<bool, ModelError> {
        let Some(jac) = self.jacobian else {
            return Ok(false);
        };
        let Some(step) = jac.lu().solve(&(-self.cur.residual)) else {
            self.jacobian = None;
            return Ok(false);
        };
        let xt = self.x + step;
        let ev = self.trial(&xt)?;
        if ev.residual.norm() < factor * self.cur.residual.norm() {
            self.broyden(&step, &ev.residual);
            self.accept(xt, ev);
            Ok(true)
        } else {
            Ok(false)
        }
    }

    /// Broyden's update of the kept Jacobian after a step `s` that moved the residual from
    /// the current one to `r_new`: the least change that makes it map `s` onto that change.
    fn broyden(&mut self, s: &Vec4, r_new: &Vec4) {
        let s2 = s.norm_squared();
        if let Some(jac) = self.jacobian.as_mut()
            && s2 > 0.0
        {
            let y = r_new - self.cur.residual;
            *jac += (y - *jac * s) * s.transpose() / s2;
        }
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
            if let Some(model) = self.model.as_deref_mut() {
                model.set_column(q, &self.response);
            }
            let standard = if self.problem.refinement.is_some() {
                &self.standard
            } else {
                &*self.p
            };
            for ((w, pk), rk) in self.work.iter_mut().zip(standard).zip(&self.response) {
                *w = pk + delta_v * rk;
            }
            // The refined boxes answer the velocities themselves (their squeeze is not the
            // standard grid's).
            let ev = evaluate_refined(
                self.problem,
                self.solver,
                &xq,
                &mut self.work,
                &mut self.work_standard,
            )?;
            self.solves += 1;
            jac.set_column(q, &((ev.residual - self.cur.residual) / delta_v));
        }
        self.built += 1;
        if self.settings.reuse_jacobian {
            self.jacobian = Some(jac);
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
                self.broyden(&(step * t), &ev.residual);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Broyden's update: after learning that a step moved the pressure by `dp`, the response
    /// predicts exactly that change for that step, and predicts as before for a step at right
    /// angles to it.
    #[test]
    fn the_pressure_response_learns_the_secant_of_a_trial() {
        let n = 5;
        let mut response = PressureResponse::default();
        let columns: Vec<Vec<f64>> = (0..4)
            .map(|q| (0..n).map(|k| (q * n + k) as f64 - 7.0).collect())
            .collect();
        for (q, c) in columns.iter().enumerate() {
            response.set_column(q, c);
        }
        assert!(response.fits(n) && !response.fits(n + 1));
        let predicted = |r: &PressureResponse, s: &Vec4| {
            let mut p = vec![0.0; n];
            r.predict(s, &mut p);
            p
        };
        let (s, across) = (
            Vec4::new(1.0, -2.0, 0.5, 0.0),
            Vec4::new(2.0, 1.0, 0.0, 3.0),
        );
        assert_eq!(s.dot(&across), 0.0);
        let before_across = predicted(&response, &across);
        let from = vec![1e5; n];
        let to: Vec<f64> = (0..n).map(|k| 1e5 + 3.0 * k as f64 - 4.0).collect();
        response.learn(&s, &from, &to);
        for (k, p) in predicted(&response, &s).iter().enumerate() {
            assert!((p - (to[k] - from[k])).abs() < 1e-12, "cell {k}: {p}");
        }
        for (a, b) in predicted(&response, &across).iter().zip(&before_across) {
            assert!((a - b).abs() < 1e-12, "{a} {b}");
        }
        // Without columns (before the first Jacobian) it predicts nothing and learns nothing.
        let mut empty = PressureResponse::default();
        empty.learn(&s, &from, &to);
        assert_eq!(predicted(&empty, &s), vec![0.0; n]);
    }
}
