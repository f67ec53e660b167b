//! The fluid grid: the gap unwrapped into a rectangle (physics.md §1, §4).
//!
//! `x` is the circumferential arc `R_K * phi_K` (periodic, `phi_K` measured from the piston's
//! radial axis `x_K`), `y` the axial position from the DC end (`y = 0`) to the case end
//! (`y = length`). The grid is attached to the bore; its number of cells is fixed while its
//! length follows the current overlap of piston and bushing. Cell `(i, j)` has circumferential
//! index `i` and axial index `j`; values live at cell centres.

use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GapGrid {
    /// Cells around the circumference.
    pub n_circ: usize,
    /// Cells along the axis.
    pub n_axial: usize,
    /// Radius of the unwrapped surface, m (the piston radius).
    pub radius: f64,
    /// Axial length of the gap, m.
    pub length: f64,
}

impl GapGrid {
    pub fn new(n_circ: usize, n_axial: usize, radius: f64, length: f64) -> Self {
        assert!(
            n_circ >= 4 && n_axial >= 2,
            "grid too small: {n_circ} x {n_axial}"
        );
        Self {
            n_circ,
            n_axial,
            radius,
            length,
        }
    }

    pub fn len(&self) -> usize {
        self.n_circ * self.n_axial
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Angular width of a cell, rad.
    pub fn dtheta(&self) -> f64 {
        TAU / self.n_circ as f64
    }

    /// Circumferential width of a cell, m.
    pub fn dx(&self) -> f64 {
        self.radius * self.dtheta()
    }

    /// Axial height of a cell, m.
    pub fn dy(&self) -> f64 {
        self.length / self.n_axial as f64
    }

    /// Area of a cell, m².
    pub fn cell_area(&self) -> f64 {
        self.dx() * self.dy()
    }

    /// Angle of the centre of column `i`, rad.
    pub fn theta(&self, i: usize) -> f64 {
        (i as f64 + 0.5) * self.dtheta()
    }

    /// Axial position of the centre of row `j`, m.
    pub fn y(&self, j: usize) -> f64 {
        (j as f64 + 0.5) * self.dy()
    }

    /// Axial position of the face below row `j` (`j = n_axial` is the case end), m.
    pub fn y_face(&self, j: usize) -> f64 {
        j as f64 * self.dy()
    }

    #[inline]
    pub fn index(&self, i: usize, j: usize) -> usize {
        j * self.n_circ + i
    }

    /// Circumferential neighbour to the east (increasing angle), periodic.
    #[inline]
    pub fn east(&self, i: usize) -> usize {
        self.topology().east_column(i)
    }

    /// Circumferential neighbour to the west, periodic.
    #[inline]
    pub fn west(&self, i: usize) -> usize {
        self.topology().west_column(i)
    }

    /// The cells' neighbourhood, without the geometry.
    #[inline]
    pub fn topology(&self) -> Topology {
        Topology::new(self.n_circ, self.n_axial)
    }

    /// Weights that reduce a radial surface load at row `j` to the four generalised
    /// coordinates (physics.md §2): `(1 - y/l) cos, (1 - y/l) sin, (y/l) cos, (y/l) sin`.
    pub fn reduction_weights(&self, i: usize, j: usize) -> [f64; 4] {
        self.weights(self.theta(i).sin_cos(), j)
    }

    /// `(sin, cos)` of every column's centre angle, for loops that need many weights.
    pub fn column_trig(&self) -> Vec<(f64, f64)> {
        (0..self.n_circ).map(|i| self.theta(i).sin_cos()).collect()
    }

    /// [`Self::reduction_weights`] from a column's `(sin, cos)`.
    #[inline]
    pub fn weights(&self, (sin, cos): (f64, f64), j: usize) -> [f64; 4] {
        let s = self.y(j) / self.length;
        [(1.0 - s) * cos, (1.0 - s) * sin, s * cos, s * sin]
    }
}

/// A scalar field at the cell centres of a [`GapGrid`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Field {
    pub n_circ: usize,
    pub values: Vec<f64>,
}

impl Field {
    pub fn filled(grid: &GapGrid, value: f64) -> Self {
        Self {
            n_circ: grid.n_circ,
            values: vec![value; grid.len()],
        }
    }

    #[inline]
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.values[j * self.n_circ + i]
    }

    pub fn max(&self) -> f64 {
        self.values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }

    pub fn min(&self) -> f64 {
        self.values.iter().copied().fold(f64::INFINITY, f64::min)
    }
}

/// Who neighbours whom on an `nx × ny` cell grid that is periodic around (`i`) and bounded
/// along the axis (`j`), cells numbered `k = j * nx + i`: the one place the periodic wrap is
/// written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topology {
    pub nx: usize,
    pub ny: usize,
}

impl Topology {
    /// Most iterations of a cavitation active-set search on this grid: the free boundary can
    /// move by about a cell per iteration where the cells are long and thin (an 8 × 4096 grid
    /// needs thousands), so twice the longer side, and at least 200.
    pub fn active_set_iterations(&self) -> usize {
        (2 * self.nx.max(self.ny)).max(200)
    }

    #[inline]
    pub fn new(nx: usize, ny: usize) -> Self {
        Self { nx, ny }
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `(i, j)` of cell `k`.
    #[inline]
    pub fn coords(&self, k: usize) -> (usize, usize) {
        (k % self.nx, k / self.nx)
    }

    /// Column east of column `i` (periodic).
    #[inline]
    pub fn east_column(&self, i: usize) -> usize {
        if i + 1 == self.nx { 0 } else { i + 1 }
    }

    /// Column west of column `i` (periodic).
    #[inline]
    pub fn west_column(&self, i: usize) -> usize {
        if i == 0 { self.nx - 1 } else { i - 1 }
    }

    /// Column `i` for any integer `i`, wrapped into the grid (periodic).
    #[inline]
    pub fn wrap_column(&self, i: isize) -> usize {
        i.rem_euclid(self.nx as isize) as usize
    }

    /// Cell east of cell `k` (periodic).
    #[inline]
    pub fn east(&self, k: usize) -> usize {
        if k % self.nx + 1 == self.nx {
            k + 1 - self.nx
        } else {
            k + 1
        }
    }

    /// Cell west of cell `k` (periodic).
    #[inline]
    pub fn west(&self, k: usize) -> usize {
        if k.is_multiple_of(self.nx) {
            k + self.nx - 1
        } else {
            k - 1
        }
    }

    /// Cell towards the case end (`None` in the last row).
    #[inline]
    pub fn north(&self, k: usize) -> Option<usize> {
        (k + self.nx < self.len()).then_some(k + self.nx)
    }

    /// Cell towards the DC end (`None` in the first row).
    #[inline]
    pub fn south(&self, k: usize) -> Option<usize> {
        k.checked_sub(self.nx)
    }

    /// Row `j` clamped to the grid (for stencils that repeat the end rows beyond the ends).
    #[inline]
    pub fn clamp_row(&self, j: isize) -> usize {
        j.clamp(0, self.ny as isize - 1) as usize
    }
}
