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

    /// A[i][j] (zero outside the band).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (a, b) = if i <= j { (i, j) } else { (j, i) };
        if b - a > self.p || b >= self.n {
            return 0.0;
        }
        self.a[a * (self.p + 1) + (b - a)]
    }

    /// Adds `v` to A[i][j] (and so to A[j][i]); |i - j| must be at most p.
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
            _ => self.mul_any(x, y),
        }
    }

    fn mul_p<const P: usize>(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n;
        let full = n.saturating_sub(P);
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..full {
            // Fixed-length windows: the compiler drops the bounds checks.
            let row = &self.a[j * (P + 1)..j * (P + 1) + P + 1];
            let xs = &x[j..j + P + 1];
            let ys = &mut y[j..j + P + 1];
            let mut s = row[0] * xs[0];
            for k in 1..=P {
                s += row[k] * xs[k];
                ys[k] += row[k] * xs[0];
            }
            ys[0] += s;
        }
        self.mul_rows(full, x, y);
    }

    fn mul_any(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        self.mul_rows(0, x, y);
    }

    /// Adds the contributions of rows `from..n` of the upper band to y = A x.
    fn mul_rows(&self, from: usize, x: &[f64], y: &mut [f64]) {
        let (n, p) = (self.n, self.p);
        for j in from..n {
            let row = &self.a[j * (p + 1)..(j + 1) * (p + 1)];
            let mut s = row[0] * x[j];
            for k in 1..=p.min(n - 1 - j) {
                s += row[k] * x[j + k];
                y[j + k] += row[k] * x[j];
            }
            y[j] += s;
        }
    }

    /// x^T A x.
    pub fn quad(&self, x: &[f64]) -> f64 {
        let (n, p) = (self.n, self.p);
        let mut s = 0.0;
        for j in 0..n {
            let row = &self.a[j * (p + 1)..(j + 1) * (p + 1)];
            let mut r = 0.5 * row[0] * x[j];
            for k in 1..=p.min(n - 1 - j) {
                r += row[k] * x[j + k];
            }
            s += 2.0 * r * x[j];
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
        Ok(LdlBand {
            p,
            dinv: d.iter().map(|d| 1.0 / d).collect(),
            l,
        })
    }
}

/// Factors of a [`SymBand`]: A = L D L^T, L unit lower triangular.
#[derive(Debug, Clone, PartialEq)]
pub struct LdlBand {
    p: usize,
    dinv: Vec<f64>,
    l: Vec<f64>,
}

impl LdlBand {
    /// Solves A x = b in place (b is overwritten by x).
    pub fn solve_in_place(&self, b: &mut [f64]) {
        debug_assert_eq!(b.len(), self.dinv.len());
        match self.p {
            0 => self.solve_p::<0>(b),
            2 => self.solve_p::<2>(b),
            3 => self.solve_p::<3>(b),
            _ => self.solve_p_any(b),
        }
    }

    /// The solve with a constant bandwidth P for the columns that have all P
    /// sub-diagonal entries; the last P columns go through the general loop.
    fn solve_p<const P: usize>(&self, b: &mut [f64]) {
        let n = self.dinv.len();
        let full = n.saturating_sub(P);
        // L y = b, pushed forward by columns.
        for j in 0..full {
            let col = &self.l[j * P..j * P + P];
            let bs = &mut b[j..j + P + 1];
            let yj = bs[0];
            for k in 1..=P {
                bs[k] -= col[k - 1] * yj;
            }
        }
        self.forward_cols(full, b);
        for (x, di) in b.iter_mut().zip(&self.dinv) {
            *x *= di;
        }
        // L^T x = y, from the bottom.
        self.backward_cols(full, b);
        for j in (0..full).rev() {
            let col = &self.l[j * P..j * P + P];
            let bs = &mut b[j..j + P + 1];
            let mut s = bs[0];
            for k in 1..=P {
                s -= col[k - 1] * bs[k];
            }
            bs[0] = s;
        }
    }

    fn solve_p_any(&self, b: &mut [f64]) {
        self.forward_cols(0, b);
        for (x, di) in b.iter_mut().zip(&self.dinv) {
            *x *= di;
        }
        self.backward_cols(0, b);
    }

    /// Forward substitution over the columns `from..n`.
    fn forward_cols(&self, from: usize, b: &mut [f64]) {
        let (n, p) = (self.dinv.len(), self.p);
        for j in from..n {
            let yj = b[j];
            let col = &self.l[j * p..(j + 1) * p];
            for k in 1..=p.min(n - 1 - j) {
                b[j + k] -= col[k - 1] * yj;
            }
        }
    }

    /// Back substitution over the rows `from..n`, last first.
    fn backward_cols(&self, from: usize, b: &mut [f64]) {
        let (n, p) = (self.dinv.len(), self.p);
        for j in (from..n).rev() {
            let col = &self.l[j * p..(j + 1) * p];
            let mut s = b[j];
            for k in 1..=p.min(n - 1 - j) {
                s -= col[k - 1] * b[j + k];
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
    fn non_positive_pivot_is_an_error() {
        let mut a = SymBand::zeros(3, 2);
        a.add(0, 0, 1.0);
        a.add(1, 1, -1.0);
        a.add(2, 2, 1.0);
        assert!(a.factor().is_err());
    }
}
