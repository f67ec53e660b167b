//! Numerics used by several parts of the model, each in one place: the direct sparse solver
//! ([`linsolve`]), interpolation ([`interp`]), Anderson acceleration ([`anderson`]) and the
//! hierarchical low-rank form of dense influence matrices ([`hmatrix`]), the dot product of
//! the iterative methods ([`dot`]), and the run-time choice of the hot loops' instruction set
//! ([`isa`]).

pub mod anderson;
pub mod hmatrix;
pub mod interp;
pub mod isa;
pub mod linsolve;

/// `a · b` with four partial sums (a single running sum waits on each addition and does not
/// vectorise): the conjugate gradients take two per cycle, the Anderson acceleration's
/// Gram–Schmidt steps a few per iterate.
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    let mut acc = [0.0; 4];
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}
