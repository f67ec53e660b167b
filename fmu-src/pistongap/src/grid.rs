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
        if i + 1 == self.n_circ { 0 } else { i + 1 }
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
