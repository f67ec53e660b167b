//! Mass-conserving cavitation (Jakobsson–Floberg–Olsson), steady, as a linear
//! complementarity problem (physics.md §4; issue 3). **Stage: a validation solver, not yet
//! used by the time-stepping model** (that needs the void fraction's time derivative and the
//! force balance's Jacobian through it).
//!
//! Unknowns per cell: the pressure `p >= p_cav` and the void fraction `r >= 0` (the film fills
//! `1 - r` of the gap), with `(p - p_cav) r = 0`. The mass flux through a face is the
//! Poiseuille flux of `p` plus the Couette flux `(U/2) rho h (1 - r_upwind)`. In the full film
//! (`r = 0`) the cell equation is the Reynolds equation of [`crate::reynolds`]; in a cavitated
//! cell (`p = p_cav`) it transports the partial film. Every cell conserves mass, so the film
//! ruptures and reforms without losing or creating oil — unlike the Swift–Stieber floor, where
//! the cavitated cells' equations are dropped.
//!
//! Solved by a primal–dual active set: for a guess of the cavitated cells the system is linear
//! (non-symmetric because of the upwinding) and solved by `faer`'s sparse LU; cells that
//! violate `p >= p_cav` or `r >= 0` switch, until none does.

use crate::error::ModelError;
use crate::film::Film;
use crate::grid::GapGrid;
use crate::reynolds::{CellProperties, FlowConditions};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, prelude::Solve};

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
/// pressure (required).
pub fn solve_steady(
    grid: &GapGrid,
    film: &Film,
    props: &CellProperties,
    cond: &FlowConditions,
) -> Result<JfoSolution, ModelError> {
    let p_cav = cond
        .p_cav
        .ok_or_else(|| ModelError::LinearSolver("the mass-conserving model needs p_cav".into()))?;
    let (nx, ny) = (grid.n_circ, grid.n_axial);
    let n = nx * ny;
    let (dx, dy) = (grid.dx(), grid.dy());
    let hc = |k: usize| film.h.values[k].max(cond.h_min);
    let k_cell = |k: usize| props.rho[k] * hc(k).powi(3) / (12.0 * props.mu[k]);
    let harmonic = |a: f64, b: f64| 2.0 * a * b / (a + b);
    // A face between cells `a` (upstream side for positive velocity) and `b`: conductance,
    // Couette coefficient (U/2) rho h len, and the upwind cell.
    struct Face {
        a: Option<usize>,
        b: Option<usize>,
        c: f64,
        couette: f64,
        p_boundary: f64,
    }
    let mut faces = Vec::with_capacity(2 * n + nx);
    for j in 0..ny {
        for i in 0..nx {
            let k = grid.index(i, j);
            let e = grid.index(grid.east(i), j);
            let rho = 0.5 * (props.rho[k] + props.rho[e]);
            faces.push(Face {
                a: Some(k),
                b: Some(e),
                c: harmonic(k_cell(k), k_cell(e)) * dy / dx,
                couette: 0.5 * cond.u * rho * film.h_east[k].max(cond.h_min) * dy,
                p_boundary: 0.0,
            });
        }
    }
    for j in 0..=ny {
        for i in 0..nx {
            let below = (j > 0).then(|| grid.index(i, j - 1));
            let above = (j < ny).then(|| grid.index(i, j));
            let inner = below.or(above).unwrap();
            let (c, rho) = match (below, above) {
                (Some(s), Some(t)) => (
                    harmonic(k_cell(s), k_cell(t)) * dx / dy,
                    0.5 * (props.rho[s] + props.rho[t]),
                ),
                _ => (k_cell(inner) * dx / (0.5 * dy), props.rho[inner]),
            };
            faces.push(Face {
                a: below,
                b: above,
                c,
                couette: 0.5 * cond.v * rho * film.h_north[j * nx + i].max(cond.h_min) * dx,
                p_boundary: if j == 0 { cond.p_dc } else { cond.p_case },
            });
        }
    }

    let mut cavitated = vec![false; n];
    let mut x = vec![0.0; n];
    let mut iterations = 0;
    let (p, void) = loop {
        iterations += 1;
        // Equation k: mass out of cell k = 0. Flux a -> b through a face:
        // c (p_a - p_b) + couette (1 - r_up), up = a if couette > 0 else b.
        let mut triplets = Vec::with_capacity(7 * n);
        let mut rhs = vec![0.0; n];
        let p_of = |k: usize,
                    t: &mut Vec<Triplet<usize, usize, f64>>,
                    rhs: &mut [f64],
                    eq: usize,
                    coef: f64| {
            if cavitated[k] {
                rhs[eq] -= coef * p_cav
            } else {
                t.push(Triplet::new(eq, k, coef))
            }
        };
        for f in &faces {
            let up = if f.couette >= 0.0 { f.a } else { f.b };
            for (eq, sign) in [(f.a, 1.0), (f.b, -1.0)] {
                let Some(eq) = eq else { continue };
                // Poiseuille part.
                for (cell, s) in [(f.a, 1.0), (f.b, -1.0)] {
                    match cell {
                        Some(k) => p_of(k, &mut triplets, &mut rhs, eq, sign * s * f.c),
                        None => rhs[eq] -= sign * s * f.c * f.p_boundary,
                    }
                }
                // Couette part: constant, and the upwind void fraction if it is cavitated.
                rhs[eq] -= sign * f.couette;
                if let Some(u) = up
                    && cavitated[u]
                {
                    triplets.push(Triplet::new(eq, u, -sign * f.couette));
                }
            }
        }
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
            .map_err(|e| ModelError::LinearSolver(format!("{e:?}")))?;
        let lu = a
            .sp_lu()
            .map_err(|e| ModelError::LinearSolver(format!("sparse LU: {e:?}")))?;
        let sol = lu.solve(Mat::from_fn(n, 1, |r, _| rhs[r]));
        for (k, xk) in x.iter_mut().enumerate() {
            *xk = sol[(k, 0)];
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::NonFinite("mass-conserving pressure"));
        }
        let tol_p = 1e-10 * cond.p_dc.abs().max(cond.p_case.abs()).max(1e5);
        let mut changed = false;
        for k in 0..n {
            let now = if cavitated[k] {
                x[k] > -1e-12
            } else {
                x[k] < p_cav - tol_p
            };
            changed |= now != cavitated[k];
            cavitated[k] = now;
        }
        if !changed {
            let p = (0..n)
                .map(|k| if cavitated[k] { p_cav } else { x[k] })
                .collect::<Vec<_>>();
            let void = (0..n)
                .map(|k| if cavitated[k] { x[k] } else { 0.0 })
                .collect::<Vec<_>>();
            break (p, void);
        }
        if iterations >= 500 {
            return Err(ModelError::LinearSolver(
                "mass-conserving active set did not settle in 500 iterations".into(),
            ));
        }
    };
    // Mass flows through the end faces (the last 2 n_circ rows of faces are j = 0 and j = ny).
    let axial = &faces[n..];
    let flow = |f: &Face| {
        let pa = f.a.map_or(f.p_boundary, |k| p[k]);
        let pb = f.b.map_or(f.p_boundary, |k| p[k]);
        let up = if f.couette >= 0.0 { f.a } else { f.b };
        f.c * (pa - pb) + f.couette * (1.0 - up.map_or(0.0, |k| void[k]))
    };
    let mass_in_dc = axial[..nx].iter().map(flow).sum();
    let mass_out_case = axial[ny * nx..].iter().map(flow).sum();
    Ok(JfoSolution {
        p,
        void,
        mass_in_dc,
        mass_out_case,
        iterations,
    })
}
