//! Anderson acceleration of a fixed-point iteration `x = G(x)` (Walker & Ni 2011; in
//! partitioned fluid–structure coupling the same idea is the interface quasi-Newton method
//! IQN-ILS of Degroote et al. 2009). From the last `m` iterates it fits the residual's linear
//! response and steps to where that fit vanishes: a stiff mode that makes the plain (or
//! Aitken-relaxed) iteration oscillate — a few cells where the film pressure reacts strongly
//! to the deformation — is found in a few iterations instead of being damped by a small
//! relaxation factor that slows every other mode.

use nalgebra::{DMatrix, DVector};
use std::collections::VecDeque;

/// The deepest history a memory may keep.
pub const MAX_DEPTH: usize = 64;

/// The iteration's memory (serialisable: the thermal coupling keeps it in the FMU state).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Anderson {
    /// History length.
    depth: usize,
    /// Relaxation of the plain step (`x + beta r`).
    beta: f64,
    last: Option<(Vec<f64>, Vec<f64>)>,
    dx: VecDeque<Vec<f64>>,
    dr: VecDeque<Vec<f64>>,
}

impl Anderson {
    pub fn new(depth: usize, beta: f64) -> Self {
        Self {
            depth,
            beta,
            last: None,
            dx: VecDeque::new(),
            dr: VecDeque::new(),
        }
    }

    /// Whether a restored memory fits its loop: every kept vector `n` finite values, no more
    /// pairs than its depth, and a depth no larger than [`MAX_DEPTH`] (so that a damaged
    /// state cannot grow the history without bound).
    pub fn fits(&self, n: usize) -> bool {
        let fit = |v: &Vec<f64>| v.len() == n && v.iter().all(|x| x.is_finite());
        self.depth <= MAX_DEPTH
            && self.dx.len() <= self.depth
            && self.dx.len() == self.dr.len()
            && self.dx.iter().chain(&self.dr).all(fit)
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
        self.dr.clear();
    }

    /// The next iterate from the current one `x` and its residual `r = G(x) - x`.
    pub fn next(&mut self, x: &[f64], r: &[f64]) -> Vec<f64> {
        if let Some((x_old, r_old)) = self.last.take() {
            self.dx
                .push_back(x.iter().zip(&x_old).map(|(a, b)| a - b).collect());
            self.dr
                .push_back(r.iter().zip(&r_old).map(|(a, b)| a - b).collect());
            if self.dx.len() > self.depth {
                self.dx.pop_front();
                self.dr.pop_front();
            }
        }
        self.last = Some((x.to_vec(), r.to_vec()));
        let mut next: Vec<f64> = x.iter().zip(r).map(|(a, b)| a + self.beta * b).collect();
        let m = self.dr.len();
        if m == 0 {
            return next;
        }
        // gamma = argmin |r - dR gamma|: the thin QR of the tall dR, then a truncated SVD of
        // its small triangle (columns can be nearly parallel).
        let n = x.len();
        let qr = DMatrix::from_fn(n, m, |i, j| self.dr[j][i]).qr();
        let mut qt_r = DVector::from_column_slice(r);
        qr.q_tr_mul(&mut qt_r);
        let svd = qr.r().svd(true, true);
        let tol = 1e-10 * svd.singular_values.max();
        let Ok(gamma) = svd.solve(&qt_r.rows(0, m), tol) else {
            return next;
        };
        for j in 0..m {
            let g = gamma[j];
            for (k, v) in next.iter_mut().enumerate() {
                *v -= g * (self.dx[j][k] + self.beta * self.dr[j][k]);
            }
        }
        next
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
}
