//! Influence matrices of the bushing and the piston (physics.md §7): the radial
//! displacement of the gap surface, at the centre of every cell of a surface grid, under a
//! unit pressure on one cell — and under unit pressures on the end faces (chamber and case
//! sides). Displacements count positive where they open the gap.
//!
//! Both bodies are thick-walled tubes ([`TubeModel`]: inner and outer radius, length) meshed
//! with 10-node tetrahedra ([`crate::solids::fe`]) so that each surface cell is one quadrilateral of
//! the mesh (two triangles); its centre is the mid-node of the quadrilateral's diagonal, where
//! the displacement is read. [`TubeKind`] says which surface faces the gap and how the body is
//! supported:
//! - **bushing**: the gap is the bore (inner surface); the outer surface is held (the bushing
//!   pressed into a block taken as rigid) — the simplification of this first piece; the better
//!   model, a sector of the cylinder block with its neighbouring bores, is not here yet;
//! - **piston**: the gap is the outer surface; the piston is hollow (inner bore filled with
//!   chamber oil, which also loads the head at `z = 0`) and held at the ball-joint end
//!   (`z = length`, all displacements of that end face fixed — a clamped end, which removes the
//!   rigid-body modes; the ball joint itself is stiffer radially than axially, so this is the
//!   simplification to keep in mind near that end).
//!
//! **Rotational symmetry**: the mesh is the same after a rotation by one surface cell, so the
//! response to a load on cell `(i, j)` is that of cell `(0, j)` rotated by `i` cells: one
//! solve per axial ring of cells, and `n_axial` stored columns instead of `n_circ × n_axial`.
//!
//! Matrices are cached on disk, keyed by a hash of geometry, mesh, material and grid
//! ([`Influence::load_or_build`]).

use crate::numerics::isa::with_best;
use crate::solids::cache::{self, Fnv};
use crate::solids::fe::{Body, Material, Mesh, structured};
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::collections::BTreeMap;
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError, Weak};

/// The spectra this process holds, by their tube's key: instances of one pump (same tube,
/// material and grid) share one set.
static SHARED: Mutex<BTreeMap<u64, Weak<Spectra>>> = Mutex::new(BTreeMap::new());

/// Which body a tube is: which surface faces the gap, and the support.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TubeKind {
    /// Gap on the inner surface, outer surface held.
    Bushing,
    /// Gap on the outer surface, end face `z = length` held, chamber pressure inside.
    Piston,
}

/// A body around (bushing) or inside (piston) the gap, and how finely it is meshed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TubeModel {
    pub kind: TubeKind,
    /// Inner radius (the bore of the bushing; the inner bore of a hollow piston), m.
    pub r_inner: f64,
    /// Outer radius, m.
    pub r_outer: f64,
    /// Length, m (`z = 0` at the chamber end: the bushing's chamber side, the piston head).
    pub length: f64,
    pub material: Material,
    /// Surface cells around the circumference and along the bore.
    pub n_circ: usize,
    pub n_axial: usize,
    /// Element layers through the wall.
    pub n_radial: usize,
}

/// Radial displacements of the gap surface (positive where the gap opens), m per Pa.
#[derive(Debug, Clone, PartialEq)]
pub struct Influence {
    pub n_circ: usize,
    pub n_axial: usize,
    /// `ring[j][k]`: displacement at surface cell `k = j' * n_circ + i'` from a unit pressure on
    /// cell `(0, j)`.
    pub ring: Vec<Vec<f64>>,
    /// Displacement at every cell from a unit pressure on the chamber-end face and on the
    /// case-end face.
    pub chamber_end: Vec<f64>,
    pub case_end: Vec<f64>,
    /// Seconds it took to build (0 when loaded from the cache).
    pub build_seconds: f64,
    /// Why the cache entry was not used though it existed (damaged or altered), if so.
    pub cache_note: Option<String>,
}

/// Face tags of the tube meshes: the gap's cells get `FIRST_CELL_TAG + cell`.
pub const TAG_OUTER: u32 = 2;
pub const TAG_CHAMBER_END: u32 = 3;
pub const TAG_CASE_END: u32 = 4;
pub const FIRST_CELL_TAG: u32 = 100;

impl TubeModel {
    fn check(&self) -> Result<(), String> {
        if !(self.r_inner > 0.0 && self.r_outer > self.r_inner && self.length > 0.0) {
            return Err(format!(
                "{:?}: need 0 < r_inner ({}) < r_outer ({}) and length ({}) > 0",
                self.kind, self.r_inner, self.r_outer, self.length
            ));
        }
        if self.n_circ < 3 || self.n_axial < 1 || self.n_radial < 1 {
            return Err(format!(
                "{:?} mesh: n_circ = {} (>= 3), n_axial = {}, n_radial = {} (>= 1)",
                self.kind, self.n_circ, self.n_axial, self.n_radial
            ));
        }
        Ok(())
    }

    /// Radius of the surface that faces the gap.
    fn r_gap(&self) -> f64 {
        match self.kind {
            TubeKind::Bushing => self.r_inner,
            TubeKind::Piston => self.r_outer,
        }
    }

    /// The meshed, supported and factorised body, and the node at each cell centre.
    pub fn body(&self) -> Result<(Body, Vec<usize>), String> {
        let (mesh, centre) = self.mesh()?;
        let mut fixed = vec![false; 3 * mesh.nodes.len()];
        for (n, x) in mesh.nodes.iter().enumerate() {
            let held = match self.kind {
                TubeKind::Bushing => (x[0].hypot(x[1]) - self.r_outer).abs() < 1e-9 * self.r_outer,
                TubeKind::Piston => (x[2] - self.length).abs() < 1e-9 * self.length,
            };
            if held {
                fixed[3 * n..3 * n + 3].iter_mut().for_each(|f| *f = true);
            }
        }
        let body = Body::new(mesh, self.material, fixed)?;
        Ok((body, centre))
    }

    /// The body held against its rigid-body motion only: the axial displacement of the end
    /// face away from the chamber (the bushing's case end, the piston's ball end: it may slide
    /// on that plane), and on that face's gap-side rim the tangential displacement at 0° and
    /// 180° and the `x` displacement at the node nearest 90°. The in-plane constraints are
    /// statically determinate, so a free thermal expansion is stress-free; with the node at
    /// each cell centre.
    pub fn free_body(&self) -> Result<(Body, Vec<usize>), String> {
        let (mesh, centre) = self.mesh()?;
        let r = self.r_gap();
        let tol = 1e-9 * self.length.max(r);
        let rim: Vec<usize> = (0..mesh.nodes.len())
            .filter(|&n| {
                let x = mesh.nodes[n];
                (x[2] - self.length).abs() < tol && (x[0].hypot(x[1]) - r).abs() < tol
            })
            .collect();
        let nearest = |angle: f64| {
            rim.iter().copied().min_by(|&a, &b| {
                let off = |n: usize| {
                    let x = mesh.nodes[n];
                    let d = (x[1].atan2(x[0]) - angle).rem_euclid(TAU);
                    d.min(TAU - d)
                };
                off(a).total_cmp(&off(b))
            })
        };
        let (Some(a), Some(b), Some(c)) = (nearest(0.0), nearest(0.5 * PI), nearest(PI)) else {
            return Err(format!(
                "{:?} mesh: no nodes on the rim of its end face",
                self.kind
            ));
        };
        let mut fixed = vec![false; 3 * mesh.nodes.len()];
        for (n, x) in mesh.nodes.iter().enumerate() {
            if (x[2] - self.length).abs() < tol {
                fixed[3 * n + 2] = true;
            }
        }
        fixed[3 * a + 1] = true;
        fixed[3 * c + 1] = true;
        fixed[3 * b] = true;
        let body = Body::new(mesh, self.material, fixed)?;
        Ok((body, centre))
    }

    /// Gap opening at every cell centre for nodal displacements `u` (the radial
    /// displacement, outwards for the bushing, inwards for the piston).
    pub fn opening(&self, body: &Body, centre: &[usize], u: &[f64]) -> Vec<f64> {
        self.sample(body, centre, u)
    }

    /// The mesh, and the node at each surface cell's centre. Face tags: the gap's cells
    /// [`FIRST_CELL_TAG`]` + cell` (`cell = j * n_circ + i`), the chamber end (and a piston's
    /// inner bore) [`TAG_CHAMBER_END`], the case end [`TAG_CASE_END`], a bushing's outer
    /// surface [`TAG_OUTER`].
    pub fn mesh(&self) -> Result<(Mesh, Vec<usize>), String> {
        self.check()?;
        let (nc, na, nr) = (self.n_circ, self.n_axial, self.n_radial);
        let lin = |lo: f64, hi: f64, n: usize| -> Vec<f64> {
            (0..=n)
                .map(|i| lo + (hi - lo) * i as f64 / n as f64)
                .collect()
        };
        let mut mesh = structured(
            &lin(self.r_inner, self.r_outer, nr),
            &lin(0.0, TAU, nc),
            &lin(0.0, self.length, na),
            true,
            |q| [q[0] * q[1].cos(), q[0] * q[1].sin(), q[2]],
        );
        // Gap faces (tag 1 inner, 2 outer) take the tag of their surface cell; a piston's inner
        // bore joins its head (chamber pressure).
        let gap_tag = match self.kind {
            TubeKind::Bushing => 1,
            TubeKind::Piston => 2,
        };
        let (dth, dz) = (TAU / nc as f64, self.length / na as f64);
        let piston = self.kind == TubeKind::Piston;
        mesh.retag(|tag, c| {
            if piston && tag == 1 {
                return Some(TAG_CHAMBER_END);
            }
            (tag == gap_tag).then(|| {
                let th = c[1].atan2(c[0]).rem_euclid(TAU);
                let i = ((th / dth) as usize).min(nc - 1);
                let j = ((c[2] / dz) as usize).min(na - 1);
                FIRST_CELL_TAG + (j * nc + i) as u32
            })
        });
        // The cell centres: nodes on the gap surface at the centre angle and height.
        let r_gap = self.r_gap();
        let mut centre = vec![usize::MAX; nc * na];
        for (n, x) in mesh.nodes.iter().enumerate() {
            let r = x[0].hypot(x[1]);
            if (r - r_gap).abs() > 1e-9 * r_gap {
                continue;
            }
            let th = x[1].atan2(x[0]).rem_euclid(TAU) / dth - 0.5;
            let z = x[2] / dz - 0.5;
            let (i, j) = (th.round(), z.round());
            if (th - i).abs() < 1e-6 && (z - j).abs() < 1e-6 && j >= 0.0 && (j as usize) < na {
                centre[j as usize * nc + (i as usize) % nc] = n;
            }
        }
        if centre.contains(&usize::MAX) {
            return Err(format!(
                "{:?} mesh: a surface cell has no node at its centre",
                self.kind
            ));
        }
        Ok((mesh, centre))
    }

    /// Gap opening at every cell centre for nodal displacements `u`: the radial displacement,
    /// outwards for the bushing, inwards for the piston.
    fn sample(&self, body: &Body, centre: &[usize], u: &[f64]) -> Vec<f64> {
        let sign = match self.kind {
            TubeKind::Bushing => 1.0,
            TubeKind::Piston => -1.0,
        };
        centre
            .iter()
            .map(|&n| {
                let x = body.mesh.nodes[n];
                let r = x[0].hypot(x[1]);
                sign * (u[3 * n] * x[0] + u[3 * n + 1] * x[1]) / r
            })
            .collect()
    }

    /// Displacement at every cell centre for a pressure per surface cell (and on the ends),
    /// by one direct FE solve (the reference for the influence matrices).
    pub fn direct(
        &self,
        body: &mut Body,
        centre: &[usize],
        p_cells: &[f64],
        p_chamber: f64,
        p_case: f64,
    ) -> Vec<f64> {
        let mut f = vec![0.0; body.dofs()];
        for (k, &p) in p_cells.iter().enumerate() {
            if p != 0.0 {
                body.add_pressure(FIRST_CELL_TAG + k as u32, p, &mut f);
            }
        }
        body.add_pressure(TAG_CHAMBER_END, p_chamber, &mut f);
        body.add_pressure(TAG_CASE_END, p_case, &mut f);
        body.solve_in_place(&mut f);
        self.sample(body, centre, &f)
    }

    /// Builds the influence matrices: one solve per axial ring and one per end face.
    pub fn build(&self) -> Result<Influence, String> {
        let start = std::time::Instant::now();
        let (mut body, centre) = self.body()?;
        let nc = self.n_circ;
        let mut ring = Vec::with_capacity(self.n_axial);
        let mut f = vec![0.0; body.dofs()];
        for j in 0..self.n_axial {
            f.iter_mut().for_each(|v| *v = 0.0);
            body.add_pressure(FIRST_CELL_TAG + (j * nc) as u32, 1.0, &mut f);
            body.solve_in_place(&mut f);
            ring.push(self.sample(&body, &centre, &f));
        }
        let mut end = |tag: u32| {
            f.iter_mut().for_each(|v| *v = 0.0);
            body.add_pressure(tag, 1.0, &mut f);
            body.solve_in_place(&mut f);
            self.sample(&body, &centre, &f)
        };
        let chamber_end = end(TAG_CHAMBER_END);
        let case_end = end(TAG_CASE_END);
        Ok(Influence {
            n_circ: nc,
            n_axial: self.n_axial,
            ring,
            chamber_end,
            case_end,
            build_seconds: start.elapsed().as_secs_f64(),
            cache_note: None,
        })
    }

    /// A stable 64-bit key of everything the matrices depend on (FNV-1a over the values).
    pub fn key(&self) -> u64 {
        let mut h = Fnv::new(b"pistongap-tube-influence-v2");
        h.eat(&[self.kind as u8]);
        for v in [
            self.r_inner,
            self.r_outer,
            self.length,
            self.material.e,
            self.material.nu,
        ] {
            h.eat(&v.to_le_bytes());
        }
        for n in [self.n_circ, self.n_axial, self.n_radial] {
            h.eat(&(n as u64).to_le_bytes());
        }
        h.0
    }

    /// Loads the matrices from `dir` if a file with this model's key is there, else builds
    /// and stores them. A damaged or foreign file is rebuilt.
    pub fn load_or_build(&self, dir: &Path) -> Result<Influence, String> {
        let (mut inf, note) = cache::load_or_build(
            &self.cache_path(dir),
            |b| self.decode(b),
            || self.build(),
            |inf| self.encode(inf),
        )?;
        inf.cache_note = note;
        Ok(inf)
    }

    /// The Fourier-space form of the matrices: this process's if another instance holds
    /// them, else loaded or built as [`Self::load_or_build`] does (the registry is locked
    /// meanwhile, so instances that start together build once). The second element is why
    /// the cache entry was rebuilt, if it was.
    pub fn load_or_build_spectral(
        &self,
        dir: &Path,
    ) -> Result<(SpectralInfluence, Option<String>), String> {
        let key = self.key();
        let mut shared = SHARED.lock().unwrap_or_else(PoisonError::into_inner);
        shared.retain(|_, w| w.strong_count() > 0);
        let spectra = match shared.get(&key).and_then(Weak::upgrade) {
            Some(spectra) => spectra,
            None => {
                let spectra = Arc::new(self.load_or_build(dir)?.spectra());
                shared.insert(key, Arc::downgrade(&spectra));
                spectra
            }
        };
        let note = spectra.cache_note.clone();
        Ok((SpectralInfluence::of(spectra), note))
    }

    pub fn cache_path(&self, dir: &Path) -> PathBuf {
        dir.join(format!("{:?}-{:016x}.bin", self.kind, self.key()).to_lowercase())
    }

    fn encode(&self, inf: &Influence) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(b"PGIM");
        out.extend_from_slice(&self.key().to_le_bytes());
        out.extend_from_slice(&(inf.n_circ as u64).to_le_bytes());
        out.extend_from_slice(&(inf.n_axial as u64).to_le_bytes());
        for col in inf.ring.iter().chain([&inf.chamber_end, &inf.case_end]) {
            for v in col {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }

    fn decode(&self, b: &[u8]) -> Option<Influence> {
        let word = |k: usize| -> Option<u64> {
            Some(u64::from_le_bytes(
                b.get(4 + 8 * k..12 + 8 * k)?.try_into().ok()?,
            ))
        };
        if b.get(..4)? != b"PGIM" || word(0)? != self.key() {
            return None;
        }
        let (nc, na) = (word(1)? as usize, word(2)? as usize);
        if (nc, na) != (self.n_circ, self.n_axial) {
            return None;
        }
        let n = nc * na;
        let values: Vec<f64> = b[28..]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect();
        if values.len() != (na + 2) * n || values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let mut cols = values.chunks_exact(n).map(<[f64]>::to_vec);
        let ring = (0..na).map(|_| cols.next()).collect::<Option<Vec<_>>>()?;
        Some(Influence {
            n_circ: nc,
            n_axial: na,
            ring,
            chamber_end: cols.next()?,
            case_end: cols.next()?,
            build_seconds: 0.0,
            cache_note: None,
        })
    }
}

impl Influence {
    /// Radial displacement at every cell centre for a pressure per cell and on the ends:
    /// the superposition of the (rotated) influence columns.
    pub fn apply(&self, p_cells: &[f64], p_chamber: f64, p_case: f64, out: &mut [f64]) {
        let nc = self.n_circ;
        for (k, o) in out.iter_mut().enumerate() {
            *o = p_chamber * self.chamber_end[k] + p_case * self.case_end[k];
        }
        for (m, &p) in p_cells.iter().enumerate() {
            if p == 0.0 {
                continue;
            }
            let (i, j) = (m % nc, m / nc);
            let col = &self.ring[j];
            // Response at cell (i', j') = column of (0, j) at (i' - i, j').
            for jj in 0..self.n_axial {
                let row = jj * nc;
                for ii in 0..nc {
                    out[row + ii] += p * col[row + (ii + nc - i) % nc];
                }
            }
        }
    }

    /// Bytes held by the matrices.
    pub fn bytes(&self) -> usize {
        8 * (self.ring.len() + 2) * self.n_circ * self.n_axial
    }
}

/// The influence matrices in Fourier space around the circumference. Rotational symmetry
/// makes every ring-to-ring block a circular convolution, so one deformation field costs
/// `n_axial` FFTs forward, `n_axial²·(n_circ/2 + 1)` complex multiply-adds (the spectra of
/// real fields are Hermitian: only the modes up to `n_circ / 2` are kept) and `n_axial` FFTs
/// back instead of `(n_circ·n_axial)²` multiply-adds. The spectra are stored mode by mode,
/// each mode's `n_axial × n_axial` ring-to-ring block with its real and imaginary parts
/// apart, so that the product runs through contiguous memory in vector lanes.
pub struct SpectralInfluence {
    n_circ: usize,
    n_axial: usize,
    spectra: Arc<Spectra>,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
    load_hat: Vec<Complex64>,
    out_hat: Vec<Complex64>,
    /// One mode of the load on every ring (real and imaginary parts).
    mode_re: Vec<f64>,
    mode_im: Vec<f64>,
    scratch: Vec<Complex64>,
}

impl std::fmt::Debug for SpectralInfluence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "SpectralInfluence {{ {} x {} }}",
            self.n_circ, self.n_axial
        )
    }
}

/// The matrices of a [`SpectralInfluence`], which instances share (the product's buffers are
/// each instance's own).
struct Spectra {
    n_circ: usize,
    n_axial: usize,
    /// `re[(m * n_axial + jj) * n_axial + j]` (and `im`): mode `m` of the response on ring
    /// `jj` to a unit load on cell `(0, j)`, for `m <= n_circ / 2`.
    re: Vec<f64>,
    im: Vec<f64>,
    chamber_end: Vec<f64>,
    case_end: Vec<f64>,
    cache_note: Option<String>,
}

impl Influence {
    /// The Fourier-space form for fast application.
    pub fn spectral(&self) -> SpectralInfluence {
        SpectralInfluence::of(Arc::new(self.spectra()))
    }

    fn spectra(&self) -> Spectra {
        let (nc, na) = (self.n_circ, self.n_axial);
        let half = nc / 2 + 1;
        let forward = FftPlanner::<f64>::new().plan_fft_forward(nc);
        let (mut re, mut im) = (vec![0.0; half * na * na], vec![0.0; half * na * na]);
        let mut scratch = vec![Complex64::default(); forward.get_inplace_scratch_len()];
        let mut row = vec![Complex64::default(); nc];
        for j in 0..na {
            for jj in 0..na {
                for (r, &v) in row.iter_mut().zip(&self.ring[j][jj * nc..(jj + 1) * nc]) {
                    *r = Complex64::new(v, 0.0);
                }
                forward.process_with_scratch(&mut row, &mut scratch);
                for (m, s) in row[..half].iter().enumerate() {
                    re[(m * na + jj) * na + j] = s.re;
                    im[(m * na + jj) * na + j] = s.im;
                }
            }
        }
        Spectra {
            n_circ: nc,
            n_axial: na,
            re,
            im,
            chamber_end: self.chamber_end.clone(),
            case_end: self.case_end.clone(),
            cache_note: self.cache_note.clone(),
        }
    }
}

/// `sum_j (a_j + i b_j) (c_j + i d_j)` in four lanes of partial sums (a single running sum
/// waits on each addition and does not vectorise).
#[inline(always)]
fn complex_dot(a: &[f64], b: &[f64], c: &[f64], d: &[f64]) -> (f64, f64) {
    let (mut re, mut im) = ([0.0; 4], [0.0; 4]);
    let quads = a
        .chunks_exact(4)
        .zip(b.chunks_exact(4))
        .zip(c.chunks_exact(4).zip(d.chunks_exact(4)));
    for ((a, b), (c, d)) in quads {
        for l in 0..4 {
            re[l] += a[l] * c[l] - b[l] * d[l];
            im[l] += a[l] * d[l] + b[l] * c[l];
        }
    }
    let n4 = a.len() / 4 * 4;
    let (mut sr, mut si) = (
        (re[0] + re[1]) + (re[2] + re[3]),
        (im[0] + im[1]) + (im[2] + im[3]),
    );
    for k in n4..a.len() {
        sr += a[k] * c[k] - b[k] * d[k];
        si += a[k] * d[k] + b[k] * c[k];
    }
    (sr, si)
}

impl SpectralInfluence {
    /// The product of `spectra`, with buffers of its own.
    fn of(spectra: Arc<Spectra>) -> Self {
        let (nc, na) = (spectra.n_circ, spectra.n_axial);
        let mut planner = FftPlanner::<f64>::new();
        let forward = planner.plan_fft_forward(nc);
        let inverse = planner.plan_fft_inverse(nc);
        let scratch_len = forward
            .get_inplace_scratch_len()
            .max(inverse.get_inplace_scratch_len());
        Self {
            n_circ: nc,
            n_axial: na,
            spectra,
            forward,
            inverse,
            load_hat: vec![Complex64::default(); na * nc],
            out_hat: vec![Complex64::default(); na * nc],
            mode_re: vec![0.0; na],
            mode_im: vec![0.0; na],
            scratch: vec![Complex64::default(); scratch_len],
        }
    }

    /// Whether `other` applies the same matrices in memory (instances that share them).
    pub fn shares_matrices_with(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.spectra, &other.spectra)
    }

    /// As [`Influence::apply`].
    pub fn apply(&mut self, p_cells: &[f64], p_chamber: f64, p_case: f64, out: &mut [f64]) {
        self.apply_rings(p_cells, p_chamber, p_case, out, 0..self.n_axial);
    }

    /// As [`Influence::apply`], the response only on the surface rings `rings` (the rest of
    /// `out` is left as it is). A ring loaded uniformly (the chamber or the case pressure
    /// before and beyond the gap) has only the mode `0`, so the other modes' products skip
    /// it; the result is the full product's to round-off.
    pub fn apply_rings(
        &mut self,
        p_cells: &[f64],
        p_chamber: f64,
        p_case: f64,
        out: &mut [f64],
        rings: std::ops::Range<usize>,
    ) {
        with_best!(self.apply_rings_body(p_cells, p_chamber, p_case, out, rings))
    }

    #[inline(always)]
    fn apply_rings_body(
        &mut self,
        p_cells: &[f64],
        p_chamber: f64,
        p_case: f64,
        out: &mut [f64],
        rings: std::ops::Range<usize>,
    ) {
        let (nc, na) = (self.n_circ, self.n_axial);
        let spectra = &*self.spectra;
        // The span of rings with a load that varies around the circumference.
        let (mut lo, mut hi) = (na, 0);
        for (j, (ring, hat)) in p_cells
            .chunks_exact(nc)
            .zip(self.load_hat.chunks_exact_mut(nc))
            .enumerate()
        {
            if ring.iter().all(|&p| p == ring[0]) {
                hat.iter_mut().for_each(|h| *h = Complex64::default());
                hat[0] = Complex64::new(ring[0] * nc as f64, 0.0);
            } else {
                for (h, &p) in hat.iter_mut().zip(ring) {
                    *h = Complex64::new(p, 0.0);
                }
                self.forward.process_with_scratch(hat, &mut self.scratch);
                (lo, hi) = (lo.min(j), j + 1);
            }
        }
        // Loads and responses are real, so their spectra are Hermitian: the modes above
        // `nc / 2` are the conjugates of those below, and only the lower half is multiplied.
        let half = nc / 2 + 1;
        for m in 0..half {
            let span = if m == 0 { 0..na } else { lo..hi.max(lo) };
            for (j, (a, b)) in self.mode_re.iter_mut().zip(&mut self.mode_im).enumerate() {
                (*a, *b) = (self.load_hat[j * nc + m].re, self.load_hat[j * nc + m].im);
            }
            for jj in rings.clone() {
                let row = (m * na + jj) * na;
                let (re, im) = complex_dot(
                    &spectra.re[row + span.start..row + span.end],
                    &spectra.im[row + span.start..row + span.end],
                    &self.mode_re[span.clone()],
                    &self.mode_im[span.clone()],
                );
                self.out_hat[jj * nc + m] = Complex64::new(re, im);
            }
        }
        let scale = 1.0 / nc as f64;
        for jj in rings {
            let ring = &mut self.out_hat[jj * nc..(jj + 1) * nc];
            for m in half..nc {
                ring[m] = ring[nc - m].conj();
            }
            self.inverse.process_with_scratch(ring, &mut self.scratch);
            let cells = jj * nc..(jj + 1) * nc;
            let ends = spectra.chamber_end[cells.clone()]
                .iter()
                .zip(&spectra.case_end[cells.clone()]);
            for ((o, u), (c, e)) in out[cells.clone()]
                .iter_mut()
                .zip(&self.out_hat[cells])
                .zip(ends)
            {
                *o = u.re * scale + p_chamber * c + p_case * e;
            }
        }
    }
}
