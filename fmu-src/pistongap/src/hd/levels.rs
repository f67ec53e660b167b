//! The refined levels of a patch (physics.md §11, thesis §5.1.3 and (6.3)) and their
//! half-space deformation level by level (Fig. 5.5).
//!
//! A patch's box of standard cells is level 0. A cell of a level is refined (split into
//! 2 × 2 cells of the next) where the film's non-uniformity to a neighbour,
//! `U_h = (h_max - h_min) / (h_max + h_min)`, exceeds `hd_threshold` (0.3), up to
//! `hd_levels` levels (5); the new cells' film is the bilinear interpolation of the coarser
//! level's at their centres.
//!
//! The half-space is loaded level by level: level 0 with its cells' pressure, each finer
//! level only with the difference between its pressure and the coarser one's, on its own
//! (active) cells, so that no pressure is counted twice (Fig. 5.5).
//!
//! **Which coarser pressure.** The thesis takes the difference to the *bilinear
//! interpolation* of the coarser level. But the coarser level loaded the half-space with a
//! pressure *uniform on each of its cells*; the difference to that (the coarser cell's own
//! value, [`Difference::Cell`]) telescopes over the levels to the finest level's cell
//! pressures, and the deflection converges to the exact one as levels are added (test: the
//! Hertz contact's centre from 1.2 % off on the standard cells to 0.05 % at three levels).
//! The difference to the bilinear interpolation ([`Difference::Bilinear`], the thesis'
//! reading) leaves the difference between the bilinear and the uniform coarse field
//! unloaded: in the same test it converges to 3.5 % off. `Cell` is the one to use;
//! `Bilinear` is kept to show it.

use crate::hd::halfspace::{HalfSpace, love};

/// The thesis' refinement threshold of `U_h` and its most levels.
pub const THRESHOLD: f64 = 0.3;
pub const MAX_LEVELS: usize = 5;

/// One level of a patch: a uniform grid over the whole box, with the cells that exist at this
/// level (`active`) and the film there, m (row-major, `i + j nx`).
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    pub nx: usize,
    pub ny: usize,
    pub hx: f64,
    pub hy: f64,
    pub active: Vec<bool>,
    pub h: Vec<f64>,
}

impl Level {
    /// The centre of cell `(i, j)`, m from the box's corner.
    pub fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        ((i as f64 + 0.5) * self.hx, (j as f64 + 0.5) * self.hy)
    }

    /// Bilinear interpolation of this level's cell values `v` at `(x, y)` (m from the box's
    /// corner), held at the values of the edge cells beyond their centres.
    pub fn interpolate(&self, v: &[f64], x: f64, y: f64) -> f64 {
        let fx = (x / self.hx - 0.5).clamp(0.0, (self.nx - 1) as f64);
        let fy = (y / self.hy - 0.5).clamp(0.0, (self.ny - 1) as f64);
        let (i0, j0) = (fx.floor() as usize, fy.floor() as usize);
        let (i1, j1) = ((i0 + 1).min(self.nx - 1), (j0 + 1).min(self.ny - 1));
        let (wx, wy) = (fx - i0 as f64, fy - j0 as f64);
        let at = |i: usize, j: usize| v[i + j * self.nx];
        (1.0 - wy) * ((1.0 - wx) * at(i0, j0) + wx * at(i1, j0))
            + wy * ((1.0 - wx) * at(i0, j1) + wx * at(i1, j1))
    }

    /// Whether cell `k` and an active 4-neighbour differ in film by more than `threshold`.
    pub(crate) fn non_uniform(&self, k: usize, threshold: f64) -> bool {
        let (i, j) = (k % self.nx, k / self.nx);
        let mut neighbours = Vec::with_capacity(4);
        if i > 0 {
            neighbours.push(k - 1);
        }
        if i + 1 < self.nx {
            neighbours.push(k + 1);
        }
        if j > 0 {
            neighbours.push(k - self.nx);
        }
        if j + 1 < self.ny {
            neighbours.push(k + self.nx);
        }
        neighbours.into_iter().filter(|&m| self.active[m]).any(|m| {
            let (a, b) = (self.h[k], self.h[m]);
            (a - b).abs() / (a + b) > threshold
        })
    }
}

/// What a finer level's load is the difference to (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Difference {
    /// The coarser cell's own pressure: consistent with its uniform load.
    Cell,
    /// The bilinear interpolation of the coarser level's pressure (the thesis' Fig. 5.5).
    Bilinear,
}

/// The levels of a patch, coarsest (the standard cells) first.
#[derive(Debug, Clone, PartialEq)]
pub struct Hierarchy {
    pub levels: Vec<Level>,
}

impl Hierarchy {
    /// Refines the box of `nx × ny` standard cells of `hx × hy` with film `h` (m) where the
    /// film's non-uniformity exceeds `threshold`, up to `max_levels` levels beyond the
    /// standard one.
    pub fn refine(
        nx: usize,
        ny: usize,
        (hx, hy): (f64, f64),
        h: Vec<f64>,
        threshold: f64,
        max_levels: usize,
    ) -> Self {
        assert_eq!(h.len(), nx * ny, "one film per cell");
        let first = Level {
            nx,
            ny,
            hx,
            hy,
            active: vec![true; nx * ny],
            h,
        };
        let interpolate = |coarse: &Level, fine: &mut Level| {
            for k in (0..fine.nx * fine.ny).filter(|&k| fine.active[k]) {
                let (x, y) = fine.centre(k % fine.nx, k / fine.nx);
                fine.h[k] = coarse.interpolate(&coarse.h, x, y);
            }
        };
        let non_uniform = |level: &Level, k: usize| level.non_uniform(k, threshold);
        Self::grow(first, max_levels, non_uniform, interpolate)
    }

    /// The levels from `first`: each level's active cells for which `split(level, k)` holds
    /// split 2 × 2 into the next, whose film `fill(coarser, finer)` sets, up to `max_levels`
    /// levels beyond the first or until no cell splits.
    pub(crate) fn grow(
        first: Level,
        max_levels: usize,
        split: impl Fn(&Level, usize) -> bool,
        fill: impl Fn(&Level, &mut Level),
    ) -> Self {
        let mut levels = vec![first];
        while levels.len() <= max_levels {
            let coarse = levels.last().expect("the first level");
            let marked: Vec<bool> = (0..coarse.nx * coarse.ny)
                .map(|k| coarse.active[k] && split(coarse, k))
                .collect();
            if !marked.contains(&true) {
                break;
            }
            let mut fine = coarse.children(&marked);
            fill(coarse, &mut fine);
            levels.push(fine);
        }
        Self { levels }
    }

    /// A uniformly refined box: every cell of every level active down to `levels` levels,
    /// with no film.
    pub fn uniform(nx: usize, ny: usize, (hx, hy): (f64, f64), levels: usize) -> Self {
        let levels = (0..=levels)
            .map(|l| {
                let s = 1 << l;
                let n = nx * s * ny * s;
                Level {
                    nx: nx * s,
                    ny: ny * s,
                    hx: hx / s as f64,
                    hy: hy / s as f64,
                    active: vec![true; n],
                    h: vec![0.0; n],
                }
            })
            .collect();
        Self { levels }
    }

    /// The closing of the gap at `points` (m from the box's corner) by the pressures `p` of
    /// every level (`p[l]` on all cells of level `l`; inactive ones unused), loaded level by
    /// level: level 0 with its pressure, each finer level with the difference to the coarser
    /// one's (`difference`).
    pub fn deflection(
        &self,
        half_space: &HalfSpace,
        p: &[Vec<f64>],
        points: &[(f64, f64)],
        difference: Difference,
    ) -> Vec<f64> {
        assert_eq!(p.len(), self.levels.len(), "one pressure field per level");
        let mut w = vec![0.0; points.len()];
        for (l, level) in self.levels.iter().enumerate() {
            let (a, b) = (0.5 * level.hx, 0.5 * level.hy);
            for k in (0..level.nx * level.ny).filter(|&k| level.active[k]) {
                let (x1, y1) = level.centre(k % level.nx, k / level.nx);
                let load = if l == 0 {
                    p[0][k]
                } else {
                    let coarse = &self.levels[l - 1];
                    let (i, j) = (k % level.nx, k / level.nx);
                    p[l][k]
                        - match difference {
                            Difference::Cell => p[l - 1][i / 2 + (j / 2) * coarse.nx],
                            Difference::Bilinear => coarse.interpolate(&p[l - 1], x1, y1),
                        }
                };
                if load == 0.0 {
                    continue;
                }
                for (wi, &(x, y)) in w.iter_mut().zip(points) {
                    *wi += load * love(x - x1, y - y1, a, b);
                }
            }
        }
        w.iter_mut().for_each(|wi| *wi *= half_space.compliance);
        w
    }
}

impl Level {
    /// The next level: the `marked` cells split into 2 × 2 (their film zero).
    fn children(&self, marked: &[bool]) -> Level {
        let (nx, ny) = (2 * self.nx, 2 * self.ny);
        let active = (0..nx * ny)
            .map(|k| marked[(k % nx) / 2 + (k / nx / 2) * self.nx])
            .collect();
        Level {
            nx,
            ny,
            hx: 0.5 * self.hx,
            hy: 0.5 * self.hy,
            active,
            h: vec![0.0; nx * ny],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn cells_refine_where_the_film_is_not_uniform_and_stop_where_it_is() {
        // A film that drops from 2 µm to 0.1 µm across one cell edge of an 8 × 4 box.
        let (nx, ny) = (8, 4);
        let h: Vec<f64> = (0..nx * ny)
            .map(|k| if k % nx < 4 { 2e-6 } else { 0.1e-6 })
            .collect();
        let hier = Hierarchy::refine(nx, ny, (1e-4, 1e-4), h, THRESHOLD, MAX_LEVELS);
        let l1 = &hier.levels[1];
        // Only the two columns at the drop split.
        let split: Vec<usize> = (0..nx).filter(|&i| l1.active[2 * i]).collect();
        assert_eq!(split, vec![3, 4]);
        // Each level narrows in on the drop and is never coarser than it needs: the film
        // interpolated on a finer level is smoother, so the refinement ends within the limit.
        assert!(hier.levels.len() > 2 && hier.levels.len() <= MAX_LEVELS + 1);
        for w in hier.levels.windows(2) {
            let count = |l: &Level| l.active.iter().filter(|&&a| a).count();
            assert!(count(&w[1]) <= 4 * count(&w[0]));
        }
        // A uniform film refines nothing; a linear one is interpolated exactly.
        let flat = Hierarchy::refine(
            nx,
            ny,
            (1e-4, 1e-4),
            vec![1e-6; nx * ny],
            THRESHOLD,
            MAX_LEVELS,
        );
        assert_eq!(flat.levels.len(), 1);
        let lin: Vec<f64> = (0..nx * ny)
            .map(|k| 1e-6 * (1.0 + (k % nx) as f64))
            .collect();
        let hier = Hierarchy::refine(nx, ny, (1e-4, 1e-4), lin, 0.05, 1);
        let l1 = &hier.levels[1];
        for k in (0..l1.nx * l1.ny).filter(|&k| l1.active[k]) {
            let (x, _) = l1.centre(k % l1.nx, k / l1.nx);
            let exact = 1e-6 * (1.0 + (x / 1e-4 - 0.5).clamp(0.0, 7.0));
            assert!((l1.h[k] - exact).abs() < 1e-18, "{k}");
        }
    }

    #[test]
    fn level_by_level_loading_converges_to_the_hertz_deflection() {
        // Hertz pressure p0 sqrt(1 - r²/a²) on a box of 8 × 8 cells of a/2: the centre
        // moves by pi p0 a (1 - nu²) / (2 E) (exact); the levels' differences refine it.
        let (p0, a) = (1e9, 0.2e-3);
        let hs = HalfSpace::one_body(210e9, 0.3);
        let exact = PI * p0 * a * (1.0 - 0.09) / (2.0 * 210e9);
        let hertz = |x: f64, y: f64| {
            let r2 = (x - 2.0 * a).powi(2) + (y - 2.0 * a).powi(2);
            p0 * (1.0 - r2 / (a * a)).max(0.0).sqrt()
        };
        let errors = |difference: Difference| -> Vec<f64> {
            (0..=3)
                .map(|levels| {
                    let hier = Hierarchy::uniform(8, 8, (0.5 * a, 0.5 * a), levels);
                    let p: Vec<Vec<f64>> = hier
                        .levels
                        .iter()
                        .map(|l| {
                            (0..l.nx * l.ny)
                                .map(|k| {
                                    let (x, y) = l.centre(k % l.nx, k / l.nx);
                                    hertz(x, y)
                                })
                                .collect()
                        })
                        .collect();
                    let w = hier.deflection(&hs, &p, &[(2.0 * a, 2.0 * a)], difference)[0];
                    w / exact - 1.0
                })
                .collect()
        };
        let (cell, bilinear) = (errors(Difference::Cell), errors(Difference::Bilinear));
        eprintln!("Hertz centre deflection by levels 0..3: cell {cell:?}, bilinear {bilinear:?}");
        // The cell differences telescope to the finest cells' pressure: converging.
        assert!(
            cell[3].abs() < 2e-3 && cell[3].abs() < 0.25 * cell[0].abs(),
            "{cell:?}"
        );
        for w in cell.windows(2) {
            assert!(w[1].abs() < w[0].abs(), "{cell:?}");
        }
        // The bilinear differences converge too, but away from the exact deflection.
        assert!(
            (bilinear[3] - bilinear[2]).abs() < 2e-3 && bilinear[3].abs() > 0.02,
            "{bilinear:?}"
        );
    }
}
