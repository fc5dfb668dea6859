//! Symmetric banded matrices and their LDL^T factorisation.
//!
//! The beam block of every operator in this crate is banded: half-bandwidth 2
//! for the five-point finite-difference stencil, 3 for Hermite cubic elements
//! (two unknowns per node), 0 for the lumped finite-difference mass. A
//! factorisation costs O(N p^2) and each solve O(N p).

use crate::error::{FmError, FmResult, Num};

/// A symmetric matrix of half-bandwidth `p`, stored by rows of its upper band:
/// `a[j * (p + 1) + k] = A[j][j + k]` for `k = 0..=p` (zero past the end).
#[derive(Debug, Clone, PartialEq)]
pub struct SymBand {
    n: usize,
    p: usize,
    a: Vec<f64>,
}

impl SymBand {
    pub fn zeros(n: usize, p: usize) -> Self {
        SymBand {
            n,
            p,
            a: vec![0.0; n * (p + 1)],
        }
    }

    pub fn n(&self) -> usize {
        self.n
    }

    /// Half-bandwidth.
    pub fn p(&self) -> usize {
        self.p
    }

    /// `A[i][j]` (zero outside the band).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (a, b) = if i <= j { (i, j) } else { (j, i) };
        if b - a > self.p || b >= self.n {
            return 0.0;
        }
        self.a[a * (self.p + 1) + (b - a)]
    }

    /// Adds `v` to `A[i][j]` (and so to `A[j][i]`); |i - j| must be at most p.
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (a, b) = if i <= j { (i, j) } else { (j, i) };
        debug_assert!(b - a <= self.p && b < self.n, "entry outside the band");
        if b - a <= self.p && b < self.n {
            self.a[a * (self.p + 1) + (b - a)] += v;
        }
    }

    /// self += s * other (same size and a bandwidth no larger).
    pub fn add_scaled(&mut self, s: f64, other: &SymBand) {
        debug_assert!(other.n == self.n && other.p <= self.p);
        for j in 0..self.n {
            for k in 0..=other.p {
                self.a[j * (self.p + 1) + k] += s * other.a[j * (other.p + 1) + k];
            }
        }
    }

    /// Copy with half-bandwidth `p` (at least the current one).
    pub fn widened(&self, p: usize) -> SymBand {
        let mut w = SymBand::zeros(self.n, p.max(self.p));
        w.add_scaled(1.0, self);
        w
    }

    /// y = A x.
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        debug_assert!(x.len() == self.n && y.len() == self.n);
        // The hot bandwidths get loops whose length is a constant.
        match self.p {
            0 => self.mul_p::<0>(x, y),
            2 => self.mul_p::<2>(x, y),
            3 => self.mul_p::<3>(x, y),
            _ => self.mul_range(0..self.n, x, y),
        }
    }

    /// Gather form: each y_j is summed in registers and stored once (a
    /// scatter would chain every row through stores and reloads of y).
    fn mul_p<const P: usize>(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n;
        if n < 2 * P + 1 {
            return self.mul_range(0..n, x, y);
        }
        let w = P + 1;
        self.mul_range(0..P, x, y);
        for j in P..n - P {
            // Upper part of row j: A[j][j..=j+P]; lower part: A[j-k][j], k = 1..P.
            let row = &self.a[j * w..j * w + w];
            let xs = &x[j..j + w];
            let mut s = 0.0;
            for k in 0..=P {
                s += row[k] * xs[k];
            }
            let above = &self.a[(j - P) * w..j * w];
            let xl = &x[j - P..j];
            for k in 1..=P {
                s += above[(P - k) * w + k] * xl[P - k];
            }
            y[j] = s;
        }
        self.mul_range(n - P..n, x, y);
    }

    /// y_j = (A x)_j for the rows in `rows`, any bandwidth.
    fn mul_range(&self, rows: std::ops::Range<usize>, x: &[f64], y: &mut [f64]) {
        let (n, p) = (self.n, self.p);
        let w = p + 1;
        for j in rows {
            let mut s = 0.0;
            for k in 0..=p.min(n - 1 - j) {
                s += self.a[j * w + k] * x[j + k];
            }
            for k in 1..=p.min(j) {
                s += self.a[(j - k) * w + k] * x[j - k];
            }
            y[j] = s;
        }
    }

    /// x^T A x.
    pub fn quad(&self, x: &[f64]) -> f64 {
        match self.p {
            0 => self.quad_p::<0>(x),
            2 => self.quad_p::<2>(x),
            3 => self.quad_p::<3>(x),
            _ => self.quad_rows(0, x),
        }
    }

    /// x^T A x with the rows whose band is whole done in a loop of constant
    /// length (the hot bandwidths), the last P rows by [`Self::quad_rows`].
    fn quad_p<const P: usize>(&self, x: &[f64]) -> f64 {
        let n = self.n;
        if n <= P {
            return self.quad_rows(0, x);
        }
        let w = P + 1;
        let mut s = 0.0;
        // Rows 0..n-P pair with the windows x[j..=j+P].
        for (row, xs) in self.a.chunks_exact(w).zip(x[..n].windows(w)) {
            let mut off = 0.0;
            for k in 1..=P {
                off += row[k] * xs[k];
            }
            s += xs[0] * (row[0] * xs[0] + 2.0 * off);
        }
        s + self.quad_rows(n - P, x)
    }

    /// The part of x^T A x from the upper band of rows `from..n`.
    fn quad_rows(&self, from: usize, x: &[f64]) -> f64 {
        let (n, p) = (self.n, self.p);
        let mut s = 0.0;
        for j in from..n {
            let row = &self.a[j * (p + 1)..(j + 1) * (p + 1)];
            let mut off = 0.0;
            for k in 1..=p.min(n - 1 - j) {
                off += row[k] * x[j + k];
            }
            s += x[j] * (row[0] * x[j] + 2.0 * off);
        }
        s
    }

    /// Dense copy (tests and eigenvalue problems only).
    pub fn to_dense(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(self.n, self.n, |i, j| self.get(i, j))
    }

    /// LDL^T factorisation without pivoting. The matrices factored here are
    /// symmetric positive definite, for which this is backward stable; a
    /// non-positive pivot is reported instead of producing garbage.
    pub fn factor(&self) -> FmResult<LdlBand> {
        let (n, p) = (self.n, self.p);
        // l[m * p + (i - m - 1)] = L[i][m] for 1 <= i - m <= p (column storage).
        let mut l = vec![0.0; n * p];
        let mut d = vec![0.0; n];
        let lij = |l: &[f64], i: usize, m: usize| l[m * p + (i - m - 1)];
        for j in 0..n {
            let lo = j.saturating_sub(p);
            let mut dj = self.get(j, j);
            for m in lo..j {
                let v = lij(&l, j, m);
                dj -= v * v * d[m];
            }
            if dj.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || !dj.is_finite() {
                return Err(FmError::invalid(
                    "system matrix",
                    Num(dj),
                    format!("pivot {j} of the banded LDL^T factorisation is not positive"),
                ));
            }
            d[j] = dj;
            for i in j + 1..(j + p + 1).min(n) {
                let mut s = self.get(i, j);
                for m in i.saturating_sub(p)..j {
                    s -= lij(&l, i, m) * lij(&l, j, m) * d[m];
                }
                l[j * p + (i - j - 1)] = s / dj;
            }
        }
        let mut lr = vec![0.0; n * p];
        for i in 0..n {
            for k in 1..=p.min(i) {
                lr[i * p + (k - 1)] = lij(&l, i, i - k);
            }
        }
        Ok(LdlBand {
            p,
            dinv: d.iter().map(|d| 1.0 / d).collect(),
            l,
            lr,
        })
    }
}

/// Whether the symmetric matrix of size `n` and half-bandwidth `p` with
/// entries `entry(i, j)` (i <= j, j - i <= p) is positive definite: all pivots
/// of its LDL^T positive (Sylvester's law of inertia). The factor is computed
/// row by row and only its last p rows are kept, O(p^2) memory. With `b`, also
/// returns b^T A^{-1} b = sum_i (L^{-1} b)_i^2 / d_i (the term the last pivot of
/// A bordered by b subtracts); without, `Some(0.0)`. `None`: not positive
/// definite (a pivot <= 0 or not finite).
pub fn positive_definite_quad(
    n: usize,
    p: usize,
    entry: impl Fn(usize, usize) -> f64,
    b: Option<&[f64]>,
) -> Option<f64> {
    banded_ldl_scan(n, p, entry, b, true).map(|(_, q)| q)
}

/// The inertia count of a symmetric banded matrix (as in
/// [`positive_definite_quad`]): the number of negative pivots of its LDL^T
/// without pivoting, which by Sylvester's law is its number of negative
/// eigenvalues, and b^T A^{-1} b. `None` if a pivot is 0 or not finite.
pub fn negative_pivots_quad(
    n: usize,
    p: usize,
    entry: impl Fn(usize, usize) -> f64,
    b: Option<&[f64]>,
) -> Option<(usize, f64)> {
    banded_ldl_scan(n, p, entry, b, false)
}

fn banded_ldl_scan(
    n: usize,
    p: usize,
    entry: impl Fn(usize, usize) -> f64,
    b: Option<&[f64]>,
    positive: bool,
) -> Option<(usize, f64)> {
    let w = p + 1;
    // Row i of L in slot i % w: l[(i % w) * p + (i - k - 1)] = L[i][k].
    let mut l = vec![0.0; w * p];
    let mut d = vec![0.0; w];
    let mut y = vec![0.0; w];
    let mut acc = 0.0;
    let mut negative = 0;
    for i in 0..n {
        let ri = i % w;
        let lo = i.saturating_sub(p);
        for m in lo..i {
            let rm = m % w;
            let mut s = entry(m, i);
            for k in lo..m {
                s -= l[ri * p + (i - k - 1)] * l[rm * p + (m - k - 1)] * d[k % w];
            }
            l[ri * p + (i - m - 1)] = s / d[rm];
        }
        let mut di = entry(i, i);
        for m in lo..i {
            let v = l[ri * p + (i - m - 1)];
            di -= v * v * d[m % w];
        }
        if di == 0.0 || !di.is_finite() || (positive && di < 0.0) {
            return None;
        }
        if di < 0.0 {
            negative += 1;
        }
        d[ri] = di;
        if let Some(b) = b {
            let mut yi = b[i];
            for m in lo..i {
                yi -= l[ri * p + (i - m - 1)] * y[m % w];
            }
            y[ri] = yi;
            acc += yi * yi / di;
        }
    }
    acc.is_finite().then_some((negative, acc))
}

/// Factors of a [`SymBand`]: A = L D L^T, L unit lower triangular.
#[derive(Debug, Clone, PartialEq)]
pub struct LdlBand {
    p: usize,
    dinv: Vec<f64>,
    /// L by columns, `l[m * p + (i - m - 1)] = L[i][m]` (back substitution).
    l: Vec<f64>,
    /// L by rows, `lr[i * p + (k - 1)] = L[i][i - k]` (forward substitution).
    lr: Vec<f64>,
}

impl LdlBand {
    /// Solves A x = b in place (b is overwritten by x).
    pub fn solve_in_place(&self, b: &mut [f64]) {
        debug_assert_eq!(b.len(), self.dinv.len());
        match self.p {
            0 => self.scale(b),
            2 => self.solve_2(b),
            3 => self.solve_3(b),
            _ => self.solve_any(b),
        }
    }

    /// b^T A^{-1} b, as the sum of (L^{-1} b)_i^2 / d_i: every term is
    /// non-negative, so it has no cancellation (this is what the last pivot of
    /// the factorisation of A bordered by b subtracts).
    pub fn inv_quad(&self, b: &[f64]) -> f64 {
        debug_assert_eq!(b.len(), self.dinv.len());
        let mut y = b.to_vec();
        self.forward_rows(0..y.len(), &mut y);
        y.iter().zip(&self.dinv).map(|(y, d)| y * y * d).sum()
    }

    /// b <- D^{-1} b.
    fn scale(&self, b: &mut [f64]) {
        for (x, di) in b.iter_mut().zip(&self.dinv) {
            *x *= di;
        }
    }

    /// P = 2 (the finite-difference stencil), written out: both substitutions
    /// gather (y_i = b_i - sum_k L[i][i-k] y_{i-k}) with the previous values
    /// in scalars, oldest term first, so that only one multiply-add per row is
    /// on the row-to-row critical path. Re-reading them from `b` right after
    /// storing them was measured three times slower.
    fn solve_2(&self, b: &mut [f64]) {
        let n = self.dinv.len();
        if n < 5 {
            return self.solve_any(b);
        }
        self.forward_rows(0..2, b);
        let (mut y2, mut y1) = (b[0], b[1]);
        for (bi, row) in b[2..].iter_mut().zip(self.lr[4..].chunks_exact(2)) {
            let y = *bi - row[1] * y2 - row[0] * y1;
            *bi = y;
            (y2, y1) = (y1, y);
        }
        self.scale(b);
        let full = n - 2;
        self.backward_rows(full..n, b);
        let (mut x2, mut x1) = (b[full + 1], b[full]);
        for (bj, col) in b[..full]
            .iter_mut()
            .zip(self.l[..2 * full].chunks_exact(2))
            .rev()
        {
            let x = *bj - col[1] * x2 - col[0] * x1;
            *bj = x;
            (x2, x1) = (x1, x);
        }
    }

    /// P = 3 (Hermite elements), written out as [`Self::solve_2`].
    fn solve_3(&self, b: &mut [f64]) {
        let n = self.dinv.len();
        if n < 7 {
            return self.solve_any(b);
        }
        self.forward_rows(0..3, b);
        let (mut y3, mut y2, mut y1) = (b[0], b[1], b[2]);
        for (bi, row) in b[3..].iter_mut().zip(self.lr[9..].chunks_exact(3)) {
            let y = *bi - row[2] * y3 - row[1] * y2 - row[0] * y1;
            *bi = y;
            (y3, y2, y1) = (y2, y1, y);
        }
        self.scale(b);
        let full = n - 3;
        self.backward_rows(full..n, b);
        let (mut x3, mut x2, mut x1) = (b[full + 2], b[full + 1], b[full]);
        for (bj, col) in b[..full]
            .iter_mut()
            .zip(self.l[..3 * full].chunks_exact(3))
            .rev()
        {
            let x = *bj - col[2] * x3 - col[1] * x2 - col[0] * x1;
            *bj = x;
            (x3, x2, x1) = (x2, x1, x);
        }
    }

    /// Any bandwidth.
    fn solve_any(&self, b: &mut [f64]) {
        self.forward_rows(0..self.dinv.len(), b);
        self.scale(b);
        self.backward_rows(0..self.dinv.len(), b);
    }

    /// Forward substitution over the rows in `rows` (all earlier rows done).
    fn forward_rows(&self, rows: std::ops::Range<usize>, b: &mut [f64]) {
        let p = self.p;
        for i in rows {
            let mut s = b[i];
            for k in 1..=p.min(i) {
                s -= self.lr[i * p + (k - 1)] * b[i - k];
            }
            b[i] = s;
        }
    }

    /// Back substitution over the rows in `rows`, last first (all later rows done).
    fn backward_rows(&self, rows: std::ops::Range<usize>, b: &mut [f64]) {
        let (n, p) = (self.dinv.len(), self.p);
        for j in rows.rev() {
            let mut s = b[j];
            for k in 1..=p.min(n - 1 - j) {
                s -= self.l[j * p + (k - 1)] * b[j + k];
            }
            b[j] = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(n: usize, p: usize) -> SymBand {
        // A diagonally dominant SPD matrix with irregular entries.
        let mut a = SymBand::zeros(n, p);
        for j in 0..n {
            let x = j as f64;
            a.add(j, j, 4.0 * p as f64 + 3.0 + (x * 0.7).sin());
            for k in 1..=p {
                if j + k < n {
                    a.add(
                        j,
                        j + k,
                        (-1.0f64).powi(k as i32) * (1.0 + 0.3 * (x * 1.3 + k as f64).cos()),
                    );
                }
            }
        }
        a
    }

    #[test]
    fn solve_matches_dense_lu() {
        for p in 0..=4 {
            for n in [1, 2, 3, 5, 17, 64] {
                let a = sample(n, p);
                let b: Vec<f64> = (0..n).map(|j| (j as f64 * 0.37).cos()).collect();
                let mut x = b.clone();
                a.factor().unwrap().solve_in_place(&mut x);
                let xd = a
                    .to_dense()
                    .lu()
                    .solve(&nalgebra::DVector::from_vec(b.clone()))
                    .unwrap();
                for j in 0..n {
                    assert!(
                        (x[j] - xd[j]).abs() < 1e-13 * (1.0 + xd[j].abs()),
                        "p={p} n={n} j={j}"
                    );
                }
            }
        }
    }

    #[test]
    fn mul_and_quad_match_dense() {
        for p in 0..=3 {
            let n = 9;
            let a = sample(n, p);
            let x: Vec<f64> = (0..n).map(|j| 1.0 + j as f64 * 0.1).collect();
            let mut y = vec![0.0; n];
            a.mul(&x, &mut y);
            let yd = a.to_dense() * nalgebra::DVector::from_vec(x.clone());
            for j in 0..n {
                assert!((y[j] - yd[j]).abs() < 1e-13, "p={p}");
            }
            let q: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
            assert!((a.quad(&x) - q).abs() < 1e-12 * q.abs());
        }
    }

    #[test]
    fn widened_and_add_scaled_keep_the_entries() {
        let a = sample(7, 1);
        let mut w = a.widened(3);
        assert_eq!(w.p(), 3);
        assert_eq!(w.to_dense(), a.to_dense());
        w.add_scaled(2.0, &a);
        assert_eq!(w.to_dense(), a.to_dense() * 3.0);
    }

    #[test]
    fn positive_definite_quad_matches_the_factorisation() {
        for p in 0..=4 {
            for n in [1, 2, 5, 17] {
                let a = sample(n, p);
                let b: Vec<f64> = (0..n).map(|j| (j as f64 * 0.37).cos()).collect();
                let mut x = b.clone();
                let f = a.factor().unwrap();
                f.solve_in_place(&mut x);
                let exact: f64 = b.iter().zip(&x).map(|(a, b)| a * b).sum();
                let q = positive_definite_quad(n, p, |i, j| a.get(i, j), Some(&b)).unwrap();
                assert!((q - exact).abs() < 1e-13 * exact.abs(), "p={p} n={n}");
                assert!((f.inv_quad(&b) - exact).abs() < 1e-13 * exact.abs());
                // Shifted past its smallest eigenvalue it is indefinite.
                let shift = a.get(0, 0) + 10.0 * (p as f64 + 1.0);
                let e = |i: usize, j: usize| a.get(i, j) - if i == j { shift } else { 0.0 };
                assert_eq!(positive_definite_quad(n, p, e, None), None);
                // The inertia at shifts between the eigenvalues: the number
                // of eigenvalues below the shift.
                let mut ev: Vec<f64> = a
                    .to_dense()
                    .symmetric_eigenvalues()
                    .iter()
                    .copied()
                    .collect();
                ev.sort_by(f64::total_cmp);
                ev.push(ev[ev.len() - 1] + 1.0);
                for i in 0..n {
                    let mid = 0.5 * (ev[i] + ev[i + 1]);
                    let e = |r: usize, c: usize| a.get(r, c) - if r == c { mid } else { 0.0 };
                    let (neg, _) = negative_pivots_quad(n, p, e, None).unwrap();
                    assert_eq!(neg, i + 1, "p={p} n={n} shift {mid}");
                }
            }
        }
    }

    #[test]
    fn non_positive_pivot_is_an_error() {
        let mut a = SymBand::zeros(3, 2);
        a.add(0, 0, 1.0);
        a.add(1, 1, -1.0);
        a.add(2, 2, 1.0);
        assert!(a.factor().is_err());
    }
}
