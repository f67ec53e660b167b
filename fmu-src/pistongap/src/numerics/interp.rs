//! Interpolation, in one place: cubic sampling of a cell-centred field on the periodic gap
//! grid, linear and bilinear brackets between cell centres, and monotone cubic Hermite
//! interpolation of tabulated data.

use crate::grid::Topology;

/// Catmull–Rom weights of the four points around a fraction `t` in `[0, 1)` of the interval
/// between the second and third: a cubic through the points whose slope at each point is
/// the central difference of its neighbours.
#[inline]
pub fn catmull_rom_weights(t: f64) -> [f64; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// A cell-centred field `v` at fractional cell coordinates `(x, y)` (cell `(i, j)` centred at
/// `(i, j)`): Catmull–Rom in both directions, periodic around, the end rows repeated beyond
/// the ends. Its slope at a cell centre is the central difference.
pub fn sample_cubic(v: &[f64], topology: Topology, x: f64, y: f64) -> f64 {
    let nx = topology.nx;
    let (fx, fy) = (x.floor(), y.floor());
    let (wx, wy) = (catmull_rom_weights(x - fx), catmull_rom_weights(y - fy));
    let mut sum = 0.0;
    for (dj, wj) in wy.iter().enumerate() {
        let j = topology.clamp_row(fy as isize + dj as isize - 1);
        for (di, wi) in wx.iter().enumerate() {
            let i = topology.wrap_column(fx as isize + di as isize - 1);
            sum += wi * wj * v[j * nx + i];
        }
    }
    sum
}

/// The two of `n` points around position `z` (in point indices) and the weight of the second:
/// `value = (1 - w) v[lo] + w v[hi]`, held at the end values outside `[0, n - 1]`.
#[inline]
pub fn linear_bracket(z: f64, n: usize) -> (usize, usize, f64) {
    let lo = (z.floor().max(0.0) as usize).min(n - 1);
    let hi = (lo + 1).min(n - 1);
    (lo, hi, (z - lo as f64).clamp(0.0, 1.0))
}

/// Bilinear hat weights of the cell centres of an `nc × na` grid at fractional cell
/// coordinates `(x, y)`: periodic in `x`, `y` clamped to the centres of the end rows. Returns
/// the four `(cell, weight)` pairs.
pub fn bilinear_periodic(x: f64, y: f64, nc: usize, na: usize) -> [(usize, f64); 4] {
    let y = y.clamp(0.0, (na - 1) as f64);
    let (fx, fy) = (x.floor(), y.floor().min((na as f64 - 2.0).max(0.0)));
    let (wx, wy) = (x - fx, (y - fy).min(1.0));
    let i0 = (fx as isize).rem_euclid(nc as isize) as usize;
    let i1 = (i0 + 1) % nc;
    let j0 = fy as usize;
    let j1 = (j0 + 1).min(na - 1);
    [
        (j0 * nc + i0, (1.0 - wx) * (1.0 - wy)),
        (j0 * nc + i1, wx * (1.0 - wy)),
        (j1 * nc + i0, (1.0 - wx) * wy),
        (j1 * nc + i1, wx * wy),
    ]
}

/// Monotone piecewise cubic Hermite interpolation of `(x[k], y(k))` at `x0` (inside the
/// range; Fritsch–Carlson slopes): value and derivative.
pub fn monotone_hermite(x: &[f64], y: impl Fn(usize) -> f64, x0: f64) -> (f64, f64) {
    let n = x.len();
    let i = x.partition_point(|&v| v <= x0).clamp(1, n - 1) - 1;
    let h = |k: usize| x[k + 1] - x[k];
    let delta = |k: usize| (y(k + 1) - y(k)) / h(k);
    let slope = |k: usize| {
        if k == 0 {
            delta(0)
        } else if k == n - 1 {
            delta(n - 2)
        } else {
            let (d0, d1) = (delta(k - 1), delta(k));
            if d0 * d1 <= 0.0 {
                0.0
            } else {
                let (w1, w2) = (2.0 * h(k) + h(k - 1), h(k) + 2.0 * h(k - 1));
                (w1 + w2) / (w1 / d0 + w2 / d1)
            }
        }
    };
    let (hi, s) = (h(i), (x0 - x[i]) / h(i));
    let (m0, m1) = (slope(i) * hi, slope(i + 1) * hi);
    let (s2, s3) = (s * s, s * s * s);
    let (y0, y1) = (y(i), y(i + 1));
    let value = (2.0 * s3 - 3.0 * s2 + 1.0) * y0
        + (s3 - 2.0 * s2 + s) * m0
        + (-2.0 * s3 + 3.0 * s2) * y1
        + (s3 - s2) * m1;
    let deriv = ((6.0 * s2 - 6.0 * s) * y0
        + (3.0 * s2 - 4.0 * s + 1.0) * m0
        + (-6.0 * s2 + 6.0 * s) * y1
        + (3.0 * s2 - 2.0 * s) * m1)
        / hi;
    (value, deriv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_sampling_reproduces_a_cubic_and_wraps_around() {
        let topo = Topology::new(8, 6);
        // Linear in y (reproduced exactly), periodic in x.
        let f = |x: f64, y: f64| (x * std::f64::consts::TAU / 8.0).sin() + 0.3 * y;
        let v: Vec<f64> = (0..48).map(|k| f((k % 8) as f64, (k / 8) as f64)).collect();
        assert!((sample_cubic(&v, topo, 3.0, 2.0) - f(3.0, 2.0)).abs() < 1e-15);
        assert!((sample_cubic(&v, topo, 2.5, 2.5) - 0.3 * 2.5 - f(2.5, 0.0)).abs() < 0.02);
        // Across the seam: x = 7.5 lies between columns 7 and 0.
        assert!((sample_cubic(&v, topo, 7.5, 1.0) - f(7.5, 1.0)).abs() < 0.02);
        assert_eq!(
            sample_cubic(&v, topo, 7.5, 1.0),
            sample_cubic(&v, topo, -0.5, 1.0)
        );
    }

    #[test]
    fn brackets_hold_the_end_values() {
        assert_eq!(linear_bracket(-0.7, 5), (0, 1, 0.0));
        assert_eq!(linear_bracket(2.25, 5), (2, 3, 0.25));
        let (lo, hi, _) = linear_bracket(9.0, 5);
        assert_eq!((lo, hi), (4, 4));
        let w = bilinear_periodic(-0.25, 7.0, 4, 3);
        assert_eq!(w.iter().map(|(_, w)| w).sum::<f64>(), 1.0);
        assert_eq!((w[0].0, w[1].0, w[2].0), (3 + 4, 4, 3 + 8));
    }

    #[test]
    fn hermite_is_monotone_and_exact_at_the_nodes() {
        let x = [0.0, 1.0, 2.0, 4.0];
        let y = [0.0, 1.0, 1.0, 3.0];
        for (k, xk) in x.iter().enumerate() {
            assert!((monotone_hermite(&x, |i| y[i], *xk).0 - y[k]).abs() < 1e-15);
        }
        // Flat between two equal values: no overshoot.
        let mid = monotone_hermite(&x, |i| y[i], 1.5).0;
        assert_eq!(mid, 1.0);
    }
}
