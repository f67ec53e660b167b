//! Sparse symmetric positive definite solves with `faer` (supernodal/simplicial Cholesky,
//! AMD ordering). The pattern is analysed once; each new set of values costs one numeric
//! factorisation, each right-hand side one pair of triangular solves. Everything runs on the
//! calling thread (`Par::Seq`): an FMU instance must not spawn threads behind the host's back.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{LltRef, SymbolicCholesky, factorize_symbolic_cholesky};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// A symmetric matrix given by its lower triangle in compressed columns, with its Cholesky
/// factorisation. The factor's storage and the scratch are allocated at the first
/// factorisation: a multigrid solver that keeps one for its fallback pays for it only if it
/// falls back.
pub struct SparseSpd {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    factor: Vec<f64>,
    factor_buffer: Option<MemBuffer>,
    solve_buffer: MemBuffer,
    /// Right-hand sides `solve_buffer` is sized for.
    solve_columns: usize,
    factorized: bool,
}

impl std::fmt::Debug for SparseSpd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "SparseSpd {{ n: {}, nnz: {}, factor: {} }}",
            self.n,
            self.row_idx.len(),
            self.factor_nnz()
        )
    }
}

impl SparseSpd {
    /// Analyses the pattern given by `(row, col)` entries of the lower triangle (`row >= col`;
    /// duplicates allowed). Every diagonal entry must be present.
    pub fn new(n: usize, entries: &[(usize, usize)]) -> Result<Self, String> {
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        for &(r, c) in entries {
            assert!(
                r >= c && r < n,
                "entry ({r}, {c}) is not in the lower triangle of {n}×{n}"
            );
            cols[c].push(r);
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for (c, rows) in cols.iter_mut().enumerate() {
            rows.sort_unstable();
            rows.dedup();
            assert!(rows.first() == Some(&c), "diagonal entry {c} missing");
            row_idx.extend_from_slice(rows);
            col_ptr.push(row_idx.len());
        }
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic = factorize_symbolic_cholesky(
            pattern,
            Side::Lower,
            Default::default(),
            Default::default(),
        )
        .map_err(|e| format!("symbolic Cholesky: {e:?}"))?;
        Ok(Self {
            n,
            col_ptr,
            row_idx,
            symbolic,
            factor: Vec::new(),
            factor_buffer: None,
            solve_buffer: MemBuffer::new(faer::dyn_stack::StackReq::EMPTY),
            solve_columns: 0,
            factorized: false,
        })
    }

    pub fn dim(&self) -> usize {
        self.n
    }

    /// Number of stored entries of the lower triangle.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Number of stored entries of the Cholesky factor.
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Position of entry `(row, col)` (lower triangle) in the value array.
    pub fn position(&self, row: usize, col: usize) -> usize {
        let (r, c) = if row >= col { (row, col) } else { (col, row) };
        let rows = &self.row_idx[self.col_ptr[c]..self.col_ptr[c + 1]];
        self.col_ptr[c]
            + rows
                .binary_search(&r)
                .unwrap_or_else(|_| panic!("({r}, {c}) not in the pattern"))
    }

    /// Factorises the matrix with these values (ordered like the pattern).
    pub fn factorize(&mut self, values: &[f64]) -> Result<(), String> {
        assert_eq!(values.len(), self.row_idx.len());
        self.factorized = false;
        let pattern = SymbolicSparseColMatRef::new_checked(
            self.n,
            self.n,
            &self.col_ptr,
            None,
            &self.row_idx,
        );
        let a = SparseColMatRef::new(pattern, values);
        self.factor.resize(self.symbolic.len_val(), 0.0);
        let symbolic = &self.symbolic;
        let buffer = self.factor_buffer.get_or_insert_with(|| {
            MemBuffer::new(
                symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            )
        });
        self.symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.factor,
                a,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(buffer),
                Default::default(),
            )
            .map_err(|e| format!("numeric Cholesky: {e:?}"))?;
        self.factorized = true;
        Ok(())
    }

    /// Solves `A x = rhs` in place with the last factorisation.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        self.solve_columns_in_place(rhs, 1);
    }

    /// Solves `A X = rhs` in place for the `k` right-hand sides stored one column after the
    /// other in `rhs` (column-major `n × k`): one pass over the factor for all of them, which
    /// is several times cheaper per column than `k` single solves.
    pub fn solve_columns_in_place(&mut self, rhs: &mut [f64], k: usize) {
        assert!(self.factorized, "solve before factorize");
        assert_eq!(rhs.len(), self.n * k, "rhs is not {} × {k}", self.n);
        if k > self.solve_columns {
            self.solve_buffer =
                MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(k, Par::Seq));
            self.solve_columns = k;
        }
        let llt = LltRef::<'_, usize, f64>::new(&self.symbolic, &self.factor);
        let rhs = MatMut::from_column_major_slice_mut(rhs, self.n, k);
        llt.solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut self.solve_buffer),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_periodic_laplacian_with_a_shift() {
        // 1D periodic Laplacian + identity: tridiagonal with corner entries.
        let n = 50;
        let mut entries = Vec::new();
        for i in 0..n {
            entries.push((i, i));
            let j = (i + 1) % n;
            entries.push((i.max(j), i.min(j)));
        }
        let mut a = SparseSpd::new(n, &entries).unwrap();
        let mut values = vec![0.0; a.nnz()];
        for i in 0..n {
            values[a.position(i, i)] += 3.0;
            values[a.position(i, (i + 1) % n)] -= 1.0;
        }
        a.factorize(&values).unwrap();
        let x_true: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin()).collect();
        let mut b: Vec<f64> = (0..n)
            .map(|i| 3.0 * x_true[i] - x_true[(i + 1) % n] - x_true[(i + n - 1) % n])
            .collect();
        // Three right-hand sides at once: the same solution scaled.
        let mut many: Vec<f64> = [1.0, -2.0, 0.5]
            .iter()
            .flat_map(|s| b.iter().map(move |v| s * v))
            .collect();
        a.solve_in_place(&mut b);
        for i in 0..n {
            assert!((b[i] - x_true[i]).abs() < 1e-12);
        }
        a.solve_columns_in_place(&mut many, 3);
        for (k, s) in [1.0, -2.0, 0.5].iter().enumerate() {
            for i in 0..n {
                assert!((many[k * n + i] - s * x_true[i]).abs() < 1e-12);
            }
        }
    }
}
