//! Film thickness (physics.md §3) and the position of the piston axis.
//!
//! The piston is rigid here: `h = (R_Z - R_K) - ex(y) cos(phi_K) - ey(y) sin(phi_K)`, with the
//! axis eccentricity interpolated linearly between the gap ends. Eccentricities are defined
//! at points fixed to the bore (the choice physics.md §4 offers), so the rigid film changes at
//! a grid point only through the axis velocity `de/dt`: spin and stroke of a perfect cylinder
//! leave it unchanged and there is no translational squeeze of the rigid film.
//! Deformations enter through [`Film::add_cell_field`] and features fixed to the piston through
//! [`Film::moving`]; surface profiles (physics.md §8, [`crate::film::profile`]) of the bore
//! are added to the film and those of the piston are also its moving part.

use crate::Vec4;
use crate::grid::{Field, GapGrid};
use serde::{Deserialize, Serialize};

/// The piston axis as a straight line in the bore frame: its eccentricity (x_K, y_K) at two
/// fixed bore positions `zeta_a > zeta_b` (m from the block top face).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PistonAxis {
    pub zeta_a: f64,
    pub zeta_b: f64,
    /// `[ex(zeta_a), ey(zeta_a), ex(zeta_b), ey(zeta_b)]`, m.
    pub e: [f64; 4],
}

impl PistonAxis {
    /// Whether every number of the axis is finite (and its two points distinct).
    pub fn is_finite(&self) -> bool {
        self.zeta_a.is_finite()
            && self.zeta_b.is_finite()
            && self.zeta_a != self.zeta_b
            && self.e.iter().all(|v| v.is_finite())
    }

    pub fn centred(zeta_a: f64, zeta_b: f64) -> Self {
        Self {
            zeta_a,
            zeta_b,
            e: [0.0; 4],
        }
    }

    /// Eccentricity `(ex, ey)` of the axis at bore position `zeta`, m.
    pub fn at(&self, zeta: f64) -> (f64, f64) {
        let s = (self.zeta_a - zeta) / (self.zeta_a - self.zeta_b);
        (
            self.e[0] + s * (self.e[2] - self.e[0]),
            self.e[1] + s * (self.e[3] - self.e[1]),
        )
    }

    /// The 4-vector of eccentricities at the gap ends `zeta_dc > zeta_case`.
    pub fn at_ends(&self, zeta_dc: f64, zeta_case: f64) -> Vec4 {
        let (x1, y1) = self.at(zeta_dc);
        let (x3, y3) = self.at(zeta_case);
        Vec4::new(x1, y1, x3, y3)
    }

    /// Moves the axis by the velocities `e_dot` given at the gap ends (held fixed in the bore)
    /// over `dt`: explicit Euler (thesis §2.1.4).
    pub fn advance(&mut self, zeta_dc: f64, zeta_case: f64, e_dot: &Vec4, dt: f64) {
        let ends = self.at_ends(zeta_dc, zeta_case) + e_dot * dt;
        let line = |za: f64| {
            let s = (zeta_dc - za) / (zeta_dc - zeta_case);
            [
                ends[0] + s * (ends[2] - ends[0]),
                ends[1] + s * (ends[3] - ends[1]),
            ]
        };
        let (a, b) = (line(self.zeta_a), line(self.zeta_b));
        self.e = [a[0], a[1], b[0], b[1]];
    }
}

/// The rigid film of a piston with radial clearance `c` and axis eccentricities `e` at the
/// gap ends (`[ex_dc, ey_dc, ex_case, ey_case]`), at the share `s` of the gap from its DC end
/// and the angle of `(sin, cos)`, m.
#[inline]
pub fn rigid_thickness(c: f64, e: &Vec4, s: f64, (sin, cos): (f64, f64)) -> f64 {
    let ex = e[0] + s * (e[2] - e[0]);
    let ey = e[1] + s * (e[3] - e[1]);
    c - ex * cos - ey * sin
}

/// Film thickness at cell centres and faces of a grid, m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Film {
    /// At cell centres (may fall below `h_min` or even below 0: penetration).
    pub h: Field,
    /// At the east face of each cell.
    pub h_east: Vec<f64>,
    /// At the axial faces: row `j` is the face below cell row `j`; `n_axial + 1` rows.
    pub h_north: Vec<f64>,
    /// `h_K`, the part of `h` fixed to the piston's material (surface profile and thermal
    /// deformation of the piston, physics.md §3), sampled like `h`; it slides past the grid
    /// with the piston surface (translational squeeze). `None`: nothing moves with the piston
    /// (the rigid film is defined at points fixed to the bore).
    pub moving: Option<Box<Film>>,
    /// Rate of elastic deformation of both bodies per cell, m/s (the EHD squeeze); `None`
    /// without a deformation model.
    pub rate: Option<Vec<f64>>,
}

impl Film {
    /// Film of a function `h(theta, y)` sampled at centres and faces.
    pub fn from_fn(grid: &GapGrid, h: impl Fn(f64, f64) -> f64) -> Self {
        Self::from_columns(grid, |theta| theta, |&theta, y| h(theta, y))
    }

    /// Film of `h(column(theta), y)`: `column` is evaluated once per circumferential
    /// position (at the centres and the east faces), for films whose angular part is
    /// costly (the rigid film's sine and cosine) and the same along the axis.
    pub fn from_columns<C>(
        grid: &GapGrid,
        column: impl Fn(f64) -> C,
        h: impl Fn(&C, f64) -> f64,
    ) -> Self {
        let (nx, ny) = (grid.n_circ, grid.n_axial);
        let half = 0.5 * grid.dtheta();
        let centres: Vec<C> = (0..nx).map(|i| column(grid.theta(i))).collect();
        let easts: Vec<C> = (0..nx).map(|i| column(grid.theta(i) + half)).collect();
        let mut centre = Field::filled(grid, 0.0);
        let mut h_east = vec![0.0; nx * ny];
        let mut h_north = vec![0.0; nx * (ny + 1)];
        for j in 0..ny {
            let y = grid.y(j);
            for i in 0..nx {
                let k = grid.index(i, j);
                centre.values[k] = h(&centres[i], y);
                h_east[k] = h(&easts[i], y);
            }
        }
        for j in 0..=ny {
            let y = grid.y_face(j);
            for i in 0..nx {
                h_north[j * nx + i] = h(&centres[i], y);
            }
        }
        Self {
            h: centre,
            h_east,
            h_north,
            moving: None,
            rate: None,
        }
    }

    /// Adds a field given at cell centres (a deformation, m) to the film: at the faces, the
    /// mean of the two cells (the adjacent cell's value at the ends).
    pub fn add_cell_field(&mut self, grid: &GapGrid, d: &[f64]) {
        let (nx, ny) = (grid.n_circ, grid.n_axial);
        for j in 0..ny {
            for i in 0..nx {
                let k = grid.index(i, j);
                self.h.values[k] += d[k];
                self.h_east[k] += 0.5 * (d[k] + d[grid.index(grid.east(i), j)]);
            }
        }
        for j in 0..=ny {
            for i in 0..nx {
                self.h_north[j * nx + i] += if j == 0 {
                    d[grid.index(i, 0)]
                } else if j == ny {
                    d[grid.index(i, ny - 1)]
                } else {
                    0.5 * (d[grid.index(i, j - 1)] + d[grid.index(i, j)])
                };
            }
        }
    }

    /// Adds another film field (at centres and faces), e.g. a surface profile sampled on the
    /// same grid.
    pub fn add(&mut self, other: &Film) {
        let pairs = [
            (&mut self.h.values, &other.h.values),
            (&mut self.h_east, &other.h_east),
            (&mut self.h_north, &other.h_north),
        ];
        for (a, b) in pairs {
            a.iter_mut().zip(b.iter()).for_each(|(x, y)| *x += y);
        }
    }

    /// Rigid film of a piston with radial clearance `c` and axis eccentricities `e` at the
    /// gap ends (`[ex_dc, ey_dc, ex_case, ey_case]`).
    pub fn rigid(grid: &GapGrid, c: f64, e: &Vec4) -> Self {
        let l = grid.length;
        Self::from_columns(
            grid,
            |theta| theta.sin_cos(),
            |&trig, y| rigid_thickness(c, e, y / l, trig),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advancing_a_fixed_line_keeps_it_fixed_whatever_the_gap_ends() {
        let mut axis = PistonAxis {
            zeta_a: 34.6e-3,
            zeta_b: 0.5e-3,
            e: [1e-6, -2e-6, 3e-6, 0.5e-6],
        };
        let before = axis;
        axis.advance(34.6e-3, 7.0e-3, &Vec4::zeros(), 1e-5);
        for k in 0..4 {
            assert!((axis.e[k] - before.e[k]).abs() < 1e-18);
        }
        // A velocity at the DC end only rotates the axis about the case end.
        axis.advance(34.6e-3, 7.0e-3, &Vec4::new(1e-3, 0.0, 0.0, 0.0), 1e-3);
        let (x_case, _) = axis.at(7.0e-3);
        let (x_dc, _) = axis.at(34.6e-3);
        assert!((x_case - before.at(7.0e-3).0).abs() < 1e-15);
        assert!((x_dc - before.at(34.6e-3).0 - 1e-6).abs() < 1e-15);
    }
}
