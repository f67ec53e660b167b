//! The piston and the bushing as heat sees them (physics.md §6): tubes meshed as for their
//! deformation ([`TubeModel::mesh`]), what each cell of their surface along the gap faces
//! over a revolution, and the quasi-steady update of their temperatures.
//!
//! A cell of a body's gap surface lies in the film for part of the revolution and outside it
//! for the rest (the piston slides in and out, the gap's case end moves along the bushing
//! near IDC): the film's heat is collected where it lies in the film, convection to the
//! oil beyond the gap's end where it does not (the chamber's oil below the gap's DC end, the
//! case's beyond its case end). Once per revolution each body is solved with the
//! revolution's means of these loads ([`ThermalBody::update`]), each a coefficient and a
//! temperature: the oil's convection, and the film's heat as `q = alpha_f (T_f - T_wall)`
//! with the film's own coefficient `alpha_f = 4 lambda / h` (how the heat into a wall of the
//! averaged film changes with that wall's temperature) and `T_f` the temperature that gives
//! the film's flux at the current wall temperature. A given flux instead would pass the heat
//! that the film conducts from one body to the other explicitly, and that iteration diverges
//! where the film conducts better than the solids (a thin film).
//!
//! The other surfaces: the chamber end (and a hollow piston's bore) convects to the chamber
//! oil (`alpha_DC`, `T_DC`), the case end (the piston's ball end) to the case oil
//! (`alpha_case`, `T_case`). The held tube's outer surface stands for the block around the
//! bushing: it convects to the case oil with `alpha_case` (a named simplification: the
//! block sector's own surfaces are the better model and do not have their thermal model
//! yet).

use crate::grid::GapGrid;
use crate::numerics::interp::bilinear_periodic;
use crate::solids::fe::Body;
use crate::solids::influence::{
    FIRST_CELL_TAG, TAG_CASE_END, TAG_CHAMBER_END, TAG_OUTER, TubeKind, TubeModel,
};
use crate::thermal::conduction::{Conduction, FaceLoad};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// The oil around the bodies: convection coefficients (W/(m² K)) and temperatures (K).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oils {
    pub alpha_dc: f64,
    pub t_dc: f64,
    pub alpha_case: f64,
    pub t_case: f64,
}

/// Where the gap lies on a body at an instant: from `offset` (m along the body's axis) over
/// `length`, and turned by `turn` (rad: the film's angle 0 is the body's angle `-turn`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnBody {
    pub offset: f64,
    pub length: f64,
    pub turn: f64,
}

/// One body's temperature and what the current revolution has given it so far (part of the
/// FMU state).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BodyHeat {
    /// Temperature of every mesh node, K.
    pub nodes: Vec<f64>,
    /// Temperature at the centre of every surface cell along the gap, K.
    pub surface: Vec<f64>,
    /// Per surface cell over the revolution so far: `int alpha dt` (J/(m² K)) and
    /// `int alpha T dt` (J/m²) of the film and of the oil it faced.
    pub alpha: Vec<f64>,
    pub alpha_t: Vec<f64>,
    /// The gap's opening by the body's thermal expansion at every surface cell, m (empty
    /// without thermal deformation).
    #[serde(default)]
    pub expansion: Vec<f64>,
}

impl BodyHeat {
    /// Whether every value is finite and the sizes fit a body of `nodes` nodes and `cells`
    /// surface cells.
    pub fn fits(&self, nodes: usize, cells: usize) -> bool {
        let sized = self.nodes.len() == nodes
            && [&self.surface, &self.alpha, &self.alpha_t]
                .iter()
                .all(|v| v.len() == cells);
        sized
            && (self.expansion.is_empty() || self.expansion.len() == cells)
            && [
                &self.expansion,
                &self.nodes,
                &self.surface,
                &self.alpha,
                &self.alpha_t,
            ]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()))
    }
}

/// The body as thermal expansion deforms it: elastic, held only against rigid-body motion.
#[derive(Debug)]
struct Expansion {
    model: TubeModel,
    body: Body,
    centre: Vec<usize>,
    /// Expansion coefficient, 1/K, and the temperature at which the body has its nominal
    /// size, K.
    alpha: f64,
    t_ref: f64,
}

/// A body's conduction problem and its surface grid along the gap.
#[derive(Debug)]
pub struct ThermalBody {
    pub kind: TubeKind,
    conduction: Conduction,
    expansion: Option<Expansion>,
    /// The node at the centre of each surface cell.
    centre: Vec<usize>,
    n_circ: usize,
    n_axial: usize,
    /// Axial height of a surface cell, m, and its area, m².
    dz: f64,
    cell_area: f64,
}

impl ThermalBody {
    /// The tube of `model` (its mesh and surface grid) with conductivity `lambda`; with
    /// `expansion = Some((alpha, t_ref))` it also deforms by its temperature (expansion
    /// coefficient `alpha`, 1/K, nominal size at `t_ref`, K).
    pub fn tube(
        model: &TubeModel,
        lambda: f64,
        expansion: Option<(f64, f64)>,
    ) -> Result<Self, String> {
        let (mesh, centre) = model.mesh()?;
        let expansion = match expansion {
            Some((alpha, t_ref)) => {
                let (body, centre) = model.free_body()?;
                Some(Expansion {
                    model: *model,
                    body,
                    centre,
                    alpha,
                    t_ref,
                })
            }
            None => None,
        };
        let r_gap = match model.kind {
            TubeKind::Bushing => model.r_inner,
            TubeKind::Piston => model.r_outer,
        };
        let dz = model.length / model.n_axial as f64;
        Ok(Self {
            kind: model.kind,
            conduction: Conduction::new(mesh, lambda)?,
            expansion,
            centre,
            n_circ: model.n_circ,
            n_axial: model.n_axial,
            dz,
            cell_area: TAU * r_gap / model.n_circ as f64 * dz,
        })
    }

    pub fn nodes(&self) -> usize {
        self.conduction.mesh.nodes.len()
    }

    pub fn cells(&self) -> usize {
        self.n_circ * self.n_axial
    }

    /// The body at a uniform temperature `t` (K), nothing collected.
    pub fn uniform(&mut self, t: f64) -> Result<BodyHeat, String> {
        let cells = self.cells();
        let mut heat = BodyHeat {
            nodes: vec![t; self.nodes()],
            surface: vec![t; cells],
            alpha: vec![0.0; cells],
            alpha_t: vec![0.0; cells],
            expansion: Vec::new(),
        };
        self.expand(&mut heat)?;
        Ok(heat)
    }

    /// The gap's opening by the thermal expansion of the nodal temperatures, at every surface
    /// cell, without the body's rigid motion (the free body's is arbitrary; the force balance
    /// places the axis), into `heat.expansion` (nothing without thermal deformation).
    pub fn expand(&mut self, heat: &mut BodyHeat) -> Result<(), String> {
        let Some(e) = self.expansion.as_mut() else {
            return Ok(());
        };
        let mut f = vec![0.0; e.body.dofs()];
        e.body
            .mesh
            .add_thermal_load(e.model.material, e.alpha, &heat.nodes, e.t_ref, &mut f)?;
        e.body.solve_in_place(&mut f);
        let mut opening = e.model.opening(&e.body, &e.centre, &f);
        remove_rigid_motion(self.n_circ, self.n_axial, &mut opening);
        heat.expansion = opening;
        Ok(())
    }

    /// A surface field (per surface cell) at the film's angle `theta` (rad) and axial
    /// position `y` (m from the gap's DC end): bilinear between the cell centres.
    pub fn sample(&self, values: &[f64], at: &OnBody, theta: f64, y: f64) -> f64 {
        let dth = TAU / self.n_circ as f64;
        let x = (theta - at.turn).rem_euclid(TAU) / dth - 0.5;
        let z = (at.offset + y) / self.dz - 0.5;
        bilinear_periodic(x, z, self.n_circ, self.n_axial)
            .iter()
            .map(|&(c, w)| w * values[c])
            .sum()
    }

    /// The four surface cells around film cell `(i, j)` and their weights.
    fn around(&self, grid: &GapGrid, at: &OnBody, i: usize, j: usize) -> [(usize, f64); 4] {
        let dth = TAU / self.n_circ as f64;
        let x = (grid.theta(i) - at.turn).rem_euclid(TAU) / dth - 0.5;
        let y = (at.offset + grid.y(j)) / self.dz - 0.5;
        bilinear_periodic(x, y, self.n_circ, self.n_axial)
    }

    /// The body's surface temperature at every film cell, K.
    pub fn wall(&self, heat: &BodyHeat, grid: &GapGrid, at: &OnBody) -> Vec<f64> {
        let mut out = vec![0.0; grid.len()];
        for j in 0..grid.n_axial {
            for i in 0..grid.n_circ {
                out[grid.index(i, j)] = self
                    .around(grid, at, i, j)
                    .iter()
                    .map(|&(c, w)| w * heat.surface[c])
                    .sum();
            }
        }
        out
    }

    /// Collects an interval `dt` (s) of the film's heat into the body where the gap lies —
    /// per film cell its coefficient `alpha_f` (W/(m² K)) and temperature `t_f` (K) — and of
    /// convection to `oils` where it does not.
    #[allow(clippy::too_many_arguments)]
    pub fn collect(
        &self,
        heat: &mut BodyHeat,
        grid: &GapGrid,
        at: &OnBody,
        alpha_f: &[f64],
        t_f: &[f64],
        dt: f64,
        oils: &Oils,
    ) {
        let share = grid.cell_area() * dt / self.cell_area;
        for j in 0..grid.n_axial {
            for i in 0..grid.n_circ {
                let k = grid.index(i, j);
                for (c, w) in self.around(grid, at, i, j) {
                    heat.alpha[c] += w * share * alpha_f[k];
                    heat.alpha_t[c] += w * share * alpha_f[k] * t_f[k];
                }
            }
        }
        for c in 0..self.cells() {
            let z = (c / self.n_circ) as f64 * self.dz + 0.5 * self.dz;
            let (alpha, t) = if z < at.offset {
                (oils.alpha_dc, oils.t_dc)
            } else if z > at.offset + at.length {
                (oils.alpha_case, oils.t_case)
            } else {
                continue;
            };
            heat.alpha[c] += alpha * dt;
            heat.alpha_t[c] += alpha * t * dt;
        }
    }

    /// The body's steady temperature (K per node) with the means of what was collected over
    /// `period` (s) and the oils' mean temperatures; clears what was collected. Which field
    /// the body takes next is the coupling's business ([`Self::set`]).
    pub fn solve(
        &mut self,
        heat: &mut BodyHeat,
        period: f64,
        oils: &Oils,
    ) -> Result<Vec<f64>, String> {
        let cells = self.cells() as u32;
        let bushing = self.kind == TubeKind::Bushing;
        let load = |tag: u32| -> Option<FaceLoad> {
            let oil = |alpha: f64, t_oil: f64| {
                Some(FaceLoad {
                    alpha,
                    t_oil,
                    q_in: 0.0,
                })
            };
            match tag {
                TAG_CHAMBER_END => oil(oils.alpha_dc, oils.t_dc),
                TAG_CASE_END => oil(oils.alpha_case, oils.t_case),
                TAG_OUTER if bushing => oil(oils.alpha_case, oils.t_case),
                t if (FIRST_CELL_TAG..FIRST_CELL_TAG + cells).contains(&t) => {
                    let c = (t - FIRST_CELL_TAG) as usize;
                    let alpha = heat.alpha[c] / period;
                    Some(FaceLoad {
                        alpha,
                        t_oil: if alpha > 0.0 {
                            heat.alpha_t[c] / heat.alpha[c]
                        } else {
                            0.0
                        },
                        q_in: 0.0,
                    })
                }
                _ => None,
            }
        };
        let fresh = self.conduction.solve(load)?;
        for v in [&mut heat.alpha, &mut heat.alpha_t] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        Ok(fresh)
    }

    /// Gives the body the nodal temperatures `nodes` (K): its surface temperatures and its
    /// thermal expansion follow.
    pub fn set(&mut self, heat: &mut BodyHeat, nodes: &[f64]) -> Result<(), String> {
        heat.nodes.copy_from_slice(nodes);
        for (s, &n) in heat.surface.iter_mut().zip(&self.centre) {
            *s = nodes[n];
        }
        self.expand(heat)
    }
}

/// Removes from a radial field on an `nc x na` surface grid its best fit of a rigid motion of
/// the axis: a shift and a tilt in each direction, `(a + b s) cos theta + (c + d s) sin theta`
/// with `s` the cell row's centre over the length.
fn remove_rigid_motion(nc: usize, na: usize, u: &mut [f64]) {
    let weights = |i: usize, j: usize| {
        let th = (i as f64 + 0.5) * TAU / nc as f64;
        let s = (j as f64 + 0.5) / na as f64;
        let (sin, cos) = th.sin_cos();
        nalgebra::Vector4::new(cos, s * cos, sin, s * sin)
    };
    let mut normal = nalgebra::Matrix4::<f64>::zeros();
    let mut rhs = nalgebra::Vector4::<f64>::zeros();
    for j in 0..na {
        for i in 0..nc {
            let w = weights(i, j);
            normal += w * w.transpose();
            rhs += w * u[j * nc + i];
        }
    }
    let Some(a) = normal.cholesky().map(|c| c.solve(&rhs)) else {
        return;
    };
    for j in 0..na {
        for i in 0..nc {
            u[j * nc + i] -= weights(i, j).dot(&a);
        }
    }
}
