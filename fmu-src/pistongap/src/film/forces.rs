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
/// `F_k = -sum p w_k dA` (the load pushes the piston away from where it acts). The weights
/// of a cell are its column's `(cos, sin)` times its row's `(1 - s, s)`, so each row is
/// summed against the columns' cosines and sines once.
#[inline(always)]
pub fn reduce_pressure(grid: &GapGrid, p: &[f64]) -> Vec4 {
    let area = grid.cell_area();
    let trig = grid.column_trig();
    let mut f = Vec4::zeros();
    for (j, row) in p.chunks_exact(grid.n_circ).enumerate() {
        let (mut along_cos, mut along_sin) = (0.0, 0.0);
        for (pk, (sin, cos)) in row.iter().zip(&trig) {
            along_cos += pk * cos;
            along_sin += pk * sin;
        }
        let s = grid.y(j) / grid.length;
        f[0] -= (1.0 - s) * along_cos * area;
        f[1] -= (1.0 - s) * along_sin * area;
        f[2] -= s * along_cos * area;
        f[3] -= s * along_sin * area;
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
    let h = &film.h.values;
    // Shear of the oil where the film is partial (mass-conserving cavitation): the Couette
    // part acts on the film fraction only.
    let void = solver.void_fraction();
    // Per cell: `h dp/dy` and `h dp/dx` (the Poiseuille shear, halved below) and the Couette
    // conductance `fraction mu / h`, summed row by row.
    let (mut h_dpdy, mut h_dpdx, mut couette) = (0.0, 0.0, 0.0);
    for j in 0..ny {
        let row = j * nx..(j + 1) * nx;
        let (pr, hr, mur) = (&p[row.clone()], &h[row.clone()], &props.mu[row.clone()]);
        // Face pressures: averages inside, the imposed values at the ends.
        let face = |i: usize, neighbour: Option<&[f64]>, end: f64| match neighbour {
            Some(q) => 0.5 * (pr[i] + q[i]),
            None => end,
        };
        let south = (j > 0).then(|| &p[row.start - nx..row.start]);
        let north = (j + 1 < ny).then(|| &p[row.end..row.end + nx]);
        for i in 0..nx {
            let hk = hr[i].max(cond.h_min);
            let dpdy = (face(i, north, cond.p_case) - face(i, south, cond.p_dc)) / dy;
            let (iw, ie) = (grid.west(i), grid.east(i));
            let dpdx = (pr[ie] - pr[iw]) / (2.0 * dx);
            let fraction = void.map_or(1.0, |v| 1.0 - v[row.start + i]);
            h_dpdy += hk * dpdy;
            h_dpdx += hk * dpdx;
            couette += fraction * mur[i] / hk;
        }
    }
    let f_y = (-0.5 * h_dpdy - couette * cond.v) * area;
    let f_x = (-0.5 * h_dpdx - couette * cond.u) * area;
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
