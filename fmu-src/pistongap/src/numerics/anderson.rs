//! Anderson acceleration of a fixed-point iteration `x = G(x)` (Walker & Ni 2011; in
//! partitioned fluid–structure coupling the same idea is the interface quasi-Newton method
//! IQN-ILS of Degroote et al. 2009). From the last `m` iterates it fits the residual's linear
//! response and steps to where that fit vanishes: a stiff mode that makes the plain (or
//! Aitken-relaxed) iteration oscillate — a few cells where the film pressure reacts strongly
//! to the deformation — is found in a few iterations instead of being damped by a small
//! relaxation factor that slows every other mode.

use crate::numerics::dot;
use crate::numerics::isa::with_best;
use nalgebra::{DMatrix, DVector};
use std::collections::VecDeque;

/// The deepest history a memory may keep.
pub const MAX_DEPTH: usize = 64;

/// The iteration's memory (serialisable: the thermal coupling keeps it in the FMU state).
///
/// The residual differences `dR` are kept as their thin QR factorisation `dR = Q R`, updated
/// as pairs come and go (a Gram–Schmidt step, repeated once, for a new column; Givens
/// rotations when the oldest leaves), rather than factorised anew at every step: the same
/// least squares at `O(n m)` instead of `O(n m²)` per step, and as accurate (the normal
/// equations, the other cheap form, lose the small modes beside the stiff ones).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Anderson {
    /// History length.
    depth: usize,
    /// Relaxation of the plain step (`x + beta r`).
    beta: f64,
    last: Option<(Vec<f64>, Vec<f64>)>,
    dx: VecDeque<Vec<f64>>,
    /// Orthonormal columns spanning the residual differences, oldest pair first.
    q: VecDeque<Vec<f64>>,
    /// The `m × m` upper triangle `R` of `dR = Q R`, column-major.
    r: Vec<f64>,
}

impl Anderson {
    pub fn new(depth: usize, beta: f64) -> Self {
        Self {
            depth,
            beta,
            last: None,
            dx: VecDeque::new(),
            q: VecDeque::new(),
            r: Vec::new(),
        }
    }

    /// Whether a restored memory fits its loop: every kept vector `n` finite values, no more
    /// pairs than its depth, a depth no larger than [`MAX_DEPTH`] (so that a damaged state
    /// cannot grow the history without bound), and a triangle of the pairs' size.
    pub fn fits(&self, n: usize) -> bool {
        let fit = |v: &Vec<f64>| v.len() == n && v.iter().all(|x| x.is_finite());
        let m = self.dx.len();
        self.depth <= MAX_DEPTH
            && m <= self.depth
            && self.q.len() == m
            && self.r.len() == m * m
            && self.r.iter().all(|x| x.is_finite())
            && self.dx.iter().chain(&self.q).all(fit)
            && self.last.iter().all(|(x, r)| fit(x) && fit(r))
            && self.beta.is_finite()
    }

    /// A new map `G` close to the last one (the next instant of a time-stepping loop): the
    /// next iterate makes no secant pair with the last one, but the kept pairs still shape its
    /// step (the reuse of past time steps' pairs in IQN-ILS, Degroote et al. 2010); the plain
    /// step's relaxation becomes `beta`.
    pub fn new_map(&mut self, beta: f64) {
        self.last = None;
        self.beta = beta;
    }

    /// Forgets every secant pair and sets the relaxation of the plain step to `beta`.
    pub fn restart(&mut self, beta: f64) {
        self.new_map(beta);
        self.dx.clear();
        self.q.clear();
        self.r.clear();
    }

    /// The next iterate from the current one `x` and its residual `r = G(x) - x`.
    pub fn next(&mut self, x: &[f64], r: &[f64]) -> Vec<f64> {
        with_best!(self.next_body(x, r))
    }

    #[inline(always)]
    fn next_body(&mut self, x: &[f64], r: &[f64]) -> Vec<f64> {
        if let Some((x_old, r_old)) = self.last.take() {
            if self.dx.len() == self.depth {
                self.drop_oldest();
            }
            self.dx
                .push_back(x.iter().zip(&x_old).map(|(a, b)| a - b).collect());
            self.push(r.iter().zip(&r_old).map(|(a, b)| a - b).collect());
        }
        self.last = Some((x.to_vec(), r.to_vec()));
        let mut next: Vec<f64> = x.iter().zip(r).map(|(a, b)| a + self.beta * b).collect();
        let m = self.dx.len();
        if m == 0 {
            return next;
        }
        // gamma = argmin |r - dR gamma| = R⁺ Qᵀ r, by a truncated SVD of the small triangle
        // (columns can be nearly parallel).
        let qt_r = DVector::from_iterator(m, self.q.iter().map(|q| dot(q, r)));
        let svd = DMatrix::from_column_slice(m, m, &self.r).svd(true, true);
        let tol = 1e-10 * svd.singular_values.max();
        let Ok(gamma) = svd.solve(&qt_r, tol) else {
            return next;
        };
        // next = x + beta r - dX gamma - beta Q (R gamma).
        let r_gamma = DMatrix::from_column_slice(m, m, &self.r) * &gamma;
        for j in 0..m {
            let (g, rg) = (gamma[j], self.beta * r_gamma[j]);
            for ((v, dx), q) in next.iter_mut().zip(&self.dx[j]).zip(&self.q[j]) {
                *v -= g * dx + rg * q;
            }
        }
        next
    }

    /// Appends the residual difference `v` as the newest column of `Q R`.
    #[inline(always)]
    fn push(&mut self, mut v: Vec<f64>) {
        let m = self.q.len();
        let mut h = vec![0.0; m + 1];
        // Classical Gram–Schmidt, twice (one pass leaves errors of the order of the
        // condition number times round-off; the second makes Q orthonormal to round-off).
        for _ in 0..2 {
            for (k, q) in self.q.iter().enumerate() {
                let c = dot(q, &v);
                h[k] += c;
                v.iter_mut().zip(q).for_each(|(a, b)| *a -= c * b);
            }
        }
        let norm = dot(&v, &v).sqrt();
        h[m] = norm;
        if norm > 0.0 {
            v.iter_mut().for_each(|a| *a /= norm);
        }
        // R grows by a row of zeros and the column h.
        let mut grown = vec![0.0; (m + 1) * (m + 1)];
        for j in 0..m {
            grown[j * (m + 1)..j * (m + 1) + m].copy_from_slice(&self.r[j * m..(j + 1) * m]);
        }
        grown[m * (m + 1)..].copy_from_slice(&h);
        self.r = grown;
        self.q.push_back(v);
    }

    /// Forgets the oldest pair: `R` without its first column is upper Hessenberg, which
    /// Givens rotations of neighbouring rows (and of the same columns of `Q`) make
    /// triangular again.
    fn drop_oldest(&mut self) {
        let m = self.q.len();
        self.dx.pop_front();
        // H = R without its first column, m × (m - 1), column-major.
        let mut h: Vec<f64> = self.r[m..].to_vec();
        for k in 0..m - 1 {
            let (a, b) = (h[k * m + k], h[k * m + k + 1]);
            let rho = a.hypot(b);
            if rho == 0.0 {
                continue;
            }
            let (c, s) = (a / rho, b / rho);
            (h[k * m + k], h[k * m + k + 1]) = (rho, 0.0);
            for j in k + 1..m - 1 {
                let (x, y) = (h[j * m + k], h[j * m + k + 1]);
                h[j * m + k] = c * x + s * y;
                h[j * m + k + 1] = -s * x + c * y;
            }
            let (lo, hi) = self.q.make_contiguous().split_at_mut(k + 1);
            for (x, y) in lo[k].iter_mut().zip(hi[0].iter_mut()) {
                (*x, *y) = (c * *x + s * *y, -s * *x + c * *y);
            }
        }
        // The last row of H is now zero: the last column of Q no longer takes part.
        self.q.pop_back();
        let mut r = vec![0.0; (m - 1) * (m - 1)];
        for j in 0..m - 1 {
            r[j * (m - 1)..(j + 1) * (m - 1)].copy_from_slice(&h[j * m..j * m + m - 1]);
        }
        self.r = r;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear map with one stiff, oscillating mode (derivative -36, as the contact cell of
    /// the pressure–deformation loop) and 49 slow ones: Anderson (depth 5) converges in a few
    /// tens of iterations; a fixed relaxation that keeps the stiff mode stable takes hundreds.
    #[test]
    fn converges_on_a_stiff_oscillating_map() {
        let n = 50;
        let slope = |k: usize| {
            if k == 7 {
                -36.0
            } else {
                0.9 * (k as f64 / n as f64) - 0.3
            }
        };
        let g = |x: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|k| slope(k) * x[k] + 1.0 + k as f64 * 0.01)
                .collect()
        };
        let exact: Vec<f64> = (0..n)
            .map(|k| (1.0 + k as f64 * 0.01) / (1.0 - slope(k)))
            .collect();
        let error = |x: &[f64]| {
            x.iter()
                .zip(&exact)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
        };
        let mut acc = Anderson::new(5, 0.5);
        let mut x = vec![0.0; n];
        let mut iterations = 0;
        while error(&x) > 1e-10 && iterations < 100 {
            let r: Vec<f64> = g(&x).iter().zip(&x).map(|(a, b)| a - b).collect();
            x = acc.next(&x, &r);
            iterations += 1;
        }
        assert!(
            iterations <= 40,
            "{iterations} iterations, error {}",
            error(&x)
        );
        // The relaxation that keeps the stiff mode stable: 1 / (1 + 36).
        let omega = 1.0 / 37.0;
        let mut y = vec![0.0; n];
        let mut plain = 0;
        while error(&y) > 1e-10 && plain < 10_000 {
            let gy = g(&y);
            for k in 0..n {
                y[k] += omega * (gy[k] - y[k]);
            }
            plain += 1;
        }
        assert!(
            plain > 10 * iterations,
            "relaxed: {plain}, Anderson: {iterations}"
        );
    }

    /// The updated factorisation is the one of the kept pairs: after pairs come and go,
    /// `Q` stays orthonormal, `Q R` reproduces the residual differences, and the step is the
    /// least-squares step of a QR factorised from scratch.
    #[test]
    fn updated_factorisation_matches_the_kept_pairs() {
        let n = 37;
        let g = |x: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|k| {
                    let s = (k as f64 * 0.37).sin();
                    0.8 * s * x[k] + 0.1 * x[(k + 1) % n] + (k as f64).cos() + 0.05 * x[k] * x[k]
                })
                .collect()
        };
        let depth = 4;
        let mut acc = Anderson::new(depth, 0.3);
        let (mut xs, mut rs) = (Vec::new(), Vec::new());
        let mut kept: VecDeque<Vec<f64>> = VecDeque::new();
        let mut x = vec![0.1; n];
        for step in 0..12 {
            if step == 7 {
                // A new map keeps the pairs but makes none with the last iterate.
                acc.new_map(0.3);
                xs.clear();
                rs.clear();
            }
            let r: Vec<f64> = g(&x).iter().zip(&x).map(|(a, b)| a - b).collect();
            xs.push(x.clone());
            rs.push(r.clone());
            let next = acc.next(&x, &r);
            let m = acc.dx.len();
            assert!(m <= depth);
            // Q orthonormal.
            for i in 0..m {
                for j in 0..m {
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((dot(&acc.q[i], &acc.q[j]) - want).abs() < 1e-12);
                }
            }
            // Q R = dR, with the residual differences kept here as they come and go.
            if rs.len() >= 2 {
                let newest = rs[rs.len() - 1].iter().zip(&rs[rs.len() - 2]);
                kept.push_back(newest.map(|(a, b)| a - b).collect::<Vec<f64>>());
                if kept.len() > depth {
                    kept.pop_front();
                }
            }
            assert_eq!(kept.len(), m);
            let qr = |j: usize, k: usize| -> f64 {
                (0..m).map(|i| acc.q[i][k] * acc.r[j * m + i]).sum()
            };
            for (j, column) in kept.iter().enumerate() {
                for (k, want) in column.iter().enumerate() {
                    assert!((qr(j, k) - want).abs() < 1e-12 * (1.0 + want.abs()));
                }
            }
            for j in 0..m {
                for i in j + 1..m {
                    assert_eq!(acc.r[j * m + i], 0.0, "R is upper triangular");
                }
            }
            // The step against a QR from scratch of the same columns.
            let dr = DMatrix::from_fn(n, m, |k, j| qr(j, k));
            let qr_full = dr.clone().qr();
            let mut rhs = DVector::from_column_slice(&r);
            qr_full.q_tr_mul(&mut rhs);
            let gamma = qr_full.r().solve_upper_triangular(&rhs.rows(0, m)).unwrap();
            for k in 0..n {
                let mut want = x[k] + 0.3 * r[k];
                for j in 0..m {
                    want -= gamma[j] * (acc.dx[j][k] + 0.3 * dr[(k, j)]);
                }
                assert!(
                    (next[k] - want).abs() < 1e-9 * (1.0 + want.abs()),
                    "step {step}, cell {k}"
                );
            }
            x = next;
        }
    }
}
