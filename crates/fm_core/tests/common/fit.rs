//! Signal analysis for the physics tests: spectrum peak, least-squares
//! cosine fit, polynomial fit, interpolation, norms.

// Each test target uses a different subset of these helpers; a failed
// factorisation here is a failed test, reported by its message.
#![allow(dead_code, clippy::expect_used)]

use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// In-place radix-2 FFT (length a power of two) of (re, im).
fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    assert!(n.is_power_of_two() && im.len() == n);
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let half = len / 2;
        // Twiddles computed directly (no accumulated rounding across a stage).
        let tw: Vec<(f64, f64)> = (0..half)
            .map(|k| {
                let a = -2.0 * PI * k as f64 / len as f64;
                (a.cos(), a.sin())
            })
            .collect();
        for start in (0..n).step_by(len) {
            for (k, &(c, s)) in tw.iter().enumerate() {
                let (a, b) = (start + k, start + k + half);
                let (xr, xi) = (re[b] * c - im[b] * s, re[b] * s + im[b] * c);
                re[b] = re[a] - xr;
                im[b] = im[a] - xi;
                re[a] += xr;
                im[a] += xi;
            }
        }
        len <<= 1;
    }
}

/// Angular frequency of the largest peak of the Hann-windowed spectrum of
/// `y` (uniform samples every `dt`, mean removed), zero-padded to the power
/// of two at or above 16 times its length: the bin spacing is at most 1/16
/// of the unpadded one, 2 pi / (n dt).
pub fn fft_peak(dt: f64, y: &[f64]) -> f64 {
    let n = y.len();
    let mean = y.iter().sum::<f64>() / n as f64;
    let len = (16 * n).next_power_of_two();
    let mut re = vec![0.0; len];
    let mut im = vec![0.0; len];
    for (i, v) in y.iter().enumerate() {
        // numpy.hanning: 0.5 - 0.5 cos(2 pi i / (n - 1)).
        let hann = 0.5 - 0.5 * (2.0 * PI * i as f64 / (n - 1) as f64).cos();
        re[i] = (v - mean) * hann;
    }
    fft(&mut re, &mut im);
    let best = (0..=len / 2)
        .max_by(|&a, &b| {
            let pa = re[a] * re[a] + im[a] * im[a];
            let pb = re[b] * re[b] + im[b] * im[b];
            pa.total_cmp(&pb)
        })
        .unwrap_or(0);
    2.0 * PI * best as f64 / (len as f64 * dt)
}

/// Least-squares solution of min |A x - b| (thin QR).
fn lstsq(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let qr = a.clone().qr();
    let qtb = qr.q().transpose() * b;
    qr.r()
        .solve_upper_triangular(&qtb)
        .expect("full column rank")
}

/// Least-squares fit y ~ sum_k A_k cos(w_k t) with free amplitudes and
/// frequencies, from the start `w0` (variable projection: the amplitudes are
/// eliminated by linear least squares; Gauss-Newton with Levenberg-Marquardt
/// damping on the frequencies, Kaufman's Jacobian). Returns the frequencies
/// and the relative RMS misfit (RMS residual / max |y|).
pub fn fit_cosines(t: &[f64], y: &[f64], w0: &[f64]) -> (Vec<f64>, f64) {
    let m = t.len();
    let k = w0.len();
    let yv = DVector::from_column_slice(y);
    // Residual C a - y at w with the least-squares amplitudes a, and the
    // thin Q of C = Q R (for the projection I - Q Q^T onto C's complement).
    let resid = |w: &[f64]| {
        let qr = DMatrix::from_fn(m, k, |i, j| (w[j] * t[i]).cos()).qr();
        let (q, r) = (qr.q(), qr.r());
        let qty = q.transpose() * &yv;
        let a = r.solve_upper_triangular(&qty).expect("full column rank");
        (&q * qty - &yv, a, q)
    };
    let mut w = w0.to_vec();
    let (mut r, mut a, mut q) = resid(&w);
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    for _ in 0..200 {
        // d r / d w_j = (I - P) dC/dw_j a, dC/dw_j = -t sin(w_j t) e_j^T.
        let d = DMatrix::from_fn(m, k, |i, j| -a[j] * t[i] * (w[j] * t[i]).sin());
        let jac = &d - &q * (q.transpose() * &d);
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * &r;
        let mut improved = false;
        for _ in 0..30 {
            let mut lhs = jtj.clone();
            for j in 0..k {
                lhs[(j, j)] *= 1.0 + lambda;
            }
            let Some(step) = lhs.cholesky().map(|ch| ch.solve(&(-&jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let trial: Vec<f64> = w.iter().zip(step.iter()).map(|(x, s)| x + s).collect();
            let (r2, a2, q2) = resid(&trial);
            let cost2 = r2.norm_squared();
            if cost2 <= cost {
                let rel_step = step
                    .iter()
                    .zip(&w)
                    .map(|(s, x)| (s / x).abs())
                    .fold(0.0, f64::max);
                (w, r, a, q, cost) = (trial, r2, a2, q2, cost2);
                lambda = (lambda * 0.1).max(1e-12);
                improved = rel_step > 1e-12;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let ymax = y.iter().fold(0.0_f64, |s, v| s.max(v.abs()));
    (w, (cost / m as f64).sqrt() / ymax)
}

/// Coefficients c_0..c_deg of the least-squares polynomial fit of (x, y)
/// (in the variable x / max|x| for conditioning, then scaled back).
pub fn polyfit(x: &[f64], y: &[f64], deg: usize) -> Vec<f64> {
    let s = x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let a = DMatrix::from_fn(x.len(), deg + 1, |i, j| (x[i] / s).powi(j as i32));
    let c = lstsq(&a, &DVector::from_column_slice(y));
    (0..=deg).map(|j| c[j] / s.powi(j as i32)).collect()
}

/// Linear interpolation of (xs, ys) (xs ascending) at x, clamped at the ends.
pub fn interp(x: f64, xs: &[f64], ys: &[f64]) -> f64 {
    let n = xs.len();
    if x <= xs[0] {
        return ys[0];
    }
    if x >= xs[n - 1] {
        return ys[n - 1];
    }
    let i = xs.partition_point(|&v| v <= x) - 1;
    let f = (x - xs[i]) / (xs[i + 1] - xs[i]);
    ys[i] + f * (ys[i + 1] - ys[i])
}

/// max |v|.
pub fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}

/// RMS of a - b over max |b|.
pub fn rms_rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let ss: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    (ss / a.len() as f64).sqrt() / max_abs(b)
}

/// n points evenly spaced on [a, b], ends included.
pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
        .collect()
}

/// A slice in scientific notation, for assertion messages.
pub fn sci(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.3e}")).collect();
    format!("[{}]", parts.join(", "))
}
