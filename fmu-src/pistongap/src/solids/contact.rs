//! The elastic contact of piston and bore at one instant (physics.md §10; thesis 3.8–3.9):
//! the contact stress `sigma >= 0` that keeps the deformed film off the surfaces.
//!
//! With the film pressure's deformation given, the film without contact is `q + h_min` per
//! cell (`q` its excess over `h_min`); a stress `sigma` on the cells opens it further by
//! `D sigma`, `D` the compliance of both bodies (each column the opening at every cell under a
//! unit stress on one cell, without the rigid axis motion that the force balance takes). The
//! stress solves the linear complementarity problem
//!
//! ```text
//! g = q + D sigma >= 0,   sigma >= 0,   sigma_k g_k = 0,
//! ```
//!
//! the surfaces touching (at `h_min`) where they carry stress and apart where they do not. The
//! thesis reaches it by the update `sigma <- sigma + C (h_min - h)` inside its iteration,
//! which settles only as fast as `C` suits the bodies' stiffness (thin walls need a lower `C`,
//! §3.5.1); here it is solved exactly at every iterate of the pressure–deformation loop, by
//! block pivoting on the contact set ([`ElasticContact::solve`]): the set of cells with stress,
//! their stresses from the dense compliance among them, the cells that would penetrate added
//! and the ones pulled at dropped, until the set stays. Its columns are built only for the
//! cells that enter the set, and kept for the instant.

use nalgebra::{DMatrix, DVector};
use std::collections::HashMap;

/// Rounds of the contact-set search before it gives up.
const MAX_ROUNDS: usize = 60;

/// The contact of one instant: the surfaces' compliance among the cells met so far.
#[derive(Debug)]
pub struct ElasticContact {
    /// The allowed shortfall of the film below `h_min`, m.
    pub tol: f64,
    /// Opening at every cell under a unit stress on the cell of the key, m/Pa.
    columns: HashMap<usize, Vec<f64>>,
}

/// The contact stress of one film.
#[derive(Debug, Clone)]
pub struct ContactSolution {
    /// Contact stress per cell, Pa.
    pub sigma: Vec<f64>,
    /// The film's opening by it, `D sigma`, per cell, m.
    pub opening: Vec<f64>,
    /// The set settled with every cell within `tol` of the complementarity conditions.
    pub converged: bool,
    /// The largest shortfall below `h_min` left, m (0 when none).
    pub shortfall: f64,
}

impl ElasticContact {
    pub fn new(tol: f64) -> Self {
        Self {
            tol,
            columns: HashMap::new(),
        }
    }

    /// The opening `D sigma` of a stress field, from the columns of its cells (built with
    /// `column` where missing).
    pub fn opening(
        &mut self,
        sigma: &[f64],
        column: &mut impl FnMut(usize) -> Vec<f64>,
    ) -> Vec<f64> {
        let mut out = vec![0.0; sigma.len()];
        for (k, &s) in sigma.iter().enumerate() {
            if s > 0.0 {
                let col = self.columns.entry(k).or_insert_with(|| column(k));
                out.iter_mut()
                    .zip(col.iter())
                    .for_each(|(o, c)| *o += s * c);
            }
        }
        out
    }

    /// The contact stress for the film excess `q` (film without contact minus `h_min`, per
    /// cell), the search started from the cells of `warm` that carry stress. `column(k)` is
    /// the opening at every cell under a unit stress on cell `k`.
    pub fn solve(
        &mut self,
        q: &[f64],
        warm: &[f64],
        column: &mut impl FnMut(usize) -> Vec<f64>,
    ) -> ContactSolution {
        let n = q.len();
        let mut set: Vec<usize> = (0..n).filter(|&k| warm[k] > 0.0).collect();
        if set.is_empty() {
            set = (0..n).filter(|&k| q[k] < -self.tol).collect();
        }
        let mut best: Option<ContactSolution> = None;
        for _ in 0..MAX_ROUNDS {
            for &k in &set {
                self.columns.entry(k).or_insert_with(|| column(k));
            }
            let Some(stress) = self.stresses(&set, q) else {
                break;
            };
            let pulled: Vec<bool> = stress.iter().map(|&s| s < 0.0).collect();
            if pulled.iter().any(|&p| p) {
                // Cells pulled at leave the set; solve again before looking for new ones.
                set = set
                    .iter()
                    .zip(&pulled)
                    .filter(|(_, p)| !**p)
                    .map(|(&k, _)| k)
                    .collect();
                continue;
            }
            let mut sigma = vec![0.0; n];
            set.iter().zip(&stress).for_each(|(&k, &s)| sigma[k] = s);
            let opening = self.opening(&sigma, column);
            let gap: Vec<f64> = q.iter().zip(&opening).map(|(q, o)| q + o).collect();
            let shortfall = gap.iter().fold(0.0f64, |m, &g| m.max(-g));
            let entering: Vec<usize> = (0..n)
                .filter(|&k| sigma[k] == 0.0 && gap[k] < -self.tol)
                .collect();
            let solution = ContactSolution {
                sigma,
                opening,
                converged: entering.is_empty(),
                shortfall,
            };
            if solution.converged {
                return solution;
            }
            if best.as_ref().is_none_or(|b| shortfall < b.shortfall) {
                best = Some(solution);
            }
            set.extend(entering);
            set.sort_unstable();
        }
        best.unwrap_or_else(|| ContactSolution {
            sigma: vec![0.0; n],
            opening: vec![0.0; n],
            converged: false,
            shortfall: q.iter().fold(0.0f64, |m, &g| m.max(-g)),
        })
    }

    /// The stresses of the contact set: `D_SS sigma_S = -q_S` (the surfaces at `h_min` on the
    /// set). `None` where the set's compliance is singular.
    fn stresses(&self, set: &[usize], q: &[f64]) -> Option<Vec<f64>> {
        if set.is_empty() {
            return Some(Vec::new());
        }
        let m = set.len();
        let d = DMatrix::from_fn(m, m, |r, c| self.columns[&set[c]][set[r]]);
        let rhs = DVector::from_iterator(m, set.iter().map(|&k| -q[k]));
        let s = d.lu().solve(&rhs)?;
        s.iter()
            .all(|v| v.is_finite())
            .then(|| s.iter().copied().collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bed of independent springs with a coupling to the neighbours: `D` tridiagonal.
    fn column_of(n: usize, own: f64, next: f64) -> impl FnMut(usize) -> Vec<f64> {
        move |k| {
            let mut c = vec![0.0; n];
            c[k] = own;
            if k > 0 {
                c[k - 1] = next;
            }
            if k + 1 < n {
                c[k + 1] = next;
            }
            c
        }
    }

    #[test]
    fn independent_springs_carry_their_own_overlap() {
        let q = [-2e-6, 1e-6, -1e-6, 0.0];
        let mut contact = ElasticContact::new(1e-12);
        let s = contact.solve(&q, &[0.0; 4], &mut column_of(4, 1e-14, 0.0));
        assert!(s.converged);
        let expected = [2e8, 0.0, 1e8, 0.0];
        for (a, b) in s.sigma.iter().zip(expected) {
            assert!((a - b).abs() <= 1e-6 * b.max(1.0), "{a} vs {b}");
        }
    }

    #[test]
    fn coupled_cells_leave_the_set_where_they_would_pull() {
        // Cell 1 overlaps a little; its neighbours' stress lifts it off: no stress there.
        let q = [-2e-6, -0.1e-6, -2e-6];
        let mut contact = ElasticContact::new(1e-12);
        let s = contact.solve(&q, &[0.0; 3], &mut column_of(3, 1e-14, 0.5e-14));
        assert!(s.converged);
        assert_eq!(s.sigma[1], 0.0);
        let gap: Vec<f64> = q.iter().zip(&s.opening).map(|(q, o)| q + o).collect();
        assert!(gap.iter().all(|&g| g >= -1e-12), "{gap:?}");
        assert!(gap[0].abs() < 1e-12 && gap[2].abs() < 1e-12);
        assert!(gap[1] > 0.0);
    }

    #[test]
    fn a_warm_start_from_the_wrong_set_finds_the_right_one() {
        let q = [1e-6, -1e-6, 1e-6];
        let mut contact = ElasticContact::new(1e-12);
        let s = contact.solve(&q, &[1.0, 0.0, 1.0], &mut column_of(3, 1e-14, 0.3e-14));
        assert!(s.converged);
        assert_eq!((s.sigma[0], s.sigma[2]), (0.0, 0.0));
        assert!((s.sigma[1] - 1e8).abs() < 1e-3);
    }
}
