//! Influence matrices from a user's mesh (physics.md §7; issue 5): a Gmsh MSH 4.1 file of
//! 10-node tetrahedra ([`crate::fe::read_msh41`]) with physical surface groups — `gap` (the
//! reference bore where the film is), `support` (held), and optionally `chamber` (chamber
//! pressure), `neighbour` (the neighbouring bores: half the chamber pressure, physics.md §7),
//! `case` and `bore_top` (case pressure). The example is the cylinder block's sector around a
//! bore with its two neighbours (`example-systems/geometry/block_sector.py`), the better model
//! of the bushing's support than [`crate::influence::TubeModel`]'s held outer surface.
//!
//! The bore's axis is parallel to `z` through `axis`; the gap's axial coordinate `s` runs from
//! its deepest point (the chamber end, as the tube models' `z`) up, and its angle is
//! `theta = atan2(y - y0, x - x0)`. A surface grid of `n_circ × n_axial` cells over the gap
//! takes the gap's triangles by their centroids; a column is the gap opening (the radial
//! displacement away from the axis) averaged over each cell's nodes under a unit pressure on
//! one cell. Such a body has no rotational symmetry, so every cell costs one solve, and the
//! matrix is dense.

use crate::fe::{Body, Material, read_msh41};
use std::f64::consts::TAU;

/// Which groups of the mesh are what, and the surface grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshModel {
    /// The reference bore's axis, `(x, y)`, m.
    pub axis: [f64; 2],
    pub material: Material,
    pub n_circ: usize,
    pub n_axial: usize,
}

/// Dense influence matrices of a meshed body, m per Pa.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshInfluence {
    pub n_circ: usize,
    pub n_axial: usize,
    /// Gap length covered (the gap group's axial extent), m, and the bore radius.
    pub length: f64,
    pub radius: f64,
    /// `columns[m][k]`: opening at cell `k` from a unit pressure on cell `m`.
    pub columns: Vec<Vec<f64>>,
    /// Opening at every cell from a unit pressure on the chamber, the neighbouring bores and
    /// the case surfaces (zero where the mesh has no such group).
    pub chamber: Vec<f64>,
    pub neighbour: Vec<f64>,
    pub case: Vec<f64>,
    /// Degrees of freedom of the body, and seconds it took to build.
    pub dofs: usize,
    pub build_seconds: f64,
}

const FIRST_CELL_TAG: u32 = 1_000_000;

impl MeshModel {
    /// Builds the matrices from the text of an MSH 4.1 file.
    pub fn build(&self, msh: &str) -> Result<MeshInfluence, String> {
        let start = std::time::Instant::now();
        let (nc, na) = (self.n_circ, self.n_axial);
        if nc < 3 || na < 1 {
            return Err(format!(
                "mesh surface grid: n_circ = {nc} (>= 3), n_axial = {na} (>= 1)"
            ));
        }
        let gmsh = read_msh41(msh)?;
        let tag_of = |name: &str| gmsh.groups.get(name).copied();
        let gap = tag_of("gap").ok_or("mesh: no physical group \"gap\"")?;
        let support = tag_of("support").ok_or("mesh: no physical group \"support\"")?;
        let [x0, y0] = self.axis;
        let radial = |p: &[f64; 3]| (p[0] - x0).hypot(p[1] - y0);
        let gap_nodes = gmsh.nodes_of("gap")?;
        let (mut z_lo, mut z_hi, mut r_sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        for &n in &gap_nodes {
            let p = gmsh.mesh.nodes[n];
            (z_lo, z_hi) = (z_lo.min(p[2]), z_hi.max(p[2]));
            r_sum += radial(&p);
        }
        let radius = r_sum / gap_nodes.len() as f64;
        let length = z_hi - z_lo;
        let cell_of = |p: [f64; 3]| {
            let theta = (p[1] - y0).atan2(p[0] - x0).rem_euclid(TAU);
            let i = ((theta / TAU * nc as f64) as usize).min(nc - 1);
            let j = (((p[2] - z_lo) / length * na as f64) as usize).min(na - 1);
            j * nc + i
        };
        let mut mesh = gmsh.mesh;
        mesh.retag(|tag, c| (tag == gap).then(|| FIRST_CELL_TAG + cell_of(c) as u32));
        // The nodes of each cell's triangles, where its opening is read.
        let mut cell_nodes: Vec<Vec<usize>> = vec![Vec::new(); nc * na];
        for (face, tag) in &mesh.faces {
            if *tag >= FIRST_CELL_TAG {
                cell_nodes[(*tag - FIRST_CELL_TAG) as usize].extend_from_slice(face);
            }
        }
        if let Some(k) = cell_nodes.iter().position(Vec::is_empty) {
            return Err(format!(
                "mesh: surface cell ({}, {}) of the {nc} × {na} grid holds no gap triangle; \
                 refine the mesh at the gap or coarsen the grid",
                k % nc,
                k / nc
            ));
        }
        let mut fixed = vec![false; 3 * mesh.nodes.len()];
        for (face, tag) in &mesh.faces {
            if *tag == support {
                for &n in face {
                    fixed[3 * n..3 * n + 3].iter_mut().for_each(|f| *f = true);
                }
            }
        }
        let nodes = mesh.nodes.clone();
        let mut body = Body::new(mesh, self.material, fixed)?;
        let sample = |u: &[f64]| -> Vec<f64> {
            cell_nodes
                .iter()
                .map(|ns| {
                    ns.iter()
                        .map(|&n| {
                            let p = nodes[n];
                            let r = radial(&p);
                            (u[3 * n] * (p[0] - x0) + u[3 * n + 1] * (p[1] - y0)) / r
                        })
                        .sum::<f64>()
                        / ns.len() as f64
                })
                .collect()
        };
        let mut f = vec![0.0; body.dofs()];
        let mut column = |body: &mut Body, tags: &[u32]| {
            f.iter_mut().for_each(|v| *v = 0.0);
            for &t in tags {
                body.add_pressure(t, 1.0, &mut f);
            }
            body.solve_in_place(&mut f);
            sample(&f)
        };
        let columns = (0..nc * na)
            .map(|k| column(&mut body, &[FIRST_CELL_TAG + k as u32]))
            .collect();
        let tags = |names: &[&str]| names.iter().filter_map(|n| tag_of(n)).collect::<Vec<_>>();
        let chamber = column(&mut body, &tags(&["chamber"]));
        let neighbour = column(&mut body, &tags(&["neighbour"]));
        let case = column(&mut body, &tags(&["case", "bore_top"]));
        Ok(MeshInfluence {
            n_circ: nc,
            n_axial: na,
            length,
            radius,
            columns,
            chamber,
            neighbour,
            case,
            dofs: body.dofs(),
            build_seconds: start.elapsed().as_secs_f64(),
        })
    }
}

impl MeshInfluence {
    /// Gap opening at every cell for a pressure per cell, the chamber pressure (the
    /// neighbouring bores at half of it) and the case pressure.
    pub fn apply(&self, p_cells: &[f64], p_chamber: f64, p_case: f64, out: &mut [f64]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = p_chamber * (self.chamber[k] + 0.5 * self.neighbour[k]) + p_case * self.case[k];
        }
        for (col, &p) in self.columns.iter().zip(p_cells) {
            if p != 0.0 {
                for (o, c) in out.iter_mut().zip(col) {
                    *o += p * c;
                }
            }
        }
    }
}
