//! Film-collapse prevention: the correction (contact) stress (physics.md §10, thesis 2.2–2.5).
//!
//! `sigma = C (h_min - h)` where `h <= h_min`, `C = 2 E' / R_K`. The *linear* method is
//! used: the stress is evaluated at the end-of-step film `h + dt dh/dt`, which depends on the
//! unknown axis velocities, so it enters the force balance implicitly and stops a thin film
//! from closing. Of the thesis' three methods only this one is implemented (the velocity
//! correction and the iterative method are not).

use crate::Vec4;
use crate::film::Film;
use crate::grid::GapGrid;

/// The correction-stress law of one piston–bore pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    /// Minimum film (roughness), m.
    pub h_min: f64,
    /// Stiffness `C = 2 E'/R_K`, Pa/m.
    pub stiffness: f64,
}

impl ContactLaw {
    pub fn new(h_min: f64, e_equivalent: f64, r_k: f64) -> Self {
        Self {
            h_min,
            stiffness: 2.0 * e_equivalent / r_k,
        }
    }

    /// The correction stress at a film `h`, Pa (0 where `h >= h_min`).
    pub fn stress(&self, h: f64) -> f64 {
        if h < self.h_min {
            self.stiffness * (self.h_min - h)
        } else {
            0.0
        }
    }

    /// Correction force 4-vector for the film `h + dt dh/dt`, with `dh/dt` the rigid squeeze
    /// of axis velocities `e_dot`. Also returns the number of cells in contact.
    pub fn force(&self, grid: &GapGrid, film: &Film, e_dot: &Vec4, dt: f64) -> (Vec4, usize) {
        let area = grid.cell_area();
        let trig = grid.column_trig();
        let mut f = Vec4::zeros();
        let mut cells = 0;
        for j in 0..grid.n_axial {
            for (i, &column) in trig.iter().enumerate() {
                let w = grid.weights(column, j);
                let dhdt = -(0..4).map(|q| e_dot[q] * w[q]).sum::<f64>();
                let h = film.h.values[grid.index(i, j)] + dt * dhdt;
                if h < self.h_min {
                    let sigma = self.stiffness * (self.h_min - h);
                    cells += 1;
                    for q in 0..4 {
                        f[q] -= sigma * w[q] * area;
                    }
                }
            }
        }
        (f, cells)
    }
}
