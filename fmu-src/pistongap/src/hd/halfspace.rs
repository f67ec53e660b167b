//! The elastic half-space under uniform pressure on rectangles (Love 1929; the form Hamrock
//! and Dowson use), the deformation of the HD model's refined levels (physics.md §11, thesis
//! (5.1)–(5.2)).
//!
//! A pressure `p` on the rectangle `|x1| <= a, |y1| <= b` of the surface of an elastic
//! half-space (Young's modulus `E`, Poisson's ratio `nu`) moves the surface at `(x, y)` by
//!
//! ```text
//! w = (1 - nu²) / (pi E) p F(x, y),   F = ∫∫ dx1 dy1 / sqrt((x - x1)² + (y - y1)²)
//! ```
//!
//! (Boussinesq's point load integrated; [`love`] is `F` in closed form). Two surfaces pressed
//! by the same pressure (the piston and the bore) close the gap by the sum of both bodies'
//! deflections: the compliance is `(1 - nu_K²)/(pi E_K) + (1 - nu_Z²)/(pi E_Z)`, that is
//! `1 / (pi E')` with `E'` of the thesis' (2.4).
//!
//! **The factor of (5.1).** The thesis writes `w = 2 P / pi ∫∫ 1/r` with `P = dp / E'` and
//! `E'` of its (2.4), `1 / ((1 - nu_K²)/E_K + (1 - nu_Z²)/E_Z)`: twice the deflection above.
//! Hamrock and Dowson's `2 / (pi E')` holds with their `E' = 2 / (...)`, twice (2.4)'s; the
//! thesis took their formula with its own `E'`. [`HalfSpace`] uses the exact compliance; the
//! tests hold it against Love's closed form for each body and for both.

use std::f64::consts::PI;

/// Love's integral `F(x, y) = ∫∫ dx1 dy1 / r` over the rectangle `|x1| <= a, |y1| <= b`, m:
/// the closed form of validation.md. Finite everywhere (the singularity at `r = 0` is
/// integrable); at the centre of a square of side `s`, `1.12220 pi s`.
pub fn love(x: f64, y: f64, a: f64, b: f64) -> f64 {
    // ∫∫ 1/r over the quadrant [0, u] × [0, v] from its corner: u asinh(v/u) + v asinh(u/v),
    // a corner term of signed extents; the rectangle is the signed sum of four.
    fn corner(u: f64, v: f64) -> f64 {
        let (au, av) = (u.abs(), v.abs());
        if au == 0.0 || av == 0.0 {
            return 0.0;
        }
        let r = (u * u + v * v).sqrt();
        let value = au * ((av + r) / au).ln() + av * ((au + r) / av).ln();
        value * u.signum() * v.signum()
    }
    corner(x + a, y + b) - corner(x - a, y + b) - corner(x + a, y - b) + corner(x - a, y - b)
}

/// Both surfaces of the gap as elastic half-spaces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSpace {
    /// The closing of the gap per pressure and per unit of Love's `F`, m/(Pa m):
    /// `sum (1 - nu²) / (pi E)` over the bodies.
    pub compliance: f64,
}

impl HalfSpace {
    /// The piston (`E_K`, `nu_K`) and the bore (`E_Z`, `nu_Z`).
    pub fn two_bodies(e_k: f64, nu_k: f64, e_z: f64, nu_z: f64) -> Self {
        Self {
            compliance: ((1.0 - nu_k * nu_k) / e_k + (1.0 - nu_z * nu_z) / e_z) / PI,
        }
    }

    /// One body alone (the other rigid).
    pub fn one_body(e: f64, nu: f64) -> Self {
        Self {
            compliance: (1.0 - nu * nu) / (PI * e),
        }
    }

    /// The closing of the gap at `(x, y)` by pressures `p` on rectangles centred at
    /// `(x1, y1)` of half-sides `(a, b)`: `(x1, y1, a, b, p)` each, superposed.
    pub fn deflection(&self, at: (f64, f64), loads: &[(f64, f64, f64, f64, f64)]) -> f64 {
        self.compliance
            * loads
                .iter()
                .map(|&(x1, y1, a, b, p)| p * love(at.0 - x1, at.1 - y1, a, b))
                .sum::<f64>()
    }
}

/// The half-space's response on a uniform grid of `nx × ny` cells of `hx × hy`: the
/// deflection at each cell's centre of a pressure uniform on each cell. It depends on the
/// offset between cells only, so it is kept as one kernel of `(2 nx - 1) × (2 ny - 1)`
/// values (the refined levels of a patch are such grids).
#[derive(Debug, Clone, PartialEq)]
pub struct CellKernel {
    nx: usize,
    ny: usize,
    compliance: f64,
    /// `F` of a cell at offset `(di, dj)`, at `(di + nx - 1) + (dj + ny - 1) (2 nx - 1)`.
    kernel: Vec<f64>,
}

impl CellKernel {
    pub fn new(half_space: &HalfSpace, nx: usize, ny: usize, hx: f64, hy: f64) -> Self {
        let (wx, wy) = (2 * nx - 1, 2 * ny - 1);
        let mut kernel = vec![0.0; wx * wy];
        for dj in 0..wy {
            for di in 0..wx {
                let x = (di as f64 - (nx - 1) as f64) * hx;
                let y = (dj as f64 - (ny - 1) as f64) * hy;
                kernel[di + dj * wx] = love(x, y, 0.5 * hx, 0.5 * hy);
            }
        }
        Self {
            nx,
            ny,
            compliance: half_space.compliance,
            kernel,
        }
    }

    /// The deflection at cell `at` per unit pressure on cell `loaded` (`(i, j)` each), m/Pa:
    /// the influence coefficient `dw_at / dp_loaded`.
    pub fn coefficient(&self, at: (usize, usize), loaded: (usize, usize)) -> f64 {
        let di = at.0 + self.nx - 1 - loaded.0;
        let dj = at.1 + self.ny - 1 - loaded.1;
        self.compliance * self.kernel[di + dj * (2 * self.nx - 1)]
    }

    /// The deflection at every cell of cell pressures `p` (row-major, `i + j nx`), m.
    pub fn apply(&self, p: &[f64]) -> Vec<f64> {
        let (nx, ny) = (self.nx, self.ny);
        assert_eq!(p.len(), nx * ny, "one pressure per cell");
        let wx = 2 * nx - 1;
        let mut w = vec![0.0; nx * ny];
        for j in 0..ny {
            for i in 0..nx {
                let mut sum = 0.0;
                for (l, &pl) in p.iter().enumerate() {
                    if pl == 0.0 {
                        continue;
                    }
                    let (il, jl) = (l % nx, l / nx);
                    let di = i + nx - 1 - il;
                    let dj = j + ny - 1 - jl;
                    sum += self.kernel[di + dj * wx] * pl;
                }
                w[i + j * nx] = self.compliance * sum;
            }
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn love_gives_the_closed_form_values_of_a_square() {
        // validation.md: centre 1.12220 (1 - nu²) p s / E, the corner exactly half.
        let s = 1e-3;
        let centre = love(0.0, 0.0, 0.5 * s, 0.5 * s) / (PI * s);
        assert!((centre - 1.12220).abs() < 5e-6, "{centre}");
        let corner = love(0.5 * s, 0.5 * s, 0.5 * s, 0.5 * s) / (PI * s);
        assert!((corner / centre - 0.5).abs() < 1e-12);
        // Steel, 10 MPa on 1 mm × 1 mm: 0.04863 µm at the centre.
        let w = HalfSpace::one_body(210e9, 0.3)
            .deflection((0.0, 0.0), &[(0.0, 0.0, 0.5 * s, 0.5 * s, 10e6)]);
        assert!((w * 1e6 - 0.04863).abs() < 5e-6, "{} um", w * 1e6);
    }

    #[test]
    fn love_is_the_integral_of_one_over_r() {
        // Far away the rectangle is a point load: F -> area / distance.
        let (a, b) = (1e-3, 0.4e-3);
        let d = 0.5;
        let far = love(d, 0.0, a, b) * d / (4.0 * a * b);
        assert!((far - 1.0).abs() < 1e-5, "{far}");
        // At an off-centre point inside, against a fine midpoint rule away from the point
        // plus the closed form on the small square around it (the singular part).
        let (x, y) = (0.3e-3, -0.1e-3);
        let n = 800;
        let (hx, hy) = (2.0 * a / n as f64, 2.0 * b / n as f64);
        let mut sum = 0.0;
        for j in 0..n {
            for i in 0..n {
                let x1 = -a + (i as f64 + 0.5) * hx;
                let y1 = -b + (j as f64 + 0.5) * hy;
                let (dx, dy) = (x - x1, y - y1);
                sum += hx * hy / (dx * dx + dy * dy).sqrt();
            }
        }
        let exact = love(x, y, a, b);
        assert!((sum / exact - 1.0).abs() < 1e-3, "{sum} vs {exact}");
    }

    #[test]
    fn cells_superpose_to_the_rectangle_they_tile_and_two_bodies_add() {
        let hs = HalfSpace::two_bodies(210e9, 0.27, 130e9, 0.32);
        let (nx, ny, hx, hy) = (6, 4, 0.2e-3, 0.3e-3);
        let kernel = CellKernel::new(&hs, nx, ny, hx, hy);
        let w = kernel.apply(&vec![50e6; nx * ny]);
        // The whole tile, centred between cells: each cell centre against Love's rectangle.
        let (a, b) = (0.5 * nx as f64 * hx, 0.5 * ny as f64 * hy);
        for j in 0..ny {
            for i in 0..nx {
                let x = (i as f64 + 0.5) * hx - a;
                let y = (j as f64 + 0.5) * hy - b;
                let exact = hs.deflection((x, y), &[(0.0, 0.0, a, b, 50e6)]);
                assert!((w[i + j * nx] / exact - 1.0).abs() < 1e-12, "{i} {j}");
            }
        }
        // Two patches of different pressure superpose; the closing of the gap is the sum
        // of each body's own Boussinesq deflection — half the thesis' (5.1) with (2.4)'s E'.
        let loads = [(0.0, 0.0, a, b, 50e6), (3e-3, 1e-3, 0.1e-3, 0.2e-3, 200e6)];
        let at = (1e-3, 0.5e-3);
        let both = hs.deflection(at, &loads);
        let piston = HalfSpace::one_body(210e9, 0.27).deflection(at, &loads);
        let bore = HalfSpace::one_body(130e9, 0.32).deflection(at, &loads);
        assert!((both / (piston + bore) - 1.0).abs() < 1e-12);
        let e_prime = 1.0 / ((1.0 - 0.27f64.powi(2)) / 210e9 + (1.0 - 0.32f64.powi(2)) / 130e9);
        let thesis: f64 = loads
            .iter()
            .map(|&(x1, y1, a, b, p)| 2.0 * p / e_prime / PI * love(at.0 - x1, at.1 - y1, a, b))
            .sum();
        assert!((thesis / both - 2.0).abs() < 1e-12);
    }
}
