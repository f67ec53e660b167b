//! A hierarchical low-rank form (H-matrix) of a square matrix whose rows and columns belong to
//! points in space and whose entries vary smoothly between well-separated groups of points: the
//! influence matrix of a meshed body, whose column `j` is the surface's response to a load at
//! point `j` (Hackbusch, *Hierarchical Matrices*, 2015, ch. 5–7; Bebendorf, *Hierarchical
//! Matrices*, 2008, ch. 3).
//!
//! The points are split into a binary cluster tree (median bisection along the longest side of
//! the bounding box). A pair of clusters whose smaller diameter is at most `eta` ([`Partition`])
//! times their distance is *admissible*: its block is stored as `U Vᵀ` of low rank, found by
//! adaptive cross approximation with full pivoting on the block and recompressed to its best
//! rank by a singular value decomposition of the factors; the other blocks are split further
//! down to the leaves, where they are kept dense. Each low-rank block's error has a Frobenius
//! norm below `tol · ‖A‖_F · sqrt(|block| / n²)`, so the whole matrix satisfies
//! `‖A − H‖_F ≤ tol · ‖A‖_F`. A block whose factors would take as much room as its entries
//! stays dense. The entries are stored in single precision (see [`BlockData`]).
//!
//! Memory and the product's cost grow as `n log n · rank` instead of `n²`; the compression
//! itself reads every entry once (it starts from the dense matrix) and costs `n² · rank`.

use std::ops::Range;

/// How the matrix is split into blocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Partition {
    /// Admissibility: a block is low-rank when `min(diam) <= eta * dist` of its two clusters.
    pub eta: f64,
    /// Most points in a leaf cluster.
    pub leaf: usize,
}

impl Default for Partition {
    fn default() -> Self {
        Self {
            eta: ETA,
            leaf: LEAF,
        }
    }
}

/// The default admissibility. On the block sector's matrix at 70 × 50 cells and `tol` 1e-4,
/// the memory is 10.3 times below the dense matrix's at 2 and 4, 10.4 at 8, 4.7 at 1 (cut off
/// too early, the blocks are too big for low rank) and 2.1 at 0.5.
pub const ETA: f64 = 2.0;

/// The default leaf size: there, 8, 16 and 32 store as much (10.3 times less than dense) and 64
/// more (8.5); 32 has the fewest blocks, so the fastest product.
pub const LEAF: usize = 32;

/// A compressed square matrix; [`HMatrix::apply_add`] adds its product with a vector.
#[derive(Debug, Clone, PartialEq)]
pub struct HMatrix {
    n: usize,
    /// `order[i]`: the original index of the `i`-th point in cluster order (each cluster holds a
    /// contiguous range of this order).
    order: Vec<usize>,
    blocks: Vec<Block>,
    /// The relative Frobenius tolerance it was built with.
    tol: f64,
}

/// One block of the partition, rows and columns as ranges of the cluster order.
#[derive(Debug, Clone, PartialEq)]
struct Block {
    rows: Range<usize>,
    cols: Range<usize>,
    data: BlockData,
}

/// Entries are kept in single precision and the products add in double precision. The rounding
/// changes an entry, or a factor of a low-rank block in its singular-value form, by at most
/// 2⁻²⁴ of itself, so the whole matrix by at most 2⁻²³ ‖A‖_F ≈ 1.2e-7 ‖A‖_F: the part of the
/// budget the truncation leaves ([`TRUNCATION_SHARE`]) covers it down to [`MIN_TOL`].
#[derive(Debug, Clone, PartialEq)]
enum BlockData {
    /// Row-major entries.
    Dense(Vec<f32>),
    /// `sum_l u_l v_lᵀ`: `u` holds the `rank` columns (length `rows`) one after the other, `v`
    /// the `rank` rows (length `cols`).
    LowRank {
        rank: usize,
        u: Vec<f32>,
        v: Vec<f32>,
    },
}

/// The smallest tolerance the single-precision storage honours.
pub const MIN_TOL: f64 = 1e-6;

/// The share of a block's error budget its truncation may take; the rest of the whole matrix's
/// budget is left to the rounding to single precision (`1.2e-7 / tol` of it: 12 % at
/// [`MIN_TOL`]).
const TRUNCATION_SHARE: f64 = 0.8;

/// The share of the truncation budget the cross approximation may leave as remainder before
/// its factors are recompressed by a singular value decomposition to the rest.
const ACA_SHARE: f64 = 0.2;

fn to_single(x: &[f64]) -> Vec<f32> {
    x.iter().map(|&v| v as f32).collect()
}

/// A node of the cluster tree: a contiguous range of the cluster order and its bounding box.
#[derive(Debug)]
struct Cluster {
    range: Range<usize>,
    lo: [f64; 3],
    hi: [f64; 3],
    children: Option<[usize; 2]>,
}

impl Cluster {
    fn diameter(&self) -> f64 {
        (0..3)
            .map(|d| (self.hi[d] - self.lo[d]).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    fn distance(&self, other: &Cluster) -> f64 {
        (0..3)
            .map(|d| {
                let gap = (other.lo[d] - self.hi[d]).max(self.lo[d] - other.hi[d]);
                gap.max(0.0).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    }
}

/// Splits `order[range]` (indices into `points`) into a tree below a new node; returns the node.
fn cluster(
    leaf: usize,
    points: &[[f64; 3]],
    order: &mut [usize],
    range: Range<usize>,
    tree: &mut Vec<Cluster>,
) -> usize {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for &i in &order[range.clone()] {
        for d in 0..3 {
            lo[d] = lo[d].min(points[i][d]);
            hi[d] = hi[d].max(points[i][d]);
        }
    }
    let node = tree.len();
    tree.push(Cluster {
        range: range.clone(),
        lo,
        hi,
        children: None,
    });
    if range.len() > leaf {
        let axis = (0..3)
            .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
            .unwrap_or(0);
        let mid = range.start + range.len() / 2;
        order[range.clone()].select_nth_unstable_by(mid - range.start, |&a, &b| {
            points[a][axis].total_cmp(&points[b][axis])
        });
        let first = cluster(leaf, points, order, range.start..mid, tree);
        let second = cluster(leaf, points, order, mid..range.end, tree);
        tree[node].children = Some([first, second]);
    }
    node
}

/// The blocks of the partition below the pair `(a, b)`: `(rows, cols, admissible)`.
fn partition(eta: f64, tree: &[Cluster], a: usize, b: usize, out: &mut Vec<(usize, usize, bool)>) {
    let (ca, cb) = (&tree[a], &tree[b]);
    if ca.diameter().min(cb.diameter()) <= eta * ca.distance(cb) {
        out.push((a, b, true));
        return;
    }
    match (ca.children, cb.children) {
        (Some(sa), Some(sb)) => {
            for x in sa {
                for y in sb {
                    partition(eta, tree, x, y, out);
                }
            }
        }
        // Clusters of one tree at the same depth are leaves together, up to one level.
        (Some(sa), None) => sa.into_iter().for_each(|x| partition(eta, tree, x, b, out)),
        (None, Some(sb)) => sb.into_iter().for_each(|y| partition(eta, tree, a, y, out)),
        (None, None) => out.push((a, b, false)),
    }
}

/// A low-rank form of the row-major `m × n` block `r` (consumed) with an error of Frobenius
/// norm at most `budget`: adaptive cross approximation with full pivoting to a part of the
/// budget, then the factors' singular value decomposition truncated to the rest (the cross
/// approximation's rank is close to, but above, the best one). `None` when the factors would
/// not be smaller than the block.
fn low_rank(r: Vec<f64>, m: usize, n: usize, budget: f64) -> Option<BlockData> {
    let (rank, u, v, remainder) = cross_approximation(r, m, n, ACA_SHARE * budget)?;
    let (rank, u, v) = recompress(rank, &u, &v, m, n, budget - remainder);
    Some(BlockData::LowRank {
        rank,
        u: to_single(&u),
        v: to_single(&v),
    })
}

/// `U Vᵀ` (`u`: `rank` columns of length `m`, `v`: `rank` rows of length `n`) truncated to its
/// fewest singular values whose dropped rest has Frobenius norm at most `budget`: from the QR
/// factors `U = Q_u R_u`, `V = Q_v R_v` and the SVD of the small core `R_u R_vᵀ = X S Yᵀ`,
/// the new factors are `Q_u X S` and `Q_v Y`.
fn recompress(
    rank: usize,
    u: &[f64],
    v: &[f64],
    m: usize,
    n: usize,
    budget: f64,
) -> (usize, Vec<f64>, Vec<f64>) {
    use nalgebra::DMatrix;
    if rank < 2 {
        return (rank, u.to_vec(), v.to_vec());
    }
    let (qu, ru) = DMatrix::from_column_slice(m, rank, u).qr().unpack();
    let (qv, rv) = DMatrix::from_column_slice(n, rank, v).qr().unpack();
    let svd = (ru * rv.transpose()).svd(true, true);
    let (Some(x), Some(yt)) = (svd.u, svd.v_t) else {
        return (rank, u.to_vec(), v.to_vec());
    };
    let mut by_size: Vec<usize> = (0..rank).collect();
    by_size.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    // Keep the fewest leading values whose dropped tail fits the budget.
    let mut dropped2 = 0.0;
    let mut kept = rank;
    while kept > 1 {
        let s = svd.singular_values[by_size[kept - 1]];
        if dropped2 + s * s > budget * budget {
            break;
        }
        dropped2 += s * s;
        kept -= 1;
    }
    let (mut nu, mut nv) = (Vec::with_capacity(kept * m), Vec::with_capacity(kept * n));
    for &l in &by_size[..kept] {
        let s = svd.singular_values[l];
        nu.extend((&qu * x.column(l)).iter().map(|a| a * s));
        nv.extend((&qv * yt.row(l).transpose()).iter());
    }
    (kept, nu, nv)
}

/// Adaptive cross approximation with full pivoting of the row-major `m × n` block `r`
/// (consumed as the remainder) to a remainder of Frobenius norm at most `budget`: the rank,
/// the factors as in [`BlockData::LowRank`] and the remainder's norm; `None` when the factors
/// would not be smaller than the block.
fn cross_approximation(
    mut r: Vec<f64>,
    m: usize,
    n: usize,
    budget: f64,
) -> Option<(usize, Vec<f64>, Vec<f64>, f64)> {
    let (mut u, mut v) = (Vec::new(), Vec::new());
    let mut rank = 0;
    let (mut norm2, mut pivot) = remainder_stats(&r);
    while norm2 > budget * budget {
        if (rank + 1) * (m + n) >= m * n {
            return None;
        }
        let (pi, pj) = (pivot / n, pivot % n);
        let scale = 1.0 / r[pivot];
        let column: Vec<f64> = (0..m).map(|i| r[i * n + pj]).collect();
        let row: Vec<f64> = r[pi * n..(pi + 1) * n].iter().map(|x| x * scale).collect();
        for (i, &ui) in column.iter().enumerate() {
            for (x, &vj) in r[i * n..(i + 1) * n].iter_mut().zip(&row) {
                *x -= ui * vj;
            }
        }
        (norm2, pivot) = remainder_stats(&r);
        u.extend_from_slice(&column);
        v.extend_from_slice(&row);
        rank += 1;
    }
    Some((rank, u, v, norm2.sqrt()))
}

/// The squared Frobenius norm of a remainder and the index of its largest entry.
fn remainder_stats(r: &[f64]) -> (f64, usize) {
    let (mut norm2, mut best, mut at) = (0.0, -1.0, 0);
    for (k, &x) in r.iter().enumerate() {
        norm2 += x * x;
        if x.abs() > best {
            (best, at) = (x.abs(), k);
        }
    }
    (norm2, at)
}

impl HMatrix {
    /// Compresses the `n × n` matrix with entries `entry(row, col)` whose rows and columns
    /// belong to `points`, to a relative Frobenius error of at most `tol` (at least
    /// [`MIN_TOL`]; a smaller one is taken as that).
    pub fn compress(points: &[[f64; 3]], entry: impl Fn(usize, usize) -> f64, tol: f64) -> Self {
        Self::compress_with(points, entry, tol, Partition::default())
    }

    /// As [`Self::compress`], with the blocks split as `split` says.
    pub fn compress_with(
        points: &[[f64; 3]],
        entry: impl Fn(usize, usize) -> f64,
        tol: f64,
        split: Partition,
    ) -> Self {
        let n = points.len();
        let tol = tol.max(MIN_TOL);
        let mut order: Vec<usize> = (0..n).collect();
        let mut tree = Vec::new();
        let mut pairs = Vec::new();
        if n > 0 {
            let root = cluster(split.leaf.max(1), points, &mut order, 0..n, &mut tree);
            partition(split.eta, &tree, root, root, &mut pairs);
        }
        let norm2: f64 = (0..n)
            .flat_map(|j| (0..n).map(move |i| (i, j)))
            .map(|(i, j)| entry(i, j).powi(2))
            .sum();
        let blocks = pairs
            .into_iter()
            .map(|(a, b, admissible)| {
                let (rows, cols) = (tree[a].range.clone(), tree[b].range.clone());
                let (m, k) = (rows.len(), cols.len());
                let dense: Vec<f64> = rows
                    .clone()
                    .flat_map(|i| cols.clone().map(move |j| (i, j)))
                    .map(|(i, j)| entry(order[i], order[j]))
                    .collect();
                let budget = TRUNCATION_SHARE * tol * (norm2 * (m * k) as f64).sqrt() / n as f64;
                let data = admissible
                    .then(|| low_rank(dense.clone(), m, k, budget))
                    .flatten()
                    .unwrap_or_else(|| BlockData::Dense(to_single(&dense)));
                Block { rows, cols, data }
            })
            .collect();
        Self {
            n,
            order,
            blocks,
            tol,
        }
    }

    pub fn size(&self) -> usize {
        self.n
    }

    pub fn tol(&self) -> f64 {
        self.tol
    }

    /// Numbers stored (entries of the dense blocks and of the factors), and how many of those
    /// are in low-rank blocks.
    pub fn stored(&self) -> (usize, usize) {
        let mut all = 0;
        let mut low = 0;
        for b in &self.blocks {
            match &b.data {
                BlockData::Dense(a) => all += a.len(),
                BlockData::LowRank { u, v, .. } => {
                    all += u.len() + v.len();
                    low += u.len() + v.len();
                }
            }
        }
        (all, low)
    }

    /// Bytes held, the ordering included.
    pub fn memory_bytes(&self) -> usize {
        size_of::<f32>() * self.stored().0 + size_of::<usize>() * self.order.len()
    }

    /// The largest rank of a low-rank block.
    pub fn max_rank(&self) -> usize {
        self.blocks
            .iter()
            .filter_map(|b| match b.data {
                BlockData::LowRank { rank, .. } => Some(rank),
                BlockData::Dense(_) => None,
            })
            .max()
            .unwrap_or(0)
    }

    /// `out += H x`, both in the original order.
    pub fn apply_add(&self, x: &[f64], out: &mut [f64]) {
        let xp: Vec<f64> = self.order.iter().map(|&i| x[i]).collect();
        let mut yp = vec![0.0; self.n];
        for b in &self.blocks {
            let (xb, yb) = (&xp[b.cols.clone()], &mut yp[b.rows.clone()]);
            match &b.data {
                BlockData::Dense(a) => {
                    for (y, row) in yb.iter_mut().zip(a.chunks_exact(xb.len())) {
                        *y += dot(row, xb);
                    }
                }
                BlockData::LowRank { u, v, .. } => {
                    for (ul, vl) in u.chunks_exact(yb.len()).zip(v.chunks_exact(xb.len())) {
                        let t = dot(vl, xb);
                        yb.iter_mut()
                            .zip(ul)
                            .for_each(|(y, &a)| *y += t * f64::from(a));
                    }
                }
            }
        }
        for (&i, y) in self.order.iter().zip(yp) {
            out[i] += y;
        }
    }

    /// The matrix as little-endian 64-bit words (see [`Self::decode`]).
    pub fn encode(&self, out: &mut Vec<u8>) {
        let mut word = |w: u64| out.extend_from_slice(&w.to_le_bytes());
        word(self.n as u64);
        word(self.tol.to_bits());
        self.order.iter().for_each(|&i| word(i as u64));
        word(self.blocks.len() as u64);
        for b in &self.blocks {
            for w in [b.rows.start, b.rows.end, b.cols.start, b.cols.end] {
                word(w as u64);
            }
            let values = match &b.data {
                BlockData::Dense(a) => {
                    word(0);
                    a.iter().collect::<Vec<_>>()
                }
                BlockData::LowRank { rank, u, v } => {
                    word(1 + *rank as u64);
                    u.iter().chain(v).collect()
                }
            };
            // Two values to a word, the first in the low half; an odd count ends in a 0.
            for pair in values.chunks(2) {
                let bits = |k: usize| pair.get(k).map_or(0, |x| u64::from(x.to_bits()));
                word(bits(0) | bits(1) << 32);
            }
        }
    }

    /// Reads a matrix of `n` points written by [`Self::encode`] from `words`; `None` if it is
    /// damaged (inconsistent sizes, ranges outside the matrix, entries not finite).
    pub fn decode(n: usize, words: &mut impl Iterator<Item = u64>) -> Option<Self> {
        let mut size = || words.next().and_then(|w| usize::try_from(w).ok());
        if size()? != n {
            return None;
        }
        let tol = f64::from_bits(words.next()?);
        let order = (0..n)
            .map(|_| {
                words
                    .next()
                    .and_then(|w| usize::try_from(w).ok())
                    .filter(|&i| i < n)
            })
            .collect::<Option<Vec<_>>>()?;
        let count = usize::try_from(words.next()?).ok()?;
        let mut blocks = Vec::with_capacity(count.min(n * n));
        let mut covered = 0usize;
        for _ in 0..count {
            let mut bound = || {
                words
                    .next()
                    .and_then(|w| usize::try_from(w).ok())
                    .filter(|&i| i <= n)
            };
            let (r0, r1, c0, c1) = (bound()?, bound()?, bound()?, bound()?);
            if r0 >= r1 || c0 >= c1 {
                return None;
            }
            let (m, k) = (r1 - r0, c1 - c0);
            let kind = usize::try_from(words.next()?).ok()?;
            let len = if kind == 0 {
                m * k
            } else {
                (kind - 1) * (m + k)
            };
            if kind > m.min(k) + 1 {
                return None;
            }
            let mut values = Vec::with_capacity(len.min(n * n));
            for _ in 0..len.div_ceil(2) {
                let w = words.next()?;
                values.extend([w as u32, (w >> 32) as u32].map(f32::from_bits));
            }
            values.truncate(len);
            if !values.iter().all(|x| x.is_finite()) {
                return None;
            }
            let data = if kind == 0 {
                BlockData::Dense(values)
            } else {
                let (u, v) = values.split_at((kind - 1) * m);
                BlockData::LowRank {
                    rank: kind - 1,
                    u: u.to_vec(),
                    v: v.to_vec(),
                }
            };
            covered += m * k;
            blocks.push(Block {
                rows: r0..r1,
                cols: c0..c1,
                data,
            });
        }
        (covered == n * n).then_some(Self {
            n,
            order,
            blocks,
            tol,
        })
    }
}

fn dot(a: &[f32], b: &[f64]) -> f64 {
    // Eight partial sums: a single running sum waits on each addition.
    const LANES: usize = 8;
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f64 = (ca.remainder().iter().zip(cb.remainder()))
        .map(|(&x, y)| f64::from(x) * y)
        .sum();
    let mut s = [0.0; LANES];
    for (x, y) in ca.zip(cb) {
        for k in 0..LANES {
            s[k] += f64::from(x[k]) * y[k];
        }
    }
    s.iter().sum::<f64>() + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on a cylinder surface, `nc` around and `na` along, as the gap's cells.
    fn cylinder(nc: usize, na: usize) -> Vec<[f64; 3]> {
        (0..nc * na)
            .map(|k| {
                let theta = (k % nc) as f64 / nc as f64 * std::f64::consts::TAU;
                let z = (k / nc) as f64 / na as f64 * 4.0;
                [theta.cos(), theta.sin(), z]
            })
            .collect()
    }

    /// A smooth kernel with the near-field singularity of a surface load's response.
    fn kernel(p: &[[f64; 3]], i: usize, j: usize) -> f64 {
        let r2: f64 = (0..3).map(|d| (p[i][d] - p[j][d]).powi(2)).sum();
        1.0 / (r2 + 0.01).sqrt() + 0.1 * p[i][2] * p[j][0]
    }

    fn dense_product(p: &[[f64; 3]], x: &[f64]) -> Vec<f64> {
        (0..p.len())
            .map(|i| (0..p.len()).map(|j| kernel(p, i, j) * x[j]).sum())
            .collect()
    }

    #[test]
    fn product_meets_the_tolerance_and_saves_memory() {
        let p = cylinder(96, 48);
        let n = p.len();
        let x: Vec<f64> = (0..n)
            .map(|k| ((k * 7919) % 101) as f64 / 50.0 - 1.0)
            .collect();
        let exact = dense_product(&p, &x);
        let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
        for tol in [1e-3, 1e-6] {
            let h = HMatrix::compress(&p, |i, j| kernel(&p, i, j), tol);
            let mut y = vec![0.0; n];
            h.apply_add(&x, &mut y);
            let err: Vec<f64> = y.iter().zip(&exact).map(|(a, b)| a - b).collect();
            // ‖(A - H) x‖ <= ‖A - H‖_F ‖x‖ <= tol ‖A‖_F ‖x‖.
            let a_f = (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| kernel(&p, i, j).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(
                norm(&err) <= tol * a_f * norm(&x),
                "tol {tol}: {}",
                norm(&err)
            );
            assert!(
                norm(&err) > 0.0,
                "tol {tol}: an exact product means nothing was compressed"
            );
            let (stored, low) = h.stored();
            eprintln!("tol {tol}: {stored} of {} entries stored", n * n);
            assert!(
                stored * 3 < n * n && low > 0,
                "tol {tol}: {stored} of {}",
                n * n
            );
        }
    }

    #[test]
    fn encoding_round_trips_and_damage_is_refused() {
        let p = cylinder(24, 12);
        let h = HMatrix::compress(&p, |i, j| kernel(&p, i, j), 1e-5);
        let mut bytes = Vec::new();
        h.encode(&mut bytes);
        let words = |b: &[u8]| -> Vec<u64> {
            b.chunks_exact(8)
                .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
                .collect()
        };
        let back = HMatrix::decode(p.len(), &mut words(&bytes).into_iter());
        assert_eq!(back.as_ref(), Some(&h));
        assert!(HMatrix::decode(p.len() + 1, &mut words(&bytes).into_iter()).is_none());
        let cut = &bytes[..bytes.len() - 8 * 40];
        assert!(HMatrix::decode(p.len(), &mut words(cut).into_iter()).is_none());
    }
}
