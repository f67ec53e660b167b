//! Influence matrices from a user's mesh (physics.md §7): a Gmsh MSH 4.1 file of
//! 10-node tetrahedra ([`crate::solids::fe::read_msh41`]) with physical surface groups — `gap` (the
//! reference bore where the film is), the groups held ([`MeshModel::held`]), and optionally
//! `chamber` (chamber pressure), the neighbouring bores (physics.md §7, thesis §3.4: each
//! with its own chamber's pressure below the bushing and half of it over the bushing, where
//! its gap is: `lead_chamber`, `lead_gap`, `trail_chamber`, `trail_gap`; or one group
//! `neighbour` for both at half their mean pressure), `case` and `bore_top` (case pressure). The example is the cylinder block's sector around a
//! bore with its two neighbours (`example-systems/geometry/block_sector.py`), the better model
//! of the bushing's support than [`crate::solids::influence::TubeModel`]'s held outer surface.
//!
//! The bore's axis is parallel to `z` through `axis`; the gap's axial coordinate `s` runs from
//! its deepest point (the chamber end, as the tube models' `z`) up, and its angle is
//! `theta = atan2(y - y0, x - x0)`. On the gap the pressure of a surface grid of
//! `n_circ × n_axial` cells is interpolated bilinearly between cell centres (periodic around,
//! constant beyond the first and last row): column `k` is the response to the hat function of
//! cell `k`, taken constant over each triangle at its centroid, so the load is consistent and
//! needs no triangle inside every cell; the opening (the radial displacement away from the
//! axis) at cell `k` is the average of the gap nodes weighted by the same hat function (its
//! adjoint). Such a body has no rotational symmetry, so every cell costs one solve, and the
//! matrix is dense. It is kept and applied compressed ([`crate::numerics::hmatrix`]) to the
//! relative tolerance [`MeshModel::tol`] unless that is 0.

use crate::numerics::hmatrix::{HMatrix, Partition};
use crate::numerics::interp::bilinear_periodic;
use crate::solids::block_mesh::BlockSector;
use crate::solids::cache::{self, Fnv};
use crate::solids::fe::{Body, GmshMesh, Material, read_msh41};
use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError, Weak};

/// The matrices built or loaded in this process, by key: instances of the same block, mesh,
/// material and grid (the pistons of one pump) share one set. Entries die with the last
/// instance that uses them.
static SHARED: Mutex<BTreeMap<u64, Weak<MeshInfluence>>> = Mutex::new(BTreeMap::new());

/// Which groups of the mesh are what, and the surface grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshModel {
    /// The reference bore's axis, `(x, y)`, m.
    pub axis: [f64; 2],
    /// Physical surface groups held (all displacements zero); at least one must exist.
    pub held: &'static [&'static str],
    pub material: Material,
    pub n_circ: usize,
    pub n_axial: usize,
    /// Relative Frobenius error allowed to the compressed cell matrix (0: kept dense).
    pub tol: f64,
}

/// The influence matrices of a meshed body, m per Pa.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshInfluence {
    pub n_circ: usize,
    pub n_axial: usize,
    /// Gap length covered (the gap group's axial extent), m, and the bore radius.
    pub length: f64,
    pub radius: f64,
    /// Opening at every cell from a unit pressure on every cell.
    pub cells: CellMatrix,
    /// Opening at every cell from a unit pressure on the chamber, on both neighbouring bores
    /// (the group `neighbour`), on the case surfaces, and from a unit pressure in the leading
    /// and in the trailing neighbour's chamber (on its chamber part, half of it on its gap
    /// part); zero where the mesh has no such group.
    pub chamber: Vec<f64>,
    pub neighbour: Vec<f64>,
    pub case: Vec<f64>,
    pub lead: Vec<f64>,
    pub trail: Vec<f64>,
    /// Degrees of freedom of the body, and seconds it took to build (0 when loaded from the
    /// cache).
    pub dofs: usize,
    pub build_seconds: f64,
    /// Why the cache entry was not used though it existed (damaged or altered), if so.
    pub cache_note: Option<String>,
}

/// The cells' matrix as built, or compressed.
#[derive(Debug, Clone, PartialEq)]
pub enum CellMatrix {
    /// `columns[m][k]`: opening at cell `k` from a unit pressure on cell `m`.
    Dense(Vec<Vec<f64>>),
    Compressed(HMatrix),
}

impl CellMatrix {
    /// Bytes held by the matrix.
    pub fn memory_bytes(&self) -> usize {
        match self {
            Self::Dense(columns) => 8 * columns.iter().map(Vec::len).sum::<usize>(),
            Self::Compressed(h) => h.memory_bytes(),
        }
    }
}

/// Load cases solved together in the build (a batch of displacements takes
/// `SOLVE_BATCH · dofs · 8` bytes: 51 MB for 200 000 dofs).
const SOLVE_BATCH: usize = 32;

/// The cache file of the matrices with key `key` in `dir`.
fn entry_path(dir: &Path, key: u64) -> PathBuf {
    dir.join(format!("mesh-{key:016x}.bin"))
}

/// Tags of the gap triangles, one each, from here on.
pub const FIRST_CELL_TAG: u32 = 1_000_000;

/// The reference bore's gap surface in a mesh, and the surface grid of `n_circ × n_axial`
/// cells over it: around from the `x` axis, along from its deepest point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GapSurface {
    pub axis: [f64; 2],
    /// The gap's deepest `z` and its length, m, and the bore's mean radius there.
    pub z_lo: f64,
    pub length: f64,
    pub radius: f64,
    pub n_circ: usize,
    pub n_axial: usize,
}

impl GapSurface {
    /// The gap group's surface of `gmsh` with its nodes.
    pub fn of(
        gmsh: &GmshMesh,
        axis: [f64; 2],
        n_circ: usize,
        n_axial: usize,
    ) -> Result<(Self, Vec<usize>), String> {
        let gap_nodes = gmsh.nodes_of("gap")?;
        let [x0, y0] = axis;
        let (mut z_lo, mut z_hi, mut r_sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        for &n in &gap_nodes {
            let p = gmsh.mesh.nodes[n];
            (z_lo, z_hi) = (z_lo.min(p[2]), z_hi.max(p[2]));
            r_sum += (p[0] - x0).hypot(p[1] - y0);
        }
        let surface = Self {
            axis,
            z_lo,
            length: z_hi - z_lo,
            radius: r_sum / gap_nodes.len() as f64,
            n_circ,
            n_axial,
        };
        Ok((surface, gap_nodes))
    }

    /// Bilinear hat weights of the cell centres at a point of the gap.
    pub fn hats(&self, p: [f64; 3]) -> [(usize, f64); 4] {
        let [x0, y0] = self.axis;
        let (nc, na) = (self.n_circ, self.n_axial);
        let theta = (p[1] - y0).atan2(p[0] - x0).rem_euclid(TAU);
        let x = theta / TAU * nc as f64 - 0.5;
        let y = (p[2] - self.z_lo) / self.length * na as f64 - 0.5;
        bilinear_periodic(x, y, nc, na)
    }
}

impl MeshModel {
    /// Builds the matrices from the text of an MSH 4.1 file.
    pub fn build(&self, msh: &str) -> Result<MeshInfluence, String> {
        let start = std::time::Instant::now();
        let mut inf = self.build_mesh(read_msh41(msh)?)?;
        inf.build_seconds = start.elapsed().as_secs_f64();
        Ok(inf)
    }

    /// Builds the matrices of a mesh with the groups above (read from a file or generated,
    /// as [`crate::solids::block_mesh::BlockSector::mesh`]).
    pub fn build_mesh(&self, gmsh: GmshMesh) -> Result<MeshInfluence, String> {
        let start = std::time::Instant::now();
        let (nc, na) = (self.n_circ, self.n_axial);
        if nc < 3 || na < 1 {
            return Err(format!(
                "mesh surface grid: n_circ = {nc} (>= 3), n_axial = {na} (>= 1)"
            ));
        }
        let tag_of = |name: &str| gmsh.groups.get(name).copied();
        let gap = tag_of("gap").ok_or("mesh: no physical group \"gap\"")?;
        let held: Vec<u32> = self.held.iter().filter_map(|n| tag_of(n)).collect();
        if held.is_empty() {
            return Err(format!(
                "mesh: none of the held groups {:?} is in the mesh",
                self.held
            ));
        }
        let [x0, y0] = self.axis;
        let radial = |p: &[f64; 3]| (p[0] - x0).hypot(p[1] - y0);
        let (surface, gap_nodes) = GapSurface::of(&gmsh, self.axis, nc, na)?;
        let (radius, length) = (surface.radius, surface.length);
        let hats = |p: [f64; 3]| surface.hats(p);
        let mut mesh = gmsh.mesh;
        // Every gap triangle gets a tag of its own, and its hat weights.
        let mut triangles = Vec::new();
        for (face, tag) in mesh.faces.iter_mut() {
            if *tag == gap {
                *tag = FIRST_CELL_TAG + triangles.len() as u32;
                triangles.push(*face);
            }
        }
        let mut loads: Vec<Vec<(u32, f64)>> = vec![Vec::new(); nc * na];
        for (t, face) in triangles.iter().enumerate() {
            for (k, w) in hats(mesh.face_centroid(face)) {
                if w > 0.0 {
                    loads[k].push((FIRST_CELL_TAG + t as u32, w));
                }
            }
        }
        let mut samples: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nc * na];
        for &n in &gap_nodes {
            for (k, w) in hats(mesh.nodes[n]) {
                if w > 0.0 {
                    samples[k].push((n, w));
                }
            }
        }
        if let Some(k) = (0..nc * na).find(|&k| loads[k].is_empty() || samples[k].is_empty()) {
            return Err(format!(
                "mesh: surface cell ({}, {}) of the {nc} × {na} grid touches no gap triangle; \
                 refine the mesh at the gap or coarsen the grid",
                k % nc,
                k / nc
            ));
        }
        let mut fixed = vec![false; 3 * mesh.nodes.len()];
        for (face, tag) in &mesh.faces {
            if held.contains(tag) {
                for &n in face {
                    fixed[3 * n..3 * n + 3].iter_mut().for_each(|f| *f = true);
                }
            }
        }
        let nodes = mesh.nodes.clone();
        let mut body = Body::new(mesh, self.material, fixed)?;
        let sample = |u: &[f64]| -> Vec<f64> {
            samples
                .iter()
                .map(|ns| {
                    let (mut sum, mut weight) = (0.0, 0.0);
                    for &(n, w) in ns {
                        let p = nodes[n];
                        let r = radial(&p);
                        sum += w * (u[3 * n] * (p[0] - x0) + u[3 * n + 1] * (p[1] - y0)) / r;
                        weight += w;
                    }
                    sum / weight
                })
                .collect()
        };
        // The load cases' responses at the gap cells, solved in batches (one pass over the
        // factor each): the cells' unit pressures, then the chamber, the neighbours, the case
        // and the two neighbouring bores.
        let dofs = body.dofs();
        let mut batch = vec![0.0; SOLVE_BATCH * dofs];
        let mut responses = |body: &mut Body, cases: &[Vec<(u32, f64)>]| -> Vec<Vec<f64>> {
            let mut out = Vec::with_capacity(cases.len());
            for chunk in cases.chunks(SOLVE_BATCH) {
                let f = &mut batch[..chunk.len() * dofs];
                f.fill(0.0);
                for (load, fk) in chunk.iter().zip(f.chunks_exact_mut(dofs)) {
                    for &(t, p) in load {
                        body.add_pressure(t, p, fk);
                    }
                }
                body.solve_columns_in_place(f, chunk.len());
                out.extend(f.chunks_exact(dofs).map(&sample));
            }
            out
        };
        let columns = responses(&mut body, &loads);
        let unit = |names: &[&str]| -> Vec<(u32, f64)> {
            names
                .iter()
                .filter_map(|n| tag_of(n))
                .map(|t| (t, 1.0))
                .collect()
        };
        let bore = |side: &str| -> Vec<(u32, f64)> {
            [("chamber", 1.0), ("gap", 0.5)]
                .iter()
                .filter_map(|(part, w)| tag_of(&format!("{side}_{part}")).map(|t| (t, *w)))
                .collect()
        };
        let others = [
            unit(&["chamber"]),
            unit(&["neighbour"]),
            unit(&["case", "bore_top"]),
            bore("lead"),
            bore("trail"),
        ];
        let [chamber, neighbour, case, lead, trail]: [Vec<f64>; 5] = responses(&mut body, &others)
            .try_into()
            .expect("five load cases, five responses");
        drop(batch);
        let inf = MeshInfluence {
            n_circ: nc,
            n_axial: na,
            length,
            radius,
            cells: CellMatrix::Dense(columns),
            chamber,
            neighbour,
            case,
            lead,
            trail,
            dofs: body.dofs(),
            build_seconds: 0.0,
            cache_note: None,
        };
        let mut inf = if self.tol > 0.0 {
            inf.compressed(self.tol)
        } else {
            inf
        };
        inf.build_seconds = start.elapsed().as_secs_f64();
        Ok(inf)
    }
}

impl MeshModel {
    /// A stable key of the mesh text and everything else the matrices depend on.
    pub fn key(&self, msh: &str) -> u64 {
        self.key_of(msh.as_bytes())
    }

    /// The key for a mesh described by `source` (its text, or its generator's parameters).
    fn key_of(&self, source: &[u8]) -> u64 {
        let mut h = Fnv::new(b"pistongap-mesh-influence-v3");
        h.eat(source);
        for v in [
            self.axis[0],
            self.axis[1],
            self.material.e,
            self.material.nu,
            self.tol,
        ] {
            h.eat(&v.to_le_bytes());
        }
        for name in self.held {
            h.eat(name.as_bytes());
            h.eat(&[0]);
        }
        for n in [self.n_circ, self.n_axial] {
            h.eat(&(n as u64).to_le_bytes());
        }
        if self.tol > 0.0 {
            // The compressed form's layout (single precision, two values to a word).
            h.eat(b"hmatrix-f32");
        }
        h.0
    }

    pub fn cache_path(&self, msh: &str, dir: &Path) -> PathBuf {
        entry_path(dir, self.key(msh))
    }

    /// Loads the matrices from `dir` if a file with this mesh's key is there, else builds and
    /// stores them. A damaged or foreign file is rebuilt.
    pub fn load_or_build(&self, msh: &str, dir: &Path) -> Result<Arc<MeshInfluence>, String> {
        self.cached(msh.as_bytes(), dir, || self.build(msh))
    }

    /// As [`Self::load_or_build`] for the program's own mesh of the block sector, keyed by
    /// its parameters.
    pub fn load_or_build_sector(
        &self,
        sector: &BlockSector,
        dir: &Path,
    ) -> Result<Arc<MeshInfluence>, String> {
        // Debug prints every f64 so that it reads back exactly: a stable, complete key.
        let source = format!("pistongap block sector {sector:?}");
        self.cached(source.as_bytes(), dir, || {
            let start = std::time::Instant::now();
            let mut inf = self.build_mesh(sector.mesh()?)?;
            inf.build_seconds = start.elapsed().as_secs_f64();
            Ok(inf)
        })
    }

    /// The matrices of `source`: this process's if another instance holds them, else from
    /// the disk cache in `dir`, else built. The process's registry is locked meanwhile, so
    /// instances that start together build once.
    fn cached(
        &self,
        source: &[u8],
        dir: &Path,
        build: impl FnOnce() -> Result<MeshInfluence, String>,
    ) -> Result<Arc<MeshInfluence>, String> {
        let key = self.key_of(source);
        let mut shared = SHARED.lock().unwrap_or_else(PoisonError::into_inner);
        shared.retain(|_, w| w.strong_count() > 0);
        if let Some(inf) = shared.get(&key).and_then(Weak::upgrade) {
            return Ok(inf);
        }
        // A compressed form is made from the dense matrix's entry when that is there (a
        // changed tolerance then costs a compression, not the finite-element solves).
        let from_dense = || {
            let dense = MeshModel { tol: 0.0, ..*self };
            let key = dense.key_of(source);
            let bytes = cache::read_cache(&entry_path(dir, key)).ok()??;
            Some(dense.decode(key, &bytes)?.compressed(self.tol))
        };
        let build = || match (self.tol > 0.0).then(from_dense).flatten() {
            Some(inf) => Ok(inf),
            None => build(),
        };
        let (mut inf, note) = cache::load_or_build(
            &entry_path(dir, key),
            |b| self.decode(key, b),
            build,
            |inf| encode(key, inf),
        )?;
        inf.cache_note = note;
        let inf = Arc::new(inf);
        shared.insert(key, Arc::downgrade(&inf));
        Ok(inf)
    }

    fn decode(&self, key: u64, b: &[u8]) -> Option<MeshInfluence> {
        if b.get(..4)? != b"PGMI" {
            return None;
        }
        let mut words = b[4..]
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")));
        if words.next()? != key {
            return None;
        }
        let (nc, na) = (words.next()? as usize, words.next()? as usize);
        let dofs = words.next()? as usize;
        let compressed = words.next()? == 1;
        if (nc, na) != (self.n_circ, self.n_axial) || compressed != (self.tol > 0.0) {
            return None;
        }
        let mut value = || words.next().map(f64::from_bits).filter(|v| v.is_finite());
        let (length, radius) = (value()?, value()?);
        let n = nc * na;
        let mut column = || (0..n).map(|_| value()).collect::<Option<Vec<f64>>>();
        let (chamber, neighbour, case) = (column()?, column()?, column()?);
        let (lead, trail) = (column()?, column()?);
        let cells = if compressed {
            CellMatrix::Compressed(HMatrix::decode(n, &mut words)?)
        } else {
            CellMatrix::Dense((0..n).map(|_| column()).collect::<Option<Vec<_>>>()?)
        };
        if words.next().is_some() {
            return None;
        }
        Some(MeshInfluence {
            n_circ: nc,
            n_axial: na,
            length,
            radius,
            cells,
            chamber,
            neighbour,
            case,
            lead,
            trail,
            dofs,
            build_seconds: 0.0,
            cache_note: None,
        })
    }
}

fn encode(key: u64, inf: &MeshInfluence) -> Vec<u8> {
    let mut out = b"PGMI".to_vec();
    let compressed = matches!(inf.cells, CellMatrix::Compressed(_));
    for w in [
        key,
        inf.n_circ as u64,
        inf.n_axial as u64,
        inf.dofs as u64,
        compressed as u64,
    ] {
        out.extend_from_slice(&w.to_le_bytes());
    }
    let boundary = [
        &inf.chamber,
        &inf.neighbour,
        &inf.case,
        &inf.lead,
        &inf.trail,
    ];
    for v in [inf.length, inf.radius]
        .into_iter()
        .chain(boundary.into_iter().flatten().copied())
    {
        out.extend_from_slice(&v.to_le_bytes());
    }
    match &inf.cells {
        CellMatrix::Dense(columns) => {
            for v in columns.iter().flatten() {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        CellMatrix::Compressed(h) => h.encode(&mut out),
    }
    out
}

/// The centres of the surface grid's cells on the bore (as [`GapSurface::hats`] places them),
/// `(x, y, z)` about its axis, m.
fn cell_centres(nc: usize, na: usize, length: f64, radius: f64) -> Vec<[f64; 3]> {
    (0..nc * na)
        .map(|k| {
            let theta = ((k % nc) as f64 + 0.5) / nc as f64 * TAU;
            let z = ((k / nc) as f64 + 0.5) / na as f64 * length;
            [radius * theta.cos(), radius * theta.sin(), z]
        })
        .collect()
}

impl MeshInfluence {
    /// These matrices with the cells' matrix compressed to the relative tolerance `tol` (> 0)
    /// from the dense one (as they are if already compressed).
    pub fn compressed(self, tol: f64) -> Self {
        self.compressed_with(tol, Partition::default())
    }

    /// As [`Self::compressed`], with the blocks split as `split` says.
    pub fn compressed_with(self, tol: f64, split: Partition) -> Self {
        let CellMatrix::Dense(columns) = &self.cells else {
            return self;
        };
        let points = cell_centres(self.n_circ, self.n_axial, self.length, self.radius);
        let h = HMatrix::compress_with(&points, |row, col| columns[col][row], tol, split);
        Self {
            cells: CellMatrix::Compressed(h),
            ..self
        }
    }

    /// Gap opening at every cell for a pressure per cell, the chamber pressure, the
    /// neighbouring chambers' pressures `[leading, trailing]` and the case pressure.
    pub fn apply(
        &self,
        p_cells: &[f64],
        p_chamber: f64,
        neighbours: [f64; 2],
        p_case: f64,
        out: &mut [f64],
    ) {
        let [lead, trail] = neighbours;
        let both = 0.25 * (lead + trail);
        for (k, o) in out.iter_mut().enumerate() {
            *o = p_chamber * self.chamber[k]
                + both * self.neighbour[k]
                + lead * self.lead[k]
                + trail * self.trail[k]
                + p_case * self.case[k];
        }
        match &self.cells {
            CellMatrix::Dense(columns) => {
                for (col, &p) in columns.iter().zip(p_cells) {
                    if p != 0.0 {
                        for (o, c) in out.iter_mut().zip(col) {
                            *o += p * c;
                        }
                    }
                }
            }
            CellMatrix::Compressed(h) => h.apply_add(p_cells, out),
        }
    }
}
