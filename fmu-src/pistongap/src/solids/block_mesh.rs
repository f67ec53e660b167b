//! The program's own mesh of the cylinder block's sector around the reference bore, with its
//! two neighbouring bores (physics.md §7): the better model of the bushing's support
//! than a tube with its outer surface held, and the same body as the Gmsh example
//! (`example-systems/geometry/block_sector.py`), made without Gmsh.
//!
//! **Blocks.** The sector is the annular sector `r_shaft <= R <= r_outer` of three pitch
//! angles around the reference bore, one block per bore: the annular sector of one pitch
//! angle around it. Each block is an **O-grid** around its bore, a structured mesh
//! ([`crate::solids::fe::structured`]) in `(t, phi, z)`: `phi` the angle around the bore, `t` from the
//! bore (`t = 0`) along the ray at `phi` to the block's boundary (`t = 1`), `z` along the
//! axis. The boundary's four sides (outer arc, radial cut, shaft arc, radial cut) get cells in
//! proportion to the angle they span as seen from the bore centre, uniform in angle within a
//! side, so the corners are nodes and curved sides are followed exactly (mid-edge nodes on the
//! arcs). Geometric grading in `t` puts the thin layers at the bore.
//!
//! **Conforming blocks.** Neighbouring blocks share the radial side between them node for
//! node: both place their nodes there by the same rule, mirror images of each other. Their
//! tetrahedra must also cut each shared quadrilateral along the same diagonal: the
//! structured mesh cuts every face along the diagonal of increasing parameters, so the
//! neighbours run `phi` the other way round (clockwise), which makes both run along the shared
//! side in the same direction. Nodes are merged by position, and the faces then found twice
//! are interior and dropped (a unit test checks that none is left on the shared sides).
//!
//! **Simplifications** (against the Gmsh example): the bores run through the whole block
//! (the kidney canal below the chamber bottom, `length_canal_B`, is taken as a bore at
//! chamber pressure instead of the narrower canal under a solid floor); one material (no
//! separate bushing sleeve); the bottom face (valve plate side) held, the cut faces as the
//! caller chooses ([`crate::solids::mesh_influence::MeshModel::held`]).
//!
//! Physical groups: `gap` (the reference bore over the bushing), `chamber` (the reference
//! bore below it), `bore_top` (the reference bore above it, at case pressure), for each
//! neighbouring bore its chamber part and its part over the bushing (`lead_chamber`,
//! `lead_gap`, `trail_chamber`, `trail_gap`; above the bushing it is `case`), `case` (top
//! face, outer surface, shaft bore), `cut` (the sector's radial cut faces), `support` (the
//! bottom face). Coordinates: `z = 0` at the block's top face, `z < 0` into the block; the
//! reference bore's axis through `(r_pitch, 0)`, `y` in the direction of rotation (physics.md
//! §2), so the leading neighbour (the bore one pitch angle ahead, at shaft angle
//! `phi + 360°/z`) is the one at `+y`. The Gmsh example has the same groups.

use crate::params::Geometry;
use crate::solids::fe::{GmshMesh, Mesh, structured};
use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

/// The sector's geometry and mesh density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockSector {
    /// Pitch radius of the bores, bore radius, shaft bore and outer radius of the block, m.
    pub r_pitch: f64,
    pub r_bore: f64,
    pub r_shaft: f64,
    pub r_outer: f64,
    /// Bores around the block (the pitch angle is `2 pi / bores`).
    pub bores: usize,
    /// Block length, m; the bushing spans `l_e ..= l_e + l_f` below the top face.
    pub length: f64,
    pub l_e: f64,
    pub l_f: f64,
    /// Cells around each bore; element layers from the reference bore out, and from each
    /// neighbouring bore; layers along the bushing and below it (one above it).
    pub cells_around: usize,
    pub layers: usize,
    pub layers_neighbour: usize,
    pub layers_gap: usize,
    pub layers_below: usize,
}

/// Group tags of the generated mesh.
const GROUPS: [(&str, u32); 10] = [
    ("gap", 1),
    ("chamber", 2),
    ("bore_top", 3),
    ("case", 5),
    ("cut", 6),
    ("support", 7),
    ("lead_chamber", 8),
    ("lead_gap", 9),
    ("trail_chamber", 10),
    ("trail_gap", 11),
];

fn tag(name: &str) -> u32 {
    GROUPS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .expect("a group of GROUPS")
}

/// The reference block's shaft bore (not in the reference data; as the Gmsh example).
pub const R_SHAFT: f64 = 20e-3;
/// The reference block's outer diameter `d_Ba` (reference-pump.md).
pub const D_BLOCK_OUTER: f64 = 113.4e-3;
/// Pistons of the reference pump.
pub const BORES: usize = 9;

impl BlockSector {
    /// The reference pump's block around a bore of `geometry` (pitch, bore, block length,
    /// bushing position), with a mesh fine enough for a surface grid of 36 cells around and
    /// 12 along the bushing.
    pub fn reference(geometry: &Geometry) -> Self {
        Self {
            r_pitch: geometry.r_b(),
            r_bore: 0.5 * geometry.d_z,
            r_shaft: R_SHAFT,
            r_outer: 0.5 * D_BLOCK_OUTER,
            bores: BORES,
            length: geometry.length_b,
            l_e: geometry.l_e,
            l_f: geometry.l_f,
            cells_around: 36,
            layers: 3,
            layers_neighbour: 2,
            layers_gap: 12,
            layers_below: 3,
        }
    }

    /// [`Self::reference`] with cells enough for a surface grid of `n_circ × n_axial` cells
    /// (the bushing's rings): the bilinear transfer of [`crate::solids::mesh_influence`] needs a
    /// boundary triangle within every cell's hat, so at least one element per two cells
    /// around and along; and at least 24 around and 6 along.
    pub fn for_grid(geometry: &Geometry, n_circ: usize, n_axial: usize) -> Self {
        Self {
            cells_around: n_circ.div_ceil(2).max(24).next_multiple_of(2),
            layers: 2,
            layers_neighbour: 1,
            layers_gap: n_axial.div_ceil(2).max(6),
            layers_below: 2,
            ..Self::reference(geometry)
        }
    }

    fn check(&self) -> Result<(), String> {
        let half = PI / self.bores as f64;
        let web = self.r_pitch * half.sin() - self.r_bore;
        let err = |what: &str| Err(format!("block sector: {what} ({self:?})"));
        if self.bores < 3 {
            return err("at least 3 bores");
        }
        if !(self.r_shaft > 0.0 && self.r_pitch - self.r_bore > self.r_shaft) {
            return err("the bores must lie outside the shaft bore");
        }
        if self.r_pitch + self.r_bore >= self.r_outer {
            return err("the bores must lie inside the block");
        }
        if web <= 0.0 {
            return err("neighbouring bores overlap");
        }
        if !(self.l_e >= 0.0 && self.l_f > 0.0 && self.l_e + self.l_f < self.length) {
            return err("the bushing must lie inside the block");
        }
        if self.cells_around < 12 || self.layers == 0 || self.layers_neighbour == 0 {
            return err("at least 12 cells around and one layer");
        }
        if self.layers_gap == 0 || self.layers_below == 0 {
            return err("at least one layer along the bushing and below it");
        }
        Ok(())
    }

    /// The sector's mesh of 10-node tetrahedra with its physical groups.
    pub fn mesh(&self) -> Result<GmshMesh, String> {
        self.check()?;
        let pitch = TAU / self.bores as f64;
        let blocks = [
            (0.0, false, self.layers),
            (-pitch, true, self.layers_neighbour),
            (pitch, true, self.layers_neighbour),
        ];
        let mut merged = Merged::default();
        for (index, &(angle, mirror, layers)) in blocks.iter().enumerate() {
            let block = self.o_grid(angle, mirror, layers);
            merged.add(&block, |face_tag, c| self.group(index, face_tag, c));
        }
        let mesh = merged.finish();
        let groups = GROUPS.iter().map(|(n, t)| (n.to_string(), *t)).collect();
        Ok(GmshMesh { mesh, groups })
    }

    /// The group of a boundary face of block `index` (0 the reference bore's) by the
    /// structured mesh's tag (1 bore, 2 block boundary, 3 bottom, 4 top) and its centroid.
    fn group(&self, index: usize, face_tag: u32, c: [f64; 3]) -> u32 {
        match face_tag {
            // The neighbours: block 1 trails (at -y), block 2 leads.
            1 if index > 0 && c[2] > -self.l_e => tag("case"),
            1 if index > 0 => {
                let over_bushing = c[2] > -self.l_e - self.l_f;
                tag(match (index, over_bushing) {
                    (2, true) => "lead_gap",
                    (2, false) => "lead_chamber",
                    (_, true) => "trail_gap",
                    (_, false) => "trail_chamber",
                })
            }
            1 if c[2] > -self.l_e => tag("bore_top"),
            1 if c[2] > -self.l_e - self.l_f => tag("gap"),
            1 => tag("chamber"),
            2 => {
                // The cut faces are flat, on the planes at 1.5 pitch angles (their centroids
                // exactly there); the faces on the arcs have their centroids inside.
                let pitch = TAU / self.bores as f64;
                if (c[1].atan2(c[0]).abs() - 1.5 * pitch).abs() < 1e-9 {
                    tag("cut")
                } else {
                    tag("case")
                }
            }
            3 => tag("support"),
            _ => tag("case"),
        }
    }

    /// The O-grid block around the bore at `angle` (its boundary the annular sector of one
    /// pitch angle); `mirror` runs the angle around the bore clockwise.
    fn o_grid(&self, angle: f64, mirror: bool, layers: usize) -> Mesh {
        let half = PI / self.bores as f64;
        let (er, et) = ([angle.cos(), angle.sin()], [-angle.sin(), angle.cos()]);
        let centre = [self.r_pitch * er[0], self.r_pitch * er[1]];
        // Angle, seen from the bore centre, of a point at (R, angle + offset).
        let seen = |r: f64, offset: f64| {
            let (x, y) = (r * (angle + offset).cos(), r * (angle + offset).sin());
            let (dx, dy) = (x - centre[0], y - centre[1]);
            (dx * et[0] + dy * et[1]).atan2(dx * er[0] + dy * er[1])
        };
        let phi_outer = seen(self.r_outer, half);
        let phi_shaft = seen(self.r_shaft, half);
        // The sides from phi = -phi_outer on: outer arc, cut at +half, shaft arc, cut at
        // -half, with cells in proportion to their angle (at least two each).
        let spans = [
            2.0 * phi_outer,
            phi_shaft - phi_outer,
            TAU - 2.0 * phi_shaft,
            phi_shaft - phi_outer,
        ];
        let n = self.cells_around;
        let mut cells = spans.map(|s| ((s / TAU * n as f64).round() as usize).max(2));
        // Keep the total, and the two cuts alike (mirror images).
        while cells.iter().sum::<usize>() > n {
            let k = if cells[0] >= cells[2] { 0 } else { 2 };
            cells[k] -= 1;
        }
        while cells.iter().sum::<usize>() < n {
            let k = if cells[0] <= cells[2] { 0 } else { 2 };
            cells[k] += 1;
        }
        let mut vs = vec![-phi_outer];
        let mut side_end = Vec::new();
        for (span, &count) in spans.iter().zip(&cells) {
            let start = *vs.last().expect("a start");
            for k in 1..=count {
                vs.push(start + span * k as f64 / count as f64);
            }
            side_end.push(*vs.last().expect("an end"));
        }
        // The side a local angle lies on (by the parameter ranges, so corners are exact).
        let side_of = |phi: f64| {
            let p = (phi + phi_outer).rem_euclid(TAU) - phi_outer;
            side_end.iter().position(|&e| p <= e + 1e-12).unwrap_or(0)
        };
        let c_len2 = centre[0] * centre[0] + centre[1] * centre[1];
        // Distance from the bore centre to the block's boundary along the ray at phi.
        let reach = |phi: f64| {
            let u = [
                er[0] * phi.cos() + et[0] * phi.sin(),
                er[1] * phi.cos() + et[1] * phi.sin(),
            ];
            let cu = centre[0] * u[0] + centre[1] * u[1];
            match side_of(phi) {
                0 => -cu + (cu * cu - c_len2 + self.r_outer * self.r_outer).sqrt(),
                2 => -cu - (cu * cu - c_len2 + self.r_shaft * self.r_shaft).sqrt(),
                side => {
                    let cut = angle + if side == 1 { half } else { -half };
                    let normal = [-cut.sin(), cut.cos()];
                    -(centre[0] * normal[0] + centre[1] * normal[1])
                        / (u[0] * normal[0] + u[1] * normal[1])
                }
            }
        };
        // Radial layers: geometric, each 1.6 times the one before.
        let ratio: f64 = 1.6;
        let total = (ratio.powi(layers as i32) - 1.0) / (ratio - 1.0);
        let ts: Vec<f64> = (0..=layers)
            .map(|i| (ratio.powi(i as i32) - 1.0) / (ratio - 1.0) / total)
            .collect();
        let bottom = -self.length;
        let gap_low = -self.l_e - self.l_f;
        let mut ws: Vec<f64> = (0..self.layers_below)
            .map(|k| bottom + (gap_low - bottom) * k as f64 / self.layers_below as f64)
            .collect();
        ws.extend(
            (0..self.layers_gap).map(|k| gap_low + self.l_f * k as f64 / self.layers_gap as f64),
        );
        if self.l_e > 0.0 {
            ws.push(-self.l_e);
        }
        ws.push(0.0);
        let r_bore = self.r_bore;
        let map = move |q: [f64; 3]| {
            let phi = if mirror { -q[1] } else { q[1] };
            let (c, s) = (phi.cos(), phi.sin());
            let u = [er[0] * c + et[0] * s, er[1] * c + et[1] * s];
            let r = (1.0 - q[0]) * r_bore + q[0] * reach(phi);
            [centre[0] + r * u[0], centre[1] + r * u[1], q[2]]
        };
        // Clockwise blocks run the angle from +phi_outer down: the parameter is -phi, the
        // node set the same (it is symmetric).
        structured(&ts, &vs, &ws, true, map)
    }
}

/// Meshes merged node by node.
#[derive(Default)]
struct Merged {
    mesh: Mesh,
    /// Node index by position, on a grid of `SNAP` metres.
    index: HashMap<[i64; 3], usize>,
}

const SNAP: f64 = 1e-9;

impl Merged {
    fn node(&mut self, p: [f64; 3]) -> usize {
        let key = p.map(|x| (x / SNAP).round() as i64);
        // A point computed twice may round to a neighbouring key: look there too.
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let k = [key[0] + dx, key[1] + dy, key[2] + dz];
                    if let Some(&i) = self.index.get(&k) {
                        let q = self.mesh.nodes[i];
                        if (0..3).all(|c| (q[c] - p[c]).abs() <= SNAP) {
                            return i;
                        }
                    }
                }
            }
        }
        self.mesh.nodes.push(p);
        self.index.insert(key, self.mesh.nodes.len() - 1);
        self.mesh.nodes.len() - 1
    }

    /// Adds a mesh; its boundary faces get the groups of `group(tag, centroid)`.
    fn add(&mut self, block: &Mesh, group: impl Fn(u32, [f64; 3]) -> u32) {
        let ids: Vec<usize> = block.nodes.iter().map(|&p| self.node(p)).collect();
        for t in &block.tets {
            self.mesh.tets.push(t.map(|n| ids[n]));
        }
        for (face, t) in &block.faces {
            let g = group(*t, block.face_centroid(face));
            self.mesh.faces.push((face.map(|n| ids[n]), g));
        }
    }

    /// Drops the faces found twice (shared by two blocks: interior).
    fn finish(mut self) -> Mesh {
        let key = |f: &[usize; 6]| {
            let mut v = [f[0], f[1], f[2]];
            v.sort_unstable();
            v
        };
        let mut count: HashMap<[usize; 3], usize> = HashMap::new();
        for (f, _) in &self.mesh.faces {
            *count.entry(key(f)).or_default() += 1;
        }
        self.mesh.faces.retain(|(f, _)| count[&key(f)] == 1);
        self.mesh
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coarse() -> BlockSector {
        BlockSector {
            cells_around: 24,
            layers: 2,
            layers_neighbour: 1,
            layers_gap: 4,
            layers_below: 2,
            ..BlockSector::reference(&Geometry::default())
        }
    }

    /// Volume of a tetrahedron from its vertices (straight edges).
    fn volume(nodes: &[[f64; 3]], t: &[usize; 10]) -> f64 {
        let [a, b, c, d] = [t[0], t[1], t[2], t[3]].map(|i| nodes[i]);
        let e = |p: [f64; 3]| [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
        let (u, v, w) = (e(b), e(c), e(d));
        (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
            + u[2] * (v[0] * w[1] - v[1] * w[0]))
            / 6.0
    }

    #[test]
    fn the_blocks_conform_and_fill_the_sector() {
        let s = coarse();
        let g = s.mesh().unwrap();
        let m = &g.mesh;
        // Every tetrahedron positive; the volume of the curved elements is the sector's minus
        // three bores.
        assert!(m.tets.iter().all(|t| volume(&m.nodes, t) > 0.0));
        let v = m.volume();
        let exact = (3.0 * TAU / s.bores as f64 / 2.0 * (s.r_outer.powi(2) - s.r_shaft.powi(2))
            - 3.0 * PI * s.r_bore.powi(2))
            * s.length;
        assert!((v / exact - 1.0).abs() < 1e-4, "volume {v} vs {exact}");
        // No face is left inside: every boundary face lies on a bore, an arc, a cut, the top
        // or the bottom.
        let pitch = TAU / s.bores as f64;
        for (f, t) in &m.faces {
            let all = |on: &dyn Fn([f64; 3]) -> bool| f.iter().all(|&n| on(m.nodes[n]));
            let on_bore = (-1..=1).any(|k| {
                let a = k as f64 * pitch;
                all(&|p| {
                    let d = (p[0] - s.r_pitch * a.cos()).hypot(p[1] - s.r_pitch * a.sin());
                    (d - s.r_bore).abs() < 1e-12
                })
            });
            let on_arc = [s.r_outer, s.r_shaft]
                .iter()
                .any(|&r| all(&|p| (p[0].hypot(p[1]) - r).abs() < 1e-12));
            let on_cut = all(&|p| (p[1].atan2(p[0]).abs() - 1.5 * pitch).abs() < 1e-12);
            let on_end = [0.0, -s.length]
                .iter()
                .any(|&z| all(&|p| (p[2] - z).abs() < 1e-15));
            let c = m.face_centroid(f);
            assert!(
                on_bore || on_arc || on_cut || on_end,
                "face {f:?} ({t}) at {c:?}"
            );
            assert_eq!(*t == tag("cut"), on_cut, "{c:?}");
        }
        // The closed surface: the faces' pressure forces sum to zero; the bores' walls have no
        // resultant (the through bores have no bottom); the top and bottom faces push along
        // the axis with their areas.
        let mut sum = [0.0; 3];
        for (name, t) in GROUPS {
            let r = m.resultant(t, 1.0);
            (0..3).for_each(|c| sum[c] += r[c]);
            if name != "case" && name != "cut" && name != "support" {
                assert!(r.iter().all(|v| v.abs() < 1e-12), "{name}: {r:?}");
            }
        }
        assert!(sum.iter().all(|v| v.abs() < 1e-12), "{sum:?}");
        let face_area = exact / s.length;
        let bottom = m.resultant(tag("support"), 1.0)[2];
        assert!(
            (bottom / face_area - 1.0).abs() < 1e-4,
            "{bottom} vs {face_area}"
        );
        // The reference bore's groups: on the bore, over their axial ranges.
        let bushing_end = -s.l_e - s.l_f;
        for (name, lo, hi) in [
            ("gap", bushing_end, -s.l_e),
            ("chamber", -s.length, bushing_end),
            ("bore_top", -s.l_e, 0.0),
        ] {
            let nodes = g.nodes_of(name).unwrap();
            let (mut z_lo, mut z_hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for &k in &nodes {
                let p = m.nodes[k];
                assert!(((p[0] - s.r_pitch).hypot(p[1]) - s.r_bore).abs() < 1e-12);
                (z_lo, z_hi) = (z_lo.min(p[2]), z_hi.max(p[2]));
            }
            assert!(
                (z_lo - lo).abs() < 1e-15 && (z_hi - hi).abs() < 1e-15,
                "{name}"
            );
        }
    }
}
