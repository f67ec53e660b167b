//! What the gap delivers (physics.md §9): fluid force reduced to the gap ends, viscous
//! friction force and torque on the piston, leakage through both ends and the power loss.
//!
//! Sign conventions: forces on the piston; the axial friction `F_TK` is positive towards the
//! case end (+y, out of the bore); the friction torque `M_TK` is about the piston axis,
//! positive in the direction of the spin `u`; the leakage is positive from chamber to case.

use crate::Vec4;
use crate::film::Film;
use crate::film::reynolds::{CellProperties, FlowConditions, ReynoldsSolver};
use crate::grid::GapGrid;
use crate::numerics::isa::with_best;

/// Integrals of one pressure solution.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GapResult {
    /// Fluid force on the piston, reduced to the gap ends (x_K, y_K at DC end, then case end), N.
    pub fluid_force: [f64; 4],
    /// Axial viscous friction force on the piston, +y (towards the case), N.
    pub friction_force: f64,
    /// Viscous friction torque about the piston axis, positive in the spin direction, N·m.
    pub friction_torque: f64,
    /// Volume flow entering the gap at the DC end, m³/s.
    pub q_dc: f64,
    /// Volume flow leaving the gap at the case end (the leakage), m³/s.
    pub q_case: f64,
    /// Viscous power loss `-(F_TK v + M_TK omega_K)`, W.
    pub p_loss_mech: f64,
    /// Volumetric power loss `Q (p_DC - p_case)`, W.
    pub p_loss_vol: f64,
    /// Smallest and largest film thickness, m.
    pub h_min: f64,
    pub h_max: f64,
    /// Largest film pressure, Pa.
    pub p_max: f64,
}

impl GapResult {
    pub fn fluid_force(&self) -> Vec4 {
        Vec4::from(self.fluid_force)
    }
    pub fn p_loss(&self) -> f64 {
        self.p_loss_mech + self.p_loss_vol
    }
}

/// Reduces a surface pressure (or stress) field acting on the piston to the 4-vector:
/// `F_k = -sum p w_k dA` (the load pushes the piston away from where it acts).
#[inline(always)]
pub fn reduce_pressure(grid: &GapGrid, p: &[f64]) -> Vec4 {
    let area = grid.cell_area();
    let mut f = Vec4::zeros();
    let trig = grid.column_trig();

    for j in 0..grid.n_axial {
        for i in 0..grid.n_circ {
            let pk = p[grid.index(i, j)];
            if pk != 0.0 {
                let w = grid.weights(trig[i], j);
                for q in 0..4 {
                    f[q] -= pk * w[q] * area;
                }
            }
        }
    }
    f
}

/// Friction, leakage and losses of the pressure field `p` (solved by `solver` for this film).
pub fn evaluate(
    grid: &GapGrid,
    film: &Film,
    props: &CellProperties,
    cond: &FlowConditions,
    omega_k: f64,
    solver: &ReynoldsSolver,
    p: &[f64],
) -> GapResult {
    with_best!(evaluate_body(grid, film, props, cond, omega_k, solver, p))
}

#[inline(always)]
fn evaluate_body(
    grid: &GapGrid,
    film: &Film,
    props: &CellProperties,
    cond: &FlowConditions,
    omega_k: f64,
    solver: &ReynoldsSolver,
    p: &[f64],
) -> GapResult {
    let (nx, ny) = (grid.n_circ, grid.n_axial);
    let (dx, dy) = (grid.dx(), grid.dy());
    let area = dx * dy;
    // Face pressures: averages inside, the imposed values at the ends.
    let p_south = |i: usize, j: usize| {
        if j == 0 {
            cond.p_dc
        } else {
            0.5 * (p[grid.index(i, j)] + p[grid.index(i, j - 1)])
        }
    };
    let p_north = |i: usize, j: usize| {
        if j + 1 == ny {
            cond.p_case
        } else {
            0.5 * (p[grid.index(i, j)] + p[grid.index(i, j + 1)])
        }
    };
    let (mut f_y, mut f_x) = (0.0, 0.0);
    for j in 0..ny {
        for i in 0..nx {
            let k = grid.index(i, j);
            let h = film.h.values[k].max(cond.h_min);
            let mu = props.mu[k];
            let dpdy = (p_north(i, j) - p_south(i, j)) / dy;
            let (iw, ie) = (grid.west(i), grid.east(i));
            let dpdx = (p[grid.index(ie, j)] - p[grid.index(iw, j)]) / (2.0 * dx);
            // Shear of the oil where the film is partial (mass-conserving cavitation): the
            // Couette part acts on the film fraction only.
            let fraction = solver.film_fraction(k);
            f_y += (-0.5 * h * dpdy - fraction * mu * cond.v / h) * area;
            f_x += (-0.5 * h * dpdx - fraction * mu * cond.u / h) * area;
        }
    }
    let friction_torque = grid.radius * f_x;
    let (q_dc, q_case) = solver.end_volume_flows(p);
    GapResult {
        fluid_force: reduce_pressure(grid, p).into(),
        friction_force: f_y,
        friction_torque,
        q_dc,
        q_case,
        p_loss_mech: -(f_y * cond.v + friction_torque * omega_k),
        p_loss_vol: q_case * (cond.p_dc - cond.p_case),
        h_min: film.h.min(),
        h_max: film.h.max(),
        p_max: p.iter().copied().fold(cond.p_dc.max(cond.p_case), f64::max),
    }
}
