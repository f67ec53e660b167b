//! A patch's film on its adaptive composite grid (physics.md §11, thesis §5.1.3, 6.3): the
//! leaves of the refined levels — each standard cell of the patch's box split 2 × 2 where the
//! film's non-uniformity `U_h` to a neighbour exceeds the threshold, level by level — solved
//! as one problem.
//!
//! The finite volumes are those of the uniform solve ([`crate::hd::solve`]) on cells of
//! several sizes: every face between two leaves (of the same level, or a finer leaf's side on
//! a coarser one) carries the two-point flux `g (p_a - p_b)` with
//! `g = L / (d_a / c_a + d_b / c_b)` (`c = rho h³ / (12 mu)`, `d` the half-widths across the
//! face, `L` the finer side's length: the harmonic conductance of the uniform grid where the
//! sizes agree) and the central Couette flux `u rho h L`; the box's border faces see the
//! standard pressure half a leaf away. Where a finer leaf meets a coarser one the two centres
//! are not on one normal to the face: the flux is then first order there (no 2 : 1 grading
//! is imposed; `U_h` refines the film's steep parts together).
//!
//! The half-space loads each leaf's rectangle with its own pressure difference to the
//! standard one: the level-by-level loading of [`crate::hd::levels`] with the coarser cell's
//! own pressure ([`crate::hd::levels::Difference::Cell`]) telescopes to exactly this. Its
//! coefficients are a dense leaf-to-leaf matrix (Love's rectangle), and the pressure and the
//! deformation are solved together by Newton's method as on the uniform grid, up to
//! [`COUPLED_CELLS`] leaves. The adaptive grid is what lets 4 and 5 levels stay within that:
//! only the film's steep parts are refined.

use std::cell::RefCell;

use nalgebra::{DMatrix, DVector};

use crate::fluid::Fluid;
use crate::hd::halfspace::{HalfSpace, love};
use crate::hd::levels::{Hierarchy, Level};
use crate::hd::solve::{
    COUPLED_CELLS, CellFields, KeptJacobian, PatchFilm, RefinedFilm, cell_state,
    newton_on_the_floor, newton_step_by_differences,
};

/// Most Newton solves of one compliance continuation ([`CompositeProblem::continuation`]).
const CONTINUATION_SOLVES: usize = 10;

/// A leaf of the composite grid: its level, centre and size, m (from the box's corner).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leaf {
    pub level: usize,
    pub x: f64,
    pub y: f64,
    pub hx: f64,
    pub hy: f64,
}

impl Leaf {
    pub fn area(&self) -> f64 {
        self.hx * self.hy
    }
}

/// A face of the composite grid, from leaf `a` to leaf `b` (or to the box's border) along
/// `x` or `y`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Face {
    a: usize,
    /// The leaf beyond, or the border point's index.
    b: Beyond,
    /// The face's normal is along `x` (else `y`), pointing from `a` in `sign` (±1).
    along_x: bool,
    sign: f64,
    length: f64,
    /// Half-widths of `a` and `b` across the face (the border is half of `a` away).
    d_a: f64,
    d_b: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Beyond {
    Leaf(usize),
    Border(usize),
}

/// The composite grid of a patch's box.
#[derive(Debug, Clone, PartialEq)]
pub struct Composite {
    pub leaves: Vec<Leaf>,
    /// The film at each leaf's centre, m.
    pub film: Vec<f64>,
    faces: Vec<Face>,
    /// Each leaf's faces.
    faces_of: Vec<Vec<usize>>,
    /// Where each border face meets the border, m from the box's corner.
    pub border: Vec<(f64, f64)>,
    /// Levels beyond the standard one that have leaves.
    pub depth: usize,
}

impl Composite {
    /// The box of `nx × ny` standard cells of `hx × hy`, refined where the film `film(x, y)`
    /// (m, from the box's corner) is non-uniform by more than `threshold`, up to `max_levels`
    /// levels beyond the standard one; each new cell's film sampled at its centre.
    pub fn refine(
        nx: usize,
        ny: usize,
        (hx, hy): (f64, f64),
        film: impl Fn(f64, f64) -> f64,
        threshold: f64,
        max_levels: usize,
    ) -> Self {
        Self::build(nx, ny, (hx, hy), film, max_levels, |level, k| {
            level.non_uniform(k, threshold)
        })
    }

    /// Every cell split down to `levels` levels (the uniform grid, as a composite one).
    pub fn uniform(
        nx: usize,
        ny: usize,
        (hx, hy): (f64, f64),
        film: impl Fn(f64, f64) -> f64,
        levels: usize,
    ) -> Self {
        Self::build(nx, ny, (hx, hy), film, levels, |_, _| true)
    }

    fn build(
        nx: usize,
        ny: usize,
        (hx, hy): (f64, f64),
        film: impl Fn(f64, f64) -> f64,
        max_levels: usize,
        split: impl Fn(&Level, usize) -> bool,
    ) -> Self {
        let sample = |level: &mut Level| {
            for k in 0..level.nx * level.ny {
                if level.active[k] {
                    let (x, y) = level.centre(k % level.nx, k / level.nx);
                    level.h[k] = film(x, y);
                }
            }
        };
        let mut first = Level {
            nx,
            ny,
            hx,
            hy,
            active: vec![true; nx * ny],
            h: vec![0.0; nx * ny],
        };
        sample(&mut first);
        let hierarchy = Hierarchy::grow(first, max_levels, split, |_, fine| sample(fine));
        Self::from_levels(&hierarchy.levels)
    }

    /// The leaves of `levels` (active cells not split further) and their faces.
    fn from_levels(levels: &[Level]) -> Self {
        let split = |l: usize, k: usize| {
            let Some(fine) = levels.get(l + 1) else {
                return false;
            };
            let nx = levels[l].nx;
            let (i, j) = (k % nx, k / nx);
            fine.active[2 * i + 2 * j * fine.nx]
        };
        let mut leaf_of: Vec<Vec<Option<usize>>> = Vec::with_capacity(levels.len());
        let (mut leaves, mut film, mut cells) = (Vec::new(), Vec::new(), Vec::new());
        for (l, level) in levels.iter().enumerate() {
            let ids = (0..level.nx * level.ny)
                .map(|k| {
                    (level.active[k] && !split(l, k)).then(|| {
                        let (x, y) = level.centre(k % level.nx, k / level.nx);
                        leaves.push(Leaf {
                            level: l,
                            x,
                            y,
                            hx: level.hx,
                            hy: level.hy,
                        });
                        film.push(level.h[k]);
                        cells.push(k);
                        leaves.len() - 1
                    })
                })
                .collect();
            leaf_of.push(ids);
        }
        let (mut faces, mut border) = (Vec::new(), Vec::new());
        let (width, height) = (
            levels[0].nx as f64 * levels[0].hx,
            levels[0].ny as f64 * levels[0].hy,
        );
        for (a, leaf) in leaves.iter().enumerate() {
            let level = &levels[leaf.level];
            let (nx, ny) = (level.nx as isize, level.ny as isize);
            let k = cells[a];
            let (i, j) = ((k % level.nx) as isize, (k / level.nx) as isize);
            for (di, dj) in [(1isize, 0isize), (-1, 0), (0, 1), (0, -1)] {
                let along_x = di != 0;
                let sign = (di + dj) as f64;
                let (length, d_a) = if along_x {
                    (leaf.hy, 0.5 * leaf.hx)
                } else {
                    (leaf.hx, 0.5 * leaf.hy)
                };
                let (ni, nj) = (i + di, j + dj);
                if ni < 0 || nj < 0 || ni >= nx || nj >= ny {
                    let point = if along_x {
                        (if di > 0 { width } else { 0.0 }, leaf.y)
                    } else {
                        (leaf.x, if dj > 0 { height } else { 0.0 })
                    };
                    border.push(point);
                    faces.push(Face {
                        a,
                        b: Beyond::Border(border.len() - 1),
                        along_x,
                        sign,
                        length,
                        d_a,
                        d_b: 0.0,
                    });
                    continue;
                }
                let m = (ni + nj * nx) as usize;
                let neighbour = if level.active[m] {
                    // The same level: a leaf (its face taken once, from the west or south
                    // side), or split (its finer leaves take the face).
                    match leaf_of[leaf.level][m] {
                        Some(b) if di + dj > 0 => Some(b),
                        _ => None,
                    }
                } else {
                    // A coarser leaf: the first ancestor that is one.
                    let (mut ci, mut cj, mut l) = (ni as usize, nj as usize, leaf.level);
                    loop {
                        (ci, cj, l) = (ci / 2, cj / 2, l - 1);
                        if let Some(b) = leaf_of[l][ci + cj * levels[l].nx] {
                            break Some(b);
                        }
                    }
                };
                if let Some(b) = neighbour {
                    let other = &leaves[b];
                    let d_b = 0.5 * if along_x { other.hx } else { other.hy };
                    faces.push(Face {
                        a,
                        b: Beyond::Leaf(b),
                        along_x,
                        sign,
                        length,
                        d_a,
                        d_b,
                    });
                }
            }
        }
        let mut faces_of = vec![Vec::new(); leaves.len()];
        for (f, face) in faces.iter().enumerate() {
            faces_of[face.a].push(f);
            if let Beyond::Leaf(b) = face.b {
                faces_of[b].push(f);
            }
        }
        Self {
            leaves,
            film,
            faces,
            faces_of,
            border,
            depth: levels.len() - 1,
        }
    }

    pub fn len(&self) -> usize {
        self.leaves.len()
    }

    pub fn is_empty(&self) -> bool {
        self.leaves.is_empty()
    }

    /// The middle of every face, m from the box's corner (on the finer leaf's side).
    pub fn face_points(&self) -> Vec<(f64, f64)> {
        self.faces
            .iter()
            .map(|face| {
                let a = &self.leaves[face.a];
                if face.along_x {
                    (a.x + face.sign * 0.5 * a.hx, a.y)
                } else {
                    (a.x, a.y + face.sign * 0.5 * a.hy)
                }
            })
            .collect()
    }

    /// The leaves that share a face with leaf `k`, and `k` itself, into `s`.
    fn stencil(&self, k: usize, s: &mut Vec<usize>) {
        s.clear();
        s.push(k);
        for &f in &self.faces_of[k] {
            let face = &self.faces[f];
            if let Beyond::Leaf(b) = face.b {
                s.push(if face.a == k { b } else { face.a });
            }
        }
    }
}

/// The half-space's coefficients between the leaves: `dw_m / dp_l`, m/Pa, dense.
pub struct LeafKernel {
    matrix: DMatrix<f64>,
}

impl LeafKernel {
    pub fn new(half_space: &HalfSpace, grid: &Composite) -> Self {
        let n = grid.len();
        let matrix = DMatrix::from_fn(n, n, |m, l| {
            let (at, loaded) = (&grid.leaves[m], &grid.leaves[l]);
            half_space.compliance
                * love(
                    at.x - loaded.x,
                    at.y - loaded.y,
                    0.5 * loaded.hx,
                    0.5 * loaded.hy,
                )
        });
        Self { matrix }
    }

    /// The kernel of the leaves' pressure relative to the mean over each leaf's standard cell
    /// (`owner`, areas `cell_area`, m²): `w = K (p - M p)`, what the half-space adds to
    /// surfaces that already deform under the cells' mean pressure.
    pub fn relative_to_cell_means(self, grid: &Composite, owner: &[usize], cell_area: f64) -> Self {
        let n = grid.len();
        let mut cells: Vec<usize> = owner.to_vec();
        cells.sort_unstable();
        cells.dedup();
        let index = |k: usize| cells.binary_search(&k).expect("an owner");
        // Per leaf m and standard cell c: the sum of K[m, l'] over the leaves l' in c.
        let mut sums = DMatrix::<f64>::zeros(n, cells.len());
        for (l, &k) in owner.iter().enumerate() {
            let c = index(k);
            for m in 0..n {
                sums[(m, c)] += self.matrix[(m, l)];
            }
        }
        let matrix = DMatrix::from_fn(n, n, |m, l| {
            self.matrix[(m, l)] - grid.leaves[l].area() / cell_area * sums[(m, index(owner[l]))]
        });
        Self { matrix }
    }

    /// The closing of the gap at every leaf under the pressure `load` (Pa) on each leaf.
    pub fn apply(&self, load: &[f64]) -> Vec<f64> {
        (&self.matrix * DVector::from_column_slice(load))
            .iter()
            .copied()
            .collect()
    }
}

/// A patch's film on its composite grid: what the standard solution gives it, per leaf.
pub struct CompositeProblem<'a> {
    pub grid: &'a Composite,
    /// The unsaturated film per leaf, m, and its rate (the squeeze), m/s.
    pub h0: &'a [f64],
    pub dh_dt: &'a [f64],
    /// Mean velocity of the two surfaces across `x` and along `y`, m/s.
    pub u: (f64, f64),
    /// The standard pressure at each of the grid's border points, Pa.
    pub border: &'a [f64],
    pub fluid: &'a Fluid,
    /// The oil's temperature, K.
    pub temperature: f64,
    pub p_cav: f64,
    /// The half-space between the leaves and the pressure the standard surfaces already
    /// carry, per leaf: `None` keeps the surfaces rigid.
    pub elastic: Option<(&'a LeafKernel, &'a [f64])>,
    /// Per border point, the conductance `rho h³ / (12 mu)` of the film its pressure is taken
    /// in and that point's distance beyond the border face, m (the two-point flux through the
    /// face then has both sides' resistance); `None`: the border pressures are on the faces.
    pub beyond: Option<&'a [(f64, f64)]>,
    /// The oil's compressibility storage over a step: per leaf the pressure at the step's
    /// start and `1 / (K dt)`, 1/(Pa s) (`h drho/dt = rho h (p - p_prev) / (K dt)`); `None`:
    /// a steady film.
    pub storage: Option<(&'a [f64], &'a [f64])>,
    /// The film at each face's middle ([`Composite::face_points`]), m, for the Couette flux
    /// `u rho h L` there (rigid surfaces at offset 0 only); `None`: the mean of the two
    /// leaves' `rho h`.
    pub face_film: Option<&'a [f64]>,
    /// The elastic film held at least at this, m (collapsed leaves, as the standard grid's
    /// cells at `h_min`); `None`: a film that closes collapses the solve.
    pub film_floor: Option<f64>,
    /// Where the rigid leaves' last Newton Jacobian is kept for the next solves of the same
    /// leaves (a balance's evaluations of one box): their first steps are its chord steps,
    /// a fresh Jacobian only where one does not quarter the sum of squares. `None`: every
    /// step a fresh Jacobian.
    pub kept: Option<&'a RefCell<Option<KeptStep>>>,
}

/// A box's rigid leaves' Newton Jacobian kept from one solve to the next, with the rows'
/// scale and the pressure unit it was made in (each solve scales its rows by its start).
pub struct KeptStep {
    jacobian: KeptJacobian,
    scale: Vec<f64>,
    p_unit: f64,
}

impl CompositeProblem<'_> {
    fn cell(&self, k: usize, p: f64, h: f64) -> (f64, f64, f64) {
        cell_state(self.fluid, self.temperature, p, h, self.dh_dt[k])
    }

    fn fields(&self, p: &[f64], h: &[f64]) -> CellFields {
        CellFields::of(p, h, |k, p, h| self.cell(k, p, h))
    }

    /// Leaf `k`'s mass balance per unit area, `sum of its faces' outflows / area + squeeze`,
    /// and its diagonal (the pressure terms' `sum g / area`).
    fn balance(&self, k: usize, p: &[f64], f: &CellFields) -> (f64, f64) {
        let grid = self.grid;
        let (mut out, mut diag) = (0.0, 0.0);
        for &i in &grid.faces_of[k] {
            let face = &grid.faces[i];
            let u = if face.along_x { self.u.0 } else { self.u.1 };
            let a = face.a;
            let rho = |k: usize| f.rho_h[k] / self.h0[k];
            let (g, dp, rho_h) = match face.b {
                Beyond::Leaf(b) => {
                    let resistance = face.d_a / f.cond[a] + face.d_b / f.cond[b];
                    let g = if resistance.is_finite() {
                        face.length / resistance
                    } else {
                        0.0
                    };
                    let rho_h = match self.face_film {
                        Some(h) => 0.5 * (rho(a) + rho(b)) * h[i],
                        None => 0.5 * (f.rho_h[a] + f.rho_h[b]),
                    };
                    (g, p[a] - p[b], rho_h)
                }
                Beyond::Border(q) => {
                    let resistance = match self.beyond {
                        Some(beyond) => face.d_a / f.cond[a] + beyond[q].1 / beyond[q].0,
                        None => face.d_a / f.cond[a],
                    };
                    let rho_h = self.face_film.map_or(f.rho_h[a], |h| rho(a) * h[i]);
                    (face.length / resistance, p[a] - self.border[q], rho_h)
                }
            };
            // The outflow of `a` through the face; `b` sees it as an inflow.
            let flow = g * dp + face.sign * u * rho_h * face.length;
            if a == k {
                out += flow;
            } else {
                out -= flow;
            }
            diag += g;
        }
        let area = grid.leaves[k].area();
        let (storage, storage_diag) = match self.storage {
            Some((p_prev, per_k_dt)) => {
                let c = f.rho_h[k] * per_k_dt[k];
                (c * (p[k] - p_prev[k]), c)
            }
            None => (0.0, 0.0),
        };
        (
            out / area + f.squeeze[k] + storage,
            diag / area + storage_diag,
        )
    }

    /// The film at `offset` with the half-space's compliance times `compliance` (1: the
    /// bodies').
    fn film_of(&self, p: &[f64], offset: f64, compliance: f64) -> Vec<f64> {
        let w = match self.elastic {
            Some((kernel, p_std)) if compliance > 0.0 => {
                let load: Vec<f64> = p
                    .iter()
                    .zip(p_std)
                    .map(|(a, b)| compliance * (a - b))
                    .collect();
                kernel.apply(&load)
            }
            _ => vec![0.0; p.len()],
        };
        let floor = self.film_floor.unwrap_or(f64::NEG_INFINITY);
        self.h0
            .iter()
            .zip(&w)
            .map(|(h, w)| (h + offset + w).max(floor))
            .collect()
    }

    fn result(
        &self,
        p: Vec<f64>,
        h: Vec<f64>,
        offset: f64,
        sweeps: usize,
        (converged, collapsed): (bool, bool),
    ) -> PatchFilm {
        let load = p
            .iter()
            .zip(&self.grid.leaves)
            .map(|(p, leaf)| (p - self.p_cav) * leaf.area())
            .sum();
        PatchFilm {
            p,
            h,
            load,
            sweeps,
            converged,
            collapsed,
            offset,
        }
    }

    /// Newton's method on the leaf pressures with the film `h0 + offset + w(p - p_std)`, as
    /// the uniform grid's coupled solve ([`newton_on_the_floor`]): per leaf the mass balance
    /// where the film is full and `p = p_cav` where it cavitates (a semi-smooth `min` row),
    /// the local derivatives by differences, the half-space's coefficients the exact `dh/dp`.
    fn newton(&self, offset: f64, start: &[f64]) -> PatchFilm {
        let full = self.newton_at(offset, start, 1.0);
        if full.converged || full.collapsed || self.elastic.is_none() {
            return full;
        }
        self.continuation(offset, start, full)
    }

    /// The elastic film that Newton's method did not settle from `start`, approached from the
    /// rigid leaves: the compliance raised step by step from 0, each solve started from the
    /// last settled one, a step that does not settle halved (at most
    /// [`CONTINUATION_SOLVES`] solves). Newton stalls where leaves meet the film's floor (a
    /// leaf held there does not follow the pressure, so the step's direction can miss every
    /// descent); from a nearby settled film it does not. Returns `failed` if the path does
    /// not reach the full compliance, its sweeps counting the path's too.
    fn continuation(&self, offset: f64, start: &[f64], mut failed: PatchFilm) -> PatchFilm {
        let mut settled = self.newton_at(offset, start, 0.0);
        let mut iterations = failed.sweeps + settled.sweeps;
        if !settled.converged {
            failed.sweeps = iterations;
            return failed;
        }
        let (mut at, mut step) = (0.0f64, 0.25);
        let mut solves = 1;
        while solves < CONTINUATION_SOLVES {
            let next = (at + step).min(1.0);
            let film = self.newton_at(offset, &settled.p, next);
            solves += 1;
            iterations += film.sweeps;
            if film.converged {
                (at, settled) = (next, film);
                if at >= 1.0 {
                    settled.sweeps = iterations;
                    return settled;
                }
                step *= 1.5;
            } else {
                step *= 0.5;
            }
        }
        failed.sweeps = iterations;
        failed
    }

    /// Newton's method at the half-space's compliance times `compliance`.
    fn newton_at(&self, offset: f64, start: &[f64], compliance: f64) -> PatchFilm {
        let n = self.grid.len();
        let p_unit = start
            .iter()
            .fold(1e5f64, |m, &p| m.max((p - self.p_cav).abs()));
        let p: Vec<f64> = start.iter().map(|&p| p.max(self.p_cav)).collect();
        let h = self.film_of(&p, offset, compliance);
        if h.iter().any(|&h| h.is_nan() || h <= 0.0) {
            return self.result(p, h, offset, 0, (false, true));
        }
        let scale: Vec<f64> = {
            let f = self.fields(&p, &h);
            (0..n)
                .map(|k| self.balance(k, &p, &f).1.max(f64::MIN_POSITIVE) * p_unit)
                .collect()
        };
        let residual = |p: &[f64], h: &[f64]| -> Vec<f64> {
            let f = self.fields(p, h);
            (0..n)
                .map(|k| ((p[k] - self.p_cav) / p_unit).min(self.balance(k, p, &f).0 / scale[k]))
                .collect()
        };
        let step = |p: &[f64], h: &[f64], r: &[f64], fresh: bool| {
            // Rigid leaves only: an elastic film's Jacobian is dense and not kept.
            if !fresh
                && self.rigid_at(compliance)
                && let Some(d) = self.kept_step(p, r, &scale, p_unit)
            {
                return Some((d, true));
            }
            self.newton_step(p, h, r, &scale, p_unit, compliance)
                .map(|d| (d, false))
        };
        let film_of = |p: &[f64]| self.film_of(p, offset, compliance);
        let (p, h, iterations, status) =
            newton_on_the_floor(p, h, self.p_cav, film_of, residual, step);
        self.result(p, h, offset, iterations, status)
    }

    /// Whether the leaves are rigid at the half-space's compliance times `compliance`
    /// (without a half-space, or at none of its compliance).
    fn rigid_at(&self, compliance: f64) -> bool {
        self.elastic.is_none() || compliance <= 0.0
    }

    /// The kept Jacobian's step for the residual `r` (rows scaled by `scale`, pressures in
    /// units of `p_unit`), in Pa, if one is kept for these leaves: the rows rescaled to the
    /// kept Jacobian's scale and unit.
    fn kept_step(&self, p: &[f64], r: &[f64], scale: &[f64], p_unit: f64) -> Option<Vec<f64>> {
        let kept = self.kept?.borrow();
        let kept = kept.as_ref()?;
        if kept.scale.len() != p.len() {
            return None;
        }
        // A leaf's row is `min((p - p_cav) / p_unit, flux / scale)`: on the floor where the
        // first is the smaller.
        let r_kept: Vec<f64> = (0..p.len())
            .map(|k| {
                if (p[k] - self.p_cav) / p_unit <= r[k] {
                    r[k] * p_unit / kept.p_unit
                } else {
                    r[k] * scale[k] / kept.scale[k]
                }
            })
            .collect();
        let step = kept.jacobian.step(&r_kept)?;
        Some(step.iter().map(|d| d * kept.p_unit).collect())
    }

    /// Newton's step for the residual `r` ([`newton_step_by_differences`]).
    fn newton_step(
        &self,
        p: &[f64],
        h: &[f64],
        r: &[f64],
        scale: &[f64],
        p_unit: f64,
        compliance: f64,
    ) -> Option<Vec<f64>> {
        let flux = |k: usize, p: &[f64], f: &CellFields| self.balance(k, p, f).0 / scale[k];
        // A leaf held at the floor does not follow the pressure.
        let floor = self.film_floor.unwrap_or(f64::NEG_INFINITY);
        let coefficient = self
            .elastic
            .filter(|_| !self.rigid_at(compliance))
            .map(|(kernel, _)| {
                move |m: usize, l: usize| {
                    if h[m] > floor {
                        compliance * kernel.matrix[(m, l)]
                    } else {
                        0.0
                    }
                }
            });
        newton_step_by_differences(
            p,
            h,
            r,
            (p_unit, self.p_cav),
            |k, p, h| self.cell(k, p, h),
            |m, s| self.grid.stencil(m, s),
            flux,
            coefficient
                .as_ref()
                .map(|c| c as &dyn Fn(usize, usize) -> f64),
            self.kept
                .map(|kept| {
                    move |jacobian| {
                        *kept.borrow_mut() = Some(KeptStep {
                            jacobian,
                            scale: scale.to_vec(),
                            p_unit,
                        });
                    }
                })
                .as_mut()
                .map(|keep| keep as &mut dyn FnMut(KeptJacobian)),
        )
    }
}

impl RefinedFilm for CompositeProblem<'_> {
    /// The leaves' film at `offset` by Newton's method (with or without the half-space).
    fn solve(&self, offset: f64, start: &[f64]) -> PatchFilm {
        self.newton(offset, start)
    }

    fn coupled(&self) -> bool {
        self.grid.len() <= COUPLED_CELLS
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hd::solve::PatchProblem;
    use crate::params::{FluidModel, FluidParams};

    fn oil() -> Fluid {
        Fluid::new(FluidParams {
            model: FluidModel::Constant,
            ..FluidParams::default()
        })
    }

    /// A tilted, converging film over a 4 × 3 box of 100 µm cells with a dimple.
    fn film(x: f64, y: f64) -> f64 {
        0.8e-6
            + 2.0e-3 * x
            + 1.0e-3 * y
            + 0.6e-6 * (-((x - 2e-4).powi(2) + (y - 1.5e-4).powi(2)) / 4e-9).exp()
    }

    fn border_pressure((x, y): (f64, f64)) -> f64 {
        1e5 + 2e7 * (1.0 - x / 4e-4) + 5e6 * y / 3e-4
    }

    #[test]
    fn the_uniformly_refined_composite_grid_is_the_uniform_solve() {
        // Every cell split twice: the composite grid's leaves are the uniform grid's cells,
        // and both solves give the same pressure and load.
        let (nx0, ny0, h) = (4, 3, 1e-4);
        let grid = Composite::uniform(nx0, ny0, (h, h), film, 2);
        let (nx, ny, hf) = (16, 12, 0.25e-4);
        assert_eq!(grid.len(), nx * ny);
        let fluid = oil();
        let half_space = HalfSpace::two_bodies(2.1e11, 0.3, 2.1e11, 0.3);
        let h0: Vec<f64> = grid.film.clone();
        let dh_dt = vec![0.0; nx * ny];
        let p_std = vec![1e5; nx * ny];
        let border: Vec<f64> = grid.border.iter().map(|&q| border_pressure(q)).collect();
        let side = |points: Vec<(f64, f64)>| -> Vec<f64> {
            points.into_iter().map(border_pressure).collect()
        };
        let centre = |i: usize| (i as f64 + 0.5) * hf;
        let (south, north) = (
            side((0..nx).map(|i| (centre(i), 0.0)).collect()),
            side((0..nx).map(|i| (centre(i), ny as f64 * hf)).collect()),
        );
        let (west, east) = (
            side((0..ny).map(|j| (0.0, centre(j))).collect()),
            side((0..ny).map(|j| (nx as f64 * hf, centre(j))).collect()),
        );
        let uniform_kernel = crate::hd::halfspace::CellKernel::new(&half_space, nx, ny, hf, hf);
        let leaf_kernel = LeafKernel::new(&half_space, &grid);
        let start = vec![1e5; nx * ny];
        for elastic in [false, true] {
            let uniform = PatchProblem {
                nx,
                ny,
                hx: hf,
                hy: hf,
                h0: &h0,
                dh_dt: &dh_dt,
                u: (2.0, -1.0),
                south: &south,
                north: &north,
                west: &west,
                east: &east,
                fluid: &fluid,
                temperature: 323.15,
                p_cav: 1e5,
                elastic: elastic.then_some((&uniform_kernel, p_std.as_slice())),
            };
            let composite = CompositeProblem {
                grid: &grid,
                h0: &h0,
                dh_dt: &dh_dt,
                u: (2.0, -1.0),
                border: &border,
                fluid: &fluid,
                temperature: 323.15,
                p_cav: 1e5,
                elastic: elastic.then_some((&leaf_kernel, p_std.as_slice())),
                beyond: None,
                storage: None,
                face_film: None,
                film_floor: None,
                kept: None,
            };
            // The uniform grid's rigid film is solved by Gauss–Seidel, the composite's by Newton.
            let (a, b) = (uniform.solve(0.0, &start), composite.solve(0.0, &start));
            assert!(a.converged && b.converged, "{elastic}");
            let p_max = a.p.iter().fold(0.0f64, |m, &p| m.max(p));
            let dp =
                a.p.iter()
                    .zip(&b.p)
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(dp <= 1e-6 * p_max, "{elastic}: {dp} of {p_max}");
            assert!(
                (a.load - b.load).abs() <= 1e-6 * a.load,
                "{} {}",
                a.load,
                b.load
            );
        }
    }

    /// A pad whose film closes to 0.1 µm in a valley across the box: the steep part is
    /// refined, the rest stays coarse.
    #[test]
    fn the_compliance_continuation_settles_the_soft_films_newton_stalls_on() {
        // The test film's pressures on pads of decreasing stiffness. Where Newton's method
        // settles from the start (10 GPa), the continuation from the rigid leaves ends at the
        // same film; on a softer pad (2 GPa) Newton stalls at its first step and the
        // continuation settles it (the elastic films carry more than the rigid one, the
        // softer more).
        let grid = Composite::uniform(4, 3, (1e-4, 1e-4), film, 2);
        let n = grid.len();
        let fluid = oil();
        let (dh_dt, p_std) = (vec![0.0; n], vec![1e5; n]);
        let border: Vec<f64> = grid.border.iter().map(|&q| border_pressure(q)).collect();
        let start = vec![1e5; n];
        let solve = |e: f64| {
            let kernel = LeafKernel::new(&HalfSpace::two_bodies(e, 0.3, e, 0.3), &grid);
            let problem = CompositeProblem {
                grid: &grid,
                h0: &grid.film,
                dh_dt: &dh_dt,
                u: (2.0, -1.0),
                border: &border,
                fluid: &fluid,
                temperature: 323.15,
                p_cav: 1e5,
                elastic: Some((&kernel, p_std.as_slice())),
                beyond: None,
                storage: None,
                face_film: None,
                film_floor: Some(0.1e-6),
                kept: None,
            };
            let direct = problem.newton_at(0.0, &start, 1.0);
            let rigid = problem.newton_at(0.0, &start, 0.0);
            let stalled = PatchFilm {
                converged: false,
                ..rigid.clone()
            };
            let path = problem.continuation(0.0, &start, stalled);
            (direct, rigid, path, problem.solve(0.0, &start))
        };
        let (direct, rigid, path, solved) = solve(1e10);
        assert!(direct.converged && rigid.converged && path.converged);
        assert!(
            direct.load > 1.1 * rigid.load,
            "elastic {} rigid {} N",
            direct.load,
            rigid.load
        );
        assert!(
            path.sweeps > direct.sweeps,
            "{} {}",
            path.sweeps,
            direct.sweeps
        );
        let p_max = direct.p.iter().fold(0.0f64, |m, &p| m.max(p));
        let dp = direct
            .p
            .iter()
            .zip(&path.p)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(dp <= 1e-6 * p_max, "{dp} of {p_max}");
        assert_eq!(solved, direct);

        let (soft_direct, _, soft_path, soft_solved) = solve(2e9);
        assert!(!soft_direct.converged && !soft_direct.collapsed);
        assert!(soft_path.converged && soft_solved.converged);
        assert_eq!(
            (&soft_solved.p, soft_solved.load),
            (&soft_path.p, soft_path.load)
        );
        assert!(
            soft_path.load > direct.load,
            "{} {}",
            soft_path.load,
            direct.load
        );
    }

    fn valley(x: f64, _y: f64) -> f64 {
        0.1e-6 + 1.5e-6 * (1.0 - (-((x - 2.2e-4) / 8e-5).powi(2)).exp()) + 2.0e-3 * x
    }

    fn load_on(grid: &Composite, fluid: &Fluid, kernel: Option<&LeafKernel>) -> (f64, bool) {
        let n = grid.len();
        let dh_dt = vec![0.0; n];
        let p_std = vec![1e5; n];
        let border: Vec<f64> = grid.border.iter().map(|&q| border_pressure(q)).collect();
        let problem = CompositeProblem {
            grid,
            h0: &grid.film,
            dh_dt: &dh_dt,
            u: (2.0, 0.0),
            border: &border,
            fluid,
            temperature: 323.15,
            p_cav: 1e5,
            elastic: kernel.map(|k| (k, p_std.as_slice())),
            beyond: None,
            storage: None,
            face_film: None,
            film_floor: None,
            kept: None,
        };
        let film = problem.solve(0.0, &vec![1e5; n]);
        (film.load, film.converged)
    }

    #[test]
    fn a_kept_jacobian_solves_the_next_squeeze_to_the_fresh_film() {
        // Rigid leaves over the valley, solved for one squeeze (keeping the Jacobian), then
        // for others: the kept Jacobian's chord steps end at the film that fresh Newton
        // steps give, to the solve's tolerance, from a small change (which they settle
        // without a fresh Jacobian) and from large ones.
        let grid = Composite::refine(4, 3, (1e-4, 1e-4), valley, 0.05, 2);
        let n = grid.len();
        let fluid = oil();
        let border: Vec<f64> = grid.border.iter().map(|&q| border_pressure(q)).collect();
        let kept = RefCell::new(None);
        let solve = |squeeze: f64, keep: bool, start: &[f64]| {
            let dh_dt: Vec<f64> = grid.leaves.iter().map(|l| squeeze * l.x / 4e-4).collect();
            let problem = CompositeProblem {
                grid: &grid,
                h0: &grid.film,
                dh_dt: &dh_dt,
                u: (2.0, -1.0),
                border: &border,
                fluid: &fluid,
                temperature: 323.15,
                p_cav: 1e5,
                elastic: None,
                beyond: None,
                storage: None,
                face_film: None,
                film_floor: Some(0.1e-6),
                kept: keep.then_some(&kept),
            };
            problem.solve(0.0, start)
        };
        let first = solve(-1e-4, true, &vec![1e5; n]);
        assert!(first.converged && kept.borrow().is_some());
        let made = |kept: &RefCell<Option<KeptStep>>| kept.borrow().as_ref().unwrap().scale.clone();
        let first_jacobian = made(&kept);
        for squeeze in [-1.01e-4, -2e-4, 1e-4] {
            let chord = solve(squeeze, true, &first.p);
            if squeeze == -1.01e-4 {
                // Settled by chord steps alone: no fresh Jacobian was made.
                assert_eq!(made(&kept), first_jacobian);
                assert!(chord.sweeps > 0);
            }
            let fresh = solve(squeeze, false, &first.p);
            assert!(chord.converged && fresh.converged, "{squeeze}");
            let p_max = fresh.p.iter().fold(0.0f64, |m, &p| m.max(p));
            for (a, b) in chord.p.iter().zip(&fresh.p) {
                assert!((a - b).abs() <= 1e-7 * p_max, "{squeeze}: {a} against {b}");
            }
            assert!(
                (chord.load / fresh.load - 1.0).abs() < 1e-9,
                "{squeeze}: {} against {}",
                chord.load,
                fresh.load
            );
        }
    }

    #[test]
    fn the_adaptive_levels_converge_to_the_uniform_refinement_with_fewer_cells() {
        // Three levels over a film that closes in a valley, with the half-space: the uniform
        // refinement (768 cells) against the adaptive one. With the thesis' threshold the
        // valley's flanks are refined and the load is within 3 % (the coarse cells keep the
        // film of their centre, and a finer leaf's face on a coarser one is first order);
        // a finer threshold refines more and converges to the uniform load.
        let (nx0, ny0, h) = (4, 3, 1e-4);
        let fluid = oil();
        let half_space = HalfSpace::two_bodies(2.1e11, 0.3, 2.1e11, 0.3);
        let uniform = Composite::uniform(nx0, ny0, (h, h), valley, 3);
        let ku = LeafKernel::new(&half_space, &uniform);
        let (reference, settled) = load_on(&uniform, &fluid, Some(&ku));
        assert!(settled);
        for (threshold, cells, within) in [(0.3, 0.1, 0.03), (0.05, 0.75, 1e-3)] {
            let adaptive = Composite::refine(nx0, ny0, (h, h), valley, threshold, 3);
            let ka = LeafKernel::new(&half_space, &adaptive);
            let (load, settled) = load_on(&adaptive, &fluid, Some(&ka));
            assert!(settled && adaptive.depth >= 2, "{threshold}");
            assert!(
                (adaptive.len() as f64) < cells * uniform.len() as f64,
                "{threshold}: {} leaves",
                adaptive.len()
            );
            let error = (load / reference - 1.0).abs();
            assert!(error <= within, "{threshold}: {load} against {reference}");
        }
    }

    #[test]
    fn the_kernel_relative_to_the_cell_means_ignores_what_the_cells_carry() {
        // `K (p - M p)`: a pressure uniform over each standard cell (what the standard
        // surfaces already carry) closes nothing more; a pressure varying within the cells
        // does, as the full kernel says for its part off the cells' means.
        let grid = Composite::refine(4, 3, (1e-4, 1e-4), valley, 0.05, 2);
        let half_space = HalfSpace::two_bodies(2.1e11, 0.3, 2.1e11, 0.3);
        let owner: Vec<usize> = grid
            .leaves
            .iter()
            .map(|l| (l.x / 1e-4) as usize + 4 * (l.y / 1e-4) as usize)
            .collect();
        let full = LeafKernel::new(&half_space, &grid);
        let relative =
            LeafKernel::new(&half_space, &grid).relative_to_cell_means(&grid, &owner, 1e-8);
        let per_cell: Vec<f64> = owner.iter().map(|&k| 1e7 * (1.0 + k as f64)).collect();
        let w_full = full.apply(&per_cell);
        for w in relative.apply(&per_cell) {
            assert!(w.abs() < 1e-12 * w_full[0], "{w}");
        }
        let varying: Vec<f64> = grid
            .leaves
            .iter()
            .map(|l| 1e7 * (l.x / 1e-4).sin())
            .collect();
        let mean_of = |k: usize| {
            let (sum, area) = grid
                .leaves
                .iter()
                .zip(&owner)
                .zip(&varying)
                .filter(|((_, o), _)| **o == k)
                .fold((0.0, 0.0), |(s, a), ((l, _), p)| {
                    (s + p * l.area(), a + l.area())
                });
            sum / area
        };
        let off_means: Vec<f64> = varying
            .iter()
            .zip(&owner)
            .map(|(p, &k)| p - mean_of(k))
            .collect();
        for (a, b) in relative.apply(&varying).iter().zip(full.apply(&off_means)) {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-12), "{a} {b}");
        }
    }

    #[test]
    fn every_leaf_side_is_covered_by_its_faces_once() {
        // A sharp dimple refines a few cells four times beside coarse ones: leaves of levels
        // that differ by more than one meet. Each side of every leaf is tiled by its faces
        // (to finer leaves, one coarser leaf, or the border), each face counted once.
        let dimple = |x: f64, y: f64| {
            0.2e-6 + 3e-6 * (1.0 - (-((x - 1.4e-4).powi(2) + (y - 1.4e-4).powi(2)) / 2e-9).exp())
        };
        let grid = Composite::refine(4, 3, (1e-4, 1e-4), dimple, 0.3, 4);
        assert!(grid.depth >= 3, "depth {}", grid.depth);
        let jumps = grid.faces.iter().any(|f| match f.b {
            Beyond::Leaf(b) => grid.leaves[f.a].level >= grid.leaves[b].level + 2,
            Beyond::Border(_) => false,
        });
        assert!(jumps, "leaves two levels apart meet");
        let area: f64 = grid.leaves.iter().map(Leaf::area).sum();
        assert!(
            (area / 12e-8 - 1.0).abs() < 1e-12,
            "the leaves tile the box"
        );
        for (k, leaf) in grid.leaves.iter().enumerate() {
            // Per side (normal along x or y, outwards sign): the faces' lengths.
            let mut sides = [0.0; 4];
            for &f in &grid.faces_of[k] {
                let face = &grid.faces[f];
                let outward = if face.a == k { face.sign } else { -face.sign };
                let side = usize::from(face.along_x) * 2 + usize::from(outward > 0.0);
                sides[side] += face.length;
            }
            for (side, length) in sides.iter().enumerate() {
                let expected = if side >= 2 { leaf.hy } else { leaf.hx };
                assert!(
                    (length / expected - 1.0).abs() < 1e-12,
                    "leaf {k} {leaf:?}: side {side} covered {length} of {expected}"
                );
            }
        }
    }
}
