//! The integrated HD model (physics.md §11, thesis ch. 6): the refined pressure inside the
//! force balance. Where the film of an instant is thin, the pressure of the standard grid is
//! computed again on adaptive levels of refined cells, at every evaluation of the balance, and
//! the forces are those of the refined pressure.
//!
//! At every balance, the patches are the connected regions of the film thinner than
//! [`GROWTH_FILMS`] `h_min` (the analysis' growth criterion, here also its seed, so that the
//! refined film is in place before the standard one collapses), each in its box of standard
//! cells with one more around it ([`PatchBox`]). Each box is refined where the film's `U_h` to
//! a neighbour exceeds `hd_threshold`, up to `hd_levels` levels, the new cells' film sampled
//! from the film of the balance: the piston axis' rigid film exactly (it is curved, and
//! thinnest, where the piston nears the bore), the rest (profiles, the deformation of the
//! coupling's iterate) bilinearly; cells below `h_min` are collapsed as on the standard grid
//! (`h = h_min`, no squeeze). At
//! every evaluation of the balance (the axis velocities `e_dot` and the standard grid's
//! pressure for them) the leaves' pressure is solved on the composite grid
//! ([`crate::hd::composite`]): the border at the standard pressure (the gap's ends at theirs),
//! the surfaces sliding as on the standard grid, the squeeze of the axis velocities and the
//! film's other rates (the translating features of the piston, the elastic deformation's
//! rate) at each leaf, the oil's properties at each leaf's own pressure (not lagged), its
//! compressibility storage against the leaf's own pressure a step ago ([`LeafPressure`], in
//! the FMU state), the cavitation floor. Each standard cell of the box then takes the mean of its leaves'
//! pressure, so that forces, friction, leakage and the deformation of the solids see the
//! refined pressure.
//!
//! Named simplifications, each a switch to keep open: the surfaces' deformation is the
//! standard grid's (the thesis' ch. 6 refines the pressure calculation only; the leaves'
//! half-space is the experimental switch `hd_half_space`, [`LeafElasticity`]); the leaves'
//! storage is backward Euler; the oil has one temperature per box; the standard pressure
//! outside the boxes does not see the refined one inside (the border is one-way); the
//! friction's Couette part and the correction stress stay those of the standard cells; a box
//! whose refined film does not settle keeps the standard pressure (counted, `hd_unsettled`).
//! The boxes and leaves are rebuilt from the film of every instant, which the FMU state
//! holds, and the leaves' pressures are in the state, so a restored state continues bit for
//! bit.

use std::cell::RefCell;
use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::Vec4;
use crate::film::Film;
use crate::film::assembly::{FlowConditions, open_share};
use crate::fluid::Fluid;
use crate::grid::GapGrid;
use crate::hd::analysis::PatchBox;
use crate::hd::composite::{Composite, CompositeProblem, KeptStep, LeafKernel};
use crate::hd::halfspace::HalfSpace;
use crate::hd::levels::Level;
use crate::hd::patch::{GROWTH_FILMS, patches};
use crate::hd::solve::{COUPLED_CELLS, RefinedFilm, cell_state};
use crate::params::HdParams;

/// A leaf of the last balance's refined boxes, as the FMU state keeps it: its standard cell,
/// its rectangle within that cell (corner and size, in units of the cell's sides) and its
/// pressure, Pa. The next step's leaves take their compressibility storage from it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LeafPressure {
    pub cell: usize,
    pub rect: [f64; 4],
    pub p: f64,
}

impl LeafPressure {
    fn contains(&self, x: f64, y: f64) -> bool {
        let [x0, y0, w, h] = self.rect;
        (x0..x0 + w).contains(&x) && (y0..y0 + h).contains(&y)
    }

    pub fn is_valid(&self, cells: usize) -> bool {
        let [x0, y0, w, h] = self.rect;
        let within = |a: f64, size: f64| a >= 0.0 && size > 0.0 && a + size <= 1.0 + 1e-9;
        self.cell < cells && self.p.is_finite() && within(x0, w) && within(y0, h)
    }
}

/// The film's memory for the leaves' compressibility storage: the step, the standard pressure
/// at its start and the leaves of the balance then (newly refined leaves take the standard
/// pressure, bilinearly).
#[derive(Debug, Clone, Copy)]
pub struct LeafMemory<'m> {
    pub dt: f64,
    pub p_prev: &'m [f64],
    pub leaves: &'m [LeafPressure],
}

/// The refined leaves' elastic surfaces: the half-space of both bodies, and whether the
/// standard surfaces deform (then the half-space carries the leaves' pressure relative to
/// their cell's mean, which the standard surfaces' deformation already follows; else the
/// whole pressure above the case's).
#[derive(Debug, Clone, Copy)]
pub struct LeafElasticity {
    pub half_space: HalfSpace,
    pub relative: bool,
    pub p_case: f64,
}

/// The boxes and their leaves of a refinement, without the film on them.
#[derive(Debug, Clone)]
pub struct Layout(Vec<(PatchBox, Composite)>);

/// Most leaves of one box: beyond, the box keeps the standard pressure (counted unsettled).
pub const MAX_LEAVES: usize = 20_000;

/// What the refinement of the last evaluation did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RefinedSummary {
    pub patches: usize,
    /// Leaves of all boxes.
    pub leaves: usize,
    /// Boxes whose refined film did not settle (or exceeded [`MAX_LEAVES`]).
    pub unsettled: usize,
    /// Standard cells of all boxes.
    pub cells: usize,
    /// The share of the boxes' load (fluid above the cavitation pressure and correction
    /// stress on their cells) that the fluid carries (1 without boxes).
    pub support: f64,
}

/// One patch's box on its adaptive levels, with what the balance's film gives each leaf.
struct RefinedBox {
    place: PatchBox,
    /// The box and its ring as standard cells (bilinear interpolation of the standard
    /// pressure onto the border).
    ring: Level,
    composite: Composite,
    /// Per leaf: the film's change per unit of each axis velocity, `-dh/dt / e_dot_q`, and its
    /// other rate (translating features, elastic deformation), m/s; both 0 where collapsed.
    weights: Vec<[f64; 4]>,
    rate: Vec<f64>,
    /// Per leaf its standard cell.
    owner: Vec<usize>,
    /// The film at each face's middle, m.
    face_film: Vec<f64>,
    /// With elastic leaves: their half-space's coefficients and the pressure it is relative
    /// to, per leaf.
    kernel: Option<(LeafKernel, Vec<f64>)>,
    /// Per border point: the pressure of a gap end it lies on, or where beyond the face (at
    /// the centre of the standard cell there, m in the ring's coordinates) the standard
    /// pressure is taken, and the film there.
    border: Vec<Border>,
    /// With the oil's compressibility: per leaf the pressure at the step's start and
    /// `1 / (K dt)`, 1/(Pa s).
    storage: Option<(Vec<f64>, Vec<f64>)>,
    /// The box's standard cells.
    cells: Vec<usize>,
    /// The oil's temperature in the box, K.
    temperature: f64,
    /// The rigid leaves' last Newton Jacobian, for the chord steps of the balance's next
    /// evaluations (made anew with the refinement at every balance, so that a restored
    /// state solves the same way).
    jacobian: RefCell<Option<KeptStep>>,
}

/// Where a border face of a box takes its pressure.
#[derive(Debug, Clone, Copy)]
enum Border {
    /// On the face, a gap end's pressure.
    End(f64),
    /// The standard pressure at `(x, y)` in the ring, half a standard cell beyond the face
    /// (`distance`), where the film is `h`.
    Beyond {
        x: f64,
        y: f64,
        distance: f64,
        h: f64,
    },
}

/// The refinement of one balance: the boxes of its film, and the leaves' pressure of the last
/// evaluation (the next one's start).
pub struct Refinement<'a> {
    grid: &'a GapGrid,
    fluid: &'a Fluid,
    cond: FlowConditions,
    p_cav: f64,
    boxes: Vec<RefinedBox>,
    last: RefCell<Vec<Vec<f64>>>,
    summary: RefCell<RefinedSummary>,
}

impl<'a> Refinement<'a> {
    /// The boxes of `film` on `grid` (the patches of film thinner than `GROWTH_FILMS h_min`),
    /// refined by `hd`; `rigid(theta, y)`: the rigid film of the piston's axis (m, at the
    /// angle, rad, and the distance from the DC end, m), which the refined cells sample
    /// exactly (the rest of `film` bilinearly); `other_rate`: per standard cell the film's
    /// rate besides the axis motion, m/s; `memory`: the step's start (with the oil's compressibility; `None`: a
    /// steady film); `layout`: boxes and leaves to keep (the coupling's later iterates of an
    /// instant keep its first one's, so that the refined pressure follows the deformation
    /// continuously), else found in `film`; `temperature(cells)`: the oil's temperature over a
    /// box's cells, K; `elastic`: the leaves' half-space (`None`: rigid leaves).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        grid: &'a GapGrid,
        film: &Film,
        rigid: impl Fn(f64, f64) -> f64,
        cond: FlowConditions,
        fluid: &'a Fluid,
        hd: &HdParams,
        other_rate: &[f64],
        memory: Option<LeafMemory>,
        layout: Option<&Layout>,
        elastic: Option<LeafElasticity>,
        temperature: impl Fn(&[usize]) -> f64,
    ) -> Self {
        let h_min = cond.h_min;
        let h = &film.h.values;
        let thin: Vec<f64> = h
            .iter()
            .map(|&h| f64::from(u8::from(h < GROWTH_FILMS * h_min)))
            .collect();
        let (dx, dy, dtheta) = (grid.dx(), grid.dy(), grid.dtheta());
        let mut previous: HashMap<usize, Vec<LeafPressure>> = HashMap::new();
        for leaf in memory.iter().flat_map(|m| m.leaves) {
            previous.entry(leaf.cell).or_default().push(*leaf);
        }
        let rest: Vec<f64> = (0..grid.len())
            .map(|k| {
                let (i, j) = (k % grid.n_circ, k / grid.n_circ);
                h[k] - rigid(grid.theta(i), grid.y(j))
            })
            .collect();
        let box_cells = |place: &PatchBox| -> Vec<usize> {
            (0..place.ny)
                .flat_map(|jj| (0..place.nx).map(move |ii| (ii + 1, jj + 1)))
                .map(|(ii, jj)| place.ring_cell(grid, ii, jj))
                .collect()
        };
        let kept: Vec<(PatchBox, Option<Composite>)> = match layout {
            Some(layout) => layout
                .0
                .iter()
                .map(|(place, composite)| (*place, Some(composite.clone())))
                .collect(),
            None => patches(&grid.topology(), &thin, h, h_min)
                .iter()
                .map(|patch| (PatchBox::around(grid, patch), None))
                .collect(),
        };
        let boxes = kept
            .into_iter()
            .map(|(place, kept)| {
                // The film anywhere in the box: the rigid film exactly (it is curved, and
                // thinnest, where the piston nears the bore), the rest (profiles, deformation)
                // bilinear between the standard cells.
                let ring = place.ring_level(grid, place.ring(grid, &rest));
                let in_ring = |v: &[f64], x: f64, y: f64| ring.interpolate(v, dx + x, dy + y);
                let film_at = |x: f64, y: f64| {
                    let theta = (place.i0 as f64 + x / dx) * dtheta;
                    rigid(theta, place.j0 as f64 * dy + y) + in_ring(&ring.h, x, y)
                };
                let composite = match kept {
                    // The leaves kept, their film sampled anew.
                    Some(mut composite) => {
                        composite.film = composite
                            .leaves
                            .iter()
                            .map(|l| film_at(l.x, l.y).max(h_min))
                            .collect();
                        composite
                    }
                    None => Composite::refine(
                        place.nx,
                        place.ny,
                        (dx, dy),
                        |x, y| film_at(x, y).max(h_min),
                        hd.threshold,
                        hd.levels,
                    ),
                };
                let face_film = composite
                    .face_points()
                    .into_iter()
                    .map(|(x, y)| film_at(x, y).max(h_min))
                    .collect();
                let rates = place.ring(grid, other_rate);
                let (mut weights, mut rate, mut owner) = (Vec::new(), Vec::new(), Vec::new());
                for leaf in &composite.leaves {
                    let open = open_share(film_at(leaf.x, leaf.y), h_min, cond.collapse_band);
                    let theta = (place.i0 as f64 + leaf.x / dx) * dtheta;
                    let s = (place.j0 as f64 * dy + leaf.y) / grid.length;
                    let (sin, cos) = theta.sin_cos();
                    weights.push(
                        [(1.0 - s) * cos, (1.0 - s) * sin, s * cos, s * sin].map(|w| open * w),
                    );
                    rate.push(open * in_ring(&rates, leaf.x, leaf.y));
                    let (i, j) = ((leaf.x / dx) as usize, (leaf.y / dy) as usize);
                    owner.push(place.ring_cell(grid, i + 1, j + 1));
                }
                let width = place.nx as f64 * dx;
                let border = composite
                    .border
                    .iter()
                    .map(|&(x, y)| {
                        let (bx, by, distance) = if x <= 0.0 {
                            (x - 0.5 * dx, y, 0.5 * dx)
                        } else if x >= width {
                            (x + 0.5 * dx, y, 0.5 * dx)
                        } else if y <= 0.0 {
                            if place.j0 == 0 {
                                return Border::End(cond.p_dc);
                            }
                            (x, y - 0.5 * dy, 0.5 * dy)
                        } else {
                            if place.j0 + place.ny == grid.n_axial {
                                return Border::End(cond.p_case);
                            }
                            (x, y + 0.5 * dy, 0.5 * dy)
                        };
                        Border::Beyond {
                            x: dx + bx,
                            y: dy + by,
                            distance,
                            h: film_at(bx, by).max(h_min),
                        }
                    })
                    .collect();
                let cells = box_cells(&place);
                let t_box = temperature(&cells);
                let storage = memory.map(|m| {
                    let prev = place.ring(grid, m.p_prev);
                    let p_prev: Vec<f64> = composite
                        .leaves
                        .iter()
                        .zip(&owner)
                        .map(|(l, k)| {
                            // Where the leaf's centre lies in its cell: the leaf there a step
                            // ago, else the standard pressure then.
                            let (u, v) =
                                (l.x / dx - (l.x / dx).floor(), l.y / dy - (l.y / dy).floor());
                            previous
                                .get(k)
                                .and_then(|old| old.iter().find(|o| o.contains(u, v)))
                                .map_or_else(|| in_ring(&prev, l.x, l.y), |o| o.p)
                        })
                        .collect();
                    let per_k_dt = p_prev
                        .iter()
                        .map(|&p| 1.0 / (fluid.state(p, t_box).bulk_modulus * m.dt))
                        .collect();
                    (p_prev, per_k_dt)
                });
                let kernel = elastic
                    .filter(|_| composite.len() <= COUPLED_CELLS)
                    .map(|e| {
                        let kernel = LeafKernel::new(&e.half_space, &composite);
                        if e.relative {
                            let kernel =
                                kernel.relative_to_cell_means(&composite, &owner, grid.cell_area());
                            (kernel, vec![0.0; composite.len()])
                        } else {
                            (kernel, vec![e.p_case; composite.len()])
                        }
                    });
                RefinedBox {
                    place,
                    ring,
                    temperature: t_box,
                    composite,
                    weights,
                    rate,
                    owner,
                    face_film,
                    kernel,
                    border,
                    storage,
                    cells,
                    jacobian: RefCell::new(None),
                }
            })
            .collect::<Vec<_>>();
        let summary = RefinedSummary {
            patches: boxes.len(),
            leaves: boxes.iter().map(|b| b.composite.len()).sum(),
            cells: boxes.iter().map(|b| b.cells.len()).sum(),
            unsettled: 0,
            support: 1.0,
        };
        Self {
            grid,
            fluid,
            cond,
            p_cav: cond.p_cav.unwrap_or(f64::NEG_INFINITY),
            // The first evaluation starts from the leaves' pressure a step ago.
            last: RefCell::new(
                boxes
                    .iter()
                    .map(|b| b.storage.as_ref().map_or_else(Vec::new, |(p, _)| p.clone()))
                    .collect(),
            ),
            boxes,
            summary: RefCell::new(summary),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// What the last evaluation's refinement did.
    pub fn summary(&self) -> RefinedSummary {
        *self.summary.borrow()
    }

    /// [`Self::summary`] with the share of the boxes' load the fluid of the pressure `p`
    /// carries against the correction stress `sigma(k)` (Pa) of each standard cell.
    pub fn summary_with_support(&self, p: &[f64], sigma: impl Fn(usize) -> f64) -> RefinedSummary {
        let mut cells: Vec<usize> = self.boxes.iter().flat_map(|b| b.cells.clone()).collect();
        cells.sort_unstable();
        cells.dedup();
        let area = self.grid.cell_area();
        let fluid: f64 = cells
            .iter()
            .map(|&k| (p[k] - self.p_cav).max(0.0) * area)
            .sum();
        let contact: f64 = cells.iter().map(|&k| sigma(k) * area).sum();
        let mut summary = self.summary();
        summary.support = if fluid + contact > 0.0 {
            fluid / (fluid + contact)
        } else {
            1.0
        };
        summary
    }

    /// Its boxes and leaves.
    pub fn layout(&self) -> Layout {
        Layout(
            self.boxes
                .iter()
                .map(|b| (b.place, b.composite.clone()))
                .collect(),
        )
    }

    /// The leaves of the last evaluation whose box settled, as the state keeps them.
    pub fn leaves(&self) -> Vec<LeafPressure> {
        let (dx, dy) = (self.grid.dx(), self.grid.dy());
        let last = self.last.borrow();
        let mut kept = Vec::new();
        for (b, p) in self.boxes.iter().zip(last.iter()) {
            if p.len() != b.composite.len() {
                continue;
            }
            for ((leaf, &cell), &p) in b.composite.leaves.iter().zip(&b.owner).zip(p) {
                let (u, v) = (leaf.x / dx, leaf.y / dy);
                let (cu, cv) = (u.floor(), v.floor());
                kept.push(LeafPressure {
                    cell,
                    rect: [
                        (u - cu - 0.5 * leaf.hx / dx).clamp(0.0, 1.0),
                        (v - cv - 0.5 * leaf.hy / dy).clamp(0.0, 1.0),
                        leaf.hx / dx,
                        leaf.hy / dy,
                    ],
                    p,
                });
            }
        }
        kept
    }

    /// The refined pressure of the axis velocities `e_dot` into the standard pressure `p`
    /// (solved for them on the standard grid): each box's cells take the mean of their leaves'
    /// pressure where its refined film settles.
    pub fn apply(&self, e_dot: &Vec4, p: &mut [f64]) {
        let mut unsettled = 0;
        let mut last = self.last.borrow_mut();
        let (dx, dy) = (self.grid.dx(), self.grid.dy());
        for (b, last) in self.boxes.iter().zip(last.iter_mut()) {
            let n = b.composite.len();
            if n > MAX_LEAVES {
                unsettled += 1;
                continue;
            }
            let p_ring = b.place.ring(self.grid, p);
            let (mut border, mut beyond) = (Vec::new(), Vec::new());
            for point in &b.border {
                match *point {
                    Border::End(p_end) => {
                        border.push(p_end);
                        beyond.push((1.0, 0.0));
                    }
                    Border::Beyond { x, y, distance, h } => {
                        let p_b = b.ring.interpolate(&p_ring, x, y);
                        let (cond, _, _) = cell_state(self.fluid, b.temperature, p_b, h, 0.0);
                        border.push(p_b);
                        beyond.push((cond, distance));
                    }
                }
            }
            let dh_dt: Vec<f64> = b
                .weights
                .iter()
                .zip(&b.rate)
                .map(|(w, r)| r - (0..4).map(|q| e_dot[q] * w[q]).sum::<f64>())
                .collect();
            if last.len() != n {
                *last = b
                    .composite
                    .leaves
                    .iter()
                    .map(|l| {
                        b.ring
                            .interpolate(&p_ring, dx + l.x, dy + l.y)
                            .max(self.p_cav)
                    })
                    .collect();
            }
            let problem = CompositeProblem {
                grid: &b.composite,
                h0: &b.composite.film,
                dh_dt: &dh_dt,
                u: (0.5 * self.cond.u, 0.5 * self.cond.v),
                border: &border,
                fluid: self.fluid,
                temperature: b.temperature,
                p_cav: self.p_cav,
                elastic: b.kernel.as_ref().map(|(k, p)| (k, p.as_slice())),
                beyond: Some(&beyond),
                // The faces' own film is the rigid one; elastic leaves' faces take the mean.
                face_film: b.kernel.is_none().then_some(b.face_film.as_slice()),
                film_floor: Some(self.cond.h_min),
                kept: Some(&b.jacobian),
                storage: b
                    .storage
                    .as_ref()
                    .map(|(p, c)| (p.as_slice(), c.as_slice())),
            };
            let film = problem.solve(0.0, last);
            if !film.converged {
                unsettled += 1;
                continue;
            }
            let area = dx * dy;
            for &k in &b.cells {
                p[k] = 0.0;
            }
            for ((leaf, &k), pl) in b.composite.leaves.iter().zip(&b.owner).zip(&film.p) {
                p[k] += pl * leaf.area() / area;
            }
            *last = film.p;
        }
        self.summary.borrow_mut().unsettled = unsettled;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::assembly::CellProperties;
    use crate::film::floor::PressureSolver;
    use crate::film::reynolds::ReynoldsSolver;
    use crate::film::thickness::rigid_thickness;
    use crate::params::{FluidModel, FluidParams, HdModel};

    const AXIS: [f64; 4] = [9.8e-6, 0.0, 8e-6, 0.0];

    fn rigid_film(grid: &GapGrid, theta: f64, y: f64) -> f64 {
        rigid_thickness(10e-6, &Vec4::from(AXIS), y / grid.length, theta.sin_cos())
    }

    /// A tilted piston close to the bore at its DC end: the thin film there is a patch.
    fn setup(e_dot: Vec4) -> (GapGrid, Film, FlowConditions, Fluid, Vec<f64>) {
        setup_on(36, 24, AXIS, e_dot)
    }

    fn setup_on(
        nc: usize,
        na: usize,
        axis: [f64; 4],
        e_dot: Vec4,
    ) -> (GapGrid, Film, FlowConditions, Fluid, Vec<f64>) {
        let grid = GapGrid::new(nc, na, 9.5e-3, 30e-3);
        let c = 10e-6;
        let film = Film::rigid(&grid, c, &Vec4::from(axis));
        let fluid = Fluid::new(FluidParams {
            model: FluidModel::Constant,
            ..FluidParams::default()
        });
        let s = fluid.state(1e5, 323.15);
        let props = CellProperties::uniform(&grid, s.mu, s.rho);
        let cond = FlowConditions {
            u: 2.0,
            v: -1.0,
            p_dc: 2e7,
            p_case: 1e5,
            h_min: 0.1e-6,
            collapse_band: 0.0,
            p_cav: Some(2e4),
        };
        let mut solver = ReynoldsSolver::new(&grid, PressureSolver::Direct).unwrap();
        solver.prepare(&grid, &film, &props, &cond);
        let mut p = vec![1e5; grid.len()];
        solver.solve(&e_dot, &mut p).unwrap();
        (grid, film, cond, fluid, p)
    }

    /// The refinement of `film` with rigid leaves (`levels`, `threshold`, the step's
    /// `memory`), applied for `e_dot` to the standard pressure `p`, every box settled: the
    /// pressure with the refined boxes, and the refinement.
    #[allow(clippy::too_many_arguments)]
    fn refine_rigid<'a>(
        grid: &'a GapGrid,
        film: &Film,
        rigid: impl Fn(f64, f64) -> f64,
        (cond, fluid): (FlowConditions, &'a Fluid),
        (levels, threshold): (usize, f64),
        memory: Option<LeafMemory>,
        e_dot: Vec4,
        p: &[f64],
    ) -> (Vec<f64>, Refinement<'a>) {
        let hd = HdParams {
            model: HdModel::Integrated,
            levels,
            threshold,
            half_space: false,
        };
        let rate = vec![0.0; grid.len()];
        let r = Refinement::new(
            grid,
            film,
            rigid,
            cond,
            fluid,
            &hd,
            &rate,
            memory,
            None,
            None,
            |_| 323.15,
        );
        let mut q = p.to_vec();
        r.apply(&e_dot, &mut q);
        assert_eq!(r.summary().unsettled, 0);
        (q, r)
    }

    fn refined(e_dot: Vec4, threshold: f64, levels: usize) -> (Vec<f64>, Vec<f64>, Vec<usize>) {
        let (grid, film, cond, fluid, p) = setup(e_dot);
        let rigid = |theta: f64, y: f64| rigid_film(&grid, theta, y);
        let (q, refinement) = refine_rigid(
            &grid,
            &film,
            rigid,
            (cond, &fluid),
            (levels, threshold),
            None,
            e_dot,
            &p,
        );
        assert_eq!(refinement.summary().patches, 1);
        let cells = refinement.boxes[0].cells.clone();
        (p, q, cells)
    }

    #[test]
    fn an_unrefined_box_keeps_the_standard_pressure() {
        // Nothing non-uniform enough to refine: the box's leaves are its standard cells, and
        // the composite solve with the standard pressure beyond its border is the standard
        // solve there, with and without a squeeze.
        for e_dot in [Vec4::zeros(), Vec4::new(-2e-4, 0.0, 1e-4, 0.0)] {
            let (p, q, cells) = refined(e_dot, 0.99, 1);
            let p_max = cells.iter().fold(0.0f64, |m, &k| m.max(p[k]));
            for &k in &cells {
                assert!(
                    (p[k] - q[k]).abs() <= 2e-3 * p_max,
                    "{e_dot:?} cell {k}: {} against {}",
                    q[k],
                    p[k]
                );
            }
        }
    }

    #[test]
    fn a_settled_refined_film_stays_settled_over_a_short_step() {
        // The leaves' storage takes each leaf's pressure a step ago from the leaf of the
        // state that holds its centre: a refined film that remembers its own settled
        // pressure keeps it over a step short enough for the storage to dominate; with the
        // coarse pressure interpolated instead it is pulled towards that.
        let e_dot = Vec4::zeros();
        let (grid, film, cond, fluid, p) = setup_on(36, 24, AXIS, e_dot);
        let rigid = |theta: f64, y: f64| rigid_film(&grid, theta, y);
        let refine = |memory: Option<LeafMemory>| {
            let (q, r) = refine_rigid(
                &grid,
                &film,
                rigid,
                (cond, &fluid),
                (3, 0.05),
                memory,
                e_dot,
                &p,
            );
            (q, r.leaves(), r.summary().leaves)
        };
        let (settled, leaves, n) = refine(None);
        assert!(n > 100, "{n} leaves");
        let p_max = leaves.iter().fold(0.0f64, |m, l| m.max(l.p));
        let remembered = LeafMemory {
            dt: 1e-9,
            p_prev: &settled,
            leaves: &leaves,
        };
        let (_, kept, _) = refine(Some(remembered));
        for (a, b) in leaves.iter().zip(&kept) {
            assert_eq!((a.cell, a.rect), (b.cell, b.rect));
            assert!((a.p - b.p).abs() <= 1e-6 * p_max, "{a:?} {b:?}");
        }
        let coarse = LeafMemory {
            dt: 1e-9,
            p_prev: &settled,
            leaves: &[],
        };
        let (_, pulled, _) = refine(Some(coarse));
        let moved = leaves
            .iter()
            .zip(&pulled)
            .fold(0.0f64, |m, (a, b)| m.max((a.p - b.p).abs()));
        assert!(moved > 1e-2 * p_max, "{moved} of {p_max}");
    }

    #[test]
    fn the_refined_box_converges_to_the_standard_grid_refined_everywhere() {
        // A piston edge 50 nm from the bore, squeezing: the load near it on the standard grid
        // falls as the whole grid is refined (the coarse cells overestimate what the thin film
        // carries). Refining the thin film's box alone follows: each level closer to the
        // finest standard grid's load, three levels within 3 % of it.
        let axis = [9.95e-6, 0.0, 8e-6, 0.0];
        let e_dot = Vec4::new(-2e-4, 0.0, 1e-4, 0.0);
        // The load on |theta| < 30°, y < 3 mm (the box and around it), towards theta = 0.
        let near_edge = |grid: &GapGrid, p: &[f64]| -> f64 {
            let mut load = 0.0;
            for j in (0..grid.n_axial).filter(|&j| grid.y(j) < 3e-3) {
                for i in 0..grid.n_circ {
                    let theta = grid.theta(i);
                    if theta.cos() > 30f64.to_radians().cos() {
                        load += (p[grid.index(i, j)] - 2e4) * grid.cell_area() * theta.cos();
                    }
                }
            }
            load
        };
        let (fine, _, _, _, p) = setup_on(36 * 8, 30 * 8, axis, e_dot);
        let reference = near_edge(&fine, &p);
        let (grid, film, cond, fluid, p) = setup_on(36, 30, axis, e_dot);
        let rigid = |theta: f64, y: f64| {
            rigid_thickness(10e-6, &Vec4::from(axis), y / grid.length, theta.sin_cos())
        };
        let mut error = near_edge(&grid, &p) / reference - 1.0;
        assert!(error > 0.1, "the coarse grid is {error:+.3} off");
        for levels in 1..=3 {
            let (q, _) = refine_rigid(
                &grid,
                &film,
                rigid,
                (cond, &fluid),
                (levels, 0.05),
                None,
                e_dot,
                &p,
            );
            let refined = near_edge(&grid, &q) / reference - 1.0;
            assert!(
                refined.abs() < error.abs(),
                "{levels} levels: {refined:+.4} after {error:+.4}"
            );
            error = refined;
        }
        assert!(error.abs() < 0.03, "three levels {error:+.4} off");
    }
}
