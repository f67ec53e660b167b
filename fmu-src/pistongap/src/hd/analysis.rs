//! The patch analysis of the thesis' ch. 5 (physics.md §11, Fig. 5.7): at an instant of the
//! standard model, each patch's film resolved on refined cells with the half-space, its
//! vertical offset lowered step by step until it carries the load the standard model put on
//! the patch (fluid and contact) or collapses; per patch the share of that load the refined
//! film carries.
//!
//! The half-space carries the pressure the refined film adds to what the standard surfaces'
//! deformation already carries (5.2): the film pressure with deformation on, with the contact
//! stress where it loads the solids (the iterative correction); with rigid standard surfaces
//! the whole pressure above the case's.
//!
//! The patch's box is refined adaptively (up to `levels` levels where the film's `U_h`
//! exceeds `hd_threshold`, [`crate::hd::composite`]), the leaves of all levels solved
//! together. Named simplifications: the refined film is steady at the instant (no squeeze);
//! the part of the film that translates with the piston (a piston profile) is not carried
//! into the patch separately (no translational squeeze there);
//! the surfaces slide at the piston's spin and stroke speeds; the oil has one temperature per
//! patch (with heat, the film's mean over the patch's box; else the isothermal model's
//! `T_film`).

use crate::Inputs;
use crate::fields::GapFields;
use crate::fluid::Fluid;
use crate::grid::GapGrid;
use crate::hd::composite::{Composite, CompositeProblem, LeafKernel};
use crate::hd::halfspace::HalfSpace;
use crate::hd::levels::Level;
use crate::hd::patch::{Patch, patches};
use crate::hd::solve::{COUPLED_CELLS, PatchFilm, RefinedFilm};
use crate::motion::kinematics::piston_motion;
use crate::params::{CorrectionMethod, Geometry, Parameters};

/// One patch at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct PatchReport {
    /// Standard cells of the patch and of them with correction stress.
    pub cells: usize,
    pub seeds: usize,
    /// The load the standard model put on the patch's box (fluid above the cavitation
    /// pressure, and contact), N; what the refined film carries at its best offset, N; their
    /// ratio (1 when carried).
    pub required: f64,
    pub carried: f64,
    pub share: f64,
    /// The refined film's smallest value at that offset, and the offset, m.
    pub smallest_film: f64,
    pub offset: f64,
    /// Whether the refined film's pressure settled at that offset, and in how many sweeps.
    pub converged: bool,
    pub sweeps: usize,
    /// Leaves of the patch's adaptive levels (cells of every level not refined further).
    pub refined_cells: usize,
}

/// The box of standard cells around a patch, with one cell more on each side (the columns
/// periodic, the rows within the gap): its first column, columns, first row and rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PatchBox {
    pub i0: usize,
    pub nx: usize,
    pub j0: usize,
    pub ny: usize,
}

impl PatchBox {
    pub(crate) fn around(grid: &GapGrid, patch: &Patch) -> Self {
        let (nc, na) = (grid.n_circ, grid.n_axial);
        let mut used = vec![false; nc];
        let (mut j_lo, mut j_hi) = (na, 0);
        for &k in &patch.cells {
            used[k % nc] = true;
            j_lo = j_lo.min(k / nc);
            j_hi = j_hi.max(k / nc);
        }
        // The columns: the circular interval left when the longest run of unused ones is cut.
        let (mut best_gap, mut best_end, mut run) = (0, 0, 0);
        for i in 0..2 * nc {
            if used[i % nc] {
                run = 0;
            } else {
                run += 1;
                if run > best_gap && run <= nc {
                    (best_gap, best_end) = (run, i % nc);
                }
            }
        }
        let (i0, columns) = if best_gap == 0 {
            (0, nc)
        } else {
            ((best_end + 1) % nc, nc - best_gap)
        };
        let (i0, nx) = if columns + 2 <= nc {
            ((i0 + nc - 1) % nc, columns + 2)
        } else {
            (i0, columns)
        };
        let j0 = j_lo.saturating_sub(1);
        let j1 = (j_hi + 1).min(na - 1);
        Self {
            i0,
            nx,
            j0,
            ny: j1 - j0 + 1,
        }
    }

    /// The standard cell of the box's cell `(ii, jj)`, counted from the ring one cell around
    /// it (`ii, jj` from 0 to `nx + 1`, `ny + 1`; rows beyond the gap's ends held at them).
    pub(crate) fn ring_cell(&self, grid: &GapGrid, ii: usize, jj: usize) -> usize {
        let j = (self.j0 + jj).saturating_sub(1).min(grid.n_axial - 1);
        let i = (self.i0 + ii + grid.n_circ - 1) % grid.n_circ;
        grid.index(i, j)
    }

    /// The values of `f` on the box's cells and the ring around them, row-major.
    pub(crate) fn ring(&self, grid: &GapGrid, f: &[f64]) -> Vec<f64> {
        let mut v = Vec::with_capacity((self.nx + 2) * (self.ny + 2));
        for jj in 0..self.ny + 2 {
            for ii in 0..self.nx + 2 {
                v.push(f[self.ring_cell(grid, ii, jj)]);
            }
        }
        v
    }

    /// The box and its ring as a level of standard cells with the film `h` (for bilinear
    /// interpolation: the box's corner is one cell in).
    pub(crate) fn ring_level(&self, grid: &GapGrid, h: Vec<f64>) -> Level {
        let (nx, ny) = (self.nx + 2, self.ny + 2);
        Level {
            nx,
            ny,
            hx: grid.dx(),
            hy: grid.dy(),
            active: vec![true; nx * ny],
            h,
        }
    }
}

/// The piston surface's speed at shaft angle `phi` (rad) with `inputs`, the `surface_speed`
/// of [`analyse`]: around the bore (the spin at the piston's radius) and along it (the
/// stroke, into the bore towards the DC end, so against the grid's `y`), m/s.
pub fn surface_speed(g: &Geometry, phi: f64, inputs: &Inputs) -> (f64, f64) {
    (
        g.speed_k * inputs.shaft_speed * 0.5 * g.d_k,
        -piston_motion(g, phi, inputs.shaft_speed, inputs.swash_angle).velocity,
    )
}

/// The patches of the standard model's instant `fields` analysed on refined cells (up to
/// `levels` halvings of the standard cells where the film is non-uniform). `surface_speed`: the piston's surface speed
/// around the bore (spin) and along it (stroke, towards the case end positive), m/s.
pub fn analyse(
    fields: &GapFields,
    params: &Parameters,
    fluid: &Fluid,
    surface_speed: (f64, f64),
    levels: usize,
) -> Vec<PatchReport> {
    let grid = &fields.grid;
    let get = |name: &str| fields.get(name).expect("a field of the model");
    let (film, pressure, sigma) = (get("film_m"), get("pressure_Pa"), get("contact_stress_Pa"));
    // With heat, the film's temperature field (else the isothermal model's one temperature).
    let film_temperature = fields.get("temperature_film_K");
    let h_min = params.h_min;
    let m = params.materials;
    let half_space = HalfSpace::two_bodies(m.e_k, m.nu_k, m.e_b, m.nu_b);
    let found = patches(&grid.topology(), sigma, film, h_min);
    found
        .iter()
        .map(|patch| {
            let bx = PatchBox::around(grid, patch);
            let (nx0, ny0) = (bx.nx, bx.ny);
            let ring = |f: &[f64]| bx.ring(grid, f);
            let coarse = bx.ring_level(grid, ring(film));
            let (p_ring, sigma_ring) = (ring(pressure), ring(sigma));
            // What the standard surfaces' deformation already carries (5.2): their film
            // pressure with deformation on, and the contact stress where it loads the solids
            // (the iterative correction); nothing above the case pressure when rigid.
            let d = &params.deformation;
            let stress_loads = d.enabled && params.contact.method == CorrectionMethod::Iterative;
            let carried_already: Vec<f64> = if d.enabled {
                p_ring
                    .iter()
                    .zip(&sigma_ring)
                    .map(|(p, s)| if stress_loads { p + s } else { *p })
                    .collect()
            } else {
                vec![params.p_case; p_ring.len()]
            };
            let loaded: Vec<f64> = p_ring.iter().zip(&sigma_ring).map(|(p, s)| p + s).collect();
            // The box's adaptive levels, in the ring's coordinates one standard cell in.
            let (x0, y0) = (grid.dx(), grid.dy());
            let in_ring = |v: &[f64], (x, y): (f64, f64)| coarse.interpolate(v, x0 + x, y0 + y);
            let composite = Composite::refine(
                nx0,
                ny0,
                (grid.dx(), grid.dy()),
                |x, y| in_ring(&coarse.h, (x, y)),
                params.hd.threshold,
                levels,
            );
            let leaves = &composite.leaves;
            let on_leaves =
                |v: &[f64]| -> Vec<f64> { leaves.iter().map(|l| in_ring(v, (l.x, l.y))).collect() };
            let h0 = &composite.film;
            let required_field = on_leaves(&loaded);
            let p_std = on_leaves(&carried_already);
            let start: Vec<f64> = on_leaves(&p_ring)
                .iter()
                .map(|p| p.max(params.p_cav))
                .collect();
            let border: Vec<f64> = composite
                .border
                .iter()
                .map(|&q| in_ring(&p_ring, q))
                .collect();
            let dh_dt = vec![0.0; composite.len()];
            // One oil temperature per patch: the film's mean over the box's standard cells.
            let temperature = film_temperature.map_or(params.fluid.t_film, |t| {
                let box_t = ring(t);
                box_t.iter().sum::<f64>() / box_t.len() as f64
            });
            let analysed = composite.len() <= COUPLED_CELLS;
            let kernel = analysed.then(|| LeafKernel::new(&half_space, &composite));
            let problem = CompositeProblem {
                grid: &composite,
                h0,
                dh_dt: &dh_dt,
                u: (0.5 * surface_speed.0, 0.5 * surface_speed.1),
                border: &border,
                fluid,
                temperature,
                p_cav: params.p_cav,
                elastic: kernel.as_ref().map(|k| (k, p_std.as_slice())),
                beyond: None,
                storage: None,
                face_film: None,
                film_floor: None,
                kept: None,
            };
            let required = required_field
                .iter()
                .zip(leaves)
                .map(|(p, leaf)| (p - params.p_cav) * leaf.area())
                .sum::<f64>();
            let smallest = h0.iter().fold(f64::MAX, |m, &h| m.min(h));
            let report = |share: f64, best: Option<&PatchFilm>| PatchReport {
                cells: patch.cells.len(),
                seeds: patch.seeds,
                required,
                carried: best.map_or(0.0, |b| b.load),
                share,
                smallest_film: best
                    .map_or(smallest, |b| b.h.iter().fold(f64::MAX, |m, &h| m.min(h))),
                offset: best.map_or(0.0, |b| b.offset),
                converged: best.is_some_and(|b| b.converged),
                sweeps: best.map_or(0, |b| b.sweeps),
                refined_cells: composite.len(),
            };
            if !analysed {
                // Beyond the coupled solve the relaxation does not settle (and takes minutes):
                // the patch is reported, not analysed.
                return report(0.0, None);
            }
            let offset_start = (3.0 * h_min - smallest).max(0.0);
            let (share, best) = problem.support(required, offset_start, 0.25 * h_min, &start);
            report(share, Some(&best))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PistonGapModel;

    #[test]
    fn the_patches_of_a_collapsing_film_are_analysed_with_open_refined_films() {
        // The rigid film of the reference point penetrates the bore during the displacement
        // stroke: patches, each analysed one level finer.
        let mut params = Parameters::default();
        params.numerics.n_circ = 35;
        params.numerics.n_axial = 25;
        let mut model = PistonGapModel::new(params).unwrap();
        let inputs = Inputs::reference_pump;
        model.initialize(&inputs(0.0)).unwrap();
        let h = 1f64.to_radians() / inputs(0.0).shaft_speed;
        let mut reports = Vec::new();
        for step in 1..=90 {
            model.do_step(h, &inputs(model.state().phi)).unwrap();
            if step == 90 {
                let phi = model.state().phi;
                let speeds = surface_speed(&params.geometry, phi, &inputs(phi));
                let fluid = Fluid::new(params.fluid);
                reports.extend(analyse(&model.fields(), &params, &fluid, speeds, 1));
            }
        }
        assert!(
            !reports.is_empty(),
            "the coarse rigid film collapses somewhere"
        );
        for r in &reports {
            assert!(r.required > 0.0 && r.carried > 0.0, "{r:?}");
            assert!((0.0..=1.0).contains(&r.share), "{r:?}");
            assert!(
                r.smallest_film > 0.0,
                "the best refined film is open: {r:?}"
            );
            assert!(r.seeds >= 1 && r.cells >= r.seeds);
        }
    }

    #[test]
    fn with_heat_the_patch_oil_is_at_the_film_temperature() {
        // Roelands oil: the same instant with the film 40 K hotter than `T_film` (as a heat
        // model's field would say) asks the same load and carries less at the same offset.
        let mut params = Parameters::default();
        params.numerics.n_circ = 35;
        params.numerics.n_axial = 25;
        params.fluid.model = crate::params::FluidModel::RoelandsDowsonHigginson;
        let mut model = PistonGapModel::new(params).unwrap();
        let inputs = Inputs::reference_pump;
        model.initialize(&inputs(0.0)).unwrap();
        let h = 30f64.to_radians() / inputs(0.0).shaft_speed;
        let fluid = Fluid::new(params.fluid);
        // The first communication point with a patch.
        let cold = (0..12)
            .find_map(|_| {
                model.do_step(h, &inputs(model.state().phi)).unwrap();
                let fields = model.fields();
                let sigma = fields.get("contact_stress_Pa").unwrap();
                sigma.iter().any(|&s| s > 0.0).then_some(fields)
            })
            .expect("the rigid film collapses somewhere over a revolution");
        let phi = cold.shaft_angle;
        let speeds = surface_speed(&params.geometry, phi, &inputs(phi));
        let mut hot = cold.clone();
        let n = hot.grid.len();
        hot.cells
            .push(("temperature_film_K", vec![params.fluid.t_film + 40.0; n]));
        let (a, b) = (
            analyse(&cold, &params, &fluid, speeds, 1),
            analyse(&hot, &params, &fluid, speeds, 1),
        );
        assert!(!a.is_empty() && a.len() == b.len());
        for (a, b) in a.iter().zip(&b) {
            assert_eq!(a.required, b.required);
            assert!(b.carried < a.carried || b.share < a.share, "{a:?} {b:?}");
        }
    }
}
