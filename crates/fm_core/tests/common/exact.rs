//! Exact natural frequencies of the continuum hub-beam model, and an
//! independent Rayleigh-Ritz approximation to cross-check them.
//!
//! Model (undamped, unforced), z in [0, L], kappa = alpha + z theta:
//!
//! ```text
//! rho kappa_tt = -EI alpha_zzzz + T alpha_zz
//! alpha(0) = alpha_z(0) = 0,  alpha_zz(L) = 0,  T alpha_z(L) = EI alpha_zzz(L)
//! I theta_tt - EI alpha_zz(0) - T alpha(L) = 0
//! ```
//!
//! The model is the Euler-Lagrange system of int (KE - PE) dt with
//! KE = rho/2 Int kappa_t^2 + I/2 theta_t^2 and PE = EI/2 Int alpha_zz^2 +
//! T/2 Int alpha_z^2: the first variation gives the beam PDE, the two free-end
//! conditions as natural boundary conditions and the hub equation
//! I theta_tt + rho Int z kappa_tt dz = 0, which becomes the stated hub row
//! after substituting the PDE and integrating by parts twice (with the tip
//! conditions). So the system is conservative and self-adjoint, and the Ritz
//! method below (the same functional, a different approximation) is an
//! independent check of the characteristic equation.
//!
//! Characteristic equation. Put alpha = phi(z) e^{iwt}, theta = Th e^{iwt} and
//! K = phi + z Th (the absolute shape). Since K'' = phi'', the PDE becomes
//! EI K'''' - T K'' - rho w^2 K = 0, with roots +-s1, +-i s2,
//! s1^2, s2^2 = (+-T + sqrt(T^2 + 4 EI rho w^2)) / (2 EI). The conditions become
//! K(0) = 0, K'(0) = Th, K''(L) = 0, EI K'''(L) = T (K'(L) - Th) and the hub row
//! -I w^2 Th - EI K''(0) - T (K(L) - L Th) = 0: a 5x5 homogeneous linear system
//! in (A, B, C, D, Th) whose determinant vanishes at a natural frequency. A
//! clamped hub (Th = 0) drops the hub row and the Th column (4x4). To avoid
//! overflow the basis is the bounded K = A e^{-s1 z} + B e^{s1 (z - L)} +
//! C cos(s2 z) + D sin(s2 z) instead of cosh/sinh (the same span for s1 > 0);
//! its entries are analytic in w > 0, so the determinant has no poles. Rows,
//! then columns, are scaled to unit max-abs entry by positive factors that
//! depend continuously on w, which keeps the determinant's sign and its zeros.

// Each test target uses a different subset of these helpers; a failed
// factorisation here is a failed test, reported by its message.
#![allow(dead_code, clippy::expect_used)]

use fm_core::Plant;
use nalgebra::{DMatrix, SymmetricEigen};

/// Tabulated beta_n L of the clamped-free Euler-Bernoulli beam (7 digits).
pub const CANTILEVER_BETA_L: [f64; 5] = [1.875104, 4.694091, 7.854757, 10.995541, 14.137168];

/// Wavenumbers (s1, s2) at angular frequency w, cancellation-free.
fn wavenumbers(w: f64, p: &Plant) -> (f64, f64) {
    let (ei, t, rho) = (p.ei, p.tension, p.rho);
    let root = (t * t + 4.0 * ei * rho * w * w).sqrt();
    let s1 = ((t + root) / (2.0 * ei)).sqrt();
    // (-T + root) / (2 EI) written as 4 EI rho w^2 / (T + root) / (2 EI).
    let s2 = (4.0 * ei * rho * w * w / (t + root) / (2.0 * ei)).sqrt();
    (s1, s2)
}

/// The equilibrated characteristic matrix at angular frequency `w` > 0, acting
/// on (A, B, C, D[, Th]); singular exactly at the natural frequencies.
pub fn characteristic_matrix(w: f64, p: &Plant, clamped_hub: bool) -> DMatrix<f64> {
    equilibrated(w, p, clamped_hub).0
}

/// The characteristic matrix with rows, then columns, scaled to unit max-abs
/// entry, and the column scales (the unscaled null vector is the scaled one
/// divided by them entrywise).
fn equilibrated(w: f64, p: &Plant, clamped_hub: bool) -> (DMatrix<f64>, Vec<f64>) {
    let (a, b) = wavenumbers(w, p);
    let (l, ei, t, hub) = (p.length, p.ei, p.tension, p.hub_inertia);
    let e = (-a * l).exp();
    let (c, s) = ((b * l).cos(), (b * l).sin());
    let g1 = ei * a * b * b; // = EI a^3 - T a
    let g2 = ei * b * a * a; // = EI b^3 + T b
    #[rustfmt::skip]
    let rows: [[f64; 5]; 5] = [
        // K(0) = 0
        [1.0, e, 1.0, 0.0, 0.0],
        // K'(0) = Th
        [-a, a * e, 0.0, b, -1.0],
        // K''(L) = 0
        [a * a * e, a * a, -b * b * c, -b * b * s, 0.0],
        // EI K'''(L) = T (K'(L) - Th)
        [-g1 * e, g1, g2 * s, -g2 * c, t],
        // hub: -I w^2 Th - EI K''(0) - T (K(L) - L Th) = 0
        [-ei * a * a - t * e, -ei * a * a * e - t, ei * b * b - t * c, -t * s, t * l - hub * w * w],
    ];
    let n = if clamped_hub { 4 } else { 5 };
    let mut m = DMatrix::from_fn(n, n, |i, j| rows[i][j]);
    for i in 0..n {
        let r = m.row(i).amax();
        m.row_mut(i).unscale_mut(r);
    }
    let mut col = vec![0.0; n];
    for (j, c) in col.iter_mut().enumerate() {
        *c = m.column(j).amax();
        m.column_mut(j).unscale_mut(*c);
    }
    (m, col)
}

/// Smallest over largest singular value.
pub fn singularity(m: &DMatrix<f64>) -> f64 {
    let sv = m.singular_values();
    sv.min() / sv.max()
}

/// The first `count` flexible natural frequencies (rad/s, ascending) of the
/// continuum; the rigid-body mode w = 0 of the free hub is excluded.
///
/// The determinant is scanned in q = L (rho w^2 / EI)^(1/4) (w = scale q^2)
/// with step 0.01 (roots are about pi apart in q); each sign change is refined
/// by bisection to adjacent floating-point numbers and accepted only if the
/// smallest singular value of the matrix there is below 1e-9 of the largest
/// (a sign change without a singular matrix would be a pole; there are none,
/// so this only guards the scan).
pub fn exact_frequencies(p: &Plant, count: usize, clamped_hub: bool) -> Vec<f64> {
    let scale = (p.ei / p.rho).sqrt() / (p.length * p.length);
    let det = |q: f64| characteristic_matrix(scale * q * q, p, clamped_hub).determinant();
    let step = 0.01;
    let mut roots = Vec::new();
    let (mut q0, mut f0) = (step, det(step));
    while roots.len() < count {
        assert!(q0 < 1e4, "root scan did not find {count} frequencies");
        let q1 = q0 + step;
        let f1 = det(q1);
        if f0 == 0.0 {
            f0 = det(q0 * (1.0 + 1e-9));
        }
        if (f0 < 0.0) != (f1 < 0.0) {
            let q = bisect(&det, q0, q1, f0);
            if singularity(&characteristic_matrix(scale * q * q, p, clamped_hub)) < 1e-9 {
                roots.push(scale * q * q);
            }
        }
        (q0, f0) = (q1, f1);
    }
    roots
}

/// A sign change of `f` on [lo, hi] (f(lo) = `f_lo`) located by bisection
/// until the bracket is two adjacent floating-point numbers (or f is 0).
fn bisect(f: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64, f_lo: f64) -> f64 {
    let neg_lo = f_lo < 0.0;
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            return mid;
        }
        let fm = f(mid);
        if fm == 0.0 {
            return mid;
        }
        if (fm < 0.0) == neg_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
}

/// Gauss-Legendre nodes and weights on [-1, 1] (Newton on P_m from the
/// Chebyshev guesses; the weights 2 / ((1 - x^2) P_m'(x)^2)).
pub fn gauss_legendre(m: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; m];
    let mut w = vec![0.0; m];
    for i in 0..m {
        let mut t = (std::f64::consts::PI * (i as f64 + 0.75) / (m as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (p, dp) = legendre_and_derivative(m, t);
            let dt = p / dp;
            t -= dt;
            if dt.abs() < 1e-16 {
                break;
            }
        }
        let (_, dp) = legendre_and_derivative(m, t);
        x[i] = t;
        w[i] = 2.0 / ((1.0 - t * t) * dp * dp);
    }
    (x, w)
}

/// P_m(t) and P_m'(t) by the three-term recurrence.
fn legendre_and_derivative(m: usize, t: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, t);
    if m == 0 {
        return (1.0, 0.0);
    }
    for k in 1..m {
        let k = k as f64;
        let p2 = ((2.0 * k + 1.0) * t * p1 - k * p0) / (k + 1.0);
        (p0, p1) = (p1, p2);
    }
    let dp = m as f64 * (t * p1 - p0) / (t * t - 1.0);
    (p1, dp)
}

/// P_j, P_j' and P_j'' (j < n) at t, by P_{k+1} = ((2k+1) t P_k - k P_{k-1})/(k+1),
/// P'_{k+1} = P'_{k-1} + (2k+1) P_k and P''_{k+1} = P''_{k-1} + (2k+1) P'_k.
fn legendre_table(n: usize, t: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut p = vec![0.0; n.max(2)];
    let mut d = vec![0.0; n.max(2)];
    let mut dd = vec![0.0; n.max(2)];
    p[0] = 1.0;
    p[1] = t;
    d[1] = 1.0;
    for k in 1..n.saturating_sub(1) {
        let kf = k as f64;
        p[k + 1] = ((2.0 * kf + 1.0) * t * p[k] - kf * p[k - 1]) / (kf + 1.0);
        d[k + 1] = d[k - 1] + (2.0 * kf + 1.0) * p[k];
        dd[k + 1] = dd[k - 1] + (2.0 * kf + 1.0) * d[k];
    }
    p.truncate(n);
    d.truncate(n);
    dd.truncate(n);
    (p, d, dd)
}

/// Rayleigh-Ritz frequencies (rad/s, ascending, flexible modes only) with the
/// admissible functions alpha = sum_j c_j x^2 P_j(2x - 1), x = z / L, j < n
/// (they satisfy the clamp; the tip conditions are natural), plus theta for a
/// free hub. The integrands are polynomials of degree <= 2n + 2, so 2n + 10
/// Gauss points integrate them exactly; K x = w^2 M x is solved through the
/// Cholesky factor of M.
pub fn ritz_frequencies(p: &Plant, count: usize, clamped_hub: bool, n: usize) -> Vec<f64> {
    let (l, ei, t, rho) = (p.length, p.ei, p.tension, p.rho);
    let (tq, wq) = gauss_legendre(2 * n + 10);
    let size = if clamped_hub { n } else { n + 1 };
    let mut k = DMatrix::<f64>::zeros(size, size);
    let mut m = DMatrix::<f64>::zeros(size, size);
    for (&tk, &wk) in tq.iter().zip(&wq) {
        let x = 0.5 * (tk + 1.0);
        let w = 0.5 * wk * l;
        let (pj, dpj, ddpj) = legendre_table(n, tk);
        // d/dx P_j(2x - 1) = 2 P_j', d^2/dx^2 = 4 P_j''.
        let phi: Vec<f64> = (0..n).map(|j| x * x * pj[j]).collect();
        let phi_z: Vec<f64> = (0..n)
            .map(|j| (2.0 * x * pj[j] + x * x * 2.0 * dpj[j]) / l)
            .collect();
        let phi_zz: Vec<f64> = (0..n)
            .map(|j| (2.0 * pj[j] + 4.0 * x * 2.0 * dpj[j] + x * x * 4.0 * ddpj[j]) / (l * l))
            .collect();
        for i in 0..n {
            for j in 0..n {
                k[(i, j)] += w * (ei * phi_zz[i] * phi_zz[j] + t * phi_z[i] * phi_z[j]);
                m[(i, j)] += w * rho * phi[i] * phi[j];
            }
            if !clamped_hub {
                // Coupling rho Int phi_i z of kappa = alpha + z theta.
                m[(i, n)] += w * rho * phi[i] * x * l;
                m[(n, i)] += w * rho * phi[i] * x * l;
            }
        }
    }
    if !clamped_hub {
        m[(n, n)] = rho * l.powi(3) / 3.0 + p.hub_inertia;
    }
    let chol = m
        .cholesky()
        .expect("the Ritz mass matrix is positive definite");
    let r = chol.l();
    let x = r.solve_lower_triangular(&k).expect("invertible factor");
    let b = r
        .solve_lower_triangular(&x.transpose())
        .expect("invertible factor");
    let b = DMatrix::from_fn(size, size, |i, j| 0.5 * (b[(i, j)] + b[(j, i)]));
    let mut lam: Vec<f64> = SymmetricEigen::new(b).eigenvalues.iter().copied().collect();
    lam.sort_by(|a, b| a.total_cmp(b));
    let w: Vec<f64> = lam.iter().map(|l| l.abs().sqrt()).collect();
    let first = if clamped_hub { 0 } else { 1 };
    w[first..first + count].to_vec()
}

/// Relative errors |a - b| / |b|.
pub fn rel_errors(a: &[f64], b: &[f64]) -> Vec<f64> {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / y.abs())
        .collect()
}

// ------------------------------------------------ free response

/// One flexible natural mode of the continuum: its angular frequency and
/// the coefficients (A, B, C, D, Th) of the absolute shape K(z) =
/// A e^{-s1 z} + B e^{s1 (z - L)} + C cos(s2 z) + D sin(s2 z), hub angle Th.
#[derive(Debug, Clone, Copy)]
pub struct Mode {
    pub w: f64,
    s1: f64,
    s2: f64,
    coef: [f64; 5],
}

impl Mode {
    /// The mode at the natural frequency `w` (a root of the characteristic
    /// equation): the null vector of the equilibrated matrix, for the
    /// singular value that vanishes, mapped back through its column scales.
    pub fn at(w: f64, p: &Plant) -> Mode {
        let (s1, s2) = wavenumbers(w, p);
        let (m, col) = equilibrated(w, p, false);
        let svd = m.svd(false, true);
        let v_t = svd.v_t.expect("right singular vectors were asked for");
        let k = svd.singular_values.imin();
        let mut coef = [0.0; 5];
        for (j, c) in coef.iter_mut().enumerate() {
            *c = v_t[(k, j)] / col[j];
        }
        Mode { w, s1, s2, coef }
    }

    /// The absolute shape K(z) and the hub angle Th.
    pub fn absolute(&self, z: f64, l: f64) -> f64 {
        let [a, b, c, d, _] = self.coef;
        a * (-self.s1 * z).exp()
            + b * (self.s1 * (z - l)).exp()
            + c * (self.s2 * z).cos()
            + d * (self.s2 * z).sin()
    }

    /// The deflection shape phi(z) = K(z) - z Th.
    pub fn deflection(&self, z: f64, l: f64) -> f64 {
        self.absolute(z, l) - z * self.coef[4]
    }

    pub fn hub(&self) -> f64 {
        self.coef[4]
    }
}

/// Composite Gauss-Legendre rule on [0, l]: `panels` panels of 16 points
/// (exact for polynomials of degree 31 on each panel).
pub fn composite_rule(l: f64, panels: usize) -> Vec<(f64, f64)> {
    let (x, w) = gauss_legendre(16);
    let h = l / panels as f64;
    (0..panels)
        .flat_map(|k| {
            let a = k as f64 * h;
            x.iter()
                .zip(&w)
                .map(move |(&xi, &wi)| (a + 0.5 * h * (xi + 1.0), 0.5 * h * wi))
        })
        .collect()
}

/// The undamped, unforced, free-hub response of the continuum from rest at
/// theta = 0 with the deflection `alpha0`, as its modal series: the tip
/// deflection alpha(L, t) = sum_n a_n cos(w_n t) phi_n(L) over the first
/// `count` flexible modes at the times `t`. The coefficients are the
/// projections a_n = <u0, U_n> / <U_n, U_n> in the kinetic-energy inner
/// product <U, V> = rho Int K_U K_V dz + I Th_U Th_V, in which the modes
/// (and the rigid rotation, K = z, Th = 1, which carries no deflection) are
/// orthogonal; the integrals use [`composite_rule`] with 64 panels, which
/// resolves the 60th mode's 30 half-waves to round-off.
pub fn free_tip_series(
    p: &Plant,
    alpha0: impl Fn(f64) -> f64,
    count: usize,
    t: &[f64],
) -> Vec<f64> {
    let l = p.length;
    let rule = composite_rule(l, 64);
    let terms: Vec<(f64, f64)> = exact_frequencies(p, count, false)
        .into_iter()
        .map(|w| {
            let m = Mode::at(w, p);
            let (mut num, mut den) = (0.0, 0.0);
            for &(z, wq) in &rule {
                let k = m.absolute(z, l);
                num += wq * p.rho * k * alpha0(z);
                den += wq * p.rho * k * k;
            }
            den += p.hub_inertia * m.hub() * m.hub();
            (w, num / den * m.deflection(l, l))
        })
        .collect();
    t.iter()
        .map(|&ti| terms.iter().map(|&(w, a)| a * (w * ti).cos()).sum())
        .collect()
}
