//! Iterative eigen-solves on the banded operators, O(N) memory and O(N) work
//! per iteration.
//!
//! The undamped link K x = lambda M x, x = (q, theta), has K = diag(K_b, 0).
//! With the hub free, the theta row gives theta = -m_z.q / J (J = I + m_zz)
//! for every lambda != 0, so the flexible modes are those of the pencil
//!
//! ```text
//! K_b q = lambda S q,   S = M_b - m_z m_z^T / J,
//! ```
//!
//! on the beam unknowns alone (S is the Schur complement of the hub corner of
//! M, positive definite), and the rigid-body mode (q = 0, lambda = 0) is
//! gone. With the hub clamped, S = M_b. S^{-1} is M_b^{-1} plus a rank-one
//! term through the banded LDL^T of M_b, as in the explicit scheme.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::beam::banded::{negative_pivots_quad, positive_definite_quad, LdlBand};
use crate::beam::Beam;
use crate::error::{FmError, FmResult};

/// The pencil (K_b, S) of the flexible modes.
pub(crate) struct Pencil<'a> {
    beam: &'a Beam,
    /// M_b = L D L^T.
    mass: LdlBand,
    /// Free hub: 1/J, g = M_b^{-1} m_z and J - m_z.g. Clamped: None.
    hub: Option<Hub>,
}

struct Hub {
    inv_j: f64,
    j: f64,
    g: Vec<f64>,
    schur: f64,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl<'a> Pencil<'a> {
    pub(crate) fn new(beam: &'a Beam, clamped_hub: bool) -> FmResult<Self> {
        let mass = beam.m.factor()?;
        let hub = if clamped_hub {
            None
        } else {
            let mut g = beam.mz.clone();
            mass.solve_in_place(&mut g);
            let j = beam.plant.hub_inertia + beam.mzz;
            // J - m_z.g = I + (m_zz - m_z.g); the bracket is a Schur complement
            // of the beam's (semi-definite) kinetic form, exactly 0 for the
            // lumped finite-difference mass: clamp its rounding at 0.
            let schur = beam.plant.hub_inertia + (beam.mzz - dot(&beam.mz, &g)).max(0.0);
            Some(Hub {
                inv_j: 1.0 / j,
                j,
                g,
                schur,
            })
        };
        Ok(Pencil { beam, mass, hub })
    }

    pub(crate) fn unknowns(&self) -> usize {
        self.beam.ndof
    }

    /// y = K_b x.
    pub(crate) fn mul_k(&self, x: &[f64], y: &mut [f64]) {
        self.beam.k.mul(x, y);
    }

    /// y = S x.
    pub(crate) fn mul_s(&self, x: &[f64], y: &mut [f64]) {
        self.beam.m.mul(x, y);
        if let Some(h) = &self.hub {
            let c = dot(&self.beam.mz, x) * h.inv_j;
            for (y, m) in y.iter_mut().zip(&self.beam.mz) {
                *y -= c * m;
            }
        }
    }

    /// b <- S^{-1} b (Sherman-Morrison: M_b^{-1} b + g (g.b) / (J - m_z.g)).
    pub(crate) fn solve_s(&self, b: &mut [f64]) {
        self.mass.solve_in_place(b);
        if let Some(h) = &self.hub {
            // g.b_original = m_z.(M_b^{-1} b_original).
            let c = dot(&self.beam.mz, b) / h.schur;
            for (x, g) in b.iter_mut().zip(&h.g) {
                *x += c * g;
            }
        }
    }

    /// Whether sigma S - K_b is positive definite, i.e. every eigenvalue of the
    /// pencil is below sigma (Sylvester's law of inertia). Decided by the
    /// banded LDL^T of sigma M_b - K_b and, with the hub free, the last pivot
    /// of the bordered matrix [[sigma M_b - K_b, sigma m_z], [sigma m_z^T,
    /// sigma J]] (which is sigma M - K): all pivots positive.
    pub(crate) fn below(&self, sigma: f64) -> bool {
        let b = self.beam;
        let entry = |i: usize, j: usize| sigma * b.m.get(i, j) - b.k.get(i, j);
        let p = b.m.p().max(b.k.p());
        match &self.hub {
            None => positive_definite_quad(b.ndof, p, entry, None).is_some(),
            Some(h) => {
                let sm: Vec<f64> = b.mz.iter().map(|m| sigma * m).collect();
                match positive_definite_quad(b.ndof, p, entry, Some(&sm)) {
                    Some(q) => {
                        let last = sigma * h.j - q;
                        last > 0.0 && last.is_finite()
                    }
                    None => false,
                }
            }
        }
    }
}

impl Pencil<'_> {
    /// The number of eigenvalues of the pencil below sigma > 0 (Sylvester's
    /// law: the negative pivots of the LDL^T, without pivoting, of
    /// K - sigma M, the hub last, less the rigid-body mode of a free hub).
    /// `None` if a pivot is 0 or not finite.
    pub(crate) fn count_below(&self, sigma: f64) -> Option<usize> {
        let b = self.beam;
        let entry = |i: usize, j: usize| b.k.get(i, j) - sigma * b.m.get(i, j);
        let p = b.m.p().max(b.k.p());
        match &self.hub {
            None => negative_pivots_quad(b.ndof, p, entry, None).map(|(n, _)| n),
            Some(h) => {
                let border: Vec<f64> = b.mz.iter().map(|m| -sigma * m).collect();
                let (neg, q) = negative_pivots_quad(b.ndof, p, entry, Some(&border))?;
                let last = -sigma * h.j - q;
                if last == 0.0 || !last.is_finite() {
                    return None;
                }
                (neg + usize::from(last < 0.0)).checked_sub(1)
            }
        }
    }
}

/// A fixed pseudo-random start (splitmix64, uniform in [-1, 1)): Krylov
/// methods need a start with a component along every wanted eigenvector, which
/// a vector with independent random entries has with probability one.
fn start_vector(n: usize) -> Vec<f64> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
}

/// Number of eigenvalues below x of the symmetric tridiagonal matrix with
/// diagonal `a` and off-diagonal `b` (Sturm count through the pivots of
/// T - x I).
fn tridiag_count_below(a: &[f64], b: &[f64], x: f64) -> usize {
    let mut count = 0;
    let mut d = 1.0;
    for i in 0..a.len() {
        let off = if i == 0 { 0.0 } else { b[i - 1] * b[i - 1] / d };
        d = a[i] - x - off;
        if d == 0.0 {
            d = -f64::EPSILON * (a[i].abs() + x.abs()).max(f64::MIN_POSITIVE);
        }
        if d < 0.0 {
            count += 1;
        }
    }
    count
}

/// Largest eigenvalue of a symmetric tridiagonal matrix, by bisection on the
/// Sturm count inside the Gershgorin interval.
fn tridiag_max(a: &[f64], b: &[f64]) -> f64 {
    let k = a.len();
    let radius = |i: usize| {
        let l = if i > 0 { b[i - 1].abs() } else { 0.0 };
        let r = if i + 1 < k { b[i].abs() } else { 0.0 };
        l + r
    };
    let mut hi = (0..k).map(|i| a[i] + radius(i)).fold(f64::MIN, f64::max);
    let mut lo = (0..k).map(|i| a[i] - radius(i)).fold(f64::MAX, f64::min);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if tridiag_count_below(a, b, mid) == k {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// Relative change of the largest Ritz value over 8 steps at which the
/// Lanczos phase of [`lambda_max`] stops.
const STALL: f64 = 1e-4;
/// At most this many Lanczos steps for the largest eigenvalue.
const MAX_STEPS: usize = 400;

/// Largest Ritz value of the pencil from plain Lanczos on S^{-1} K_b in the S
/// inner product (four vectors, no reorthogonalisation: loss of
/// orthogonality only repeats converged Ritz values). A Ritz value is a
/// Rayleigh quotient, so it never exceeds lambda_max (up to rounding).
fn lanczos_top(p: &Pencil) -> f64 {
    let n = p.unknowns();
    let mut v = start_vector(n);
    let mut sv = vec![0.0; n];
    p.mul_s(&v, &mut sv);
    let s = 1.0 / dot(&v, &sv).sqrt();
    v.iter_mut().for_each(|x| *x *= s);
    let mut v_prev = vec![0.0; n];
    let mut w = vec![0.0; n];
    let (mut alpha, mut beta) = (Vec::new(), Vec::new());
    let mut beta_prev = 0.0;
    let mut last = f64::NEG_INFINITY;
    let steps = MAX_STEPS.min(n);
    for j in 0..steps {
        p.mul_k(&v, &mut w);
        let a = dot(&v, &w);
        alpha.push(a);
        p.solve_s(&mut w);
        for ((w, v), vp) in w.iter_mut().zip(&v).zip(&v_prev) {
            *w -= a * v + beta_prev * vp;
        }
        p.mul_s(&w, &mut sv);
        let b = dot(&w, &sv).max(0.0).sqrt();
        let done = j + 1 == steps || b <= 1e-14 * a.abs() || !b.is_finite();
        if done || j % 8 == 7 {
            let theta = tridiag_max(&alpha, &beta);
            if done || theta - last <= STALL * theta.abs() {
                return theta;
            }
            last = theta;
        }
        beta.push(b);
        // v_prev <- v, v <- w / b.
        std::mem::swap(&mut v_prev, &mut v);
        for (v, w) in v.iter_mut().zip(&w) {
            *v = w / b;
        }
        beta_prev = b;
    }
    tridiag_max(&alpha, &beta)
}

/// Relative width of the bracket [lo, hi] of lambda_max that `lambda_max`
/// returns.
pub const LAMBDA_MAX_RTOL: f64 = 1e-10;

/// A bracket `lo <= lambda_max <= hi` of the largest eigenvalue of the pencil
/// with `hi - lo <= LAMBDA_MAX_RTOL * hi`; `hi` is certified (sigma S - K_b
/// positive definite at sigma = hi, see [`Pencil::below`]).
pub(crate) fn lambda_max(p: &Pencil) -> FmResult<(f64, f64)> {
    let theta = lanczos_top(p);
    if !(theta > 0.0 && theta.is_finite()) {
        return Err(FmError::invalid(
            "n_nodes",
            p.beam.n,
            "no positive eigenvalue found",
        ));
    }
    // Upward search for a certified upper bound from the Ritz value.
    let mut lo = theta;
    let mut step = 16.0 * STALL;
    let mut hi = theta * (1.0 + step);
    while !p.below(hi) {
        lo = hi;
        step *= 8.0;
        hi = theta * (1.0 + step);
        if step > 1e6 {
            return Err(FmError::invalid(
                "n_nodes",
                p.beam.n,
                "the largest eigenvalue could not be bracketed",
            ));
        }
    }
    while hi - lo > LAMBDA_MAX_RTOL * hi {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if p.below(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok((lo, hi))
}

/// Residual tolerance of a Ritz value of `lowest`, relative to it.
pub const MODE_RTOL: f64 = 1e-10;

/// The `count` smallest eigenvalues of the pencil, ascending, by shift-invert
/// Lanczos on K_b^{-1} S (eigenvalues 1/lambda, self-adjoint in the S inner
/// product) with full reorthogonalisation, using at most `max_basis` vectors.
///
/// Stops when each wanted Ritz value mu_i has a residual bound beta |s_i| (the
/// last component of its eigenvector of the tridiagonal matrix times the
/// next Lanczos norm) below `MODE_RTOL mu_i`: the interval mu_i +- that bound
/// then holds an eigenvalue of K_b^{-1} S (Krylov-Weinstein). That they are
/// the lowest ones is then checked by an inertia count ([`check_none_missed`]).
pub(crate) fn lowest(p: &Pencil, count: usize, max_basis: usize) -> FmResult<Vec<f64>> {
    let n = p.unknowns();
    // K_b's condition grows like N^4: on very fine grids its LDL^T meets a
    // non-positive pivot, and its lowest modes are lost to rounding anyway.
    let kfac = p.beam.k.factor().map_err(|_| {
        FmError::invalid(
            "n_nodes",
            p.beam.n,
            "too large for the lowest modes: the stiffness matrix is not positive \
             definite in floating point on this grid (its condition grows like n_nodes^4)",
        )
    })?;
    let limit = max_basis.min(n);
    let mut basis: Vec<Vec<f64>> = Vec::with_capacity(limit);
    let mut v = start_vector(n);
    let mut sv = vec![0.0; n];
    p.mul_s(&v, &mut sv);
    let s = 1.0 / dot(&v, &sv).sqrt();
    v.iter_mut().for_each(|x| *x *= s);
    sv.iter_mut().for_each(|x| *x *= s);
    let (mut alpha, mut beta): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    let mut w = vec![0.0; n];
    loop {
        let j = basis.len();
        // w = K_b^{-1} S v_j.
        w.copy_from_slice(&sv);
        kfac.solve_in_place(&mut w);
        alpha.push(dot(&w, &sv));
        basis.push(v);
        // Full reorthogonalisation in the S inner product, (v_i, w)_S =
        // v_i.(S w), run twice (classical Gram-Schmidt twice is orthogonal to
        // working precision); `sv` is scratch for S w here.
        for _ in 0..2 {
            p.mul_s(&w, &mut sv);
            let c: Vec<f64> = basis.iter().map(|b| dot(b, &sv)).collect();
            for (b, c) in basis.iter().zip(c) {
                for (w, b) in w.iter_mut().zip(b) {
                    *w -= c * b;
                }
            }
        }
        p.mul_s(&w, &mut sv);
        let b = dot(&w, &sv).max(0.0).sqrt();
        let k = j + 1;
        let exhausted = k == limit || b.is_nan() || b <= 1e-14 * alpha[j].abs();
        if exhausted && k < count {
            return Err(FmError::invalid(
                "count",
                count,
                format!(
                    "the Krylov space of the start vector has only {k} dimensions \
                     (n_nodes = {})",
                    p.beam.n
                ),
            ));
        }
        if k >= count && (exhausted || k % 4 == 0 || k == count) {
            let t = DMatrix::from_fn(k, k, |r, c| {
                if r == c {
                    alpha[r]
                } else if r.abs_diff(c) == 1 {
                    beta[r.min(c)]
                } else {
                    0.0
                }
            });
            let eig = SymmetricEigen::new(t);
            let mut order: Vec<usize> = (0..k).collect();
            order.sort_by(|&x, &y| eig.eigenvalues[y].total_cmp(&eig.eigenvalues[x]));
            let wanted = &order[..count];
            // After n steps the basis spans everything: T is the operator.
            let bound = if k == n { 0.0 } else { b };
            let converged = wanted.iter().all(|&i| {
                let mu = eig.eigenvalues[i];
                mu > 0.0 && bound * eig.eigenvectors[(k - 1, i)].abs() <= MODE_RTOL * mu
            });
            if converged {
                let mut lambdas: Vec<f64> =
                    wanted.iter().map(|&i| 1.0 / eig.eigenvalues[i]).collect();
                lambdas.sort_by(f64::total_cmp);
                check_none_missed(p, &lambdas)?;
                return Ok(lambdas);
            }
            if exhausted {
                return Err(FmError::invalid(
                    "count",
                    count,
                    format!(
                        "the Lanczos iteration did not converge within {k} vectors \
                         (n_nodes = {})",
                        p.beam.n
                    ),
                ));
            }
        }
        beta.push(b);
        v = w.iter().map(|x| x / b).collect();
        sv.iter_mut().for_each(|x| *x /= b);
    }
}

/// Verifies with an inertia count that no eigenvalue below the largest
/// returned one was skipped (a start vector nearly orthogonal to a mode would
/// do that): below lambda_count (1 - delta) there must be at most count - 1
/// eigenvalues. delta leaves room for rounding, which perturbs lambda_i by
/// about eps lambda_max (estimated by max_j K_jj / M_jj); one-sided, so a
/// double eigenvalue at lambda_count is no false alarm.
fn check_none_missed(p: &Pencil, lambdas: &[f64]) -> FmResult<()> {
    let b = p.beam;
    let count = lambdas.len();
    let top = lambdas[count - 1];
    let scale = (0..b.ndof)
        .map(|j| b.k.get(j, j) / b.m.get(j, j))
        .fold(0.0, f64::max);
    let delta = 1e-6 + 256.0 * f64::EPSILON * scale / top;
    if delta >= 0.5 {
        // Rounding swamps the modes themselves: nothing to resolve.
        return Ok(());
    }
    match p.count_below(top * (1.0 - delta)) {
        Some(below) if below >= count => Err(FmError::invalid(
            "count",
            count,
            format!(
                "the Lanczos iteration skipped {} mode(s) below omega^2 = {top:e} \
                 (n_nodes = {})",
                below + 1 - count,
                b.n
            ),
        )),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inertia count of the pencil equals the number of dense
    /// eigenvalues below the shift, free hub (rigid mode excluded) and clamped.
    #[test]
    fn count_below_matches_the_dense_spectrum() {
        use crate::beam::Discretization;
        use crate::modes::dense_omega_squared;
        let plant = crate::plant::Plant::paper();
        for kind in [Discretization::FiniteDifference, Discretization::Hermite] {
            let beam = Beam::new(&plant, 12, kind).unwrap();
            for clamped in [false, true] {
                let mut ev = dense_omega_squared(&beam, clamped).unwrap();
                if !clamped {
                    ev.remove(0);
                }
                let pencil = Pencil::new(&beam, clamped).unwrap();
                for i in [0, 1, 5, ev.len() - 2] {
                    let mid = (ev[i] * ev[i + 1]).sqrt();
                    assert_eq!(
                        pencil.count_below(mid),
                        Some(i + 1),
                        "{kind:?} {clamped} {i}"
                    );
                }
                assert_eq!(pencil.count_below(0.5 * ev[0]), Some(0));
            }
        }
    }

    /// A list of modes with one skipped is caught; the true list passes.
    #[test]
    fn a_skipped_mode_is_reported() {
        use crate::beam::Discretization;
        let beam = Beam::new(&crate::plant::Plant::paper(), 12, Discretization::Hermite).unwrap();
        let ev = crate::modes::dense_omega_squared(&beam, false).unwrap();
        let pencil = Pencil::new(&beam, false).unwrap();
        assert!(check_none_missed(&pencil, &ev[1..5]).is_ok());
        let skipped = [ev[1], ev[3], ev[4]];
        let e = check_none_missed(&pencil, &skipped)
            .unwrap_err()
            .to_string();
        assert!(e.contains("skipped 1 mode(s)"), "{e}");
    }

    #[test]
    fn tridiagonal_sturm_count_and_max() {
        // T = tridiag(-1, 2, -1) of size 6: eigenvalues 2 - 2 cos(k pi / 7).
        let a = vec![2.0; 6];
        let b = vec![-1.0; 5];
        let exact: Vec<f64> = (1..=6)
            .map(|k| 2.0 - 2.0 * (k as f64 * std::f64::consts::PI / 7.0).cos())
            .collect();
        for (i, &e) in exact.iter().enumerate() {
            assert_eq!(tridiag_count_below(&a, &b, e - 1e-9), i);
            assert_eq!(tridiag_count_below(&a, &b, e + 1e-9), i + 1);
        }
        assert!((tridiag_max(&a, &b) - exact[5]).abs() < 1e-14);
    }
}
