//! The piston and the bushing as heat sees them (physics.md §6): tubes meshed as for their
//! deformation ([`TubeModel::mesh`]) or a meshed block, what each cell of their surface along
//! the gap faces over a revolution, and the quasi-steady update of their temperatures.
//!
//! A cell of a body's gap surface lies in the film for part of the revolution and outside it
//! for the rest (the piston slides in and out, the gap's case end moves along the bushing
//! near IDC): the film's heat is collected where it lies in the film, convection to the
//! oil beyond the gap's end where it does not (the chamber's oil below the gap's DC end, the
//! case's beyond its case end). Once per revolution each body is solved with the
//! revolution's means of these loads ([`ThermalBody::update`]), each a coefficient and a
//! temperature: the oil's convection, and the film's heat as `q = alpha_f (T_f - T_wall)`
//! with the film's conductance between the walls `alpha_f = lambda / h` (how the heat into a
//! wall changes with that wall's temperature when the film's mean temperature follows both
//! walls, as it does where conduction across the film wins over the oil it carries on) and
//! `T_f` the temperature that gives the film's flux at the current wall temperature. A given
//! flux instead would pass the heat that the film conducts from one body to the other
//! explicitly, and that iteration diverges where the film conducts better than the solids (a
//! thin film). How both walls warm together is solved in each update
//! ([`crate::thermal::Thermal`], `common_mode`): each body's [`Solved::response`] to the
//! other wall one kelvin warmer.
//!
//! The other surfaces of a tube: the chamber end (and a hollow piston's bore) convects to the
//! chamber oil (`alpha_DC`, `T_DC`), the case end (the piston's ball end) to the case oil
//! (`alpha_case`, `T_case`). The held tube's outer surface stands for the block around the
//! bushing: it convects to the case oil with `alpha_case` (a named simplification; the block
//! sector or a user's mesh is the better model).
//!
//! A meshed block ([`ThermalBody::mesh`], the groups of [`crate::solids::mesh_influence`]):
//! the `gap` group's triangles take the surface grid's loads by the bilinear hat functions of
//! the cell centres (as the pressure of the deformation), the cells' temperatures are the
//! hat-weighted means of the gap's nodes; `chamber` and the neighbours' chambers
//! (`lead_chamber`, `trail_chamber`, `neighbour`) convect to the chamber oil, `case` and
//! `bore_top` to the case oil; the neighbours' gaps (`lead_gap`, `trail_gap`) take the mean
//! load of this bore's gap over the revolution (in periodic operation each neighbour's gap has
//! this one's loads, shifted in time, and the revolution's mean does not see the shift);
//! `cut` (the sector's symmetry planes) and `support` are adiabatic. Its thermal expansion
//! ([`free_block`]) holds it by the same symmetry.

use crate::grid::GapGrid;
use crate::numerics::interp::bilinear_periodic;
use crate::solids::fe::Body;
use crate::solids::fe::GmshMesh;
use crate::solids::influence::{
    FIRST_CELL_TAG, TAG_CASE_END, TAG_CHAMBER_END, TAG_OUTER, TubeKind, TubeModel,
};
use crate::solids::mesh_influence::{self, GapSurface};
use crate::thermal::conduction::{Conduction, FaceLoad};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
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
    /// The film's part of `alpha`, J/(m² K): how long and how closely each cell faced the
    /// film (empty in a state saved before it was kept: nothing collected).
    #[serde(default)]
    pub alpha_film: Vec<f64>,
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
            && (self.alpha_film.is_empty() || self.alpha_film.len() == cells)
            && [
                &self.expansion,
                &self.alpha_film,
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
    material: crate::solids::fe::Material,
    body: Body,
    /// Where the opening is read: a tube's cell centres, or a block's hat-weighted gap nodes.
    read: Reading,
    /// Expansion coefficient, 1/K, and the temperature at which the body has its nominal
    /// size, K.
    alpha: f64,
    t_ref: f64,
}

/// What a meshed block's group faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Facing {
    Chamber,
    Case,
    /// A neighbouring bore's gap: this gap's mean load.
    NeighbourGap,
}

/// How a body's gap surface meets the surface grid.
#[derive(Debug)]
enum Surface {
    /// A tube: the faces of cell `k` tagged `FIRST_CELL_TAG + k`, a node at each cell's
    /// centre.
    Tube { centre: Vec<usize>, bushing: bool },
    /// A meshed block: the gap's triangle `t` tagged `mesh_influence::FIRST_CELL_TAG + t` with
    /// its hat weights, each cell's temperature the hat-weighted mean of `samples`, the other
    /// groups by what they face.
    Mesh {
        triangles: Vec<[(usize, f64); 4]>,
        samples: Vec<Vec<(usize, f64)>>,
        groups: HashMap<u32, Facing>,
    },
}

impl Surface {
    /// What the faces of `tag` take of a field `cell` of the `cells` surface cells if they lie
    /// on the gap: a tube's cell its own value, a meshed block's gap triangle the hat-weighted
    /// sum of its cells', a neighbouring bore's gap the mean over the cells; `None` elsewhere.
    fn on_gap(&self, cells: usize, tag: u32, cell: impl Fn(usize) -> f64) -> Option<f64> {
        match self {
            Self::Tube { .. } => (FIRST_CELL_TAG..FIRST_CELL_TAG + cells as u32)
                .contains(&tag)
                .then(|| cell((tag - FIRST_CELL_TAG) as usize)),
            Self::Mesh {
                triangles, groups, ..
            } => {
                let first = mesh_influence::FIRST_CELL_TAG;
                if (first..first + triangles.len() as u32).contains(&tag) {
                    let hats = &triangles[(tag - first) as usize];
                    return Some(hats.iter().map(|&(c, w)| w * cell(c)).sum());
                }
                (groups.get(&tag) == Some(&Facing::NeighbourGap))
                    .then(|| (0..cells).map(&cell).sum::<f64>() / cells as f64)
            }
        }
    }
}

/// How a body's thermal displacement becomes the gap's opening at the surface cells.
#[derive(Debug)]
enum Reading {
    Tube {
        model: TubeModel,
        centre: Vec<usize>,
    },
    /// The displacement averaged over each cell's gap nodes, along the cell centre's radial
    /// direction.
    Mesh { samples: Vec<Vec<(usize, f64)>> },
}

/// A body solved with a revolution's loads ([`ThermalBody::solve`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Solved {
    /// The steady temperature of every node, K.
    pub nodes: Vec<f64>,
    /// How much warmer every node is with the other wall all one kelvin warmer, K/K.
    pub response: Vec<f64>,
    /// The film's part of the coefficient collected at every surface cell over the
    /// revolution, J/(m² K).
    pub exposure: Vec<f64>,
}

/// A body's conduction problem and its surface grid along the gap.
#[derive(Debug)]
pub struct ThermalBody {
    pub kind: TubeKind,
    conduction: Conduction,
    expansion: Option<Expansion>,
    surface: Surface,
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
                    material: model.material,
                    body,
                    read: Reading::Tube {
                        model: *model,
                        centre,
                    },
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
            surface: Surface::Tube {
                centre,
                bushing: model.kind == TubeKind::Bushing,
            },
            n_circ: model.n_circ,
            n_axial: model.n_axial,
            dz,
            cell_area: TAU * r_gap / model.n_circ as f64 * dz,
        })
    }

    /// The block of a Gmsh mesh with the groups of [`crate::solids::mesh_influence`] (the
    /// reference bore's axis at `axis`), conductivity `lambda`, its gap's surface grid of
    /// `n_circ × n_axial` cells.
    /// With `expansion = Some((material, alpha, t_ref))` the block also deforms by its
    /// temperature: its `support` group slides on its plane (the normal displacement held), its
    /// `cut` group's faces are symmetry planes (the normal displacement held by a penalty),
    /// which leave it free to expand as the periodic block around it does.
    pub fn mesh(
        gmsh: GmshMesh,
        axis: [f64; 2],
        lambda: f64,
        (n_circ, n_axial): (usize, usize),
        expansion: Option<(crate::solids::fe::Material, f64, f64)>,
    ) -> Result<Self, String> {
        let (gap_surface, gap_nodes) = GapSurface::of(&gmsh, axis, n_circ, n_axial)?;
        let tag_of = |name: &str| gmsh.groups.get(name).copied();
        let gap = tag_of("gap").ok_or("mesh: no physical group \"gap\"")?;
        let mut groups = HashMap::new();
        for (names, facing) in [
            (
                &["chamber", "lead_chamber", "trail_chamber", "neighbour"][..],
                Facing::Chamber,
            ),
            (&["case", "bore_top"][..], Facing::Case),
            (&["lead_gap", "trail_gap"][..], Facing::NeighbourGap),
        ] {
            for name in names {
                if let Some(t) = tag_of(name) {
                    groups.insert(t, facing);
                }
            }
        }
        let mut mesh = gmsh.mesh;
        let mut triangles = Vec::new();
        for k in 0..mesh.faces.len() {
            if mesh.faces[k].1 == gap {
                let centroid = mesh.face_centroid(&mesh.faces[k].0);
                mesh.faces[k].1 = mesh_influence::FIRST_CELL_TAG + triangles.len() as u32;
                triangles.push(gap_surface.hats(centroid));
            }
        }
        let mut samples: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n_circ * n_axial];
        for &n in &gap_nodes {
            for (k, w) in gap_surface.hats(mesh.nodes[n]) {
                if w > 0.0 {
                    samples[k].push((n, w));
                }
            }
        }
        if samples.iter().any(Vec::is_empty) {
            return Err(format!(
                "mesh: a cell of the {n_circ} × {n_axial} surface grid has no gap node near it; refine the mesh at the gap or coarsen the grid"
            ));
        }
        let dz = gap_surface.length / n_axial as f64;
        let expansion = match expansion {
            Some((material, alpha, t_ref)) => Some(Expansion {
                material,
                body: free_block(&mesh, material, tag_of("support"), tag_of("cut"))?,
                read: Reading::Mesh {
                    samples: samples.clone(),
                },
                alpha,
                t_ref,
            }),
            None => None,
        };
        Ok(Self {
            kind: TubeKind::Bushing,
            conduction: Conduction::new(mesh, lambda)?,
            expansion,
            surface: Surface::Mesh {
                triangles,
                samples,
                groups,
            },
            n_circ,
            n_axial,
            dz,
            cell_area: TAU * gap_surface.radius / n_circ as f64 * dz,
        })
    }

    /// The temperature at each surface cell of nodal temperatures `nodes`, K.
    pub fn surface_of(&self, nodes: &[f64]) -> Vec<f64> {
        match &self.surface {
            Surface::Tube { centre, .. } => centre.iter().map(|&n| nodes[n]).collect(),
            Surface::Mesh { samples, .. } => samples
                .iter()
                .map(|s| {
                    let w: f64 = s.iter().map(|(_, w)| w).sum();
                    s.iter().map(|&(n, wn)| wn * nodes[n]).sum::<f64>() / w
                })
                .collect(),
        }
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
            alpha_film: vec![0.0; cells],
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
            .add_thermal_load(e.material, e.alpha, &heat.nodes, e.t_ref, &mut f)?;
        e.body.solve_in_place(&mut f);
        let mut opening = match &e.read {
            Reading::Tube { model, centre } => model.opening(&e.body, centre, &f),
            // The displacement averaged over the cell's gap nodes, then its component along
            // the cell centre's radial direction: a translation of the bore (a rigid motion,
            // removed below) is then exactly a shift, whatever the nodes' spacing.
            Reading::Mesh { samples, .. } => samples
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    let (mut ux, mut uy, mut weight) = (0.0, 0.0, 0.0);
                    for &(n, w) in s {
                        ux += w * f[3 * n];
                        uy += w * f[3 * n + 1];
                        weight += w;
                    }
                    let theta = ((k % self.n_circ) as f64 + 0.5) * TAU / self.n_circ as f64;
                    let (sin, cos) = theta.sin_cos();
                    (ux * cos + uy * sin) / weight
                })
                .collect(),
        };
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
        if heat.alpha_film.len() != self.cells() {
            heat.alpha_film = vec![0.0; self.cells()];
        }
        for j in 0..grid.n_axial {
            for i in 0..grid.n_circ {
                let k = grid.index(i, j);
                for (c, w) in self.around(grid, at, i, j) {
                    heat.alpha[c] += w * share * alpha_f[k];
                    heat.alpha_t[c] += w * share * alpha_f[k] * t_f[k];
                    heat.alpha_film[c] += w * share * alpha_f[k];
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

    /// The body's steady temperature with the means of what was collected over `period` (s)
    /// and the oils' mean temperatures, and its response to the other wall all one kelvin
    /// warmer; clears what was collected. Which field the body takes next is the
    /// coupling's business ([`Self::set`]).
    pub fn solve(
        &mut self,
        heat: &mut BodyHeat,
        period: f64,
        oils: &Oils,
    ) -> Result<Solved, String> {
        let cells = self.cells();
        if heat.alpha_film.len() != cells {
            heat.alpha_film = vec![0.0; cells];
        }
        let oil = |alpha: f64, t_oil: f64| {
            Some(FaceLoad {
                alpha,
                t_oil,
                q_in: 0.0,
            })
        };
        // `(int alpha dt, int alpha T dt)` to a load.
        let load_of =
            |alpha: f64, alpha_t: f64| oil(alpha, if alpha > 0.0 { alpha_t / alpha } else { 0.0 });
        let load = |tag: u32| -> Option<FaceLoad> {
            let gap = |field: &[f64]| self.surface.on_gap(cells, tag, |c| field[c] / period);
            if let (Some(a), Some(at)) = (gap(&heat.alpha), gap(&heat.alpha_t)) {
                return load_of(a, at);
            }
            match &self.surface {
                Surface::Tube { bushing, .. } => match tag {
                    TAG_CHAMBER_END => oil(oils.alpha_dc, oils.t_dc),
                    TAG_CASE_END => oil(oils.alpha_case, oils.t_case),
                    TAG_OUTER if *bushing => oil(oils.alpha_case, oils.t_case),
                    _ => None,
                },
                Surface::Mesh { groups, .. } => match groups.get(&tag)? {
                    Facing::Chamber => oil(oils.alpha_dc, oils.t_dc),
                    Facing::Case => oil(oils.alpha_case, oils.t_case),
                    // Its gap load is taken above.
                    Facing::NeighbourGap => None,
                },
            }
        };
        // The other wall one kelvin warmer: the film's heat grows by its coefficient.
        let warmer = |tag: u32| {
            let film = |c: usize| heat.alpha_film[c] / period;
            self.surface.on_gap(cells, tag, film).unwrap_or(0.0)
        };
        let (nodes, response) = self.conduction.solve_with(load, warmer)?;
        let exposure = std::mem::replace(&mut heat.alpha_film, vec![0.0; cells]);
        for v in [&mut heat.alpha, &mut heat.alpha_t] {
            v.iter_mut().for_each(|x| *x = 0.0);
        }
        Ok(Solved {
            nodes,
            response,
            exposure,
        })
    }

    /// Gives the body the nodal temperatures `nodes` (K): its surface temperatures and its
    /// thermal expansion follow.
    pub fn set(&mut self, heat: &mut BodyHeat, nodes: &[f64]) -> Result<(), String> {
        heat.nodes.copy_from_slice(nodes);
        heat.surface = self.surface_of(nodes);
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

/// The block held only by its symmetry: the nodes of `support` and `cut` faces keep their
/// displacement along the face's normal (the support's by elimination where the normal is an
/// axis, else both by a stiff spring), which holds its rigid motion and lets it expand.
fn free_block(
    mesh: &crate::solids::fe::Mesh,
    material: crate::solids::fe::Material,
    support: Option<u32>,
    cut: Option<u32>,
) -> Result<Body, String> {
    let held: Vec<u32> = [support, cut].into_iter().flatten().collect();
    if held.is_empty() {
        return Err("mesh: thermal expansion needs the groups support and cut".into());
    }
    let mut normal_of: HashMap<usize, [f64; 3]> = HashMap::new();
    for (face, tag) in &mesh.faces {
        if !held.contains(tag) {
            continue;
        }
        let x = |i: usize| mesh.nodes[face[i]];
        let (a, b, c) = (x(0), x(1), x(2));
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        for &node in face {
            normal_of.insert(node, [n[0] / len, n[1] / len, n[2] / len]);
        }
    }
    // Stiff beside the elements: E times the block's size, times 1e4.
    let size = mesh.nodes.iter().fold(0.0f64, |m, p| {
        m.max(p[0].abs()).max(p[1].abs()).max(p[2].abs())
    });
    let k = 1e4 * material.e * size;
    let mut fixed = vec![false; 3 * mesh.nodes.len()];
    let mut springs = Vec::new();
    for (&node, &n) in &normal_of {
        match (0..3).find(|&c| n[c].abs() > 1.0 - 1e-9) {
            Some(c) => fixed[3 * node + c] = true,
            None => springs.push((node, n, k)),
        }
    }
    Body::with_springs(mesh.clone(), material, fixed, &springs)
}
