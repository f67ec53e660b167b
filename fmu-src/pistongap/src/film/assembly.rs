//! The Reynolds equation discretised (physics.md §4): cell-centred finite volumes on the
//! unwrapped gap, assembled term by term into an [`Operator`] that the cavitation strategies
//! ([`crate::film::cavitation`]) solve.
//!
//! ```text
//! div( rho h³/(12 mu) grad p ) = (u/2) d(rho h)/dx + (v/2) d(rho h)/dy + rho dh/dt
//! ```
//!
//! - **Poiseuille** ([`Operator::poiseuille`]): face conductances `rho h³/(12 mu)`, harmonic
//!   means of the two cells (half a cell of the adjacent cell's conductance at the ends).
//! - **Wedge** ([`wedge_faces`]): Couette fluxes with `rho h` at the face (film sampled at the
//!   face, density averaged), a central scheme.
//! - **Rigid squeeze**: `rho dh/dt = -rho sum_k e_dot_k w_k` with the reduction weights of
//!   [`GapGrid::reduction_weights`], one right-hand side per axis velocity.
//! - **Translational squeeze** ([`translational_squeeze`]) of features fixed to the piston
//!   (`-rho U · grad h_K`, or Shang's difference over the step), **EHD squeeze**
//!   `rho dh_el/dt`, and **compressibility** `h drho/dt` (backward difference of the
//!   pressure, [`Transient`]), each behind a switch of [`ReynoldsTerms`].
//! - **Collapsed cells** (thesis 3.3): below `h_min` a cell is computed with `h = h_min` and
//!   the gradient terms of `h` vanish; [`open_share`] blends the two forms.
//!
//! Properties are given per cell and held fixed during a solve, so the system is linear and
//! symmetric positive definite.

use crate::Vec4;
use crate::film::Film;
use crate::grid::{GapGrid, Topology};
use crate::numerics::interp::sample_cubic;
use crate::numerics::isa::with_best;
pub use crate::params::ReynoldsTerms;

/// Fluid properties per cell, held constant during one pressure solve.
#[derive(Debug, Clone, PartialEq)]
pub struct CellProperties {
    /// Dynamic viscosity, Pa·s.
    pub mu: Vec<f64>,
    /// Density, kg/m³.
    pub rho: Vec<f64>,
    /// Compressibility `drho/dp = rho / K`, kg/(m³ Pa) (0: incompressible).
    pub drho_dp: Vec<f64>,
}

impl CellProperties {
    /// Incompressible fluid of uniform properties.
    pub fn uniform(grid: &GapGrid, mu: f64, rho: f64) -> Self {
        Self::uniform_compressible(grid, mu, rho, f64::INFINITY)
    }

    /// Uniform properties with bulk modulus `k`, Pa.
    pub fn uniform_compressible(grid: &GapGrid, mu: f64, rho: f64, k: f64) -> Self {
        Self {
            mu: vec![mu; grid.len()],
            rho: vec![rho; grid.len()],
            drho_dp: vec![rho / k; grid.len()],
        }
    }
}

/// The time derivative of the density, by a backward difference over the step that led to
/// this instant: `h drho/dt = h (drho/dp) (p - p_prev) / dt` (backward Euler), or with the
/// pressure a step earlier the second-order backward difference (BDF2, variable step:
/// `((1 + 2w)/(1 + w) p - (1 + w) p_prev + w²/(1 + w) p_older) / dt`, `w` the ratio of this
/// step to the one before). Implicit in `p`, it adds its coefficient of `p` times
/// `h (drho/dp)` per unit area to the diagonal (the operator stays symmetric positive
/// definite) and the rest to the right-hand side.
#[derive(Debug, Clone, Copy)]
pub struct Transient<'a> {
    /// The step, s.
    pub dt: f64,
    /// The pressure at the start of the step, Pa, per cell.
    pub p_prev: &'a [f64],
    /// BDF2: the pressure at the start of the step before, per cell, and the ratio `w` of
    /// this step to that one.
    pub p_older: Option<(&'a [f64], f64)>,
    /// The void fraction at the start of the step, per cell (mass-conserving cavitation;
    /// empty: a full film).
    pub void_prev: &'a [f64],
}

/// What the pressure equation needs besides the film.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowConditions {
    /// Piston surface velocity along the grid's `x` (circumferential), m/s.
    pub u: f64,
    /// Piston surface velocity along the grid's `y` (DC end → case end), m/s.
    pub v: f64,
    /// Pressure at the DC end (`y = 0`), Pa.
    pub p_dc: f64,
    /// Pressure at the case end (`y = length`), Pa.
    pub p_case: f64,
    /// Minimum film: cells below it are collapsed, m.
    pub h_min: f64,
    /// Width of the transition from the collapsed to the open form, in `h_min` above `h_min`
    /// (0: the thesis' sharp switch at `h_min`; see
    /// [`crate::params::DeformationParams::collapse_band`]).
    pub collapse_band: f64,
    /// Cavitation floor, Pa; `None` lets the pressure fall freely (validation only).
    pub p_cav: Option<f64>,
}

/// The assembled equation of one film: conductances, Couette flows, storage and right-hand
/// sides, per cell. Mass flows are in kg/s, conductances in kg/(s Pa).
#[derive(Debug, Clone)]
pub struct Operator {
    pub topology: Topology,
    /// Cell aspect `dx / dy` (chooses the multigrid's line direction).
    pub aspect: f64,
    /// Conductances (mass flow per pressure difference) of each cell's east and north faces,
    /// and of the boundary half cells at the DC (`y = 0`) and case ends.
    pub c_east: Vec<f64>,
    pub c_north: Vec<f64>,
    pub c_dc: Vec<f64>,
    pub c_case: Vec<f64>,
    /// Storage `h (drho/dp) dA / dt` of each cell (compressibility).
    pub c_storage: Vec<f64>,
    /// Couette mass flows through the end faces along +y.
    pub couette_dc: Vec<f64>,
    pub couette_case: Vec<f64>,
    /// The Couette mass flows of each cell's wedge term through its east, west, north and
    /// south faces (along +x, +x, +y, +y): `wedge = east - west + north - south`.
    pub couette_faces: Vec<[f64; 4]>,
    /// Density at the end faces, kg/m³.
    pub rho_dc: Vec<f64>,
    pub rho_case: Vec<f64>,
    /// Right-hand side without squeeze, and the squeeze part per unit of each `e_dot_k`.
    pub b0: Vec<f64>,
    pub b_squeeze: [Vec<f64>; 4],
    /// The conditions of the last assembly (`None` before the first).
    pub conditions: Option<FlowConditions>,
    /// Each cell's `rho h³ / (12 mu)` of the last assembly (storage kept between them).
    cell_conductance: Vec<f64>,
}

impl Operator {
    pub fn new(topology: Topology) -> Self {
        let (nx, n) = (topology.nx, topology.len());
        Self {
            topology,
            aspect: 1.0,
            c_east: vec![0.0; n],
            c_north: vec![0.0; n],
            c_dc: vec![0.0; nx],
            c_case: vec![0.0; nx],
            c_storage: vec![0.0; n],
            couette_dc: vec![0.0; nx],
            couette_case: vec![0.0; nx],
            couette_faces: vec![[0.0; 4]; n],
            rho_dc: vec![0.0; nx],
            rho_case: vec![0.0; nx],
            b0: vec![0.0; n],
            b_squeeze: std::array::from_fn(|_| vec![0.0; n]),
            conditions: None,
            cell_conductance: Vec::new(),
        }
    }

    /// The conditions of the last assembly.
    pub fn conditions(&self) -> FlowConditions {
        self.conditions.expect("prepare before solve")
    }

    /// Assembles the equation for a film, properties and conditions with the `terms`
    /// switched on, and the compressibility term if `transient` gives the previous pressure
    /// and the step.
    pub fn assemble(
        &mut self,
        grid: &GapGrid,
        film: &Film,
        props: &CellProperties,
        cond: &FlowConditions,
        terms: &ReynoldsTerms,
        transient: Option<Transient>,
    ) {
        with_best!(self.assemble_body(grid, film, props, cond, terms, transient))
    }

    #[inline(always)]
    fn assemble_body(
        &mut self,
        grid: &GapGrid,
        film: &Film,
        props: &CellProperties,
        cond: &FlowConditions,
        terms: &ReynoldsTerms,
        transient: Option<Transient>,
    ) {
        assert_eq!(grid.topology(), self.topology, "grid size changed");
        self.poiseuille(grid, film, props, cond);
        self.right_hand_side(grid, film, props, cond, terms, transient);
        self.conditions = Some(*cond);
        self.aspect = grid.dx() / grid.dy();
    }

    /// The Poiseuille conductances of the faces and the ends, and the Couette flows through
    /// the ends.
    #[inline(always)]
    fn poiseuille(
        &mut self,
        grid: &GapGrid,
        film: &Film,
        props: &CellProperties,
        cond: &FlowConditions,
    ) {
        let Topology { nx, ny } = self.topology;
        let (dx, dy) = (grid.dx(), grid.dy());
        let h_min = cond.h_min;
        // Each cell's conductance once, then the faces' harmonic means.
        let mut cell = std::mem::take(&mut self.cell_conductance);
        cell.clear();
        cell.extend(
            (0..nx * ny)
                .map(|k| props.rho[k] * film.h.values[k].max(h_min).powi(3) / (12.0 * props.mu[k])),
        );
        let conductance = |k: usize| cell[k];
        let harmonic = |a: f64, b: f64| 2.0 * a * b / (a + b);
        for j in 0..ny {
            for i in 0..nx {
                let k = grid.index(i, j);
                let ke = grid.index(grid.east(i), j);
                self.c_east[k] = harmonic(conductance(k), conductance(ke)) * dy / dx;
                self.c_north[k] = if j + 1 < ny {
                    harmonic(conductance(k), conductance(k + nx)) * dx / dy
                } else {
                    0.0
                };
            }
        }
        for i in 0..nx {
            let (k0, k1) = (grid.index(i, 0), grid.index(i, ny - 1));
            self.c_dc[i] = conductance(k0) * dx / (0.5 * dy);
            self.c_case[i] = conductance(k1) * dx / (0.5 * dy);
            self.rho_dc[i] = props.rho[k0];
            self.rho_case[i] = props.rho[k1];
            self.couette_dc[i] = props.rho[k0] * film.h_north[i].max(h_min) * 0.5 * cond.v * dx;
            self.couette_case[i] =
                props.rho[k1] * film.h_north[ny * nx + i].max(h_min) * 0.5 * cond.v * dx;
        }
        self.cell_conductance = cell;
    }

    /// Right-hand side per cell: the ends' pressures, minus wedge and squeeze integrated over
    /// the cell, and the storage of the compressibility term.
    #[inline(always)]
    fn right_hand_side(
        &mut self,
        grid: &GapGrid,
        film: &Film,
        props: &CellProperties,
        cond: &FlowConditions,
        terms: &ReynoldsTerms,
        transient: Option<Transient>,
    ) {
        let ny = self.topology.ny;
        let area = grid.dx() * grid.dy();
        let h_min = cond.h_min;
        let trig = grid.column_trig();
        for j in 0..ny {
            for (i, &column) in trig.iter().enumerate() {
                let k = grid.index(i, j);
                let open = open_share(film.h.values[k], h_min, cond.collapse_band);
                let faces = wedge_faces(grid, film, props, cond, open, i, j);
                self.couette_faces[k] = faces;
                let wedge = faces[0] - faces[1] + faces[2] - faces[3];
                let mut b = -wedge;
                if open > 0.0 {
                    // Film changes at a grid point other than the axis motion: features fixed
                    // to the piston sliding past (rho dh/dt = -rho U · grad h_K) and the
                    // elastic deformation rate.
                    if let (true, Some(_)) = (terms.translational_squeeze, &film.moving) {
                        b += open
                            * props.rho[k]
                            * translational_squeeze(grid, film, cond, terms, transient, i, j);
                    }
                    if let (true, Some(rate)) = (terms.ehd_squeeze, &film.rate) {
                        b -= open * props.rho[k] * rate[k] * area;
                    }
                }
                self.c_storage[k] = 0.0;
                if let Some(t) = transient.filter(|_| terms.compressibility) {
                    let c = film.h.values[k].max(h_min) * props.drho_dp[k] * area / t.dt;
                    match t.p_older {
                        Some((older, w)) => {
                            self.c_storage[k] = c * (1.0 + 2.0 * w) / (1.0 + w);
                            b += c * ((1.0 + w) * t.p_prev[k] - w * w / (1.0 + w) * older[k]);
                        }
                        None => {
                            self.c_storage[k] = c;
                            b += c * t.p_prev[k];
                        }
                    }
                }
                if j == 0 {
                    b += self.c_dc[i] * cond.p_dc;
                }
                if j + 1 == ny {
                    b += self.c_case[i] * cond.p_case;
                }
                self.b0[k] = b;
                let w = grid.weights(column, j);
                for (q, wq) in w.iter().enumerate() {
                    // -rho dh/dt dA with dh/dt = -sum e_dot_q w_q.
                    self.b_squeeze[q][k] = open * props.rho[k] * wq * area;
                }
            }
        }
    }

    /// Diagonal of the full operator at cell `k`.
    pub fn diagonal(&self, k: usize) -> f64 {
        let (i, j) = self.topology.coords(k);
        let west = self.topology.west(k);
        let mut d = self.c_storage[k] + self.c_east[k] + self.c_east[west];
        if j + 1 < self.topology.ny {
            d += self.c_north[k];
        } else {
            d += self.c_case[i];
        }
        if j > 0 {
            d += self.c_north[k - self.topology.nx];
        } else {
            d += self.c_dc[i];
        }
        d
    }

    /// `out = A p` with the full operator (no cell held), row by row.
    pub fn apply(&self, p: &[f64], out: &mut [f64]) {
        with_best!(self.apply_body(p, out))
    }

    #[inline(always)]
    fn apply_body(&self, p: &[f64], out: &mut [f64]) {
        let Topology { nx, ny } = self.topology;
        // Row by row in contiguous slices (the periodic ends of a row apart), so that the
        // loops run in vector lanes.
        for j in 0..ny {
            let row = j * nx..(j + 1) * nx;
            let (ce, cs, pr) = (
                &self.c_east[row.clone()],
                &self.c_storage[row.clone()],
                &p[row.clone()],
            );
            let o = &mut out[row.clone()];
            let w = nx - 1;
            // Around the circumference: each cell's east face is `ce[i]`, its west `ce[i - 1]`.
            o[0] = (cs[0] + ce[0] + ce[w]) * pr[0] - ce[0] * pr[1 % nx] - ce[w] * pr[w];
            for i in 1..w {
                o[i] =
                    (cs[i] + ce[i] + ce[i - 1]) * pr[i] - ce[i] * pr[i + 1] - ce[i - 1] * pr[i - 1];
            }
            if w > 0 {
                o[w] = (cs[w] + ce[w] + ce[w - 1]) * pr[w] - ce[w] * pr[0] - ce[w - 1] * pr[w - 1];
            }
            // Along the axis: the north face to the next row (or the case end), the south face
            // to the row before (or the DC end).
            if j + 1 < ny {
                let (cn, up) = (&self.c_north[row.clone()], &p[row.start + nx..row.end + nx]);
                for (((o, &c), &pk), &pu) in o.iter_mut().zip(cn).zip(pr).zip(up) {
                    *o += c * (pk - pu);
                }
            } else {
                for ((o, &c), &pk) in o.iter_mut().zip(&self.c_case).zip(pr) {
                    *o += c * pk;
                }
            }
            if j > 0 {
                let below = row.start - nx..row.start;
                let (cn, down) = (&self.c_north[below.clone()], &p[below]);
                for (((o, &c), &pk), &pd) in o.iter_mut().zip(cn).zip(pr).zip(down) {
                    *o += c * (pk - pd);
                }
            } else {
                for ((o, &c), &pk) in o.iter_mut().zip(&self.c_dc).zip(pr) {
                    *o += c * pk;
                }
            }
        }
    }

    /// The right-hand side for axis velocities `e_dot`.
    pub fn rhs_for(&self, e_dot: &Vec4, out: &mut [f64]) {
        out.copy_from_slice(&self.b0);
        for q in 0..4 {
            if e_dot[q] != 0.0 {
                for (o, b) in out.iter_mut().zip(&self.b_squeeze[q]) {
                    *o += e_dot[q] * b;
                }
            }
        }
    }

    /// Mass flows along +y through the DC-end and case-end faces of each column, kg/s, for a
    /// pressure field `p` solved with this operator; `film_fraction(k)` is the share of cell
    /// `k` that the film fills (the Couette flow leaving the gap carries it; what enters from
    /// beyond an end is full film).
    pub fn end_mass_flows(
        &self,
        p: &[f64],
        film_fraction: impl Fn(usize) -> f64,
    ) -> (Vec<f64>, Vec<f64>) {
        let cond = self.conditions.expect("prepare before end_mass_flows");
        let Topology { nx, ny } = self.topology;
        let top = (ny - 1) * nx;
        let fraction =
            |f: f64, k: usize, leaving: bool| f * if leaving { film_fraction(k) } else { 1.0 };
        let dc = (0..nx)
            .map(|i| {
                let f = self.couette_dc[i];
                self.c_dc[i] * (cond.p_dc - p[i]) + fraction(f, i, f < 0.0)
            })
            .collect();
        let case = (0..nx)
            .map(|i| {
                let f = self.couette_case[i];
                self.c_case[i] * (p[top + i] - cond.p_case) + fraction(f, top + i, f > 0.0)
            })
            .collect();
        (dc, case)
    }
}

/// The mass flows through every face of a solved film, kg/s, each split into its pressure
/// (Poiseuille) and shear (Couette) parts: what the film's energy equation
/// ([`crate::thermal::film`]) distributes across the film's height.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaceFlows {
    /// Through the east face of each cell, along +x: `[poiseuille, couette]`.
    pub east: Vec<[f64; 2]>,
    /// Through the axial faces along +y, `n_axial + 1` rows as [`Film::h_north`]: row `j` is
    /// the face below cell row `j`, row 0 the DC end, the last row the case end.
    pub north: Vec<[f64; 2]>,
}

impl Operator {
    /// The face mass flows of the pressure `p` solved with this operator; `film_fraction` as
    /// in [`Self::end_mass_flows`] (the shear flow leaving a partly filled cell carries its
    /// film only).
    pub fn face_flows(&self, p: &[f64], film_fraction: impl Fn(usize) -> f64) -> FaceFlows {
        let cond = self.conditions.expect("prepare before face_flows");
        let Topology { nx, ny } = self.topology;
        let carried = |f: f64, from: usize| f * film_fraction(from);
        let east = (0..nx * ny)
            .map(|k| {
                let ke = self.topology.east(k);
                let c = self.couette_faces[k][0];
                let from = if c >= 0.0 { k } else { ke };
                [self.c_east[k] * (p[k] - p[ke]), carried(c, from)]
            })
            .collect();
        let mut north = vec![[0.0; 2]; nx * (ny + 1)];
        for i in 0..nx {
            let c = self.couette_dc[i];
            north[i] = [
                self.c_dc[i] * (cond.p_dc - p[i]),
                if c < 0.0 { carried(c, i) } else { c },
            ];
            let top = (ny - 1) * nx + i;
            let c = self.couette_case[i];
            north[ny * nx + i] = [
                self.c_case[i] * (p[top] - cond.p_case),
                if c > 0.0 { carried(c, top) } else { c },
            ];
        }
        for k in 0..nx * (ny - 1) {
            let c = self.couette_faces[k][2];
            let from = if c >= 0.0 { k } else { k + nx };
            north[k + nx] = [self.c_north[k] * (p[k] - p[k + nx]), carried(c, from)];
        }
        FaceFlows { east, north }
    }
}

/// Share of the open-film form in a cell of film `h`: 0 collapsed (thesis 3.3), 1 open,
/// blended linearly over `collapse_band * h_min` above `h_min` (0: the sharp switch).
#[inline]
pub fn open_share(h: f64, h_min: f64, collapse_band: f64) -> f64 {
    let band = collapse_band * h_min;
    if band > 0.0 {
        ((h - h_min) / band).clamp(0.0, 1.0)
    } else if h < h_min {
        0.0
    } else {
        1.0
    }
}

/// The Couette mass flows of cell `(i, j)`'s wedge term through its east, west, north and
/// south faces, for its open share `open` (collapsed: every face at the cell's own film).
#[inline(always)]
fn wedge_faces(
    grid: &GapGrid,
    film: &Film,
    props: &CellProperties,
    cond: &FlowConditions,
    open: f64,
    i: usize,
    j: usize,
) -> [f64; 4] {
    let (nx, ny) = (grid.n_circ, grid.n_axial);
    let (dx, dy) = (grid.dx(), grid.dy());
    let h_min = cond.h_min;
    let k = grid.index(i, j);
    let kw = grid.index(grid.west(i), j);
    let ke = grid.index(grid.east(i), j);
    let hc = film.h.values[k].max(h_min);
    let rho_e = 0.5 * (props.rho[k] + props.rho[ke]);
    let rho_w = 0.5 * (props.rho[k] + props.rho[kw]);
    let rho_n = if j + 1 < ny {
        0.5 * (props.rho[k] + props.rho[k + nx])
    } else {
        props.rho[k]
    };
    let rho_s = if j > 0 {
        0.5 * (props.rho[k] + props.rho[k - nx])
    } else {
        props.rho[k]
    };
    let blend = |face: f64| hc + open * (face.max(h_min) - hc);
    let (h_e, h_w, h_n, h_s) = (
        blend(film.h_east[k]),
        blend(film.h_east[kw]),
        blend(film.h_north[(j + 1) * nx + i]),
        blend(film.h_north[j * nx + i]),
    );
    [
        0.5 * cond.u * dy * rho_e * h_e,
        0.5 * cond.u * dy * rho_w * h_w,
        0.5 * cond.v * dx * rho_n * h_n,
        0.5 * cond.v * dx * rho_s * h_s,
    ]
}

/// The film change of the features fixed to the piston ([`Film::moving`]) at cell `(i, j)`,
/// integrated over the cell, per unit density: `-U · grad h_K dA` in the gradient form, or
/// Shang's `-(h_K now - h_K a step ago) dA / dt`, where a step ago the feature now at `x` was
/// at `x - U dt`: `h_K(x + U dt)` now.
pub(crate) fn translational_squeeze(
    grid: &GapGrid,
    film: &Film,
    cond: &FlowConditions,
    terms: &ReynoldsTerms,
    transient: Option<Transient>,
    i: usize,
    j: usize,
) -> f64 {
    let nx = grid.n_circ;
    let (dx, dy) = (grid.dx(), grid.dy());
    let m = film.moving.as_ref().expect("a film fixed to the piston");
    let k = grid.index(i, j);
    match transient {
        Some(t) if terms.shang_form => {
            let upstream = sample_cubic(
                &m.h.values,
                grid.topology(),
                i as f64 + cond.u * t.dt / dx,
                j as f64 + cond.v * t.dt / dy,
            );
            (upstream - m.h.values[k]) / t.dt * (dx * dy)
        }
        _ => {
            let kw = grid.index(grid.west(i), j);
            let dhk_x = m.h_east[k] - m.h_east[kw];
            let dhk_y = m.h_north[(j + 1) * nx + i] - m.h_north[j * nx + i];
            cond.u * dy * dhk_x + cond.v * dx * dhk_y
        }
    }
}
