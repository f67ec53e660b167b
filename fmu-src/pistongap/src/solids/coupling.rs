//! The pressure–deformation coupling (physics.md §7; thesis §3.2): the film pressure, with the
//! chamber and case pressures, deforms the bushing (or the block around the bore) and the
//! piston through their influence matrices; the deformed film changes the pressure. At every
//! instant [`Solids::couple`] iterates the two to a fixed point.
//!
//! The rigid motion of the piston axis over the gap is removed from the deformation
//! ([`remove_axis_motion`]): the force balance finds that motion itself.

use crate::Vec4;
use crate::error::ModelError;
use crate::film::Film;
use crate::grid::GapGrid;
use crate::motion::contact::ContactLaw;
use crate::numerics::anderson::Anderson;
use crate::numerics::interp::linear_bracket;
use crate::params::{BushingSupport, DeformationParams, Geometry, Materials};
use crate::solids::block_mesh::BlockSector;
use crate::solids::cache::cache_dir;
use crate::solids::contact::ElasticContact;
use crate::solids::fe::Material;
use crate::solids::influence::{SpectralInfluence, TubeKind, TubeModel};
use crate::solids::mesh_influence::{MeshInfluence, MeshModel};
use std::path::Path;

/// History of the loop's Anderson acceleration, and the iterations after which a loop that has
/// not converged starts its acceleration afresh with half the relaxation.
const ANDERSON_DEPTH: usize = 10;
const RESTART_EVERY: usize = 10;

/// The elastic bodies around the gap: their influence matrices, applied.
#[derive(Debug)]
pub struct Solids {
    bushing: BodyDeformation,
    piston: Option<BodyDeformation>,
    /// What building them had to say (cache entries that were damaged and rebuilt).
    pub notes: Vec<String>,
}

/// Where the gap lies on the two bodies at an instant, and the pressures beyond its ends.
#[derive(Debug, Clone, Copy)]
pub struct Placement {
    /// Axial position of the gap's DC end on the bushing (from its chamber end) and on the
    /// piston (from its flat end), m.
    pub on_bushing: f64,
    pub on_piston: f64,
    /// The gap's length, m.
    pub length: f64,
    pub p_dc: f64,
    pub p_case: f64,
    /// The neighbouring chambers' pressures, `[leading, trailing]` (a meshed block loads its
    /// neighbouring bores with them; a tube has none), Pa.
    pub neighbours: [f64; 2],
}

/// The loop's switches.
#[derive(Debug, Clone, Copy)]
pub struct CouplingSettings {
    pub relaxation: f64,
    /// Largest change of the deformation at convergence, m.
    pub tol: f64,
    pub max_iter: usize,
    /// The deformation's change since the last step enters the film as its rate (EHD
    /// squeeze), over `dt_back`.
    pub ehd_squeeze: bool,
    /// The thesis' variant: the piston's pressure deformation counted in `h_K` (it slides past
    /// the grid with the piston).
    pub piston_in_h_k: bool,
}

/// The outcome of one instant's loop: the balance `T` on the best iterate and what it stood on.
#[derive(Debug)]
pub struct Coupled<T> {
    pub value: T,
    /// Deformation of both bodies per fluid cell (positive opens the gap), m.
    pub deformation: Vec<f64>,
    /// The piston's part of it.
    pub piston_part: Vec<f64>,
    /// Iterative contact: the stress the balance stood on, Pa (empty otherwise).
    pub contact_stress: Vec<f64>,
    /// The deformed film the balance stood on.
    pub film: Film,
    pub iterations: usize,
    pub converged: bool,
    /// Largest change of the deformation in the iteration of this iterate, m.
    pub change: f64,
    /// The loop's estimate of its fixed point, m: where the acceleration would go from the
    /// converged iterate (closer to the fixed point than `deformation`, which the loop only
    /// knows to within its tolerance), the contact's opening added; `deformation` where the
    /// loop stopped unconverged. The next instant's first guess starts from it.
    pub estimate: Vec<f64>,
}

/// How the loop's fixed point answers a step of the chamber pressure at a communication point
/// (a held input's jump, at every degree of the valve plate's transitions), learned from the
/// last such step: the first guesses of the balance solved again at the new inputs and of the
/// internal steps right after it add the jump times what the last jump added beyond the guess
/// without it. Consecutive steps of a transition are alike (a jump of the same size, the piston
/// about where it was), so that the guesses start several times closer (at the reference point
/// the balance again at the new inputs starts 30–150 nm off instead of 300–700 nm). Only a
/// guess: where it misses, the loop takes more iterations, its fixed point is the same. The
/// response is kept in single precision (a guess needs no more, and the state is smaller).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JumpResponse {
    /// The last jump of the chamber pressure at a communication point, Pa.
    pub jump: f64,
    /// Internal steps since that jump.
    pub steps_since: usize,
    /// Per stage (0: the balance again at the new inputs; `k`: the `k`-th internal step
    /// after it), the fixed point's change beyond the stage's guess per pascal of the jump,
    /// m/Pa (empty where none has been learned).
    pub stages: Vec<Vec<f32>>,
    /// The rate of the loop's estimate over the last internal step, m/s: the steps after a
    /// jump carry their guess on at it (the deformation's rate includes the jump itself).
    pub estimate_rate: Vec<f32>,
}

impl JumpResponse {
    /// The stages learned: the balance again and the ten internal steps after it, a
    /// communication step of 1° at the 0.1° steps near the dead centres, where the valve
    /// plate's transitions lie (at the reference point over a revolution with 1°
    /// communication steps: about 6000 balances with eleven stages, 6250 with three or six,
    /// 6770 without; after the last stage the guess jumps back to one without the response,
    /// which costs that step a few iterations).
    pub const STAGES: usize = 11;

    /// Jumps below this (Pa) are too small to learn from: the loop's tolerance, divided by the
    /// jump, would be most of the response.
    const LEARN_FROM: f64 = 1e5;

    /// The stage of the next loop: the balance again at new inputs (0), the `k`-th internal
    /// step after the last jump (`k`, below [`Self::STAGES`]), or none (no jump learned from).
    pub fn stage(&self, again: bool) -> Option<usize> {
        if again {
            Some(0)
        } else {
            let learned = self.jump.abs() >= Self::LEARN_FROM;
            (learned && self.steps_since + 1 < Self::STAGES).then_some(self.steps_since + 1)
        }
    }

    /// The guess `base` with the response of `stage` to `jump` added (where one has been
    /// learned for as many cells).
    pub fn predict(&self, stage: usize, jump: f64, base: &[f64]) -> Vec<f64> {
        match self.stages.get(stage).filter(|r| r.len() == base.len()) {
            Some(r) => base
                .iter()
                .zip(r)
                .map(|(b, r)| b + f64::from(*r) * jump)
                .collect(),
            None => base.to_vec(),
        }
    }

    /// After the loop of `stage` (`None`: a step beyond the stages) started from `base` (its
    /// guess without the response) found `estimate`: learns the stage's response, counts the
    /// steps, and keeps the estimate's rate over a step of `dt` from `before`.
    pub fn learn(
        &mut self,
        stage: Option<usize>,
        jump: f64,
        base: &[f64],
        estimate: &[f64],
        rate_over: Option<(&[f64], f64)>,
    ) {
        if stage == Some(0) {
            self.jump = jump;
            self.steps_since = 0;
        } else {
            self.steps_since = self.steps_since.saturating_add(1);
            if let Some((before, dt)) = rate_over.filter(|(b, _)| b.len() == estimate.len()) {
                self.estimate_rate.clear();
                self.estimate_rate.extend(
                    estimate
                        .iter()
                        .zip(before)
                        .map(|(e, b)| ((e - b) / dt) as f32),
                );
            }
        }
        let Some(k) = stage else { return };
        if self.jump.abs() < Self::LEARN_FROM {
            return;
        }
        if self.stages.len() <= k {
            self.stages.resize(k + 1, Vec::new());
        }
        let r = &mut self.stages[k];
        r.clear();
        r.extend(
            estimate
                .iter()
                .zip(base)
                .map(|(e, b)| ((e - b) / self.jump) as f32),
        );
    }

    /// Whether it fits a grid of `n` cells: every field empty or of `n` finite values.
    pub fn fits(&self, n: usize) -> bool {
        let fits = |v: &Vec<f32>| (v.is_empty() || v.len() == n) && v.iter().all(|x| x.is_finite());
        self.jump.is_finite()
            && self.stages.len() <= Self::STAGES
            && self.stages.iter().all(fits)
            && fits(&self.estimate_rate)
    }
}

/// The bushing as the tube out to `d_outer` and the hollow piston, with the surface grids
/// of `n_circ` cells around and the deformation's rings along each.
pub fn tube_models(
    g: &Geometry,
    materials: &Materials,
    d: &DeformationParams,
    n_circ: usize,
) -> (TubeModel, TubeModel) {
    let bushing = TubeModel {
        kind: TubeKind::Bushing,
        r_inner: 0.5 * g.d_z,
        r_outer: 0.5 * d.d_outer,
        length: g.l_f,
        material: Material {
            e: materials.e_b,
            nu: materials.nu_b,
        },
        n_circ,
        n_axial: d.n_axial,
        n_radial: d.n_radial,
    };
    let piston = TubeModel {
        kind: TubeKind::Piston,
        r_inner: 0.5 * d.d_piston_bore,
        r_outer: 0.5 * g.d_k,
        length: g.l_k,
        material: Material {
            e: materials.e_k,
            nu: materials.nu_k,
        },
        n_axial: d.n_axial_piston,
        ..bushing
    };
    (bushing, piston)
}

impl Solids {
    /// The bodies of the parameters, their influence matrices loaded from the cache or built:
    /// the bushing as the held tube, the block sector, or the mesh `bushing_mesh` (the text of
    /// a Gmsh MSH 4.1 file); the piston as a tube held at the ball centre, if switched on.
    pub fn build(
        g: &Geometry,
        materials: &Materials,
        d: &DeformationParams,
        n_circ: usize,
        bushing_mesh: Option<&str>,
    ) -> Result<Self, ModelError> {
        let (bushing, piston) = tube_models(g, materials, d, n_circ);
        let cache = cache_dir();
        let build = |m: &TubeModel| BodyDeformation::new(m, &cache);
        let meshed = MeshModel {
            axis: [0.5 * g.d_b, 0.0],
            held: &["support", "cut"],
            material: bushing.material,
            n_circ,
            n_axial: d.n_axial,
            tol: d.influence_tol,
        };
        let bushing = match (d.bushing_support, bushing_mesh) {
            (BushingSupport::HeldTube, _) => build(&bushing),
            (BushingSupport::BlockSector, _) => meshed
                .load_or_build_sector(&BlockSector::for_grid(g, n_circ, d.n_axial), &cache)
                .map(BodyDeformation::from_mesh),
            (BushingSupport::Mesh, Some(msh)) => meshed
                .load_or_build(msh, &cache)
                .map(BodyDeformation::from_mesh),
            (BushingSupport::Mesh, None) => Err(
                "bushing_support = Mesh needs the mesh (PistonGapModel::with_bushing_mesh)".into(),
            ),
        };
        let bushing = bushing.map_err(ModelError::Deformation)?;
        let piston = if d.piston {
            Some(build(&piston).map_err(ModelError::Deformation)?)
        } else {
            None
        };
        let notes = std::iter::once(&bushing)
            .chain(piston.as_ref())
            .filter_map(|b| b.cache_note.clone())
            .collect();
        Ok(Self {
            bushing,
            piston,
            notes,
        })
    }

    /// The deformation of both bodies under the film pressure `p`, without their rigid axis
    /// motion, into `out`; the piston's part also into `piston_part` (left as it is without
    /// a piston body).
    pub fn deformation(
        &mut self,
        grid: &GapGrid,
        at: &Placement,
        p: &[f64],
        out: &mut [f64],
        piston_part: &mut [f64],
    ) {
        self.bushing.deform(grid, at.on_bushing, at, p, out);
        if let Some(piston) = self.piston.as_mut() {
            piston.deform(grid, at.on_piston, at, p, piston_part);
        }
        out.iter_mut()
            .zip(piston_part.iter())
            .for_each(|(a, b)| *a += b);
    }

    /// Each body's deformation under the film pressure `p`, without its rigid axis motion:
    /// `(bushing, piston)` per fluid cell (the piston's zero without a piston body).
    pub fn parts(&mut self, grid: &GapGrid, at: &Placement, p: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let n = grid.len();
        let (mut bushing, mut piston) = (vec![0.0; n], vec![0.0; n]);
        self.bushing
            .deform(grid, at.on_bushing, at, p, &mut bushing);
        if let Some(body) = self.piston.as_mut() {
            body.deform(grid, at.on_piston, at, p, &mut piston);
        }
        (bushing, piston)
    }

    /// The opening at every fluid cell under a unit stress on cell `k` (both bodies, without
    /// their rigid axis motion; no chamber or case pressure): a column of the compliance.
    pub fn column(&mut self, grid: &GapGrid, at: &Placement, k: usize) -> Vec<f64> {
        let n = grid.len();
        let unloaded = Placement {
            p_dc: 0.0,
            p_case: 0.0,
            neighbours: [0.0; 2],
            ..*at
        };
        let mut unit = vec![0.0; n];
        unit[k] = 1.0;
        let (mut out, mut piston) = (vec![0.0; n], vec![0.0; n]);
        self.deformation(grid, &unloaded, &unit, &mut out, &mut piston);
        out
    }

    /// The pressure–deformation loop's acceleration before its first instant.
    pub fn acceleration(relaxation: f64) -> Anderson {
        Anderson::new(ANDERSON_DEPTH, relaxation)
    }

    /// The pressure–deformation loop of one instant: `balance` on the `rigid` film deformed by
    /// the current deformation, the deformation of the pressure it leaves (`pressure`), the
    /// next deformation by Anderson acceleration (IQN-ILS: the few cells where the film
    /// pressure reacts strongly to the deformation make a plain or relaxed iteration
    /// oscillate), until it changes by less than `settings.tol`; every [`RESTART_EVERY`]
    /// iterations without convergence the acceleration starts afresh with half the relaxation
    /// (where a loop stalls, the film's and the contact's active sets switch between iterates
    /// and the old secant pairs mislead). `acceleration` carries the secant pairs of the last
    /// instants into this one (IQN-ILS with reuse, Degroote et al. 2010): the loop's response
    /// changes little from one internal step to the next, so the first iterates step as a
    /// quasi-Newton method instead of a relaxed one (at the reference point a fifth fewer
    /// iterations per instant than a loop that starts afresh: docs/performance.md). Returns
    /// the best iterate: the last one when the loop converged.
    ///
    /// With `contact` (the iterative correction) the loop's iterate is the deformation by the
    /// film pressure alone; at every iterate the contact stress `sigma` that keeps the film it
    /// leaves off the surfaces is solved exactly ([`ElasticContact`]), loads both bodies
    /// together with the film pressure, and its force is given to `balance`. The loop has
    /// converged when, besides the deformation, the contact has: the deformed film is nowhere
    /// below `h_min` by more than the law's `tol`, and carries stress only where it touches.
    /// The second element of `contact` is the last step's stress, where the search for the
    /// contact set starts.
    ///
    /// `start` is the deformation of the last step (the reference of the EHD squeeze over
    /// `dt_back`), `guess` the loop's first iterate, `piston_start` the piston's part of the
    /// last deformation (the `h_K` variant).
    #[allow(clippy::too_many_arguments)]
    pub fn couple<T>(
        &mut self,
        settings: &CouplingSettings,
        grid: &GapGrid,
        rigid: &Film,
        at: &Placement,
        start: &[f64],
        guess: &[f64],
        piston_start: &[f64],
        contact: Option<(&ContactLaw, &[f64])>,
        dt_back: Option<f64>,
        acceleration: &mut Anderson,
        mut balance: impl FnMut(&Film, Option<&[f64]>) -> Result<T, ModelError>,
        pressure: impl Fn(&T) -> &[f64],
    ) -> Result<Coupled<T>, ModelError> {
        let n = grid.len();
        let mut elastic = contact.map(|(law, _)| ElasticContact::new(law.tol));
        let (h_min, contact_tol) = contact.map_or((0.0, 1.0), |(law, _)| (law.h_min, law.tol));
        let mut warm = contact.map_or_else(Vec::new, |(_, sigma)| sigma.to_vec());
        // The iterate: the deformation by the film pressure (the last step's contact opening
        // taken off the guess).
        let mut x = guess.to_vec();
        if let Some(elastic) = elastic.as_mut() {
            let opening = elastic.opening(&warm, &mut |k| self.column(grid, at, k));
            x.iter_mut().zip(&opening).for_each(|(x, o)| *x -= o);
        }
        let mut load = vec![0.0; n];
        let mut new = vec![0.0; n];
        let mut piston_part = piston_start.to_vec();
        acceleration.new_map(settings.relaxation);
        let mut restarts = 0;
        let mut best: Option<(f64, Coupled<T>)> = None;
        let mut iterations = 0;
        loop {
            iterations += 1;
            let solution = elastic.as_mut().map(|elastic| {
                let q: Vec<f64> = (0..n).map(|k| rigid.h.values[k] + x[k] - h_min).collect();
                elastic.solve(&q, &warm, &mut |k| self.column(grid, at, k))
            });
            let total: Vec<f64> = match &solution {
                Some(s) => x.iter().zip(&s.opening).map(|(x, o)| x + o).collect(),
                None => x.clone(),
            };
            let mut film = rigid.clone();
            film.add_cell_field(grid, &total);
            if let (true, Some(dtb)) = (settings.ehd_squeeze, dt_back) {
                let rate = total.iter().zip(start).map(|(a, b)| (a - b) / dtb);
                film.rate = Some(rate.collect());
            }
            if settings.piston_in_h_k {
                // The piston's pressure deformation (of the last evaluation) slides past the
                // grid with the piston, with its surface profile if it has one.
                let mut moving = match &rigid.moving {
                    Some(profile) => (**profile).clone(),
                    None => Film::from_fn(grid, |_, _| 0.0),
                };
                moving.add_cell_field(grid, &piston_part);
                film.moving = Some(Box::new(moving));
            }
            let sigma = solution.as_ref().map(|s| s.sigma.as_slice());
            let value = balance(&film, sigma)?;
            load.copy_from_slice(pressure(&value));
            if let Some(s) = &solution {
                load.iter_mut().zip(&s.sigma).for_each(|(l, s)| *l += s);
            }
            self.deformation(grid, at, &load, &mut new, &mut piston_part);
            if let Some(s) = &solution {
                new.iter_mut().zip(&s.opening).for_each(|(x, o)| *x -= o);
            }
            let change = max_change(&x, &new);
            if !change.is_finite() {
                return Err(ModelError::NonFinite("bore deformation"));
            }
            let contact_settled = solution.as_ref().is_none_or(|s| s.converged);
            let converged = change <= settings.tol && contact_settled;
            // Ranks the iterates: an unsettled contact counts by its shortfall.
            let shortfall = solution
                .as_ref()
                .filter(|s| !s.converged)
                .map_or(0.0, |s| s.shortfall / contact_tol);
            let ratio = (change / settings.tol).max(shortfall);
            if let Some(s) = &solution {
                warm.clone_from(&s.sigma);
            }
            // The contact's opening of the converged iterate, for the estimate.
            let opening = solution
                .as_ref()
                .filter(|_| converged)
                .map(|s| s.opening.clone());
            if converged || best.as_ref().is_none_or(|(b, _)| ratio < *b) {
                let coupled = Coupled {
                    value,
                    deformation: total,
                    piston_part: piston_part.clone(),
                    contact_stress: solution.map(|s| s.sigma).unwrap_or_default(),
                    film,
                    iterations,
                    converged,
                    change,
                    estimate: Vec::new(),
                };
                best = Some((ratio, coupled));
            }
            let r: Vec<f64> = new.iter().zip(&x).map(|(a, b)| a - b).collect();
            if converged || iterations >= settings.max_iter {
                let (_, mut best) = best.expect("one iterate at least");
                best.iterations = iterations;
                best.estimate = if converged {
                    // The step the loop would take next (its secant pair kept for the next
                    // instant, too).
                    let mut ahead = acceleration.next(&x, &r);
                    if let Some(opening) = &opening {
                        ahead.iter_mut().zip(opening).for_each(|(a, o)| *a += o);
                    }
                    ahead
                } else {
                    best.deformation.clone()
                };
                return Ok(best);
            }
            if iterations.is_multiple_of(RESTART_EVERY) {
                // Stalled: the secant pairs of a stalled loop are of active sets that switch
                // between iterates; start afresh with half the relaxation.
                restarts += 1;
                let beta = settings.relaxation * 0.5f64.powi(restarts);
                acceleration.restart(beta);
            }
            x = acceleration.next(&x, &r);
        }
    }
}

/// The largest difference of two fields.
fn max_change(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0, |m: f64, (a, b)| m.max((a - b).abs()))
}

/// Removes from a deformation field its rigid motion of the axis over the gap (the
/// least-squares fit of the four modes of the reduction weights): a film change of that shape
/// is an eccentricity change, which the force balance finds anyway (the film, its pressure and
/// the forces come out the same), so only the reported eccentricities would differ — and the
/// loop would fight the balance over it. It matters: held at the ball, the piston deflects as a
/// cantilever under the side load by tens of microns, and the block sector leans under the
/// chamber pressure by ten; both are a tilt and shift of an axis.
pub fn remove_axis_motion(grid: &GapGrid, u: &mut [f64]) {
    // The four weights of cell (i, j) are the products of the axial (1 - s_j, s_j) and the
    // circumferential (cos, sin) of its column, so the normal matrix is the Kronecker
    // product of their two 2 × 2 Gram matrices, and the fit needs each ring's cosine and
    // sine sums only.
    let trig = grid.column_trig();
    let nc = grid.n_circ;
    let s_of = |j: usize| grid.y(j) / grid.length;
    let mut axial = nalgebra::Matrix2::<f64>::zeros();
    let mut rhs = Vec4::zeros();
    for (j, ring) in u.chunks_exact(nc).enumerate().take(grid.n_axial) {
        let s = s_of(j);
        let a = nalgebra::Vector2::new(1.0 - s, s);
        axial += a * a.transpose();
        let (mut c, mut sn) = (0.0, 0.0);
        for (&v, &(sin, cos)) in ring.iter().zip(&trig) {
            c += cos * v;
            sn += sin * v;
        }
        rhs += Vec4::new(a[0] * c, a[0] * sn, a[1] * c, a[1] * sn);
    }
    let mut circ = nalgebra::Matrix2::<f64>::zeros();
    for &(sin, cos) in &trig {
        let t = nalgebra::Vector2::new(cos, sin);
        circ += t * t.transpose();
    }
    let normal = axial.kronecker(&circ);
    let Some(a) = normal.cholesky().map(|c| c.solve(&rhs)) else {
        return;
    };
    for (j, ring) in u.chunks_exact_mut(nc).enumerate().take(grid.n_axial) {
        let s = s_of(j);
        let (along_cos, along_sin) = ((1.0 - s) * a[0] + s * a[2], (1.0 - s) * a[1] + s * a[3]);
        for (v, &(sin, cos)) in ring.iter_mut().zip(&trig) {
            *v -= along_cos * cos + along_sin * sin;
        }
    }
}

/// One body's deformation seen by the film: pressures of the fluid grid moved onto the body's
/// surface grid (force-conserving overlap averages), the influence matrices applied, and the
/// gap opening interpolated linearly along the axis back to the fluid cells. The fluid grid
/// covers `offset <= z <= offset + gap_length` of the body's axial coordinate `z` (from its
/// chamber end); the surface before it sees the chamber pressure, beyond it the case pressure.
/// The surface grid has the fluid grid's cells around the circumference; a spinning piston is
/// axisymmetric, so its response is the same in the bore's angular frame.
#[derive(Debug)]
pub struct BodyDeformation {
    influence: Applied,
    /// Why its cache entry was rebuilt, if it was damaged or altered.
    cache_note: Option<String>,
    n_circ: usize,
    n_rings: usize,
    length: f64,
    surface_p: Vec<f64>,
    surface_u: Vec<f64>,
}

/// How a body's influence matrices are applied: by FFT (axisymmetric tubes) or densely (a
/// meshed body).
#[derive(Debug)]
enum Applied {
    Spectral(Box<SpectralInfluence>),
    Dense(std::sync::Arc<MeshInfluence>),
}

impl BodyDeformation {
    pub fn new(model: &TubeModel, cache: &Path) -> Result<Self, String> {
        let (spectral, cache_note) = model.load_or_build_spectral(cache)?;
        Ok(Self {
            cache_note,
            influence: Applied::Spectral(Box::new(spectral)),
            n_circ: model.n_circ,
            n_rings: model.n_axial,
            length: model.length,
            surface_p: vec![0.0; model.n_circ * model.n_axial],
            surface_u: vec![0.0; model.n_circ * model.n_axial],
        })
    }

    /// The deformation of a meshed body (the block sector around the bore), whose surface grid
    /// has the fluid grid's cells around the circumference and spans the gap group's length.
    pub fn from_mesh(inf: std::sync::Arc<MeshInfluence>) -> Self {
        let (nc, na, length) = (inf.n_circ, inf.n_axial, inf.length);
        Self {
            cache_note: inf.cache_note.clone(),
            influence: Applied::Dense(inf),
            n_circ: nc,
            n_rings: na,
            length,
            surface_p: vec![0.0; nc * na],
            surface_u: vec![0.0; nc * na],
        }
    }

    /// This body's deformation at the fluid cells, the gap's DC end at `offset` on the body,
    /// without its rigid axis motion, into `out` (overwritten).
    fn deform(&mut self, grid: &GapGrid, offset: f64, at: &Placement, p: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        let ny = grid.n_axial;
        self.add_deformation(offset, at, ny, p, out);
        remove_axis_motion(grid, out);
    }

    /// Gap opening (m) at the fluid cells of an `n_circ × n_axial` grid of the gap's length
    /// starting at `offset` on the body, for the film pressure `p` and the pressures beyond
    /// the gap of `at`; added to `out` (so both bodies can sum into one field).
    pub fn add_deformation(
        &mut self,
        offset: f64,
        at: &Placement,
        n_axial: usize,
        p: &[f64],
        out: &mut [f64],
    ) {
        let (gap_length, p_chamber, p_case) = (at.length, at.p_dc, at.p_case);
        let (nc, ns) = (self.n_circ, self.n_rings);
        let (dz_s, dz_f) = (self.length / ns as f64, gap_length / n_axial as f64);
        for s in 0..ns {
            // The ring in fluid coordinates y = z - offset.
            let (y0, y1) = (s as f64 * dz_s - offset, (s + 1) as f64 * dz_s - offset);
            let before = (y1.min(0.0) - y0).max(0.0);
            let beyond = (y1 - y0.max(gap_length)).max(0.0);
            let ring = &mut self.surface_p[s * nc..(s + 1) * nc];
            ring.fill(before * p_chamber + beyond * p_case);
            // Fluid cells overlapping the ring.
            let j0 = ((y0.max(0.0) / dz_f) as usize).min(n_axial);
            let j1 = ((y1.max(0.0) / dz_f).ceil() as usize).min(n_axial);
            for j in j0..j1 {
                let (a, b) = (j as f64 * dz_f, (j + 1) as f64 * dz_f);
                let overlap = (b.min(y1) - a.max(y0)).max(0.0);
                for (force, &p) in ring.iter_mut().zip(&p[j * nc..(j + 1) * nc]) {
                    *force += overlap * p;
                }
            }
            ring.iter_mut().for_each(|force| *force /= dz_s);
        }
        // The rings the fluid cells read back.
        let bracket =
            |j: usize| linear_bracket((offset + (j as f64 + 0.5) * dz_f) / dz_s - 0.5, ns);
        let rings = match n_axial {
            0 => 0..0,
            _ => bracket(0).0..bracket(n_axial - 1).1 + 1,
        };
        match &mut self.influence {
            Applied::Spectral(inf) => inf.apply_rings(
                &self.surface_p,
                p_chamber,
                p_case,
                &mut self.surface_u,
                rings,
            ),
            Applied::Dense(inf) => inf.apply(
                &self.surface_p,
                p_chamber,
                at.neighbours,
                p_case,
                &mut self.surface_u,
            ),
        }
        for j in 0..n_axial {
            // Ring coordinate of the fluid cell's centre, between ring centres.
            let (s0, s1, w) = bracket(j);
            for i in 0..nc {
                out[j * nc + i] +=
                    (1.0 - w) * self.surface_u[s0 * nc + i] + w * self.surface_u[s1 * nc + i];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What is left after the axis motion is removed has no part along any of the four
    /// modes (the least-squares fit's normal equations hold), and a field that is a pure axis
    /// motion is removed entirely.
    #[test]
    fn removing_the_axis_motion_leaves_no_part_along_its_modes() {
        let grid = GapGrid::new(30, 17, 10e-3, 30e-3);
        let trig = grid.column_trig();
        let modes = |i: usize, j: usize| Vec4::from(grid.weights(trig[i], j));
        let mut u: Vec<f64> = (0..grid.len())
            .map(|k| 1e-6 * ((k * 7919) % 101) as f64 / 101.0)
            .collect();
        let scale = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        remove_axis_motion(&grid, &mut u);
        let mut along = Vec4::zeros();
        for j in 0..grid.n_axial {
            for i in 0..grid.n_circ {
                along += modes(i, j) * u[grid.index(i, j)];
            }
        }
        assert!(
            along.amax() < 1e-12 * scale * grid.len() as f64,
            "{along:?}"
        );
        let motion = Vec4::new(2e-6, -1e-6, 0.5e-6, 3e-6);
        let mut pure: Vec<f64> = (0..grid.len())
            .map(|k| modes(k % grid.n_circ, k / grid.n_circ).dot(&motion))
            .collect();
        remove_axis_motion(&grid, &mut pure);
        assert!(pure.iter().all(|v| v.abs() < 1e-18), "{:e}", pure[0]);
    }
}
