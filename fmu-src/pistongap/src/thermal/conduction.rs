//! Steady conduction in a solid by finite elements (physics.md §6, thesis 3.4–3.7):
//!
//! ```text
//! K_T T = Q_cv + Q_b,   K_T = K_cd + K_cv = int B^T lambda B dV + sum alpha int N^T N dS,
//! Q_cv = sum alpha int N^T T_oil dS,   Q_b = int N^T q_b dS
//! ```
//!
//! on the 10-node tetrahedra of the deformation's bodies ([`crate::solids::fe::Mesh`]): the
//! conduction matrix by the 4-point rule, the boundary terms on the 6-node faces by the
//! 6-point rule. Each tagged group of faces convects to an oil (`alpha`, `T_oil`) and takes a
//! heat flux `q_b` into the body; a face whose load is `None` is adiabatic.

use crate::numerics::linsolve::SparseSpd;
use crate::solids::fe::{Mesh, face_points, tet_points};

/// What the faces of one tag exchange with their surroundings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaceLoad {
    /// Convection coefficient, W/(m² K), to the oil at `t_oil`, K.
    pub alpha: f64,
    pub t_oil: f64,
    /// Heat flux into the body, W/m².
    pub q_in: f64,
}

/// One body's conduction problem: the mesh, its conductivity and the assembled conduction
/// matrix; [`Self::solve`] adds the boundary terms, factorises and solves.
#[derive(Debug)]
pub struct Conduction {
    pub mesh: Mesh,
    matrix: SparseSpd,
    /// Values of `K_cd` in the order of the matrix's pattern.
    k_cd: Vec<f64>,
}

impl Conduction {
    /// Assembles the conduction matrix of `mesh` with conductivity `lambda` (W/(m K)).
    pub fn new(mesh: Mesh, lambda: f64) -> Result<Self, String> {
        let n = mesh.nodes.len();
        let mut entries: Vec<(usize, usize)> = (0..n).map(|k| (k, k)).collect();
        for t in &mesh.tets {
            for a in 0..10 {
                for b in 0..=a {
                    entries.push((t[a].max(t[b]), t[a].min(t[b])));
                }
            }
        }
        let matrix = SparseSpd::new(n, &entries)?;
        drop(entries);
        let mut k_cd = vec![0.0; matrix.nnz()];
        for t in &mesh.tets {
            let x: [[f64; 3]; 10] = std::array::from_fn(|i| mesh.nodes[t[i]]);
            let ke = element_conduction(&x, lambda)?;
            for a in 0..10 {
                for b in 0..=a {
                    k_cd[matrix.position(t[a], t[b])] += ke[a][b];
                }
            }
        }
        Ok(Self { mesh, matrix, k_cd })
    }

    /// The nodal temperatures (K) for the boundary loads `load(tag)` of each face's tag.
    /// Fails if no face convects (the temperature would be undetermined).
    pub fn solve(&mut self, load: impl Fn(u32) -> Option<FaceLoad>) -> Result<Vec<f64>, String> {
        Ok(self.solve_with(load, |_| 0.0)?.0)
    }

    /// As [`Self::solve`], and with the same factorisation the response (K per node) to the
    /// heat fluxes `extra(tag)` (W/m²) alone: `(temperatures, response)`.
    pub fn solve_with(
        &mut self,
        load: impl Fn(u32) -> Option<FaceLoad>,
        extra: impl Fn(u32) -> f64,
    ) -> Result<(Vec<f64>, Vec<f64>), String> {
        let mut values = self.k_cd.clone();
        let mut rhs = vec![0.0; self.mesh.nodes.len()];
        let mut response = vec![0.0; self.mesh.nodes.len()];
        let mut convects = false;
        for (face, tag) in &self.mesh.faces {
            let Some(l) = load(*tag) else { continue };
            convects |= l.alpha > 0.0;
            let x: [[f64; 3]; 6] = std::array::from_fn(|i| self.mesh.nodes[face[i]]);
            let (mass, weights) = face_integrals(&x);
            let q_extra = extra(*tag);
            for a in 0..6 {
                rhs[face[a]] += weights[a] * (l.q_in + l.alpha * l.t_oil);
                response[face[a]] += weights[a] * q_extra;
                if l.alpha > 0.0 {
                    for b in 0..=a {
                        values[self.matrix.position(face[a], face[b])] += l.alpha * mass[a][b];
                    }
                }
            }
        }
        if !convects {
            return Err("no surface convects: the temperature is undetermined".into());
        }
        self.matrix.factorize(&values)?;
        self.matrix.solve_in_place(&mut rhs);
        self.matrix.solve_in_place(&mut response);
        Ok((rhs, response))
    }

    /// Heat that leaves the body by convection through the faces of the loads, W, and that
    /// enters it as the given fluxes: the two sides of the body's balance (tests).
    pub fn balance(&self, t: &[f64], load: impl Fn(u32) -> Option<FaceLoad>) -> (f64, f64) {
        let (mut out, mut given) = (0.0, 0.0);
        for (face, tag) in &self.mesh.faces {
            let Some(l) = load(*tag) else { continue };
            let x: [[f64; 3]; 6] = std::array::from_fn(|i| self.mesh.nodes[face[i]]);
            let (_, weights) = face_integrals(&x);
            for a in 0..6 {
                out += weights[a] * l.alpha * (t[face[a]] - l.t_oil);
                given += weights[a] * l.q_in;
            }
        }
        (out, given)
    }
}

/// `int grad N_a · lambda grad N_b dV` of one element.
fn element_conduction(x: &[[f64; 3]; 10], lambda: f64) -> Result<[[f64; 10]; 10], String> {
    let mut k = [[0.0; 10]; 10];
    for (_, dv, dn) in tet_points(x)? {
        for a in 0..10 {
            for b in 0..=a {
                let v: f64 = (0..3).map(|c| dn[a][c] * dn[b][c]).sum();
                k[a][b] += lambda * v * dv;
                k[b][a] = k[a][b];
            }
        }
    }
    Ok(k)
}

/// `int N_a N_b dS` and `int N_a dS` of one 6-node face.
fn face_integrals(x: &[[f64; 3]; 6]) -> ([[f64; 6]; 6], [f64; 6]) {
    let mut mass = [[0.0; 6]; 6];
    let mut weights = [0.0; 6];
    for (n, w, normal) in face_points(x) {
        let da = (normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]).sqrt() * w;
        for a in 0..6 {
            weights[a] += n[a] * da;
            for b in 0..6 {
                mass[a][b] += n[a] * n[b] * da;
            }
        }
    }
    (mass, weights)
}
