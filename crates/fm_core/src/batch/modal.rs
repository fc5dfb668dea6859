//! The exact step in the eigenbasis of the first-order system: diagonal,
//! O(modes) per step instead of the dense O(n^2) product.
//!
//! With y = (q, theta, q', theta') the semi-discrete system is
//! y' = A y + B_F F + B_tau tau (see [`crate::integrate::exponential`]). The
//! damping acts on the beam and not on the hub's own inertia, so A is not
//! diagonalised by the undamped modes; its eigenvectors are complex. On
//! A = V diag(lambda) V^-1 the step with the torque held and F held at the
//! mean of its values at the step's ends (the dense scheme's inputs) is, per
//! mode k,
//!
//! ```text
//! w_k <- e^{lambda_k dt} w_k + phi_k (V^-1 B_F)_k F_mean + phi_k (V^-1 B_tau)_k tau,
//! phi_k = (e^{lambda_k dt} - 1) / lambda_k,
//! ```
//!
//! exact for the linear plant like the dense step, and no matrix
//! exponential is needed. The eigenvalues come in conjugate pairs (and a few
//! real ones: the hub angle, the decay of the hub rate), so one mode of each
//! pair is kept and y = sum_k c_k Re(w_k v_k) with c_k = 2 for a pair, 1 for a
//! real mode. What the controller measures is linear in y, so it is read off
//! w by the measurement of each mode's real and imaginary parts
//! ([`Measurement::shifted`]), whatever the signals of the table.
//!
//! The decomposition: A is balanced (velocities divided by a frequency
//! scale, so that its blocks are of one size), and decomposed by faer (real
//! Schur form and the eigenvectors of its quasi-triangular factor). It is
//! refused (the caller falls back to the dense step) when its residual, the
//! conditioning of V or a growing mode says the basis is not a good one: a
//! plant without damping has a Jordan block at 0 (the rigid hub), and nearly
//! critically damped modes cannot be paired.
//!
//! The numbers differ from the dense step's by rounding amplified by the
//! conditioning of V: `tests/batch.rs` measures and bounds the difference
//! of whole runs.

use std::sync::Arc;

use faer::linalg::solvers::DenseSolveCore;
use nalgebra::{Complex, DMatrix};

use crate::beam::Beam;
use crate::cache::Recent;
use crate::control::{HeldSignals, Measurement, Signals, MEASURED};
use crate::integrate::exponential::{FirstOrder, MAX_SQUARINGS, MAX_UNKNOWNS};
use crate::integrate::State;

type C64 = Complex<f64>;

/// Largest accepted relative residual ||A V - V Lambda|| / (||A|| ||V||).
const MAX_RESIDUAL: f64 = 1e-11;

/// Largest accepted condition number ||V||_F ||V^-1||_F of the basis. The
/// hub's angle and the slow decay of its rate (the damping on rho z theta_t)
/// are two real modes with nearly parallel vectors, more nearly so as the
/// damping c falls: measured 1.7e8 on the paper's plant (c = 0.02), 3.5e8 at
/// c = 0.01, 8.1e8 at c = 0.005 (where the modal runs still follow the dense
/// ones to 1.2e-5 of max |tip| and 8e-8 of max |theta|), 1.8e9 at c = 0.001;
/// without damping of the hub rate (no damping, or the rig's structural
/// damping with a drive that has none) the hub is a Jordan block, and the
/// lifted rate mode is parallel to the angle's (measured 1.8e19). Those
/// run on the dense step. The rig's plant with the motor's damping folded
/// in (0.084 N m s/rad): 3.1e6.
const MAX_CONDITION: f64 = 1e9;

/// Fastest growth accepted of a mode [1/s]. The plant is passive, so no mode
/// grows; an eigenvalue with Re > 0 is a nearly defective pair (the hub's)
/// split by rounding: +0.004 without damping, +0.0018 at c = 0.001, against
/// at most +1.3e-4 on the paper's plant under +-10% EI and rho scatter.
const MAX_GROWTH: f64 = 1e-3;

/// The step over a whole hold of a sampled loop's plant steps with the
/// input held, and a bound on how far the hub rate moves within it
/// ([`Modal::hold`]: built per run for its period, from the basis).
#[derive(Debug)]
pub struct Hold {
    mu_re: Vec<f64>,
    mu_im: Vec<f64>,
    /// The response to a unit input held over the hold (real parts, then
    /// imaginary parts).
    g: Vec<f64>,
    /// Per mode, the most the hub rate moves within the hold per unit of
    /// |Re w_k| + |Im w_k| at its start ...
    reach: Vec<f64>,
    /// ... and per unit of |input|.
    reach_input: f64,
}

/// The step of one (plant, grid, dt) in modal coordinates.
#[derive(Debug)]
pub struct Modal {
    /// Kept modes.
    m: usize,
    /// Beam unknowns plus the hub.
    n1: usize,
    /// e^{lambda dt} per mode (real and imaginary parts).
    mu_re: Vec<f64>,
    mu_im: Vec<f64>,
    /// The modal response to a unit torque held over a step (real parts,
    /// then imaginary parts).
    g: Vec<f64>,
    /// phi_k (V^-1 B_F)_k, column-major (node after node, every mode of a
    /// node together, so that the product runs across modes).
    load_re: Vec<f64>,
    load_im: Vec<f64>,
    /// Rows of V^-1 of the kept modes (modes x 2 n1, row-major) in the
    /// balanced coordinates, and the balancing frequency.
    proj_re: Vec<f64>,
    proj_im: Vec<f64>,
    omega: f64,
    /// What the real and imaginary part of each mode measures: every
    /// signal of the state.
    read: Reader<READ_ROWS>,
    /// The measurement of the unit torque response.
    pub unit: Measurement,
    /// The damping of the drive's affine part folded into the hub's
    /// (see [`Modal::new`]); 0: none.
    pub damping: f64,
    dt: f64,
    /// For [`Modal::hold`], per kept mode: lambda, the input's rate of
    /// change beta = (V^-1 B_tau)_k, and how much of the hub rate a unit
    /// of the mode carries, c_k omega |v_k[theta']|.
    lam: Vec<C64>,
    beta: Vec<C64>,
    rate: Vec<f64>,
}

/// A run's modal state: one complex coordinate per kept mode, the real
/// parts and then the imaginary parts.
#[derive(Debug, Clone)]
pub struct ModalState {
    x: Vec<f64>,
}

/// The signals of [`Measurement`] read off the state (not held), which come
/// first in [`MEASURED`].
const STATE_SIGNALS: usize = {
    let mut n = 0;
    while n < MEASURED.len() && !MEASURED[n].held {
        n += 1;
    }
    n
};

/// Lanes of [`Modal::read`]: the state's signals, padded to whole SIMD
/// vectors.
const READ_ROWS: usize = STATE_SIGNALS.div_ceil(4) * 4;

/// The measurement of some of the state's signals: one column of `R` lanes
/// per coordinate of [`ModalState`], column-major, so that a measurement is
/// one pass over the coordinates with every signal's sum in its own lane.
/// A signal's sum is the same in every reader that has it.
#[derive(Debug, Clone)]
pub struct Reader<const R: usize> {
    cols: Vec<[f64; R]>,
    /// The signal (index in [`MEASURED`]) of each lane; None: padding.
    lanes: [Option<usize>; R],
}

impl<const R: usize> Reader<R> {
    /// What the controller measures in modal state `w` at time `t`: the
    /// reader's signals (the other signals of the state are NaN) and the
    /// values `held` over the step.
    #[inline(always)]
    pub fn measure(&self, w: &ModalState, t: f64, theta_d: f64, held: HeldSignals) -> Measurement {
        // Four partial sums (coordinates k mod 4), so that the additions of
        // consecutive coordinates do not wait on each other.
        let mut acc = [[0.0; R]; 4];
        let cols = self.cols.chunks_exact(4);
        let xs = w.x.chunks_exact(4);
        let (rest_c, rest_x) = (cols.remainder(), xs.remainder());
        for (c4, x4) in cols.zip(xs) {
            for j in 0..4 {
                for r in 0..R {
                    acc[j][r] += c4[j][r] * x4[j];
                }
            }
        }
        for (j, (col, x)) in rest_c.iter().zip(rest_x).enumerate() {
            for r in 0..R {
                acc[j][r] += col[r] * x;
            }
        }
        let sig: [f64; R] =
            std::array::from_fn(|r| (acc[0][r] + acc[1][r]) + (acc[2][r] + acc[3][r]));
        let mut v = Measurement::ZERO.with_held(held).values();
        v[0] = t;
        v[1] = theta_d;
        v[2..2 + STATE_SIGNALS].fill(f64::NAN);
        for (lane, x) in self.lanes.iter().zip(sig) {
            if let Some(i) = lane {
                v[2 + i] = x;
            }
        }
        Measurement::from_values(&v)
    }
}

impl Modal {
    /// The modal step of `beam` at `dt`, or None where the eigenbasis is not
    /// a sound one (see the module docs) or the grid is beyond the
    /// exponential scheme's size.
    ///
    /// `damping` is the damping b of the drive's affine part
    /// ([`crate::actuator::DriveStage::affine`]), taken into the hub's: the
    /// step's input is then the drive's effort u, the torque u - b theta'.
    pub fn new(beam: &Beam, dt: f64, damping: f64) -> Option<Self> {
        if beam.ndof > MAX_UNKNOWNS || !(dt.is_finite() && dt > 0.0) {
            return None;
        }
        let mut fo = FirstOrder::new(beam).ok()?;
        let n1 = beam.ndof + 1;
        if damping != 0.0 {
            // tau = u - b theta': the hub's column of M^-1 C gains b M^-1 e.
            for i in 0..n1 {
                fo.minv_c[(i, n1 - 1)] += damping * fo.minv_e[(i, 0)];
            }
        }
        let ns = 2 * n1;
        let nf = beam.n + 1;
        // The dense scheme refuses a step whose Van Loan matrix has a 1-norm
        // beyond its squarings' reach; such a sample goes to the dense path,
        // which reports it, rather than running here.
        let col_sums = |m: &DMatrix<f64>| -> Vec<f64> {
            m.column_iter()
                .map(|c| c.iter().map(|x| (x * dt).abs()).sum::<f64>())
                .collect()
        };
        let norm_z = col_sums(&fo.minv_k)
            .into_iter()
            .chain(col_sums(&fo.minv_c).into_iter().map(|x| dt + x))
            .chain(col_sums(&fo.minv_l))
            .chain(col_sums(&fo.minv_e))
            .fold(0.0, f64::max);
        if norm_z.is_nan() || norm_z > 5.4 * 2f64.powi(MAX_SQUARINGS) {
            return None;
        }
        // Balance: x' scaled by 1/omega, so that both off-diagonal blocks of
        // A are of the size of the stiffest frequency.
        let row_sum = (0..n1)
            .map(|i| fo.minv_k.row(i).iter().map(|x| x.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let omega = if row_sum > 0.0 && row_sum.is_finite() {
            row_sum.sqrt()
        } else {
            1.0
        };
        let ar = faer::Mat::<f64>::from_fn(ns, ns, |i, j| match (i < n1, j < n1) {
            (true, true) => 0.0,
            (true, false) => f64::from(u8::from(j == n1 + i)) * omega,
            (false, true) => -fo.minv_k[(i - n1, j)] / omega,
            (false, false) => -fo.minv_c[(i - n1, j - n1)],
        });
        let norm_a = ar.norm_l2();
        if !norm_a.is_finite() {
            return None;
        }
        let tol = 1e-9 * norm_a;
        let (lambda, vecs) = eigenpairs(&ar, n1 - 1, omega)?;
        // Keep one mode of each conjugate pair and the real modes; the basis
        // holds each pair as v, conj(v) exactly, so that V^-1 maps a real
        // state to conjugate coordinates.
        let mut kept = Vec::new();
        let mut reals = Vec::new();
        let mut negatives = 0;
        for (k, l) in lambda.iter().enumerate() {
            if l.im > tol {
                kept.push(k);
            } else if l.im < -tol {
                negatives += 1;
            } else {
                reals.push(k);
            }
        }
        if negatives != kept.len() {
            return None;
        }
        let pairs = kept.len();
        kept.extend(&reals);
        let m = kept.len();
        let mut v = DMatrix::<C64>::zeros(ns, ns);
        let mut lam = vec![C64::new(0.0, 0.0); ns];
        for (slot, &k) in kept.iter().enumerate() {
            let mut col: Vec<C64> = vecs.column(k).iter().copied().collect();
            let mut l = lambda[k];
            if slot >= pairs {
                // A real mode: turn its phase out and drop the rounding.
                let big = col
                    .iter()
                    .copied()
                    .max_by(|a, b| a.norm().total_cmp(&b.norm()))?;
                let phase = big / big.norm();
                col.iter_mut()
                    .for_each(|x| *x = C64::new((*x / phase).re, 0.0));
                l = C64::new(l.re, 0.0);
            }
            let norm = col.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
            if !(norm > 0.0 && norm.is_finite()) {
                return None;
            }
            for (i, x) in col.iter().enumerate() {
                v[(i, slot)] = x / norm;
            }
            lam[slot] = l;
            if slot < pairs {
                for i in 0..ns {
                    v[(i, m + slot)] = (col[i] / norm).conj();
                }
                lam[m + slot] = l.conj();
            }
        }
        // V^-1 and the residual A V - V Lambda, in faer (an inverse of a
        // singular V is not finite, and refused by its condition).
        let vf = faer::Mat::<C64>::from_fn(ns, ns, |i, j| v[(i, j)]);
        let vinv_f = vf.partial_piv_lu().inverse();
        let vinv = DMatrix::<C64>::from_fn(ns, ns, |i, j| vinv_f[(i, j)]);
        let cond = v.norm() * vinv.norm();
        let af = faer::Mat::<C64>::from_fn(ns, ns, |i, j| C64::new(ar[(i, j)], 0.0));
        let av = &af * &vf;
        let mut res2 = 0.0;
        for (j, l) in lam.iter().enumerate() {
            for i in 0..ns {
                res2 += (av[(i, j)] - v[(i, j)] * l).norm_sqr();
            }
        }
        let residual = res2.sqrt() / (norm_a * v.norm());
        let growth = lam.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max);
        if !(cond.is_finite()
            && cond <= MAX_CONDITION
            && residual <= MAX_RESIDUAL
            && growth <= MAX_GROWTH)
        {
            return None;
        }

        let (mu, phi): (Vec<C64>, Vec<C64>) = lam[..m].iter().map(|&l| exp_phi(l, dt)).unzip();
        // Inputs in the balanced coordinates: accelerations scaled by 1/omega.
        let mut load_re = vec![0.0; m * nf];
        let mut load_im = vec![0.0; m * nf];
        let mut g = vec![0.0; 2 * m];
        // (V^-1 B_tau)_k: the input's rate of change of each mode.
        let mut beta = vec![C64::new(0.0, 0.0); m];
        let mut proj_re = vec![0.0; m * ns];
        let mut proj_im = vec![0.0; m * ns];
        for k in 0..m {
            for j in 0..nf {
                let mut s = C64::new(0.0, 0.0);
                for i in 0..n1 {
                    s += vinv[(k, n1 + i)] * (fo.minv_l[(i, j)] / omega);
                }
                let x = phi[k] * s;
                load_re[j * m + k] = x.re;
                load_im[j * m + k] = x.im;
            }
            let mut s = C64::new(0.0, 0.0);
            for i in 0..n1 {
                s += vinv[(k, n1 + i)] * (fo.minv_e[(i, 0)] / omega);
            }
            beta[k] = s;
            let x = phi[k] * s;
            g[k] = x.re;
            g[m + k] = x.im;
            for i in 0..ns {
                proj_re[k * ns + i] = vinv[(k, i)].re;
                proj_im[k * ns + i] = vinv[(k, i)].im;
            }
        }
        // What each mode measures, from its physical shape c Re(w v).
        let shape = |k: usize, part: fn(C64) -> f64| -> Measurement {
            let c = if k < pairs { 2.0 } else { 1.0 };
            let x: Vec<f64> = (0..ns)
                .map(|i| {
                    let scale = if i < n1 { 1.0 } else { omega };
                    c * scale * part(v[(i, k)])
                })
                .collect();
            let s = State {
                alpha: x[..n1 - 1].to_vec(),
                theta: x[n1 - 1],
                alpha_dot: x[n1..ns - 1].to_vec(),
                theta_dot: x[ns - 1],
            };
            Measurement::of_state(beam, &s, 0.0, 0.0, HeldSignals::default())
        };
        let mut cols = vec![[0.0; READ_ROWS]; 2 * m];
        for k in 0..m {
            for (col, part) in [(k, (|x| x.re) as fn(C64) -> f64), (m + k, |x: C64| -x.im)] {
                let v = shape(k, part).values();
                cols[col][..STATE_SIGNALS].copy_from_slice(&v[2..2 + STATE_SIGNALS]);
            }
        }
        let read = Reader {
            cols,
            lanes: std::array::from_fn(|i| (i < STATE_SIGNALS).then_some(i)),
        };
        let rate = (0..m)
            .map(|k| {
                let c = if k < pairs { 2.0 } else { 1.0 };
                c * omega * v[(ns - 1, k)].norm()
            })
            .collect();
        let mut out = Modal {
            m,
            n1,
            mu_re: mu.iter().map(|x| x.re).collect(),
            mu_im: mu.iter().map(|x| x.im).collect(),
            g,
            load_re,
            load_im,
            proj_re,
            proj_im,
            omega,
            read,
            unit: Measurement::ZERO,
            damping,
            dt,
            lam: lam[..m].to_vec(),
            beta,
            rate,
        };
        let g = ModalState { x: out.g.clone() };
        out.unit = out.measure(&g, 0.0, 0.0, HeldSignals::default());
        Some(out)
    }

    /// Kept modes.
    pub fn modes(&self) -> usize {
        self.m
    }

    /// The modal coordinates of a physical state.
    pub fn project(&self, s: &State) -> ModalState {
        let ns = 2 * self.n1;
        let mut y = Vec::with_capacity(ns);
        y.extend_from_slice(&s.alpha);
        y.push(s.theta);
        y.extend(s.alpha_dot.iter().map(|x| x / self.omega));
        y.push(s.theta_dot / self.omega);
        let dot = |p: &[f64]| p.iter().zip(&y).map(|(a, b)| a * b).sum::<f64>();
        let re = (0..self.m).map(|k| dot(&self.proj_re[k * ns..(k + 1) * ns]));
        let im = (0..self.m).map(|k| dot(&self.proj_im[k * ns..(k + 1) * ns]));
        ModalState {
            x: re.chain(im).collect(),
        }
    }

    /// The forcing of a step in modal coordinates, for the nodal load
    /// `mean` held over it ([`crate::disturbance::Disturbance::step_mean`]); `re` and `im` take
    /// one value per mode.
    #[inline(always)]
    pub fn load_forcing(&self, mean: &[f64], re: &mut [f64], im: &mut [f64]) {
        let m = self.m;
        let (re, im) = (&mut re[..m], &mut im[..m]);
        re.fill(0.0);
        im.fill(0.0);
        let loads = self
            .load_re
            .chunks_exact(m)
            .zip(self.load_im.chunks_exact(m));
        for ((lr, li), &f) in loads.zip(mean.iter()) {
            let (lr, li) = (&lr[..m], &li[..m]);
            for k in 0..m {
                re[k] += lr[k] * f;
                im[k] += li[k] * f;
            }
        }
    }

    /// One step with torque 0: w <- e^{lambda dt} w + the forcing (`None`:
    /// no disturbance).
    #[inline(always)]
    pub fn free_step(&self, w: &mut ModalState, forcing: Option<(&[f64], &[f64])>) {
        let m = self.m;
        let (wr, wi) = w.x.split_at_mut(m);
        let (wi, mr, mi) = (&mut wi[..m], &self.mu_re[..m], &self.mu_im[..m]);
        for k in 0..m {
            let (a, b) = (wr[k], wi[k]);
            wr[k] = mr[k] * a - mi[k] * b;
            wi[k] = mr[k] * b + mi[k] * a;
        }
        if let Some((fr, fi)) = forcing {
            let (fr, fi) = (&fr[..m], &fi[..m]);
            for k in 0..m {
                wr[k] += fr[k];
                wi[k] += fi[k];
            }
        }
    }

    /// The step over a hold of `steps` plant steps, and its bound on the
    /// hub rate's excursion. Within the hold (0 <= t <= T), w_k(t) - w_k(0)
    /// = (e^{lambda t} - 1) w_k(0) + phi_k(t) beta_k u, with |e^{lambda t} -
    /// 1| <= min(|lambda| t, 2) g_k and |phi_k(t)| <= t g_k, g_k =
    /// e^{max(Re lambda, 0) T}; the hub rate reads each mode by its `rate`.
    pub fn hold(&self, steps: usize) -> Hold {
        let span = steps as f64 * self.dt;
        let m = self.m;
        let mut h = Hold {
            mu_re: Vec::with_capacity(m),
            mu_im: Vec::with_capacity(m),
            g: vec![0.0; 2 * m],
            reach: Vec::with_capacity(m),
            reach_input: 0.0,
        };
        for k in 0..m {
            let (l, b) = (self.lam[k], self.beta[k]);
            let (e, phi) = exp_phi(l, span);
            h.mu_re.push(e.re);
            h.mu_im.push(e.im);
            let g = phi * b;
            (h.g[k], h.g[m + k]) = (g.re, g.im);
            let grow = (l.re.max(0.0) * span).exp();
            h.reach
                .push(self.rate[k] * (l.norm() * span).min(2.0) * grow);
            h.reach_input += self.rate[k] * b.norm() * span * grow;
        }
        h
    }

    /// One step over the hold `h` with the input `u` held and no
    /// disturbance.
    #[inline(always)]
    pub fn hold_step(&self, h: &Hold, w: &mut ModalState, u: f64) {
        let m = self.m;
        let (wr, wi) = w.x.split_at_mut(m);
        let (wi, mr, mi) = (&mut wi[..m], &h.mu_re[..m], &h.mu_im[..m]);
        let (gr, gi) = h.g.split_at(m);
        for k in 0..m {
            let (a, b) = (wr[k], wi[k]);
            wr[k] = mr[k] * a - mi[k] * b + u * gr[k];
            wi[k] = mr[k] * b + mi[k] * a + u * gi[k];
        }
    }

    /// A bound on how far the hub rate moves from its value at `w` within
    /// the hold `h` with the input held at a value of magnitude `u_abs`.
    #[inline(always)]
    pub fn hold_reach(&self, h: &Hold, w: &ModalState, u_abs: f64) -> f64 {
        let m = self.m;
        let (wr, wi) = w.x.split_at(m);
        let mut sum = h.reach_input * u_abs;
        for k in 0..m {
            sum += h.reach[k] * (wr[k].abs() + wi[k].abs());
        }
        sum
    }

    /// Adds the response to the torque `tau` held over the step just taken.
    #[inline(always)]
    pub fn add_torque(&self, w: &mut ModalState, tau: f64) {
        for (x, g) in w.x.iter_mut().zip(&self.g) {
            *x += tau * g;
        }
    }

    /// What the controller measures in modal state `w` at time `t`: every
    /// signal of the state is one row of `Modal::read` times the modal
    /// coordinates, summed coordinate after coordinate (the same order on
    /// every SIMD width).
    #[inline(always)]
    pub fn measure(&self, w: &ModalState, t: f64, theta_d: f64, held: HeldSignals) -> Measurement {
        self.read.measure(w, t, theta_d, held)
    }

    /// The reader of the state's signals in `signals` alone (the others
    /// read NaN), in `R` lanes; None when they need more.
    pub fn reader<const R: usize>(&self, signals: Signals) -> Option<Reader<R>> {
        let mut lanes = [None; R];
        let mut used = (0..STATE_SIGNALS).filter(|&i| signals.contains(i));
        for (lane, i) in lanes.iter_mut().zip(used.by_ref()) {
            *lane = Some(i);
        }
        if used.next().is_some() {
            return None;
        }
        let cols = self
            .read
            .cols
            .iter()
            .map(|c| lanes.map(|l| l.map_or(0.0, |i| c[i])));
        Some(Reader {
            cols: cols.collect(),
            lanes,
        })
    }

    /// The reader of every signal of the state.
    pub fn full_reader(&self) -> &Reader<READ_ROWS> {
        &self.read
    }
}

/// e^{lambda h} and phi = (e^{lambda h} - 1) / lambda, the step's response
/// to a unit rate held over h (phi by its series where lambda h is small,
/// exact to rounding there).
fn exp_phi(l: C64, h: f64) -> (C64, C64) {
    let z = l * h;
    let e = z.exp();
    let phi = if z.norm() < 1e-4 {
        C64::new(h, 0.0) * (C64::new(1.0, 0.0) + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)))
    } else {
        (e - 1.0) / l
    };
    (e, phi)
}

/// The eigenvalues and eigenvectors of the balanced first-order matrix `ar`
/// (faer: Hessenberg reduction, real Schur form, eigenvectors of the
/// quasi-triangular factor), with the hub's angle (index `angle`) taken
/// out of the decomposition where nothing depends on it (its column of
/// `ar` is 0: the beam's deflection is measured from the hub), as it is in
/// every plant here.
///
/// The angle is then an exact mode (lambda = 0, the vector e_theta), and
/// every other mode is one of the system without the angle (z: the
/// deflections and all the rates), lifted: its angle component is
/// omega z_rate / lambda (theta' = lambda theta on a mode, and the balanced
/// rate is theta' / omega). Decomposed whole instead, the angle and the
/// slow decay of the hub rate form a nearly defective pair whose
/// eigenvalues rounding moves far: the angle's came out at -9.0e-5 1/s on
/// the paper's plant and -1.8e-6 on the rig's with the motor's damping, a
/// drift of theta of that fraction of itself per second. None where a
/// mode without the angle has lambda = 0 (an undamped hub rate: a Jordan
/// block with the angle) or faer fails.
fn eigenpairs(ar: &faer::Mat<f64>, angle: usize, omega: f64) -> Option<(Vec<C64>, DMatrix<C64>)> {
    let ns = ar.nrows();
    let to_c = |x: faer::c64| C64::new(x.re, x.im);
    // Every plant here has the angle's column 0; the whole decomposition
    // stays for one that would not.
    if (0..ns).any(|i| ar[(i, angle)] != 0.0) {
        let eig = ar.eigen().ok()?;
        let (u, s) = (eig.U(), eig.S().column_vector());
        let vecs = DMatrix::<C64>::from_fn(ns, ns, |i, j| to_c(u[(i, j)]));
        return Some(((0..ns).map(|k| to_c(s[k])).collect(), vecs));
    }
    // Without the angle's row and column.
    let skip = |i: usize| if i < angle { i } else { i + 1 };
    let reduced = faer::Mat::<f64>::from_fn(ns - 1, ns - 1, |i, j| ar[(skip(i), skip(j))]);
    let eig = reduced.eigen().ok()?;
    let (u, s) = (eig.U(), eig.S().column_vector());
    let mut lambda = vec![C64::new(0.0, 0.0); ns];
    let mut vecs = DMatrix::<C64>::zeros(ns, ns);
    // The rate of the hub in the reduced coordinates (the last one).
    let rate = ns - 2;
    for k in 0..ns - 1 {
        let l = to_c(s[k]);
        if l.norm() == 0.0 {
            return None;
        }
        lambda[k] = l;
        for i in 0..ns - 1 {
            vecs[(skip(i), k)] = to_c(u[(i, k)]);
        }
        vecs[(angle, k)] = to_c(u[(rate, k)]) * omega / l;
    }
    vecs[(angle, ns - 1)] = C64::new(1.0, 0.0);
    Some((lambda, vecs))
}

/// What identifies a modal step: the plant's parameters, the grid and dt,
/// bit for bit, and the damping folded in (its bits).
type Key = (crate::beam::StepKey, u64);

/// Modal steps of the most recent grids and steps (8; None: not applicable).
static CACHE: Recent<Key, Option<Arc<Modal>>> = Recent::new(8);

/// [`Modal::new`], cached per (plant, grid, dt, damping).
pub fn cached(beam: &Beam, dt: f64, damping: f64) -> Option<Arc<Modal>> {
    let key = (beam.step_key(dt), damping.to_bits());
    CACHE.get_or(key, || Modal::new(beam, dt, damping).map(Arc::new))
}
