//! Symmetric pentadiagonal matrices and their LDL^T factorisation.
//!
//! The beam block of every operator in this crate has bandwidth two (the
//! five-point stencil of alpha''''), so a factorisation costs O(N) and so does
//! each solve.

use crate::error::{FmError, FmResult, Num};

/// A symmetric matrix with two off-diagonals, stored by diagonals.
#[derive(Debug, Clone, PartialEq)]
pub struct SymBand5 {
    /// Main diagonal, length n.
    pub d0: Vec<f64>,
    /// First off-diagonal, d1[j] = A[j][j+1], length n-1.
    pub d1: Vec<f64>,
    /// Second off-diagonal, d2[j] = A[j][j+2], length n-2.
    pub d2: Vec<f64>,
}

impl SymBand5 {
    pub fn zeros(n: usize) -> Self {
        SymBand5 {
            d0: vec![0.0; n],
            d1: vec![0.0; n.saturating_sub(1)],
            d2: vec![0.0; n.saturating_sub(2)],
        }
    }

    pub fn n(&self) -> usize {
        self.d0.len()
    }

    /// Adds `v` to A[i][j] (and A[j][i]); |i - j| must be at most 2.
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (a, b) = if i <= j { (i, j) } else { (j, i) };
        match b - a {
            0 => self.d0[a] += v,
            1 => self.d1[a] += v,
            2 => self.d2[a] += v,
            _ => debug_assert!(false, "entry outside the band"),
        }
    }

    /// y = A x.
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n();
        debug_assert!(x.len() == n && y.len() == n);
        for j in 0..n {
            let mut s = self.d0[j] * x[j];
            if j + 1 < n {
                s += self.d1[j] * x[j + 1];
            }
            if j + 2 < n {
                s += self.d2[j] * x[j + 2];
            }
            if j >= 1 {
                s += self.d1[j - 1] * x[j - 1];
            }
            if j >= 2 {
                s += self.d2[j - 2] * x[j - 2];
            }
            y[j] = s;
        }
    }

    /// x^T A x.
    pub fn quad(&self, x: &[f64]) -> f64 {
        let n = self.n();
        let mut s = 0.0;
        for j in 0..n {
            s += self.d0[j] * x[j] * x[j];
            if j + 1 < n {
                s += 2.0 * self.d1[j] * x[j] * x[j + 1];
            }
            if j + 2 < n {
                s += 2.0 * self.d2[j] * x[j] * x[j + 2];
            }
        }
        s
    }

    /// Dense copy (tests and eigenvalue problems only).
    pub fn to_dense(&self) -> nalgebra::DMatrix<f64> {
        let n = self.n();
        let mut m = nalgebra::DMatrix::zeros(n, n);
        for j in 0..n {
            m[(j, j)] = self.d0[j];
            if j + 1 < n {
                m[(j, j + 1)] = self.d1[j];
                m[(j + 1, j)] = self.d1[j];
            }
            if j + 2 < n {
                m[(j, j + 2)] = self.d2[j];
                m[(j + 2, j)] = self.d2[j];
            }
        }
        m
    }

    /// LDL^T factorisation without pivoting. The matrices factored here are
    /// symmetric positive definite, for which this is backward stable; a
    /// non-positive pivot is reported instead of producing garbage.
    pub fn factor(&self) -> FmResult<LdlBand5> {
        let n = self.n();
        let mut dinv = vec![0.0; n];
        let mut l1 = vec![0.0; n.saturating_sub(1)];
        let mut l2 = vec![0.0; n.saturating_sub(2)];
        let mut d = vec![0.0; n];
        for j in 0..n {
            let mut dj = self.d0[j];
            if j >= 1 {
                dj -= l1[j - 1] * l1[j - 1] * d[j - 1];
            }
            if j >= 2 {
                dj -= l2[j - 2] * l2[j - 2] * d[j - 2];
            }
            if dj.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || !dj.is_finite() {
                return Err(FmError::invalid(
                    "system matrix",
                    Num(dj),
                    format!("pivot {j} of the banded LDL^T factorisation is not positive"),
                ));
            }
            d[j] = dj;
            dinv[j] = 1.0 / dj;
            if j + 1 < n {
                let mut a = self.d1[j];
                if j >= 1 {
                    a -= l2[j - 1] * d[j - 1] * l1[j - 1];
                }
                l1[j] = a / dj;
            }
            if j + 2 < n {
                l2[j] = self.d2[j] / dj;
            }
        }
        Ok(LdlBand5 { dinv, l1, l2 })
    }
}

/// Factors of a [`SymBand5`]: A = L D L^T, L unit lower triangular.
#[derive(Debug, Clone, PartialEq)]
pub struct LdlBand5 {
    dinv: Vec<f64>,
    l1: Vec<f64>,
    l2: Vec<f64>,
}

impl LdlBand5 {
    /// Solves A x = b in place (b is overwritten by x).
    pub fn solve_in_place(&self, b: &mut [f64]) {
        let n = self.dinv.len();
        debug_assert_eq!(b.len(), n);
        for j in 1..n {
            let mut s = b[j] - self.l1[j - 1] * b[j - 1];
            if j >= 2 {
                s -= self.l2[j - 2] * b[j - 2];
            }
            b[j] = s;
        }
        for (x, di) in b.iter_mut().zip(&self.dinv) {
            *x *= di;
        }
        for j in (0..n.saturating_sub(1)).rev() {
            let mut s = b[j] - self.l1[j] * b[j + 1];
            if j + 2 < n {
                s -= self.l2[j] * b[j + 2];
            }
            b[j] = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(n: usize) -> SymBand5 {
        // A diagonally dominant SPD matrix with irregular entries.
        let mut a = SymBand5::zeros(n);
        for j in 0..n {
            let x = j as f64;
            a.d0[j] = 10.0 + (x * 0.7).sin();
            if j + 1 < n {
                a.d1[j] = -2.0 + 0.3 * (x * 1.3).cos();
            }
            if j + 2 < n {
                a.d2[j] = 0.5 + 0.2 * (x * 0.4).sin();
            }
        }
        a
    }

    #[test]
    fn solve_matches_dense_lu() {
        for n in [1, 2, 3, 5, 17, 64] {
            let a = sample(n);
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
                    "n={n} j={j}"
                );
            }
        }
    }

    #[test]
    fn mul_and_quad_match_dense() {
        let n = 9;
        let a = sample(n);
        let x: Vec<f64> = (0..n).map(|j| 1.0 + j as f64 * 0.1).collect();
        let mut y = vec![0.0; n];
        a.mul(&x, &mut y);
        let yd = a.to_dense() * nalgebra::DVector::from_vec(x.clone());
        for j in 0..n {
            assert!((y[j] - yd[j]).abs() < 1e-13);
        }
        let q: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
        assert!((a.quad(&x) - q).abs() < 1e-12 * q.abs());
    }

    #[test]
    fn non_positive_pivot_is_an_error() {
        let mut a = SymBand5::zeros(3);
        a.d0 = vec![1.0, -1.0, 1.0];
        assert!(a.factor().is_err());
    }
}
