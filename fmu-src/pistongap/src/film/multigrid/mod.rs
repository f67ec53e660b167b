//! Geometric multigrid for the cell-centred Reynolds operator on the unwrapped gap.
//!
//! The operator ([`FivePoint`]) is the symmetric positive definite five-point matrix of
//! [`crate::film::reynolds`] with the cavitated cells taken out (fixed cells, identity rows). Its
//! conductances `rho h³/(12 mu)` vary by eight orders of magnitude between the contact
//! region (`h = h_min`) and the open side of an eccentric piston, and the cells are wider
//! around the circumference than tall along the axis, so the axial coupling is the strong
//! one. The parts:
//!
//! - **Grids**: aggregates of 2 × 2 cells (2 × 1 or 1 × 2 where one direction is already
//!   coarse; a last single row or column where a count is odd), periodic around the
//!   circumference, down to a few dozen cells, where a dense Cholesky factorisation solves
//!   exactly.
//! - **Coarse operators**: Galerkin products `Pᵀ A P` with the piecewise-constant
//!   prolongation of the aggregates. They are again five-point operators whose face
//!   conductances are the sums of the fine ones across the coarse face, so they see every
//!   conductance jump exactly, cost one pass over the fine faces to build, and need no
//!   interpolation weights that a jump of `h³` would make wrong. A coarse cell whose fine
//!   cells are all fixed is fixed; fixed fine cells get no coarse correction. Since the
//!   piecewise-constant prolongation is only first order, the coarse correction is
//!   over-relaxed by [`OVER_CORRECTION`] (Braess' remedy for aggregation multigrid).
//! - **Smoother**: line Gauss–Seidel, one tridiagonal solve per line with its factorisation
//!   kept from the set-up; lines along the axis when the level's cells are wider than tall
//!   (the strong coupling is then axial), around the circumference otherwise (periodic: a
//!   cyclic tridiagonal solve by Sherman–Morrison). Forward before and backward after the
//!   coarse correction, so the cycle is symmetric.
//! - **Cycle**: W(1,1) by default (each coarser level visited twice: from zero it needs fewer
//!   iterations than V(1,1), and every iteration costs Krylov vector operations on top), or
//!   V(1,1) ([`Multigrid::gamma`]), which gains more per work unit on warm starts (the model's
//!   choice).
//! - **Stop**: on the row-scaled residual or on an estimate of the error ([`Stop`]).
//! - **Krylov acceleration**: the cycle preconditions conjugate gradients, which removes
//!   the few error components the aggregates represent badly and keeps the iteration count
//!   nearly independent of the grid.
//!
//! One work unit is one relaxation sweep over the fine grid; a W(1,1) cycle costs about 4
//! (a V(1,1) cycle about 2.7).
//! The cavitation floor: [`crate::film::reynolds`] fixes the cavitated cells (its primal–dual
//! active-set loop) and asks for one linear solve per active set; for a cold start,
//! [`Multigrid::projected_cycles`] (monotone multigrid) find the free boundary first.

use crate::grid::Topology;
use crate::numerics::dot;
use crate::numerics::isa::with_best;
use nalgebra::DMatrix;

/// How far below the largest correction of a warm start the local relaxation before the
/// cycles goes (`Multigrid::local_relax`): a warm start's error sits in a few cells, which
/// point relaxation fixes for a small fraction of a sweep; the smooth rest is the cycles' job.
pub const LOCAL_RELAXATION_DEPTH: f64 = 1e-3;

/// Scaling of the coarse-grid correction (between 1 and 2; 2 would lose definiteness).
pub const OVER_CORRECTION: f64 = 1.8;

/// A symmetric five-point operator on an `nx × ny` cell grid, periodic in `i` (index
/// `j * nx + i`): `(A x)_k = diag_k x_k - sum over faces c_f x_neighbour`, with
/// `diag_k = boundary_k + sum of the face conductances of k`.
#[derive(Debug, Clone, PartialEq)]
pub struct FivePoint {
    pub nx: usize,
    pub ny: usize,
    /// Cell width over cell height (`dx / dy`): chooses the direction of the line smoother.
    pub aspect: f64,
    /// Conductance of the face between cell `k` and its east neighbour (periodic).
    pub east: Vec<f64>,
    /// Conductance of the face between cell `k` and the cell above (`0` in the top row).
    pub north: Vec<f64>,
    /// Diagonal part beyond the faces: the Dirichlet ends and couplings to fixed cells.
    pub boundary: Vec<f64>,
    /// Fixed cells: identity rows, no faces.
    pub fixed: Vec<bool>,
}

impl FivePoint {
    /// An operator on an `nx × ny` grid with no faces, no boundary part and no fixed cell.
    pub fn empty(nx: usize, ny: usize, aspect: f64) -> Self {
        let n = nx * ny;
        Self {
            nx,
            ny,
            aspect,
            east: vec![0.0; n],
            north: vec![0.0; n],
            boundary: vec![0.0; n],
            fixed: vec![false; n],
        }
    }

    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The grid's neighbourhood (periodic around).
    #[inline]
    pub fn topology(&self) -> Topology {
        Topology::new(self.nx, self.ny)
    }

    #[inline(always)]
    fn west(&self, k: usize) -> usize {
        self.topology().west(k)
    }

    #[inline(always)]
    fn east_of(&self, k: usize) -> usize {
        self.topology().east(k)
    }

    pub fn diagonal(&self, k: usize) -> f64 {
        if self.fixed[k] {
            return 1.0;
        }
        let mut d = self.boundary[k] + self.east[k] + self.east[self.west(k)] + self.north[k];
        if k >= self.nx {
            d += self.north[k - self.nx];
        }
        d
    }

    /// The diagonal of every row into `out` (row by row: no division per cell).
    fn diagonals_into(&self, out: &mut Vec<f64>) {
        with_best!(self.diagonals_into_body(out))
    }

    #[inline(always)]
    fn diagonals_into_body(&self, out: &mut Vec<f64>) {
        let (nx, ny) = (self.nx, self.ny);
        out.clear();
        out.extend(
            self.boundary
                .iter()
                .zip(&self.east)
                .zip(&self.north)
                .map(|((b, e), n)| b + e + n),
        );
        // Each cell's west face (the east face of the cell before it, periodic) and south
        // face (the north face of the cell below).
        for j in 0..ny {
            let row = j * nx..(j + 1) * nx;
            let (d, east) = (&mut out[row.clone()], &self.east[row.clone()]);
            d[0] += east[nx - 1];
            for (d, e) in d[1..].iter_mut().zip(east) {
                *d += e;
            }
            if j > 0 {
                for (d, n) in d.iter_mut().zip(&self.north[row.start - nx..row.start]) {
                    *d += n;
                }
            }
        }
        for (d, &fixed) in out.iter_mut().zip(&self.fixed) {
            if fixed {
                *d = 1.0;
            }
        }
    }

    /// `y = A x`.
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        let mut diag = Vec::with_capacity(self.len());
        self.diagonals_into(&mut diag);
        self.apply_with(&diag, x, y);
    }

    /// `y = A x` with the diagonal given (row by row, gathering the neighbours).
    #[inline(always)]
    fn apply_with(&self, diag: &[f64], x: &[f64], y: &mut [f64]) {
        let (nx, ny) = (self.nx, self.ny);
        for j in 0..ny {
            let row = j * nx..(j + 1) * nx;
            let (xr, er, dr) = (&x[row.clone()], &self.east[row.clone()], &diag[row.clone()]);
            let yr = &mut y[row.clone()];
            // Along the row (periodic).
            yr[0] = dr[0] * xr[0] - er[0] * xr[1] - er[nx - 1] * xr[nx - 1];
            for i in 1..nx - 1 {
                yr[i] = dr[i] * xr[i] - er[i] * xr[i + 1] - er[i - 1] * xr[i - 1];
            }
            yr[nx - 1] = dr[nx - 1] * xr[nx - 1] - er[nx - 1] * xr[0] - er[nx - 2] * xr[nx - 2];
            // Across the rows.
            if j > 0 {
                let below = (j - 1) * nx..j * nx;
                let (xb, nb) = (&x[below.clone()], &self.north[below]);
                for i in 0..nx {
                    yr[i] -= nb[i] * xb[i];
                }
            }
            if j + 1 < ny {
                let above = &x[(j + 1) * nx..(j + 2) * nx];
                let nr = &self.north[row];
                for i in 0..nx {
                    yr[i] -= nr[i] * above[i];
                }
            }
        }
    }

    /// `r = b - A x`.
    pub fn residual(&self, x: &[f64], b: &[f64], r: &mut [f64]) {
        self.apply(x, r);
        for (rk, bk) in r.iter_mut().zip(b) {
            *rk = bk - *rk;
        }
    }

    #[inline(always)]
    fn residual_with(&self, diag: &[f64], x: &[f64], b: &[f64], r: &mut [f64]) {
        self.apply_with(diag, x, r);
        for (rk, bk) in r.iter_mut().zip(b) {
            *rk = bk - *rk;
        }
    }

    /// The entries `(row, column, value)` of the matrix (for other solvers).
    pub fn triplets(&self) -> Vec<(usize, usize, f64)> {
        let mut t = Vec::with_capacity(5 * self.len());
        for k in 0..self.len() {
            t.push((k, k, self.diagonal(k)));
            let e = self.east_of(k);
            if self.east[k] != 0.0 {
                t.push((k, e, -self.east[k]));
                t.push((e, k, -self.east[k]));
            }
            if self.north[k] != 0.0 {
                t.push((k, k + self.nx, -self.north[k]));
                t.push((k + self.nx, k, -self.north[k]));
            }
        }
        t
    }

    /// Checks the invariants (fixed cells have no faces; all coefficients finite, >= 0).
    fn check(&self) -> Result<(), String> {
        with_best!(self.check_body())
    }

    #[inline(always)]
    fn check_body(&self) -> Result<(), String> {
        let n = self.len();
        if [
            self.east.len(),
            self.north.len(),
            self.boundary.len(),
            self.fixed.len(),
        ]
        .iter()
        .any(|&l| l != n)
        {
            return Err("five-point operator: array lengths differ from the grid".into());
        }
        // Vectorised passes first (this runs at every rebuild); the cell is looked for only
        // when something is wrong.
        let values_ok = [&self.east, &self.north, &self.boundary]
            .iter()
            .all(|v| finite_non_negative(v));
        let fixed_ok = (0..n)
            .filter(|&k| self.fixed[k])
            .all(|k| self.east[k] == 0.0 && self.east[self.west(k)] == 0.0);
        if values_ok && fixed_ok {
            return Ok(());
        }
        for k in 0..n {
            let faces = [self.east[k], self.north[k], self.boundary[k]];
            if faces.iter().any(|c| !c.is_finite() || *c < 0.0) {
                return Err(format!("five-point operator: bad coefficient at cell {k}"));
            }
            let touches_fixed = self.fixed[k] || self.fixed[self.east_of(k)];
            if touches_fixed && self.east[k] != 0.0 {
                return Err(format!("five-point operator: face of fixed cell {k}"));
            }
        }
        Ok(())
    }
}

/// Whether every value is finite and not negative, in four lanes of a minimum and a sum (a
/// NaN or an infinity makes the sum non-finite), which vectorise where a test per value does
/// not.
fn finite_non_negative(v: &[f64]) -> bool {
    const LANES: usize = 4;
    let (mut low, mut sum) = ([f64::INFINITY; LANES], [0.0; LANES]);
    let chunks = v.chunks_exact(LANES);
    let tail = chunks.remainder();
    for c in chunks {
        for k in 0..LANES {
            low[k] = if c[k] < low[k] { c[k] } else { low[k] };
            sum[k] += c[k];
        }
    }
    let tail_ok = tail.iter().all(|c| c.is_finite() && *c >= 0.0);
    tail_ok && low.iter().all(|l| *l >= 0.0) && sum.iter().sum::<f64>().is_finite()
}

/// Direction of the relaxation lines on one level.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lines {
    /// Along the axis: one line per column `i`, non-periodic.
    Axial,
    /// Around the circumference: one line per row `j`, periodic.
    Circumferential,
}

#[derive(Debug)]
struct Level {
    a: FivePoint,
    diag: Vec<f64>,
    lines: Lines,
    /// Thomas factorisation of every line: `1 / pivot` and the eliminated upper coefficient,
    /// per cell. For periodic lines, `sm` holds the Sherman–Morrison vector `T'⁻¹ u` and
    /// `sm_ratio`, `sm_denominator` its scalars, per line.
    inv_pivot: Vec<f64>,
    upper: Vec<f64>,
    sm: Vec<f64>,
    sm_ratio: Vec<f64>,
    sm_denominator: Vec<f64>,
    /// Aggregation onto the next coarser level: coarse index of each cell.
    parent: Vec<usize>,
    x: Vec<f64>,
    b: Vec<f64>,
    res: Vec<f64>,
    line: Vec<f64>,
    /// Lower bound of `x` in the projected cycles (empty until they are used).
    lower: Vec<f64>,
}

impl Level {
    /// Recomputes everything that depends on the operator's values (same grid), reusing
    /// the storage.
    fn refresh(&mut self) {
        self.a.diagonals_into(&mut self.diag);
        self.factor_lines();
    }

    fn new(a: FivePoint) -> Self {
        let lines = if a.aspect >= 1.0 {
            Lines::Axial
        } else {
            Lines::Circumferential
        };
        let n = a.len();
        let mut diag = Vec::with_capacity(n);
        a.diagonals_into(&mut diag);
        let mut level = Self {
            diag,
            lines,
            inv_pivot: vec![0.0; n],
            upper: vec![0.0; n],
            sm: Vec::new(),
            sm_ratio: Vec::new(),
            sm_denominator: Vec::new(),
            parent: Vec::new(),
            x: vec![0.0; n],
            b: vec![0.0; n],
            res: vec![0.0; n],
            line: vec![0.0; a.nx.max(a.ny)],
            lower: Vec::new(),
            a,
        };
        level.factor_lines();
        level
    }

    fn len(&self) -> usize {
        self.a.len()
    }

    /// Number of lines and their length.
    #[inline(always)]
    fn shape(&self) -> (usize, usize) {
        match self.lines {
            Lines::Axial => (self.a.nx, self.a.ny),
            Lines::Circumferential => (self.a.ny, self.a.nx),
        }
    }

    /// Cell index of position `s` on line `l`.
    #[inline(always)]
    fn cell(&self, l: usize, s: usize) -> usize {
        match self.lines {
            Lines::Axial => s * self.a.nx + l,
            Lines::Circumferential => l * self.a.nx + s,
        }
    }

    /// Coupling between positions `s` and `s + 1` of line `l` (the negated off-diagonal).
    fn link(&self, l: usize, s: usize) -> f64 {
        let k = self.cell(l, s);
        match self.lines {
            Lines::Axial => self.a.north[k],
            Lines::Circumferential => self.a.east[k],
        }
    }

    /// Factorises the tridiagonal part of every line once per operator. A periodic line's
    /// corner coupling `c` (last ↔ first) is split off as `T = T' + u vᵀ` with
    /// `u = (gamma, 0, …, 0, -c)`, `v = (1, 0, …, 0, -c / gamma)`, `gamma = -diag_first`.
    fn factor_lines(&mut self) {
        with_best!(self.factor_lines_body())
    }

    #[inline(always)]
    fn factor_lines_body(&mut self) {
        if self.lines == Lines::Axial {
            return self.factor_axial_lines();
        }
        let (n_lines, len) = self.shape();
        let periodic = self.lines == Lines::Circumferential && len > 2;
        if periodic {
            self.sm = vec![0.0; self.len()];
            self.sm_ratio = vec![0.0; n_lines];
            self.sm_denominator = vec![0.0; n_lines];
        }
        for l in 0..n_lines {
            let corner = if periodic { self.link(l, len - 1) } else { 0.0 };
            let gamma = -self.diag[self.cell(l, 0)];
            let mut prev_upper = 0.0;
            for s in 0..len {
                let k = self.cell(l, s);
                let lower = if s > 0 { -self.link(l, s - 1) } else { 0.0 };
                let up = if s + 1 < len { -self.link(l, s) } else { 0.0 };
                let mut d = self.diag[k];
                if periodic && s == 0 {
                    d -= gamma;
                }
                if periodic && s + 1 == len {
                    d -= corner * corner / gamma;
                }
                let pivot = d - lower * prev_upper;
                self.inv_pivot[k] = 1.0 / pivot;
                self.upper[k] = up / pivot;
                prev_upper = self.upper[k];
            }
            if periodic {
                let mut u = vec![0.0; len];
                u[0] = gamma;
                u[len - 1] = -corner;
                self.solve_line(l, &mut u);
                let ratio = -corner / gamma;
                for (s, us) in u.iter().enumerate() {
                    let k = self.cell(l, s);
                    self.sm[k] = *us;
                }
                self.sm_ratio[l] = ratio;
                self.sm_denominator[l] = 1.0 + u[0] + ratio * u[len - 1];
            }
        }
    }

    /// [`Self::factor_lines`] for the axial lines (not periodic): all columns at once, row by
    /// row, with the arithmetic of each cell as for a single line.
    #[inline(always)]
    fn factor_axial_lines(&mut self) {
        let (nx, ny) = (self.a.nx, self.a.ny);
        for j in 0..ny {
            let row = j * nx..(j + 1) * nx;
            let (d, up) = (&self.diag[row.clone()], &self.a.north[row.clone()]);
            let (done, rest) = self.upper.split_at_mut(j * nx);
            let (upper, inv_pivot) = (&mut rest[..nx], &mut self.inv_pivot[row]);
            let top = j + 1 == ny;
            if j == 0 {
                for i in 0..nx {
                    let pivot = d[i];
                    inv_pivot[i] = 1.0 / pivot;
                    upper[i] = if top { 0.0 } else { -up[i] } / pivot;
                }
            } else {
                let (below, prev_upper) =
                    (&self.a.north[(j - 1) * nx..j * nx], &done[(j - 1) * nx..]);
                // The lower coupling is `-below`: the pivot `d - (-below) upper_prev`.
                for i in 0..nx {
                    let pivot = d[i] + below[i] * prev_upper[i];
                    inv_pivot[i] = 1.0 / pivot;
                    upper[i] = if top { 0.0 } else { -up[i] } / pivot;
                }
            }
        }
    }

    /// Solves `T' y = rhs` for line `l` in place with the stored factorisation.
    #[inline(always)]
    fn solve_line(&self, l: usize, y: &mut [f64]) {
        let len = y.len();
        let mut prev = 0.0;
        for (s, ys) in y.iter_mut().enumerate() {
            let lower = if s > 0 { -self.link(l, s - 1) } else { 0.0 };
            let k = self.cell(l, s);
            *ys = (*ys - lower * prev) * self.inv_pivot[k];
            prev = *ys;
        }
        for s in (0..len.saturating_sub(1)).rev() {
            y[s] -= self.upper[self.cell(l, s)] * y[s + 1];
        }
    }

    /// One line Gauss–Seidel sweep: the lines in increasing or decreasing order.
    #[inline(always)]
    fn smooth(&mut self, forward: bool) {
        match self.lines {
            Lines::Axial => {
                let colours = if forward { [0, 1] } else { [1, 0] };
                for colour in colours {
                    self.smooth_axial(colour);
                }
            }
            Lines::Circumferential => self.smooth_circumferential(forward),
        }
    }

    /// A forward sweep from `x = 0` ([`Self::smooth`] after zeroing `x`): the first colour of
    /// the axial lines reads no neighbour (all zero), so `x` need not be zeroed first.
    #[inline(always)]
    fn smooth_from_zero(&mut self) {
        match self.lines {
            Lines::Axial => {
                self.smooth_axial_lines::<true>(0);
                self.smooth_axial(1);
            }
            Lines::Circumferential => {
                self.x.iter_mut().for_each(|v| *v = 0.0);
                self.smooth_circumferential(true);
            }
        }
    }

    /// Relaxes all axial lines (columns) of one colour at once, row by row (zebra order:
    /// even columns, then odd ones, so that a column's neighbours are of the other colour;
    /// with an odd count the first and last column are both even and see each other's old
    /// values).
    #[inline(always)]
    fn smooth_axial(&mut self, colour: usize) {
        self.smooth_axial_lines::<false>(colour)
    }

    /// [`Self::smooth_axial`]; `FROM_ZERO`: as if `x` were zero (its old values are not read).
    #[inline(always)]
    fn smooth_axial_lines<const FROM_ZERO: bool>(&mut self, colour: usize) {
        let (nx, ny) = (self.a.nx, self.a.ny);
        let topo = self.a.topology();
        let a = &self.a;
        let (x, y) = (&mut self.x, &mut self.res);
        // Forward elimination of all lines of this colour, row by row.
        for j in 0..ny {
            let row = j * nx..(j + 1) * nx;
            let (xr, er, br) = (&x[row.clone()], &a.east[row.clone()], &self.b[row.clone()]);
            let pr = &self.inv_pivot[row.clone()];
            let (done, rest) = y.split_at_mut(j * nx);
            let yr = &mut rest[..nx];
            let coupling = |i: usize| {
                if FROM_ZERO {
                    return br[i];
                }
                let (w, e) = (topo.west_column(i), topo.east_column(i));
                br[i] + er[i] * xr[e] + er[w] * xr[w]
            };
            if j == 0 {
                for i in (colour..nx).step_by(2) {
                    yr[i] = coupling(i) * pr[i];
                }
            } else {
                let yb = &done[(j - 1) * nx..];
                let nb = &a.north[(j - 1) * nx..j * nx];
                for i in (colour..nx).step_by(2) {
                    yr[i] = (coupling(i) + nb[i] * yb[i]) * pr[i];
                }
            }
        }
        // Back substitution, written straight into x.
        let top = (ny - 1) * nx;
        for i in (colour..nx).step_by(2) {
            x[top + i] = y[top + i];
        }
        for j in (0..ny.saturating_sub(1)).rev() {
            let (lower, upper) = x.split_at_mut((j + 1) * nx);
            let (xr, xa) = (&mut lower[j * nx..], &upper[..nx]);
            let (yr, ur) = (&y[j * nx..(j + 1) * nx], &self.upper[j * nx..(j + 1) * nx]);
            for i in (colour..nx).step_by(2) {
                xr[i] = yr[i] - ur[i] * xa[i];
            }
        }
    }

    #[inline(always)]
    fn smooth_circumferential(&mut self, forward: bool) {
        let (n_lines, len) = self.shape();
        let mut y = std::mem::take(&mut self.line);
        for step in 0..n_lines {
            let l = if forward { step } else { n_lines - 1 - step };
            let a = &self.a;
            for (s, ys) in y.iter_mut().enumerate().take(len) {
                let k = self.cell(l, s);
                let mut c = self.b[k];
                if k + a.nx < a.len() {
                    c += a.north[k] * self.x[k + a.nx];
                }
                if k >= a.nx {
                    c += a.north[k - a.nx] * self.x[k - a.nx];
                }
                *ys = c;
            }
            let y = &mut y[..len];
            self.solve_line(l, y);
            if !self.sm.is_empty() {
                let factor = (y[0] + self.sm_ratio[l] * y[len - 1]) / self.sm_denominator[l];
                for (s, ys) in y.iter_mut().enumerate() {
                    *ys -= factor * self.sm[self.cell(l, s)];
                }
            }
            for (s, ys) in y.iter().enumerate() {
                let k = self.cell(l, s);
                self.x[k] = *ys;
            }
        }
        self.line = y;
    }
}

impl Level {
    /// One projected line Gauss–Seidel sweep for `x >= lower`: each line's complementarity
    /// problem solved with the other lines (and a periodic line's wrap-around neighbour) at
    /// their current values, by a small active-set iteration on the line (each step one
    /// tridiagonal solve with the cells at the bound held there).
    ///
    /// Long on purpose: the sweep over lines, the line's active set and its tridiagonal
    /// solve share the line's scratch arrays in one loop; split, they would be re-borrowed
    /// per line in the innermost loop of the cold start.
    fn smooth_projected(&mut self, forward: bool) {
        let (n_lines, len) = self.shape();
        let nx = self.a.nx;
        let order: Vec<usize> = match self.lines {
            Lines::Axial => {
                let colours = if forward { [0, 1] } else { [1, 0] };
                colours
                    .iter()
                    .flat_map(|&c| (c..n_lines).step_by(2))
                    .collect()
            }
            Lines::Circumferential if forward => (0..n_lines).collect(),
            Lines::Circumferential => (0..n_lines).rev().collect(),
        };
        let (mut c, mut y) = (vec![0.0; len], vec![0.0; len]);
        let (mut at_bound, mut upper) = (vec![false; len], vec![0.0; len]);
        for l in order {
            let a = &self.a;
            for s in 0..len {
                let k = self.cell(l, s);
                let mut rhs = self.b[k];
                match self.lines {
                    Lines::Axial => {
                        let (w, e) = (a.west(k), a.east_of(k));
                        rhs += a.east[k] * self.x[e] + a.east[w] * self.x[w];
                    }
                    Lines::Circumferential => {
                        if k + nx < a.len() {
                            rhs += a.north[k] * self.x[k + nx];
                        }
                        if k >= nx {
                            rhs += a.north[k - nx] * self.x[k - nx];
                        }
                        // The wrap-around coupling at its current value.
                        if len > 2 && s == 0 {
                            rhs += self.link(l, len - 1) * self.x[self.cell(l, len - 1)];
                        }
                        if len > 2 && s + 1 == len {
                            rhs += self.link(l, len - 1) * self.x[self.cell(l, 0)];
                        }
                    }
                }
                c[s] = rhs;
                at_bound[s] = !a.fixed[k] && self.x[k] <= self.lower[k];
            }
            for _ in 0..8 {
                // Thomas with the cells at the bound held there.
                let mut prev_upper = 0.0;
                for s in 0..len {
                    let k = self.cell(l, s);
                    let lower_link = if s > 0 { self.link(l, s - 1) } else { 0.0 };
                    let up_link = if s + 1 < len { self.link(l, s) } else { 0.0 };
                    // A held cell's row is the identity at its bound.
                    let (d, r, off_up, off_low) = if at_bound[s] {
                        (1.0, self.lower[k], 0.0, 0.0)
                    } else {
                        (self.diag[k], c[s], -up_link, -lower_link)
                    };
                    let y_before = if s > 0 { y[s - 1] } else { 0.0 };
                    let pivot = d - off_low * prev_upper;
                    upper[s] = off_up / pivot;
                    y[s] = (r - off_low * y_before) / pivot;
                    prev_upper = upper[s];
                }
                for s in (0..len.saturating_sub(1)).rev() {
                    y[s] -= upper[s] * y[s + 1];
                }
                let mut changed = false;
                for s in 0..len {
                    let k = self.cell(l, s);
                    if a.fixed[k] {
                        continue;
                    }
                    if !at_bound[s] && y[s] < self.lower[k] {
                        at_bound[s] = true;
                        changed = true;
                    } else if at_bound[s] {
                        // The line's residual at a held cell: negative wants it up.
                        let mut ay = self.diag[k] * y[s];
                        if s > 0 {
                            ay -= self.link(l, s - 1) * y[s - 1];
                        }
                        if s + 1 < len {
                            ay -= self.link(l, s) * y[s + 1];
                        }
                        if ay - c[s] < 0.0 {
                            at_bound[s] = false;
                            changed = true;
                        }
                    }
                }
                if !changed {
                    break;
                }
            }
            for (s, ys) in y.iter().enumerate() {
                let k = self.cell(l, s);
                self.x[k] = if a.fixed[k] {
                    *ys
                } else {
                    ys.max(self.lower[k])
                };
            }
        }
    }
}

/// The aggregation of a level: the coarse grid (coarsened in a direction only while it has
/// enough cells) and the coarse index of every fine cell.
fn aggregate(nx: usize, ny: usize) -> Option<(usize, usize, Vec<usize>)> {
    let (cx, cy) = (nx >= 6, ny >= 4);
    if nx * ny <= 48 || !(cx || cy) {
        return None;
    }
    let nxc = if cx { nx.div_ceil(2) } else { nx };
    let nyc = if cy { ny.div_ceil(2) } else { ny };
    let parent = (0..nx * ny)
        .map(|k| {
            let (i, j) = (k % nx, k / nx);
            let ic = if cx { i / 2 } else { i };
            let jc = if cy { j / 2 } else { j };
            jc * nxc + ic
        })
        .collect();
    Some((nxc, nyc, parent))
}

/// Whether `coarse` halves `fine` around the circumference and along the axis ([`aggregate`]).
#[inline(always)]
fn halved(fine: &Level, coarse: &Level) -> (bool, bool) {
    (coarse.a.nx != fine.a.nx, coarse.a.ny != fine.a.ny)
}

/// The coarse right-hand side `Pᵀ r` of the fine residual: each aggregate sums its free cells'
/// residuals, row by row (in each aggregate in the order of the cells' indices, as a loop over
/// the cells through [`Level::parent`] would add them).
#[inline(always)]
fn restrict(fine: &Level, coarse: &mut Level) {
    let ((cx, cy), nx, nxc) = (halved(fine, coarse), fine.a.nx, coarse.a.nx);
    for j in 0..fine.a.ny {
        let jc = if cy { j / 2 } else { j };
        // The first fine row of an aggregate row starts its sums.
        let first = !cy || j % 2 == 0;
        let cb = &mut coarse.b[jc * nxc..(jc + 1) * nxc];
        let (r, fixed) = (
            &fine.res[j * nx..(j + 1) * nx],
            &fine.a.fixed[j * nx..(j + 1) * nx],
        );
        let free = |i: usize| if fixed[i] { 0.0 } else { r[i] };
        let add = |c: &mut f64, v: f64| *c = if first { v } else { *c + v };
        if cx {
            for (ic, c) in cb.iter_mut().enumerate().take(nx / 2) {
                add(c, free(2 * ic));
                *c += free(2 * ic + 1);
            }
            if nx % 2 == 1 {
                add(&mut cb[nx / 2], free(nx - 1));
            }
        } else {
            for (i, c) in cb.iter_mut().enumerate() {
                add(c, free(i));
            }
        }
    }
}

/// The over-corrected coarse correction `x += OVER_CORRECTION P x_c` on the free cells, row by
/// row.
#[inline(always)]
fn prolong(coarse: &Level, fine: &mut Level) {
    let ((cx, cy), nx, nxc) = (halved(fine, coarse), fine.a.nx, coarse.a.nx);
    for j in 0..fine.a.ny {
        let jc = if cy { j / 2 } else { j };
        let xc = &coarse.x[jc * nxc..(jc + 1) * nxc];
        let (x, fixed) = (
            &mut fine.x[j * nx..(j + 1) * nx],
            &fine.a.fixed[j * nx..(j + 1) * nx],
        );
        let parent_of = |i: usize| if cx { i / 2 } else { i };
        for (i, (xi, &f)) in x.iter_mut().zip(fixed).enumerate() {
            let c = OVER_CORRECTION * xc[parent_of(i)];
            *xi += if f { 0.0 } else { c };
        }
    }
}

/// The Galerkin operator `Pᵀ A P` of the piecewise-constant prolongation: faces inside an
/// aggregate vanish, faces between aggregates add up, and the Dirichlet parts add up.
fn coarsen(a: &FivePoint, nxc: usize, nyc: usize, parent: &[usize]) -> FivePoint {
    let mut c = FivePoint::empty(nxc, nyc, 0.0);
    coarsen_into(a, parent, &mut c);
    c
}

/// [`coarsen`] into an operator of the coarse size, reusing its storage.
fn coarsen_into(a: &FivePoint, parent: &[usize], c: &mut FivePoint) {
    with_best!(coarsen_into_body(a, parent, c))
}

#[inline(always)]
fn coarsen_into_body(a: &FivePoint, parent: &[usize], c: &mut FivePoint) {
    let n = c.nx * c.ny;
    c.aspect = a.aspect * (a.nx as f64 / c.nx as f64) / (a.ny as f64 / c.ny as f64);
    for v in [&mut c.east, &mut c.north, &mut c.boundary] {
        v.clear();
        v.resize(n, 0.0);
    }
    c.fixed.clear();
    c.fixed.resize(n, true);
    for k in 0..a.len() {
        if a.fixed[k] {
            continue;
        }
        let pk = parent[k];
        c.fixed[pk] = false;
        c.boundary[pk] += a.boundary[k];
        let pe = parent[a.east_of(k)];
        if pe != pk {
            // The east neighbour's aggregate is pk's east neighbour (periodic).
            c.east[pk] += a.east[k];
        }
        if k + a.nx < a.len() {
            let pn = parent[k + a.nx];
            if pn != pk {
                c.north[pk] += a.north[k];
            }
        }
    }
}

/// Dense Cholesky factorisation of the coarsest level.
fn coarsest_factor(last: &Level) -> Result<nalgebra::Cholesky<f64, nalgebra::Dyn>, String> {
    let nc = last.len();
    let mut dense = DMatrix::<f64>::zeros(nc, nc);
    let a = &last.a;
    for k in 0..nc {
        dense[(k, k)] = last.diag[k];
        let e = a.east_of(k);
        if e != k {
            dense[(k, e)] -= a.east[k];
            dense[(e, k)] -= a.east[k];
        }
        if k + a.nx < nc {
            dense[(k, k + a.nx)] -= a.north[k];
            dense[(k + a.nx, k)] -= a.north[k];
        }
    }
    dense
        .cholesky()
        .ok_or_else(|| "coarsest multigrid operator is not positive definite".to_string())
}

/// When a multigrid solve stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stop {
    /// The row-scaled residual ([`scaled_residual`]) is at most this.
    Residual(f64),
    /// The estimated error of the solution (max-norm, relative to its largest value) is at
    /// most this: the last correction of the conjugate gradients times `q / (1 - q)`, `q` the
    /// observed contraction of the corrections. Unlike the residual, this does not
    /// underestimate the smooth error modes.
    Error(f64),
}

impl Stop {
    pub fn tol(self) -> f64 {
        match self {
            Stop::Residual(tol) | Stop::Error(tol) => tol,
        }
    }
}

/// Counters of one multigrid solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MgStats {
    /// Conjugate-gradient iterations (one cycle each).
    pub iterations: usize,
    /// Relaxation sweeps over all levels, in fine-grid sweeps.
    pub work_units: f64,
    /// Final relative residual, see [`scaled_residual`], and that of the start.
    pub relative_residual: f64,
    pub initial_residual: f64,
    /// Cells relaxed locally before the cycles (see `LOCAL_RELAXATION_DEPTH`).
    pub local_updates: usize,
    /// Whether the stop criterion was met (rather than `max_iter` or a breakdown).
    pub converged: bool,
}

/// Newer operators (same grid) a hierarchy serves before it is rebuilt
/// ([`Multigrid::update`]): at 8 the reference revolution's multigrid cycles stay within 1 %
/// of a rebuild for every operator, and a quarter to two fifths of the set-up time is saved.
/// (Counting the new cavitated sets among them, 4 to 32 make no difference to the
/// revolution's time.)
pub const STALE_USES: usize = 8;

/// Replaced operators whose storage a hierarchy keeps for the next ones: a set-up replaces
/// at most two (the finest level's and the newer one solved with it).
const SPARES: usize = 2;

/// The hierarchy of one operator: build it with [`Multigrid::new`], solve as often as
/// needed with [`Multigrid::solve`].
#[derive(Debug)]
pub struct Multigrid {
    levels: Vec<Level>,
    coarse: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    /// Smoothing sweeps before and after the coarse correction.
    pub sweeps: usize,
    /// Visits of each coarser level per cycle (1: V-cycle, 2: W-cycle).
    pub gamma: usize,
    work_units: f64,
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    q: Vec<f64>,
    /// Inverse diagonal of the fine operator (the residual measure).
    inv_diag: Vec<f64>,
    /// Contraction of the corrections per cycle: the mean of the last solve that measured one
    /// (the error estimate's floor, and its value for a first cycle).
    contraction: f64,
    /// The operator being solved when it is not the hierarchy's own (a newer film with the
    /// same fixed cells, the hierarchy kept as the preconditioner), with its diagonal.
    current: Option<(FivePoint, Vec<f64>)>,
    /// Newer operators solved with the hierarchy since it was built.
    stale_uses: usize,
    /// Operators newer ones replaced (at most [`SPARES`]), their storage for the next
    /// ([`Multigrid::take_spare`]).
    spares: Vec<FivePoint>,
}

impl Multigrid {
    /// The contraction per cycle that the next solve's error estimate starts from (what
    /// the earlier solves measured).
    pub fn contraction(&self) -> f64 {
        self.contraction
    }

    /// Sets the contraction the next solve's error estimate starts from (within the bounds
    /// the solves keep it in).
    pub fn set_contraction(&mut self, q: f64) {
        self.contraction = q.clamp(0.1, 0.5);
    }

    /// Builds the hierarchy of `a`.
    pub fn new(a: FivePoint) -> Result<Self, String> {
        a.check()?;
        let n = a.len();
        let mut levels = vec![Level::new(a)];
        loop {
            let fine = levels.last_mut().expect("one level");
            let Some((nxc, nyc, parent)) = aggregate(fine.a.nx, fine.a.ny) else {
                break;
            };
            let coarse = coarsen(&fine.a, nxc, nyc, &parent);
            fine.parent = parent;
            levels.push(Level::new(coarse));
        }
        let coarse = coarsest_factor(levels.last().expect("one level"))?;
        Ok(Self {
            coarse,
            sweeps: 1,
            gamma: 2,
            work_units: 0.0,
            r: vec![0.0; n],
            z: vec![0.0; n],
            d: vec![0.0; n],
            q: vec![0.0; n],
            inv_diag: levels[0].diag.iter().map(|d| 1.0 / d).collect(),
            contraction: 0.5,
            current: None,
            stale_uses: 0,
            spares: Vec::new(),
            levels,
        })
    }

    /// A new operator on the same grid, fewer than [`STALE_USES`] operators since the
    /// hierarchy was built: with the same fixed cells, the conjugate gradients solve it with
    /// the hierarchy of the older one as their preconditioner (a lagged preconditioner: still
    /// symmetric positive definite, so the iteration stays conjugate gradients, and close to
    /// the new operator where the film has changed by a step's motion or a deformation
    /// iterate); with other fixed cells (a new cavitation boundary, which most set-ups
    /// follow) the finest level takes the new operator and its line factors, and the coarser
    /// levels stay (their correction of the smooth error hardly sees a few cells more or
    /// less on the floor; the smoother has to, or the cycles slow down by a tenth). Otherwise
    /// the hierarchy is rebuilt. The set-up saved is the coarse levels' (and, with the same
    /// fixed cells, every level's line factors).
    pub fn update(&mut self, a: FivePoint) -> Result<(), String> {
        let fine = &self.levels[0].a;
        let reuse = self.stale_uses < STALE_USES
            && (fine.nx, fine.ny) == (a.nx, a.ny)
            && (fine.aspect >= 1.0) == (a.aspect >= 1.0);
        if !reuse {
            return self.rebuild(a);
        }
        a.check()?;
        if fine.fixed != a.fixed {
            // New fixed cells: the finest level takes the operator, the coarser ones stay.
            self.retire_current();
            self.stale_uses += 1;
            let old = std::mem::replace(&mut self.levels[0].a, a);
            self.retire(old);
            self.levels[0].refresh();
            set_inverse(&mut self.inv_diag, &self.levels[0].diag);
            return Ok(());
        }
        let mut diag = match self.current.take() {
            Some((old, diag)) => {
                self.retire(old);
                diag
            }
            None => Vec::with_capacity(a.len()),
        };
        a.diagonals_into(&mut diag);
        set_inverse(&mut self.inv_diag, &diag);
        self.current = Some((a, diag));
        self.stale_uses += 1;
        Ok(())
    }

    /// Storage of an operator on this grid that the hierarchy no longer needs (one that a
    /// newer operator replaced), for the next operator to be written into.
    pub fn take_spare(&mut self) -> Option<FivePoint> {
        self.spares.pop()
    }

    /// Keeps the storage of an operator no longer needed, up to [`SPARES`] of them.
    fn retire(&mut self, old: FivePoint) {
        if self.spares.len() < SPARES {
            self.spares.push(old);
        }
    }

    /// Drops the newer operator being solved; its storage becomes a spare.
    fn retire_current(&mut self) {
        if let Some((old, _)) = self.current.take() {
            self.retire(old);
        }
    }

    /// Rebuilds the hierarchy for new operator values on the same grid (a new film or a new
    /// set of fixed cells), reusing all storage: one pass over each level's faces.
    pub fn rebuild(&mut self, a: FivePoint) -> Result<(), String> {
        let same = {
            let f = &self.levels[0].a;
            (f.nx, f.ny) == (a.nx, a.ny) && (f.aspect >= 1.0) == (a.aspect >= 1.0)
        };
        if !same {
            *self = Self::new(a)?;
            return Ok(());
        }
        a.check()?;
        self.retire_current();
        self.stale_uses = 0;
        let old = std::mem::replace(&mut self.levels[0].a, a);
        self.retire(old);
        self.levels[0].refresh();
        for l in 1..self.levels.len() {
            let (fine, coarse) = self.levels.split_at_mut(l);
            let f = &fine[l - 1];
            coarsen_into(&f.a, &f.parent, &mut coarse[0].a);
            coarse[0].refresh();
        }
        self.coarse = coarsest_factor(self.levels.last().expect("one level"))?;
        set_inverse(&mut self.inv_diag, &self.levels[0].diag);
        Ok(())
    }

    /// The grids, finest first.
    pub fn grids(&self) -> Vec<(usize, usize)> {
        self.levels.iter().map(|l| (l.a.nx, l.a.ny)).collect()
    }

    /// One cycle on level `l` for the right-hand side in `levels[l].b`, from `x = 0` or from
    /// the current `x`; the coarser levels are visited `gamma` times (1: V-cycle, 2: W-cycle).
    fn cycle(&mut self, l: usize, zero_start: bool) {
        with_best!(self.cycle_body(l, zero_start))
    }

    #[inline(always)]
    fn cycle_body(&mut self, l: usize, zero_start: bool) {
        let n_fine = self.levels[0].len() as f64;
        if l + 1 == self.levels.len() {
            let lv = &mut self.levels[l];
            let sol = self
                .coarse
                .solve(&nalgebra::DVector::from_column_slice(&lv.b));
            lv.x.copy_from_slice(sol.as_slice());
            return;
        }
        let sweeps = self.sweeps;
        {
            let lv = &mut self.levels[l];
            if zero_start && sweeps == 0 {
                lv.x.iter_mut().for_each(|v| *v = 0.0);
            }
            for sweep in 0..sweeps {
                if zero_start && sweep == 0 {
                    lv.smooth_from_zero();
                } else {
                    lv.smooth(true);
                }
            }
            self.work_units += sweeps as f64 * lv.len() as f64 / n_fine;
            lv.a.residual_with(&lv.diag, &lv.x, &lv.b, &mut lv.res);
        }
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        restrict(&fine[l], &mut coarse[0]);
        let gamma = if l + 2 == self.levels.len() {
            1
        } else {
            self.gamma
        };
        for c in 0..gamma {
            self.cycle(l + 1, c == 0);
        }
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let lv = &mut fine[l];
        prolong(&coarse[0], lv);
        for _ in 0..sweeps {
            lv.smooth(false);
        }
        self.work_units += sweeps as f64 * lv.len() as f64 / n_fine;
    }

    /// Solves `A x = b` from the guess in `x` by conjugate gradients preconditioned with
    /// cycles, until `stop` (or `max_iter` cycles; `MgStats::converged` says which).
    ///
    /// Long on purpose: the conjugate-gradient recurrence and the two stops (residual, and
    /// the error estimate from the contraction of the corrections) read the same running
    /// quantities, and are easiest to check against each other in one place.
    pub fn solve(&mut self, b: &[f64], x: &mut [f64], stop: Stop, max_iter: usize) -> MgStats {
        with_best!(self.solve_body(b, x, stop, max_iter))
    }

    #[inline(always)]
    fn solve_body(&mut self, b: &[f64], x: &mut [f64], stop: Stop, max_iter: usize) -> MgStats {
        let (tol, error_based) = match stop {
            Stop::Residual(tol) => (tol, false),
            Stop::Error(tol) => (tol, true),
        };
        let n = b.len();
        self.work_units = 0.0;
        let (mut r, mut z, mut d, mut q) = (
            std::mem::take(&mut self.r),
            std::mem::take(&mut self.z),
            std::mem::take(&mut self.d),
            std::mem::take(&mut self.q),
        );
        let inv_diag = std::mem::take(&mut self.inv_diag);
        self.fine_residual(x, b, &mut r);
        let rel_of = |r: &[f64], x: &[f64]| scaled_residual_inv(&inv_diag, b, r, x);
        let b_scale = b
            .iter()
            .zip(&inv_diag)
            .fold(f64::MIN_POSITIVE, |m, (b, d)| m.max((b * d).abs()));
        let mut stats = MgStats::default();
        let mut rel = rel_of(&r, x);
        stats.initial_residual = rel;
        // With the error-based stop, the residual alone ends a solve only below the bound of
        // the slowest mode: the error is at most about `2 (n_axial / pi)^2` times it.
        let residual_tol = if error_based {
            let ny = self.levels[0].a.ny as f64;
            tol * 0.5 * (std::f64::consts::PI / ny).powi(2)
        } else {
            tol
        };
        if rel > residual_tol {
            // A warm start is wrong mostly in a few cells (where the film or the cavitated
            // set changed): relax those locally before the cycles, down to
            // LOCAL_RELAXATION_DEPTH of the largest correction or to the tolerance.
            let x_scale = x.iter().fold(b_scale, |m, v| m.max(v.abs()));
            let threshold = (LOCAL_RELAXATION_DEPTH * rel).max(0.5 * residual_tol) * x_scale;
            stats.local_updates = self.local_relax(x, &mut r, &inv_diag, threshold, n / 10);
            self.work_units += stats.local_updates as f64 / n as f64;
            rel = rel_of(&r, x);
        }
        if rel > residual_tol {
            self.precondition(&mut r, &mut z);
            d.copy_from_slice(&z);
            let mut rz = dot(&r, &z);
            let mut last_step = f64::NAN;
            let (mut q_sum, mut q_count) = (0.0, 0);
            while stats.iterations < max_iter {
                stats.iterations += 1;
                self.fine_apply(&d, &mut q);
                let dq = dot(&d, &q);
                if dq <= 0.0 || !dq.is_finite() {
                    break;
                }
                let alpha = rz / dq;
                let [worst, x_max, step] = cg_update(alpha, x, &mut r, &d, &q, &inv_diag);
                rel = worst / x_max.max(b_scale);
                if rel <= residual_tol {
                    stats.converged = true;
                    break;
                }
                if error_based {
                    // The error left is the sum of the corrections still to come: with the
                    // observed contraction q of the corrections, step q / (1 - q); q is at
                    // least the previous solve's mean, which also stands in for the first.
                    let q = if last_step.is_nan() {
                        self.contraction
                    } else {
                        let q = (step / last_step).clamp(0.0, 1.0);
                        (q_sum, q_count) = (q_sum + q, q_count + 1);
                        q.max(self.contraction)
                    };
                    last_step = step;
                    if q < 0.9 && step * q / (1.0 - q) <= tol * x_max.max(b_scale) {
                        stats.converged = true;
                        break;
                    }
                }
                self.precondition(&mut r, &mut z);
                let rz_new = dot(&r, &z);
                let beta = rz_new / rz;
                rz = rz_new;
                for k in 0..n {
                    d[k] = z[k] + beta * d[k];
                }
            }
            if q_count > 0 {
                self.contraction = (q_sum / q_count as f64).clamp(0.1, 0.5);
            }
            // The recursively updated residual drifts from the true one by round-off; report
            // the true one.
            self.fine_residual(x, b, &mut r);
            rel = rel_of(&r, x);
            // Round-off may leave the true residual a little above the recursive one.
            if !error_based {
                stats.converged = rel <= tol;
            }
        } else {
            stats.converged = true;
        }
        stats.relative_residual = rel;
        stats.work_units = self.work_units;
        (self.r, self.z, self.d, self.q) = (r, z, d, q);
        self.inv_diag = inv_diag;
        stats
    }

    /// The operator being solved and its diagonal.
    #[inline(always)]
    fn operator(&self) -> (&FivePoint, &[f64]) {
        match &self.current {
            Some((a, diag)) => (a, diag),
            None => (&self.levels[0].a, &self.levels[0].diag),
        }
    }

    #[inline(always)]
    fn fine_apply(&self, x: &[f64], y: &mut [f64]) {
        let (a, diag) = self.operator();
        a.apply_with(diag, x, y);
    }

    #[inline(always)]
    fn fine_residual(&self, x: &[f64], b: &[f64], r: &mut [f64]) {
        let (a, diag) = self.operator();
        a.residual_with(diag, x, b, r);
    }

    /// Adaptive relaxation (the fine-grid part of Rüde's fully adaptive multigrid): point
    /// Gauss–Seidel on the cells whose correction `r_k / a_kk` exceeds `threshold`, each
    /// update queuing the neighbours whose correction grows past it, until none is left or
    /// `budget` updates are done. `r` is kept equal to `b - A x`. Returns the updates made
    /// (each a fraction `1/n` of a work unit).
    #[inline(always)]
    fn local_relax(
        &self,
        x: &mut [f64],
        r: &mut [f64],
        inv_diag: &[f64],
        threshold: f64,
        budget: usize,
    ) -> usize {
        let a = self.operator().0;
        let n = a.len();
        let mut queued = vec![false; n];
        let mut queue = std::collections::VecDeque::new();
        for k in 0..n {
            if !a.fixed[k] && (r[k] * inv_diag[k]).abs() > threshold {
                queued[k] = true;
                queue.push_back(k);
            }
        }
        let mut updates = 0;
        while let Some(k) = queue.pop_front() {
            queued[k] = false;
            let e = r[k] * inv_diag[k];
            if e.abs() <= threshold {
                continue;
            }
            if updates == budget {
                break;
            }
            updates += 1;
            x[k] += e;
            r[k] = 0.0;
            let west = a.west(k);
            let mut faces = [
                (a.east_of(k), a.east[k]),
                (west, a.east[west]),
                (k, 0.0),
                (k, 0.0),
            ];
            if k + a.nx < n {
                faces[2] = (k + a.nx, a.north[k]);
            }
            if k >= a.nx {
                faces[3] = (k - a.nx, a.north[k - a.nx]);
            }
            for (nb, c) in faces {
                if c == 0.0 || a.fixed[nb] {
                    continue;
                }
                r[nb] += c * e;
                if !queued[nb] && (r[nb] * inv_diag[nb]).abs() > threshold {
                    queued[nb] = true;
                    queue.push_back(nb);
                }
            }
        }
        updates
    }

    /// Cycles of **monotone multigrid** for the obstacle problem `x >= floor`,
    /// `A x - b >= 0`, `(x - floor) (A x - b) = 0` (the cavitation floor as a complementarity
    /// problem; the hierarchy must be that of the full operator, no fixed cells). Each level
    /// relaxes its correction by projected line Gauss–Seidel and hands the coarser level the
    /// residual and a bound of the coarse correction that keeps every fine value feasible:
    /// with the piecewise-constant prolongation of the aggregates that bound is exact, the
    /// largest of its cells' room `lower - x` (Kornhuber's monotone multigrid, Mandel's coarse
    /// obstacles). No Krylov acceleration (a projection breaks it): these cycles find the free
    /// boundary, the active-set method with accelerated cycles then converges on it. Returns
    /// the work units spent.
    pub fn projected_cycles(&mut self, b: &[f64], floor: f64, x: &mut [f64], cycles: usize) -> f64 {
        self.work_units = 0.0;
        for lv in &mut self.levels {
            lv.lower.resize(lv.len(), 0.0);
        }
        for xk in x.iter_mut() {
            *xk = xk.max(floor);
        }
        let mut r = std::mem::take(&mut self.r);
        for _ in 0..cycles {
            self.fine_residual(x, b, &mut r);
            let fine = &mut self.levels[0];
            fine.b.copy_from_slice(&r);
            for (lower, xk) in fine.lower.iter_mut().zip(x.iter()) {
                *lower = floor - xk;
            }
            self.projected_cycle(0);
            for (xk, e) in x.iter_mut().zip(&self.levels[0].x) {
                *xk = (*xk + e).max(floor);
            }
        }
        self.r = r;
        self.work_units
    }

    /// One projected cycle on level `l` for the correction with right-hand side
    /// `levels[l].b` and bound `levels[l].lower`, from zero.
    fn projected_cycle(&mut self, l: usize) {
        let n_fine = self.levels[0].len() as f64;
        // The coarsest level (a few dozen cells) is relaxed to convergence instead.
        let last = l + 1 == self.levels.len();
        let sweeps = if last { 20 } else { self.sweeps };
        {
            let lv = &mut self.levels[l];
            lv.x.iter_mut().for_each(|v| *v = 0.0);
            for _ in 0..sweeps {
                lv.smooth_projected(true);
            }
            self.work_units += sweeps as f64 * lv.len() as f64 / n_fine;
            if last {
                return;
            }
            lv.a.residual_with(&lv.diag, &lv.x, &lv.b, &mut lv.res);
        }
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (lv, cv) = (&mut fine[l], &mut coarse[0]);
        cv.b.iter_mut().for_each(|v| *v = 0.0);
        cv.lower.iter_mut().for_each(|v| *v = f64::NEG_INFINITY);
        for k in 0..lv.len() {
            if !lv.a.fixed[k] {
                let c = lv.parent[k];
                cv.b[c] += lv.res[k];
                cv.lower[c] = cv.lower[c].max(lv.lower[k] - lv.x[k]);
            }
        }
        self.projected_cycle(l + 1);
        // Over-corrected as in the linear cycles, then cut off at the bound (the
        // correction itself keeps every value feasible only without the over-correction).
        let (fine, coarse) = self.levels.split_at_mut(l + 1);
        let (lv, cv) = (&mut fine[l], &coarse[0]);
        for k in 0..lv.len() {
            if !lv.a.fixed[k] {
                lv.x[k] = (lv.x[k] + OVER_CORRECTION * cv.x[lv.parent[k]]).max(lv.lower[k]);
            }
        }
        for _ in 0..sweeps {
            lv.smooth_projected(false);
        }
        self.work_units += sweeps as f64 * lv.len() as f64 / n_fine;
    }

    /// Applies the cycle as preconditioner: `z ≈ A⁻¹ r`. The finest level reads `r` and
    /// writes `z` in place: both are swapped in for its own vectors (a cycle from zero reads
    /// nothing of `x`, and on the finest level never writes `b`).
    #[inline(always)]
    fn precondition(&mut self, r: &mut Vec<f64>, z: &mut Vec<f64>) {
        let fine = &mut self.levels[0];
        std::mem::swap(&mut fine.b, r);
        std::mem::swap(&mut fine.x, z);
        self.cycle(0, true);
        let fine = &mut self.levels[0];
        std::mem::swap(&mut fine.b, r);
        std::mem::swap(&mut fine.x, z);
    }
}

/// `inv = 1 / diag` elementwise, reusing `inv`'s storage.
fn set_inverse(inv: &mut Vec<f64>, diag: &[f64]) {
    inv.clear();
    inv.extend(diag.iter().map(|d| 1.0 / d));
}

/// The conjugate-gradient update `x += alpha d`, `r -= alpha q`, returning the largest
/// scaled residual `|r_k / a_kk|`, the largest `|x_k|` and the largest step `|alpha d_k|`.
/// The maxima run in four lanes: a single running maximum waits on each comparison.
#[inline(always)]
fn cg_update(
    alpha: f64,
    x: &mut [f64],
    r: &mut [f64],
    d: &[f64],
    q: &[f64],
    inv_diag: &[f64],
) -> [f64; 3] {
    let mut acc = [[0.0f64; 4]; 3];
    let chunks = x
        .chunks_mut(4)
        .zip(r.chunks_mut(4))
        .zip(d.chunks(4).zip(q.chunks(4)).zip(inv_diag.chunks(4)));
    for ((xc, rc), ((dc, qc), ic)) in chunks {
        for l in 0..xc.len() {
            let dx = alpha * dc[l];
            xc[l] += dx;
            rc[l] -= alpha * qc[l];
            acc[0][l] = larger(acc[0][l], (rc[l] * ic[l]).abs());
            acc[1][l] = larger(acc[1][l], xc[l].abs());
            acc[2][l] = larger(acc[2][l], dx.abs());
        }
    }
    acc.map(lanes_max)
}

/// The larger of two non-negative numbers. Like `f64::max` it passes over a NaN in `b` (the
/// model checks the pressure for NaN after each solve), but without its NaN handling.
#[inline(always)]
fn larger(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// The relative residual used throughout: `max_k |r_k / a_kk| / max_k max(|x_k|, |b_k / a_kk|)`,
/// the largest correction a Jacobi step would make relative to the largest value. Scaling
/// each row by its diagonal matters here: the film conductance `h³` spans eight orders of
/// magnitude, and an unscaled residual would hide large pressure errors in the contact
/// cells, whose rows are tiny.
pub fn scaled_residual(diag: &[f64], b: &[f64], r: &[f64], x: &[f64]) -> f64 {
    let inv: Vec<f64> = diag.iter().map(|d| 1.0 / d).collect();
    scaled_residual_inv(&inv, b, r, x)
}

#[inline(always)]
fn scaled_residual_inv(inv_diag: &[f64], b: &[f64], r: &[f64], x: &[f64]) -> f64 {
    // Four lanes over exact chunks, as in `cg_update`; the tail in the first lane.
    let lane = |worst: &mut f64, scale: &mut f64, k: usize| {
        *worst = larger(*worst, (r[k] * inv_diag[k]).abs());
        *scale = larger(larger(*scale, x[k].abs()), (b[k] * inv_diag[k]).abs());
    };
    let (mut worst, mut scale) = ([0.0f64; 4], [f64::MIN_POSITIVE; 4]);
    let n = inv_diag.len();
    let whole = n - n % 4;
    for k in (0..whole).step_by(4) {
        for l in 0..4 {
            lane(&mut worst[l], &mut scale[l], k + l);
        }
    }
    for k in whole..n {
        lane(&mut worst[0], &mut scale[0], k);
    }
    lanes_max(worst) / lanes_max(scale)
}

#[inline(always)]
fn lanes_max(a: [f64; 4]) -> f64 {
    larger(larger(a[0], a[1]), larger(a[2], a[3]))
}

#[cfg(test)]
mod tests;
