//! Lumped hydraulics shared by the displacement chamber ([`crate::motion::chamber`]) and the
//! pump's circuit ([`crate::circuit`]): the orifice law and the pressure of a volume's
//! backward-Euler step.

/// Flow through an orifice of `area` (m²), discharge coefficient `cd`, oil density `rho`,
/// across `dp = p_up - p_down` (Pa), with its derivative by `dp`:
/// `Q = cd A sqrt(2 / rho) dp / (dp² + dp_lam²)^(1/4)`, the turbulent law
/// `cd A sqrt(2 |dp| / rho)` above `dp_lam` and linear (laminar) below, smooth through 0.
pub fn orifice(cd: f64, area: f64, rho: f64, dp: f64, dp_lam: f64) -> (f64, f64) {
    if area <= 0.0 {
        return (0.0, 0.0);
    }
    let c = cd * area * (2.0 / rho).sqrt();
    let s = dp * dp + dp_lam * dp_lam;
    let root = s.powf(0.25);
    // d/dp [dp s^(-1/4)] = s^(-1/4) - dp² s^(-5/4) / 2
    (c * dp / root, c * (1.0 - 0.5 * dp * dp / s) / root)
}

/// The root in `[lo, hi]` of a `residual(p) -> (r, dr/dp)` that rises with `p` (a volume's
/// storage plus the flows out of it), from `start`: Newton inside a bracket that bisection
/// keeps, to round-off. A residual already positive at `lo` gives `lo`, one still negative at
/// `hi` gives `hi` (the floor and the ceiling of the pressure).
pub fn rising_root(residual: impl Fn(f64) -> (f64, f64), lo: f64, hi: f64, start: f64) -> f64 {
    let (mut lo, mut hi) = (lo, hi);
    if residual(lo).0 >= 0.0 {
        return lo;
    }
    if residual(hi).0 <= 0.0 {
        return hi;
    }
    let mut p = start.clamp(lo, hi);
    for _ in 0..200 {
        let (r, dr) = residual(p);
        let step = r / dr;
        if step.abs() <= 1e-12 * p.abs().max(1.0) {
            break;
        }
        if r > 0.0 {
            hi = p;
        } else {
            lo = p;
        }
        let newton = p - step;
        p = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_orifice_is_turbulent_above_the_laminar_band_and_linear_below() {
        let (cd, a, rho, lam) = (0.7, 1e-5, 871.0, 1e4);
        let turbulent = |dp: f64| cd * a * (2.0 * dp / rho).sqrt();
        let (q, _) = orifice(cd, a, rho, 1e7, lam);
        assert!((q / turbulent(1e7) - 1.0).abs() < 1e-6);
        let (q_small, dq) = orifice(cd, a, rho, 1.0, lam);
        assert!((q_small - dq).abs() < 1e-8 * dq, "linear near 0");
        assert_eq!(
            orifice(cd, a, rho, -3e5, lam).0,
            -orifice(cd, a, rho, 3e5, lam).0
        );
        // The derivative is the flow's.
        let (q1, d1) = orifice(cd, a, rho, 2e4, lam);
        let q2 = orifice(cd, a, rho, 2e4 + 1.0, lam).0;
        assert!(((q2 - q1) / d1 - 1.0).abs() < 1e-4);
    }

    #[test]
    fn the_rising_root_is_found_to_round_off_and_held_in_its_bracket() {
        let f = |p: f64| (p.powi(3) - 8.0, 3.0 * p * p);
        assert!((rising_root(f, 0.0, 10.0, 9.0) - 2.0).abs() < 1e-12);
        assert_eq!(rising_root(f, 3.0, 10.0, 5.0), 3.0);
        assert_eq!(rising_root(f, 0.0, 1.0, 0.5), 1.0);
    }
}
