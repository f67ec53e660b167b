//! Linear elasticity by finite elements (physics.md §7).
//!
//! **Element: the quadratic 10-node tetrahedron** (isoparametric, Gmsh's node order). Linear
//! tetrahedra lock in bending — a bushing wall or a hollow piston bending under a one-sided
//! gap pressure would come out far too stiff — while quadratic ones represent linear strain
//! exactly and converge at second order in the displacement. Tetrahedra rather than
//! hexahedra because the same element must take a user's Gmsh mesh, which tetrahedra mesh
//! any geometry; the parametric bodies below are structured meshes of tetrahedra.
//!
//! Stiffness by the 4-point (degree 2) rule; pressure loads on 6-node triangle faces by the
//! 6-point (degree 4) Dunavant rule, with the face normal of the curved face. Assembly into
//! the sparse lower triangle, one `faer` Cholesky factorisation per body ([`SparseSpd`]),
//! as many right-hand sides as needed per factorisation.
//!
//! Supports (removing the rigid-body modes) are fixed displacement components at nodes, by
//! elimination: the row and column become the identity and the right-hand side zero.

// Element matrices are small dense arrays written with explicit indices, as in the formulas.
#![allow(clippy::needless_range_loop)]

use crate::numerics::linsolve::SparseSpd;
use std::collections::HashMap;

/// Isotropic linear-elastic material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus, Pa.
    pub e: f64,
    /// Poisson's ratio.
    pub nu: f64,
}

impl Material {
    /// The 6 × 6 elasticity matrix (Voigt order xx, yy, zz, yz, xz, xy; engineering shear).
    fn d_matrix(&self) -> [[f64; 6]; 6] {
        let (e, nu) = (self.e, self.nu);
        let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
        let mu = e / (2.0 * (1.0 + nu));
        let mut d = [[0.0; 6]; 6];
        for i in 0..3 {
            for j in 0..3 {
                d[i][j] = lambda;
            }
            d[i][i] = lambda + 2.0 * mu;
            d[i + 3][i + 3] = mu;
        }
        d
    }
}

/// A mesh of 10-node tetrahedra with tagged 6-node boundary triangles (Gmsh's physical
/// groups play the tags' role).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub nodes: Vec<[f64; 3]>,
    /// Vertices 0–3, then the mid-edge nodes of edges 01, 12, 20, 30, 32, 31.
    pub tets: Vec<[usize; 10]>,
    /// Vertices 0–2, then the mid-edge nodes of edges 01, 12, 20; with a tag.
    pub faces: Vec<([usize; 6], u32)>,
}

/// Edges of the 10-node tetrahedron (Gmsh order), as vertex pairs.
const TET_EDGES: [(usize, usize); 6] = [(0, 1), (1, 2), (2, 0), (3, 0), (3, 2), (3, 1)];

/// Shape-function derivatives of the 10-node tetrahedron with respect to the barycentric
/// parameters `(xi, eta, zeta) = (L1, L2, L3)` at one point.
pub(crate) fn tet10_gradients(l: [f64; 4]) -> [[f64; 3]; 10] {
    let dl: [[f64; 3]; 4] = [
        [-1.0, -1.0, -1.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let mut g = [[0.0; 3]; 10];
    for i in 0..4 {
        for c in 0..3 {
            g[i][c] = (4.0 * l[i] - 1.0) * dl[i][c];
        }
    }
    for (e, &(a, b)) in TET_EDGES.iter().enumerate() {
        for c in 0..3 {
            g[4 + e][c] = 4.0 * (l[b] * dl[a][c] + l[a] * dl[b][c]);
        }
    }
    g
}

/// Shape functions of the 6-node triangle at `(s, t)`, and their derivatives.
pub(crate) fn tri6(s: f64, t: f64) -> ([f64; 6], [[f64; 2]; 6]) {
    let l = [1.0 - s - t, s, t];
    let dl = [[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]];
    let edges = [(0, 1), (1, 2), (2, 0)];
    let mut n = [0.0; 6];
    let mut d = [[0.0; 2]; 6];
    for i in 0..3 {
        n[i] = l[i] * (2.0 * l[i] - 1.0);
        for c in 0..2 {
            d[i][c] = (4.0 * l[i] - 1.0) * dl[i][c];
        }
    }
    for (e, &(a, b)) in edges.iter().enumerate() {
        n[3 + e] = 4.0 * l[a] * l[b];
        for c in 0..2 {
            d[3 + e][c] = 4.0 * (l[b] * dl[a][c] + l[a] * dl[b][c]);
        }
    }
    (n, d)
}

/// 4-point rule on the reference tetrahedron (volume 1/6): barycentric points, weights.
pub(crate) fn tet_rule() -> [([f64; 4], f64); 4] {
    let (a, b) = (0.585_410_196_624_968_5, 0.138_196_601_125_010_5);
    let w = 1.0 / 24.0;
    [
        ([a, b, b, b], w),
        ([b, a, b, b], w),
        ([b, b, a, b], w),
        ([b, b, b, a], w),
    ]
}

/// Dunavant's 6-point rule (degree 4) on the reference triangle (area 1/2): `(s, t)`, weight.
pub(crate) fn tri_rule() -> [(f64, f64, f64); 6] {
    let (a1, b1, w1) = (
        0.445_948_490_915_965,
        0.108_103_018_168_070,
        0.223_381_589_678_011,
    );
    let (a2, b2, w2) = (
        0.091_576_213_509_771,
        0.816_847_572_980_459,
        0.109_951_743_655_322,
    );
    [
        (a1, a1, w1 / 2.0),
        (b1, a1, w1 / 2.0),
        (a1, b1, w1 / 2.0),
        (a2, a2, w2 / 2.0),
        (b2, a2, w2 / 2.0),
        (a2, b2, w2 / 2.0),
    ]
}

pub(crate) fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Jacobian `J[c][r] = d x_c / d xi_r` of the element with nodes `x` where the shape
/// functions have the parameter derivatives `g`.
pub(crate) fn jacobian(x: &[[f64; 3]; 10], g: &[[f64; 3]; 10]) -> [[f64; 3]; 3] {
    let mut j = [[0.0; 3]; 3];
    for (xn, gn) in x.iter().zip(g) {
        for c in 0..3 {
            for r in 0..3 {
                j[c][r] += xn[c] * gn[r];
            }
        }
    }
    j
}

/// A quadrature point of an element: barycentric coordinates, volume weight, and the
/// physical gradients of the ten shape functions.
pub(crate) type TetPoint = ([f64; 4], f64, [[f64; 3]; 10]);

/// The 4-point rule on the element with nodes `x`: at each point its barycentric
/// coordinates, its volume weight `det J w`, and the shape functions' physical gradients
/// `dN/dx = J^-T dN/dxi`. An element turned inside out is an error.
pub(crate) fn tet_points(x: &[[f64; 3]; 10]) -> Result<[TetPoint; 4], String> {
    let mut points = [([0.0; 4], 0.0, [[0.0; 3]; 10]); 4];
    for (point, (l, w)) in points.iter_mut().zip(tet_rule()) {
        let g = tet10_gradients(l);
        let j = jacobian(x, &g);
        let det = det3(&j);
        if det.is_nan() || det <= 0.0 {
            return Err(format!("element with non-positive Jacobian {det:e}"));
        }
        let inv = inverse3(&j, det);
        let dn = std::array::from_fn(|n| {
            std::array::from_fn(|c| (0..3).map(|r| inv[r][c] * g[n][r]).sum())
        });
        *point = (l, det * w, dn);
    }
    Ok(points)
}

/// Stiffness matrix of one element (30 × 30, DOF `3 * node + component`).
fn element_stiffness(x: &[[f64; 3]; 10], d: &[[f64; 6]; 6]) -> Result<[[f64; 30]; 30], String> {
    let mut k = [[0.0; 30]; 30];
    for (_, f, dn) in tet_points(x)? {
        // B (6 × 30).
        let mut b = [[0.0; 30]; 6];
        for n in 0..10 {
            let (gx, gy, gz) = (dn[n][0], dn[n][1], dn[n][2]);
            let c = 3 * n;
            b[0][c] = gx;
            b[1][c + 1] = gy;
            b[2][c + 2] = gz;
            b[3][c + 1] = gz;
            b[3][c + 2] = gy;
            b[4][c] = gz;
            b[4][c + 2] = gx;
            b[5][c] = gy;
            b[5][c + 1] = gx;
        }
        let mut db = [[0.0; 30]; 6];
        for r in 0..6 {
            for c in 0..30 {
                db[r][c] = (0..6).map(|s| d[r][s] * b[s][c]).sum();
            }
        }
        for r in 0..30 {
            for c in r..30 {
                let v: f64 = (0..6).map(|s| b[s][r] * db[s][c]).sum();
                k[r][c] += v * f;
            }
        }
    }
    for r in 0..30 {
        for c in 0..r {
            k[r][c] = k[c][r];
        }
    }
    Ok(k)
}

/// `inv[r][c]` with `inv = J^-1` (so that `dxi_r/dx_c = inv[r][c]`).
pub(crate) fn inverse3(m: &[[f64; 3]; 3], det: f64) -> [[f64; 3]; 3] {
    let mut inv = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            let (r1, r2) = ((c + 1) % 3, (c + 2) % 3);
            let (c1, c2) = ((r + 1) % 3, (r + 2) % 3);
            inv[r][c] = (m[r1][c1] * m[r2][c2] - m[r1][c2] * m[r2][c1]) / det;
        }
    }
    inv
}

/// The 6-point rule on a curved 6-node face `x`: at each point the shape functions, the
/// weight, and the normal `dx/ds × dx/dt` (its length the area's scale).
pub(crate) fn face_points(x: &[[f64; 3]; 6]) -> impl Iterator<Item = ([f64; 6], f64, [f64; 3])> {
    tri_rule().into_iter().map(move |(s, t, w)| {
        let (n, d) = tri6(s, t);
        let (mut xs, mut xt) = ([0.0; 3], [0.0; 3]);
        for k in 0..6 {
            for c in 0..3 {
                xs[c] += x[k][c] * d[k][0];
                xt[c] += x[k][c] * d[k][1];
            }
        }
        (n, w, cross(xs, xt))
    })
}

/// Consistent nodal forces of a pressure `p` (Pa, positive pushing into the body) on one
/// 6-node face whose vertices run counter-clockwise seen from outside: `f_i = -∫ N_i p n dA`.
fn pressure_forces(x: &[[f64; 3]; 6], p: f64) -> [[f64; 3]; 6] {
    let mut f = [[0.0; 3]; 6];
    for (n, w, normal) in face_points(x) {
        for k in 0..6 {
            for c in 0..3 {
                f[k][c] -= n[k] * p * normal[c] * w;
            }
        }
    }
    f
}

/// One elastic body: mesh, material, supports and the factorised stiffness.
pub struct Body {
    pub mesh: Mesh,
    fixed: Vec<bool>,
    k: SparseSpd,
}

impl std::fmt::Debug for Body {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Body {{ nodes: {}, tets: {}, dofs: {}, factor nnz: {} }}",
            self.mesh.nodes.len(),
            self.mesh.tets.len(),
            self.k.dim(),
            self.k.factor_nnz()
        )
    }
}

impl Body {
    /// Assembles and factorises. `fixed[3 * node + c]` fixes component `c` of a node.
    pub fn new(mesh: Mesh, material: Material, fixed: Vec<bool>) -> Result<Self, String> {
        Self::with_springs(mesh, material, fixed, &[])
    }

    /// As [`Self::new`], with springs `(node, n, k)` that hold a node's displacement along
    /// the unit vector `n` with stiffness `k` (N/m): a symmetry plane oblique to the axes,
    /// held by a penalty.
    pub fn with_springs(
        mesh: Mesh,
        material: Material,
        fixed: Vec<bool>,
        springs: &[(usize, [f64; 3], f64)],
    ) -> Result<Self, String> {
        let n = 3 * mesh.nodes.len();
        if fixed.len() != n {
            return Err(format!(
                "supports: {} flags for {n} degrees of freedom",
                fixed.len()
            ));
        }
        let dofs = |t: &[usize; 10]| {
            let mut d = [0usize; 30];
            for (i, &node) in t.iter().enumerate() {
                for c in 0..3 {
                    d[3 * i + c] = 3 * node + c;
                }
            }
            d
        };
        let mut entries = Vec::with_capacity(mesh.tets.len() * 465 + n);
        for k in 0..n {
            entries.push((k, k));
        }
        for t in &mesh.tets {
            let d = dofs(t);
            for a in 0..30 {
                for b in 0..=a {
                    let (r, c) = (d[a].max(d[b]), d[a].min(d[b]));
                    entries.push((r, c));
                }
            }
        }
        let mut k = SparseSpd::new(n, &entries)?;
        drop(entries);
        let mut values = vec![0.0; k.nnz()];
        let dm = material.d_matrix();
        for t in &mesh.tets {
            let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
            let ke = element_stiffness(&x, &dm)?;
            let d = dofs(t);
            for a in 0..30 {
                for b in 0..=a {
                    let (r, c) = (d[a].max(d[b]), d[a].min(d[b]));
                    if fixed[r] || fixed[c] {
                        continue;
                    }
                    // Off-diagonal entries of one element pair appear once in the lower
                    // triangle; a diagonal pair (a == b) too.
                    values[k.position(r, c)] += ke[a][b];
                }
            }
        }
        for &(node, n, stiffness) in springs {
            for a in 0..3 {
                for b in 0..=a {
                    let (r, c) = (3 * node + a, 3 * node + b);
                    if !(fixed[r] || fixed[c]) {
                        values[k.position(r, c)] += stiffness * n[a] * n[b];
                    }
                }
            }
        }
        for (dof, &f) in fixed.iter().enumerate() {
            if f {
                values[k.position(dof, dof)] = 1.0;
            }
        }
        k.factorize(&values)?;
        Ok(Self { mesh, fixed, k })
    }

    pub fn dofs(&self) -> usize {
        self.k.dim()
    }

    /// Nodal forces of a uniform pressure `p` on the faces tagged `tag`, added to `f`.
    pub fn add_pressure(&self, tag: u32, p: f64, f: &mut [f64]) {
        self.mesh.add_pressure(tag, p, f);
    }

    /// Displacements for nodal forces `f` (overwritten), m.
    pub fn solve_in_place(&mut self, f: &mut [f64]) {
        self.solve_columns_in_place(f, 1);
    }

    /// Displacements for `k` load cases at once, their nodal forces stored one after the other
    /// in `f` (overwritten by their displacements), m.
    pub fn solve_columns_in_place(&mut self, f: &mut [f64], k: usize) {
        for column in f.chunks_exact_mut(self.fixed.len()) {
            for (v, &fx) in column.iter_mut().zip(&self.fixed) {
                if fx {
                    *v = 0.0;
                }
            }
        }
        self.k.solve_columns_in_place(f, k);
    }
}

/// A structured mesh of 10-node tetrahedra of the cylindrical sector
/// `a <= r <= b`, `theta0 <= theta <= theta1`, `0 <= z <= length`, uniform in each
/// direction. Face tags: 1 inner (`r = a`), 2 outer, 3 `z = 0`, 4 `z = length`, 5 `theta0`,
/// 6 `theta1` (none for a full circle, which is periodic).
pub fn cylinder_sector(
    (a, b): (f64, f64),
    (theta0, theta1): (f64, f64),
    length: f64,
    (nr, nt, nz): (usize, usize, usize),
) -> Mesh {
    let full_circle = (theta1 - theta0 - std::f64::consts::TAU).abs() < 1e-12;
    let uniform = |lo: f64, hi: f64, n: usize| -> Vec<f64> {
        (0..=n)
            .map(|i| lo + (hi - lo) * i as f64 / n as f64)
            .collect()
    };
    structured(
        &uniform(a, b, nr),
        &uniform(theta0, theta1, nt),
        &uniform(0.0, length, nz),
        full_circle,
        |q| [q[0] * q[1].cos(), q[0] * q[1].sin(), q[2]],
    )
}

/// A structured mesh of 10-node tetrahedra of the parametric box `u × v × w` (grid
/// coordinates, increasing), mapped to space by `map`; `periodic_v` closes the `v` direction
/// (its last coordinate is the first again). Each box cell is cut into six tetrahedra along
/// its main diagonal (the same diagonal in every cell, so neighbouring cells match); the
/// mid-edge nodes are the images of the parametric midpoints, so edges follow curved
/// geometry. Face tags: 1 `u` first, 2 `u` last, 3 `w` first, 4 `w` last, 5 `v` first,
/// 6 `v` last.
pub fn structured(
    us: &[f64],
    vs: &[f64],
    ws: &[f64],
    periodic_v: bool,
    map: impl Fn([f64; 3]) -> [f64; 3],
) -> Mesh {
    let (nr, nt, nz) = (us.len() - 1, vs.len() - 1, ws.len() - 1);
    let nt_nodes = if periodic_v { nt } else { nt + 1 };
    let vid = |i: usize, j: usize, k: usize| (k * nt_nodes + j % nt_nodes) * (nr + 1) + i;
    let param = |i: usize, j: usize, k: usize| [us[i], vs[j], ws[k]];
    let mut mesh = Mesh::default();
    for k in 0..=nz {
        for j in 0..nt_nodes {
            for i in 0..=nr {
                mesh.nodes.push(map(param(i, j, k)));
            }
        }
    }
    let mut mid: HashMap<(usize, usize), usize> = HashMap::new();
    let mut midpoint = |mesh: &mut Mesh, u: usize, v: usize, qu: [f64; 3], qv: [f64; 3]| {
        *mid.entry((u.min(v), u.max(v))).or_insert_with(|| {
            let q = [
                0.5 * (qu[0] + qv[0]),
                0.5 * (qu[1] + qv[1]),
                0.5 * (qu[2] + qv[2]),
            ];
            mesh.nodes.push(map(q));
            mesh.nodes.len() - 1
        })
    };
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    // Grid index of a corner, for the boundary tests.
    let last = [nr, nt, nz];
    for k in 0..nz {
        for j in 0..nt {
            for i in 0..nr {
                for perm in perms {
                    // Path from the cell's corner (0,0,0) to (1,1,1) along the axes of `perm`.
                    let mut corner = [0usize; 3];
                    let mut verts = [[0usize; 3]; 4];
                    verts[0] = corner;
                    for (s, &ax) in perm.iter().enumerate() {
                        corner[ax] += 1;
                        verts[s + 1] = corner;
                    }
                    let index = |c: [usize; 3]| [i + c[0], j + c[1], k + c[2]];
                    let mut g: [[usize; 3]; 4] = std::array::from_fn(|s| index(verts[s]));
                    let mut v: [usize; 4] = std::array::from_fn(|s| vid(g[s][0], g[s][1], g[s][2]));
                    // Positive orientation in physical space.
                    let mut xv: [[f64; 3]; 4] = std::array::from_fn(|s| mesh.nodes[v[s]]);
                    let e = |xv: &[[f64; 3]; 4], s: usize| sub(xv[s], xv[0]);
                    if det3(&[e(&xv, 1), e(&xv, 2), e(&xv, 3)]) < 0.0 {
                        v.swap(1, 2);
                        g.swap(1, 2);
                        xv.swap(1, 2);
                    }
                    let qs: [[f64; 3]; 4] =
                        std::array::from_fn(|s| param(g[s][0], g[s][1], g[s][2]));
                    let mut tet = [0usize; 10];
                    tet[..4].copy_from_slice(&v);
                    for (m, &(x, y)) in TET_EDGES.iter().enumerate() {
                        tet[4 + m] = midpoint(&mut mesh, v[x], v[y], qs[x], qs[y]);
                    }
                    mesh.tets.push(tet);
                    // Boundary faces: the faces opposite each vertex whose three vertices lie
                    // on one boundary plane of the parametric box.
                    for opp in 0..4 {
                        let f: Vec<usize> = (0..4).filter(|&s| s != opp).collect();
                        let on = |axis: usize, at_end: bool| {
                            let val = if at_end { last[axis] } else { 0 };
                            f.iter().all(|&s| g[s][axis] == val)
                        };
                        let tag = if on(0, false) {
                            1
                        } else if on(0, true) {
                            2
                        } else if on(2, false) {
                            3
                        } else if on(2, true) {
                            4
                        } else if !periodic_v && on(1, false) {
                            5
                        } else if !periodic_v && on(1, true) {
                            6
                        } else {
                            continue;
                        };
                        // Counter-clockwise seen from outside: outward normal.
                        let (mut f0, mut f1, f2) = (f[0], f[1], f[2]);
                        let n = cross(sub(xv[f1], xv[f0]), sub(xv[f2], xv[f0]));
                        if dot(n, sub(xv[opp], xv[f0])) > 0.0 {
                            std::mem::swap(&mut f0, &mut f1);
                        }
                        let edge = |x: usize, y: usize| {
                            let m = TET_EDGES
                                .iter()
                                .position(|&(s, t)| (s, t) == (x, y) || (s, t) == (y, x))
                                .expect("an edge of the tetrahedron");
                            tet[4 + m]
                        };
                        let face = [
                            v[f0],
                            v[f1],
                            v[f2],
                            edge(f0, f1),
                            edge(f1, f2),
                            edge(f2, f0),
                        ];
                        mesh.faces.push((face, tag));
                    }
                }
            }
        }
    }
    mesh
}

/// Shape functions of the 10-node tetrahedron at the barycentric point `l`.
pub(crate) fn tet10_values(l: [f64; 4]) -> [f64; 10] {
    let mut n = [0.0; 10];
    for i in 0..4 {
        n[i] = l[i] * (2.0 * l[i] - 1.0);
    }
    for (e, &(a, b)) in TET_EDGES.iter().enumerate() {
        n[4 + e] = 4.0 * l[a] * l[b];
    }
    n
}

impl Mesh {
    /// Adds the nodal forces of the thermal strain `alpha (T - t_ref)` (isotropic) of the
    /// nodal temperatures `t` (K) to `f`: `int B^T D eps_th dV`, whose stress
    /// `alpha (T - t_ref) E / (1 - 2 nu)` acts on the normal components.
    pub fn add_thermal_load(
        &self,
        material: Material,
        alpha: f64,
        t: &[f64],
        t_ref: f64,
        f: &mut [f64],
    ) -> Result<(), String> {
        let stiffness = material.e / (1.0 - 2.0 * material.nu);
        for tet in &self.tets {
            let x: [[f64; 3]; 10] = std::array::from_fn(|i| self.nodes[tet[i]]);
            for (l, dv, dn) in tet_points(&x)? {
                let shape = tet10_values(l);
                let tq: f64 = shape.iter().zip(tet).map(|(n, &k)| n * t[k]).sum();
                let sigma = stiffness * alpha * (tq - t_ref) * dv;
                for (n, &node) in tet.iter().enumerate() {
                    for c in 0..3 {
                        f[3 * node + c] += dn[n][c] * sigma;
                    }
                }
            }
        }
        Ok(())
    }
}

impl Mesh {
    /// Adds the consistent nodal forces of a pressure `p` on the faces tagged `tag` to `f`
    /// (`3 * node + component`), N.
    pub fn add_pressure(&self, tag: u32, p: f64, f: &mut [f64]) {
        for (face, t) in &self.faces {
            if *t != tag {
                continue;
            }
            let x: [[f64; 3]; 6] = std::array::from_fn(|i| self.nodes[face[i]]);
            let fe = pressure_forces(&x, p);
            for (i, &node) in face.iter().enumerate() {
                for c in 0..3 {
                    f[3 * node + c] += fe[i][c];
                }
            }
        }
    }

    /// The resultant force of a pressure `p` on the faces tagged `tag`, N: a check of a
    /// group (a bore wall has none across its axis, a closed surface none at all).
    pub fn resultant(&self, tag: u32, p: f64) -> [f64; 3] {
        let mut r = [0.0; 3];
        for (face, t) in &self.faces {
            if *t == tag {
                let x: [[f64; 3]; 6] = std::array::from_fn(|i| self.nodes[face[i]]);
                for fi in pressure_forces(&x, p) {
                    (0..3).for_each(|c| r[c] += fi[c]);
                }
            }
        }
        r
    }

    /// Volume of the curved (isoparametric) elements, m³: the Jacobian by the 4-point rule.
    pub fn volume(&self) -> f64 {
        let mut v = 0.0;
        for t in &self.tets {
            let x: [[f64; 3]; 10] = std::array::from_fn(|i| self.nodes[t[i]]);
            for (l, w) in tet_rule() {
                v += det3(&jacobian(&x, &tet10_gradients(l))) * w;
            }
        }
        v
    }

    /// Centroid of the vertices of a boundary face.
    pub fn face_centroid(&self, face: &[usize; 6]) -> [f64; 3] {
        let mut c = [0.0; 3];
        for &n in &face[..3] {
            for (cc, x) in c.iter_mut().zip(self.nodes[n]) {
                *cc += x / 3.0;
            }
        }
        c
    }

    /// Gives the boundary faces for which `tag` returns `Some` a new tag.
    pub fn retag(&mut self, tag: impl Fn(u32, [f64; 3]) -> Option<u32>) {
        for k in 0..self.faces.len() {
            let (face, old) = self.faces[k];
            if let Some(new) = tag(old, self.face_centroid(&face)) {
                self.faces[k].1 = new;
            }
        }
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pressure_on_a_closed_surface_sums_to_zero_and_on_a_bore_to_its_projection() {
        let mesh = cylinder_sector(
            (0.01, 0.02),
            (0.0, std::f64::consts::FRAC_PI_2),
            0.03,
            (2, 4, 3),
        );
        let n = mesh.nodes.len();
        let body = Body {
            mesh,
            fixed: vec![false; 3 * n],
            k: SparseSpd::new(1, &[(0, 0)]).unwrap(),
        };
        // The inner quarter bore under p pushes outwards: its x force is p * a * L.
        let mut f = vec![0.0; 3 * n];
        body.add_pressure(1, 1e6, &mut f);
        let fx: f64 = f.iter().step_by(3).sum();
        let fy: f64 = f.iter().skip(1).step_by(3).sum();
        assert!((fx - 1e6 * 0.01 * 0.03).abs() < 1e-9 * 300.0, "{fx}");
        assert!((fy - 1e6 * 0.01 * 0.03).abs() < 1e-9 * 300.0, "{fy}");
        // All faces of the closed sector: no net force.
        let mut g = vec![0.0; 3 * n];
        for tag in 1..=6 {
            body.add_pressure(tag, 1e6, &mut g);
        }
        for c in 0..3 {
            let s: f64 = g.iter().skip(c).step_by(3).sum();
            assert!(s.abs() < 1e-9, "component {c}: {s}");
        }
    }
}

/// A Gmsh mesh with its physical groups.
#[derive(Debug, Clone, PartialEq)]
pub struct GmshMesh {
    /// Tetrahedra of every volume; boundary triangles tagged with their physical surface group.
    pub mesh: Mesh,
    /// Physical group names with their tags (surfaces and volumes).
    pub groups: HashMap<String, u32>,
}

impl GmshMesh {
    /// Nodes (indices) on the faces of a named physical surface group.
    pub fn nodes_of(&self, group: &str) -> Result<Vec<usize>, String> {
        let tag = *self
            .groups
            .get(group)
            .ok_or_else(|| format!("mesh: no physical group named \"{group}\""))?;
        let mut nodes: Vec<usize> = self
            .mesh
            .faces
            .iter()
            .filter(|(_, t)| *t == tag)
            .flat_map(|(f, _)| f.iter().copied())
            .collect();
        nodes.sort_unstable();
        nodes.dedup();
        Ok(nodes)
    }
}

/// Reads a Gmsh MSH 4.1 ASCII file of 10-node tetrahedra (element type 11) with 6-node
/// boundary triangles (type 9) in physical surface groups. Tetrahedra are reoriented to a
/// positive Jacobian and every boundary triangle to its outward normal (Gmsh orients surfaces
/// by their parametrisation, not by the volume). Triangles of surfaces without a physical group
/// are dropped; other element types are an error (a first-order mesh would lock in bending).
pub fn read_msh41(text: &str) -> Result<GmshMesh, String> {
    let section = |name: &str| -> Result<&str, String> {
        let start = text
            .find(&format!("${name}"))
            .ok_or_else(|| format!("MSH: no ${name} section"))?;
        let body = &text[start + name.len() + 1..];
        let end = body
            .find(&format!("$End{name}"))
            .ok_or_else(|| format!("MSH: ${name} is not closed"))?;
        Ok(&body[..end])
    };
    let version = section("MeshFormat")?
        .split_whitespace()
        .next()
        .unwrap_or("");
    if version != "4.1" {
        return Err(format!("MSH: version {version}, need 4.1 (ASCII)"));
    }
    let mut groups = HashMap::new();
    if let Ok(names) = section("PhysicalNames") {
        for line in names.lines().filter(|l| !l.trim().is_empty()).skip(1) {
            let mut parts = line.splitn(3, ' ');
            let (_dim, tag, name) = (parts.next(), parts.next(), parts.next());
            let tag: u32 = tag
                .and_then(|t| t.parse().ok())
                .ok_or("MSH: bad physical name")?;
            let name = name
                .ok_or("MSH: bad physical name")?
                .trim()
                .trim_matches('"');
            groups.insert(name.to_string(), tag);
        }
    }
    let bad = |what: &str| format!("MSH: malformed {what}");
    // Physical group of each surface entity.
    let mut surface_group: HashMap<u64, u32> = HashMap::new();
    {
        let mut t = section("Entities")?.split_whitespace();
        let mut next = || -> Result<f64, String> {
            t.next()
                .and_then(|s| s.parse::<f64>().ok())
                .ok_or_else(|| bad("$Entities"))
        };
        let counts = [next()?, next()?, next()?, next()?].map(|c| c as usize);
        for _ in 0..counts[0] {
            let _tag = next()?;
            for _ in 0..3 {
                next()?;
            }
            let n = next()? as usize;
            for _ in 0..n {
                next()?;
            }
        }
        for dim in 1..=3 {
            for _ in 0..counts[dim] {
                let tag = next()? as u64;
                for _ in 0..6 {
                    next()?;
                }
                let n_phys = next()? as usize;
                let mut phys = Vec::with_capacity(n_phys);
                for _ in 0..n_phys {
                    phys.push(next()? as u32);
                }
                let n_bound = next()? as usize;
                for _ in 0..n_bound {
                    next()?;
                }
                if let (2, Some(&p)) = (dim, phys.first()) {
                    surface_group.insert(tag, p);
                }
            }
        }
    }
    let mut mesh = Mesh::default();
    let mut index: HashMap<u64, usize> = HashMap::new();
    {
        let mut t = section("Nodes")?.split_whitespace();
        let mut next = || -> Result<&str, String> { t.next().ok_or_else(|| bad("$Nodes")) };
        let num = |s: &str| s.parse::<f64>().map_err(|_| bad("$Nodes"));
        let blocks = num(next()?)? as usize;
        let _total = next()?;
        let (_min, _max) = (next()?, next()?);
        for _ in 0..blocks {
            let (_dim, _tag) = (next()?, next()?);
            let parametric = num(next()?)? != 0.0;
            let n = num(next()?)? as usize;
            let tags: Vec<u64> = (0..n)
                .map(|_| next().and_then(|s| s.parse().map_err(|_| bad("node tag"))))
                .collect::<Result<_, _>>()?;
            for tag in tags {
                let x = [num(next()?)?, num(next()?)?, num(next()?)?];
                if parametric {
                    return Err("MSH: parametric node coordinates are not supported".into());
                }
                index.insert(tag, mesh.nodes.len());
                mesh.nodes.push(x);
            }
        }
    }
    let mut triangles: Vec<([usize; 6], u32)> = Vec::new();
    {
        let mut t = section("Elements")?.split_whitespace();
        let mut next = || -> Result<u64, String> {
            t.next()
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| bad("$Elements"))
        };
        let blocks = next()? as usize;
        let (_total, _min, _max) = (next()?, next()?, next()?);
        for _ in 0..blocks {
            let (dim, entity, kind, n) = (next()?, next()?, next()?, next()? as usize);
            let nodes_per = match kind {
                11 => 10,
                9 => 6,
                15 => 1,
                8 => 3,
                other if dim == 3 || dim == 2 => {
                    return Err(format!(
                        "MSH: element type {other} in a {dim}D entity; need 10-node tetrahedra (11) and 6-node triangles (9)"
                    ));
                }
                _ => 0,
            };
            for _ in 0..n {
                let _tag = next()?;
                let mut nodes = Vec::with_capacity(nodes_per);
                for _ in 0..nodes_per {
                    let tag = next()?;
                    nodes.push(*index.get(&tag).ok_or_else(|| bad("element node"))?);
                }
                match kind {
                    11 => mesh.tets.push(std::array::from_fn(|k| nodes[k])),
                    9 => {
                        if let Some(&g) = surface_group.get(&entity) {
                            triangles.push((std::array::from_fn(|k| nodes[k]), g));
                        }
                    }
                    _ => {}
                }
            }
        }
    }
    if mesh.tets.is_empty() {
        return Err("MSH: no 10-node tetrahedra".into());
    }
    // Positive orientation: swapping vertices 1 and 2 swaps the mid-nodes of edges 01 ↔ 20 and
    // 32 ↔ 31.
    let mut opposite: HashMap<[usize; 3], usize> = HashMap::new();
    for t in &mut mesh.tets {
        let x: [[f64; 3]; 4] = std::array::from_fn(|k| mesh.nodes[t[k]]);
        if det3(&[sub(x[1], x[0]), sub(x[2], x[0]), sub(x[3], x[0])]) < 0.0 {
            t.swap(1, 2);
            t.swap(4, 6);
            t.swap(8, 9);
        }
        for opp in 0..4 {
            let mut f: Vec<usize> = (0..4).filter(|&s| s != opp).map(|s| t[s]).collect();
            f.sort_unstable();
            opposite.insert([f[0], f[1], f[2]], t[opp]);
        }
    }
    for (mut f, g) in triangles {
        let mut key = [f[0], f[1], f[2]];
        key.sort_unstable();
        let inside = *opposite
            .get(&key)
            .ok_or("MSH: a boundary triangle is not a face of any tetrahedron")?;
        let x = |n: usize| mesh.nodes[n];
        let normal = cross(sub(x(f[1]), x(f[0])), sub(x(f[2]), x(f[0])));
        if dot(normal, sub(x(inside), x(f[0]))) > 0.0 {
            // Reverse: vertices 1 ↔ 2, mid-nodes 01 ↔ 20 (edge 12 stays).
            f.swap(1, 2);
            f.swap(3, 5);
        }
        mesh.faces.push((f, g));
    }
    Ok(GmshMesh { mesh, groups })
}
