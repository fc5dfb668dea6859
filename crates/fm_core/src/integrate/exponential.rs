//! Exact integration of the semi-discrete system over a step (exponential
//! integrator, the "zero-order hold" discretisation of control engineering).
//!
//! In first-order form y = (q, theta, q', theta'), y' = A y + B_F F + B_tau tau
//! with
//!
//! ```text
//! A = [[0, I], [-M^-1 K, -M^-1 C]],   B_F = [0; M^-1 L],   B_tau = [0; M^-1 e_theta],
//! ```
//!
//! L the work-consistent load map from the nodal disturbance F(z_0..z_N, t)
//! to the generalised forces ([`Beam::load`]). With the torque held and F
//! held at the mean of its values at the two ends of the step (the load the
//! trapezoidal rule uses), the step is
//!
//! ```text
//! y_{n+1} = Phi y_n + G (F_n + F_{n+1})/2 + g_tau tau,
//! ```
//!
//! with Phi = e^{A dt}, G = Int_0^dt e^{A s} ds B_F and g_tau = Int_0^dt
//! e^{A s} ds B_tau, all from one matrix exponential of Van Loan's block
//! matrix [[A dt, B dt], [0, 0]], computed once per (grid, dt). The plant has
//! no time-step error for a held torque and a load constant over the step;
//! the only step error left is that of the mean load, second order in dt
//! with the small constant of F's slow variation in time. The price is a
//! dense step: O(n^2) per step for n unknowns, so the scheme is meant for the
//! small grids that Hermite elements make accurate (its size is capped by
//! [`MAX_UNKNOWNS`]). The product runs in the widest SIMD the processor has
//! (`pulp`, chosen at run time).

use std::sync::Arc;

use crate::cache::Recent;

use nalgebra::{DMatrix, DVector};

use crate::beam::Beam;
use crate::disturbance::Disturbance;
use crate::error::{FmError, FmResult, Num};
use crate::integrate::State;

/// Most squarings the step's set-up may take (dt up to about 5 s on the
/// default grid).
pub(crate) const MAX_SQUARINGS: i32 = 40;

/// Most beam unknowns the dense step accepts (64 Hermite elements); its
/// set-up is a matrix exponential of order 2 (ndof + 1) + 2 (N + 2).
pub const MAX_UNKNOWNS: usize = 128;

#[derive(Debug, Clone)]
pub struct Exponential {
    arch: pulp::Arch,
    dt: f64,
    /// Beam unknowns plus the hub.
    n1: usize,
    ops: Arc<Operators>,
    /// g_tau as a state: the end of a step from rest, unforced, under unit torque.
    pub(crate) unit: State,
    /// [y; mean F] and the product.
    w: DVector<f64>,
    out: DVector<f64>,
    /// F at the nodes z_0..z_N at the current time of the state.
    pub(crate) f_now: Vec<f64>,
    f_next: Vec<f64>,
}

impl Exponential {
    pub fn new(beam: &Beam, dt: f64) -> FmResult<Self> {
        let n1 = beam.ndof + 1;
        let nf = beam.n + 1;
        let ops = cached(beam, dt)?;
        let g = ops.g_tau.as_slice();
        let unit = State {
            alpha: g[..n1 - 1].to_vec(),
            theta: g[n1 - 1],
            alpha_dot: g[n1..2 * n1 - 1].to_vec(),
            theta_dot: g[2 * n1 - 1],
        };
        Ok(Exponential {
            arch: pulp::Arch::new(),
            dt,
            n1,
            ops,
            unit,
            w: DVector::zeros(2 * n1 + nf),
            f_next: vec![0.0; nf],
            out: DVector::zeros(2 * n1),
            f_now: vec![0.0; nf],
        })
    }

    pub fn start(&mut self, dist: &Disturbance, t0: f64) {
        dist.eval(t0, &mut self.f_now);
    }

    pub fn step(&mut self, dist: &Disturbance, t: f64, tau: f64, s: &mut State) {
        let dt = self.dt;
        let n1 = self.n1;
        let ns = 2 * n1;
        let nf = self.f_now.len();
        let w = self.w.as_mut_slice();
        w[..n1 - 1].copy_from_slice(&s.alpha);
        w[n1 - 1] = s.theta;
        w[n1..ns - 1].copy_from_slice(&s.alpha_dot);
        w[ns - 1] = s.theta_dot;
        let cols = if dist.is_zero() {
            ns
        } else {
            dist.eval(t + dt, &mut self.f_next);
            Disturbance::step_mean(&self.f_now, &self.f_next, &mut w[ns..]);
            std::mem::swap(&mut self.f_now, &mut self.f_next);
            ns + nf
        };
        let o = self.out.as_mut_slice();
        o.copy_from_slice(self.ops.g_tau.as_slice());
        o.iter_mut().for_each(|x| *x *= tau);
        self.arch.dispatch(MulAdd {
            p: self.ops.p.as_slice(),
            rows: ns,
            w: &w[..cols],
            out: o,
        });
        let o = self.out.as_slice();
        s.alpha.copy_from_slice(&o[..n1 - 1]);
        s.theta = o[n1 - 1];
        s.alpha_dot.copy_from_slice(&o[n1..ns - 1]);
        s.theta_dot = o[ns - 1];
    }
}

/// The step's matrices for one (grid, dt): [Phi | G] and g_tau.
#[derive(Debug)]
struct Operators {
    /// [Phi | G]: 2 n1 rows, 2 n1 + N + 1 columns, column-major.
    p: DMatrix<f64>,
    g_tau: DVector<f64>,
}

/// What identifies a set of operators: the plant's parameters, the grid and
/// dt, bit for bit.
type Key = crate::beam::StepKey;

/// Operators of the most recent grids and steps (8). Setting one up is a
/// matrix exponential (milliseconds for the default grid, more than a whole
/// short run); sweeps over gains and repeated runs reuse it.
static CACHE: Recent<Key, Arc<Operators>> = Recent::new(8);

fn cached(beam: &Beam, dt: f64) -> FmResult<Arc<Operators>> {
    CACHE.get_or_try(beam.step_key(dt), || Operators::new(beam, dt).map(Arc::new))
}

impl Operators {
    fn new(beam: &Beam, dt: f64) -> FmResult<Self> {
        let n = beam.ndof;
        let n1 = n + 1;
        let ns = 2 * n1;
        if n > MAX_UNKNOWNS {
            return Err(FmError::invalid(
                "scheme",
                "\"exponential\"",
                format!(
                    "takes at most {MAX_UNKNOWNS} beam unknowns (n_nodes <= 64 Hermite elements or \
                     <= 128 finite-difference nodes); this grid has {n}: use fewer nodes or \
                     set scheme = \"implicit\" (banded, any grid)"
                ),
            ));
        }
        let nf = beam.n + 1;
        let FirstOrder {
            minv_k,
            minv_c,
            minv_l,
            minv_e,
        } = FirstOrder::new(beam)?;

        // Van Loan: Z = [[A dt, B dt], [0, 0]] with the inputs (F, tau); the
        // top blocks of e^Z are [Phi, Int_0^dt e^{A s} ds B].
        let ni = nf + 1;
        let nz = ns + ni;
        let mut z = DMatrix::zeros(nz, nz);
        for i in 0..n1 {
            z[(i, n1 + i)] = dt;
        }
        z.view_mut((n1, 0), (n1, n1)).copy_from(&(-&minv_k * dt));
        z.view_mut((n1, n1), (n1, n1)).copy_from(&(-&minv_c * dt));
        z.view_mut((n1, ns), (n1, nf)).copy_from(&(&minv_l * dt));
        z.view_mut((n1, ns + nf), (n1, 1))
            .copy_from(&(&minv_e * dt));
        // The scaling and squaring takes about log2(|Z|_1 / 5.4) squarings:
        // refuse a step so long that this would be absurd (it would only
        // overflow), rather than spend minutes finding out.
        let norm_1 = |cols: &mut dyn Iterator<Item = f64>| cols.fold(0.0, f64::max);
        let norm = norm_1(
            &mut z
                .column_iter()
                .map(|c| c.iter().map(|x| x.abs()).sum::<f64>()),
        );
        let limit = 5.4 * 2f64.powi(MAX_SQUARINGS);
        if norm.is_nan() || norm > limit {
            // The bound from the norm per second of step (Z / dt, finite on
            // every plant), not from Z's, which overflows for a huge dt.
            let col_norm = |b: &DMatrix<f64>| {
                norm_1(&mut b.column_iter().map(|c| c.iter().map(|x| x.abs()).sum()))
            };
            let per_s = [
                col_norm(&minv_k),
                1.0 + col_norm(&minv_c),
                col_norm(&minv_l),
                col_norm(&minv_e),
            ]
            .into_iter()
            .fold(0.0, f64::max);
            return Err(FmError::invalid(
                "dt",
                Num(dt),
                format!(
                    "too long for the exponential scheme on this grid (|A dt|_1 = {}); \
                     use dt below {} s",
                    Num(norm),
                    Num(limit / per_s)
                ),
            ));
        }
        let ez = z.exp();
        if ez.iter().any(|x| !x.is_finite()) {
            return Err(FmError::invalid(
                "dt",
                Num(dt),
                "the matrix exponential of the step overflowed",
            ));
        }
        let phi = ez.view((0, 0), (ns, ns));
        let psi1 = ez.view((0, ns), (ns, ni));
        let mut pm = DMatrix::zeros(ns, ns + nf);
        pm.view_mut((0, 0), (ns, ns)).copy_from(&phi);
        pm.view_mut((0, ns), (ns, nf))
            .copy_from(&psi1.columns(0, nf));
        let g_tau = DVector::from_column_slice(psi1.column(nf).as_slice());
        Ok(Operators { p: pm, g_tau })
    }
}

/// The semi-discrete system solved for its accelerations:
/// x'' = -M^-1 K x - M^-1 C x' + M^-1 L F + M^-1 e_theta tau.
#[derive(Debug)]
pub(crate) struct FirstOrder {
    pub minv_k: DMatrix<f64>,
    pub minv_c: DMatrix<f64>,
    /// n1 x (N + 1): column j the accelerations of a unit F at node j.
    pub minv_l: DMatrix<f64>,
    /// n1 x 1: the accelerations of a unit hub torque.
    pub minv_e: DMatrix<f64>,
}

impl FirstOrder {
    pub(crate) fn new(beam: &Beam) -> FmResult<Self> {
        let n = beam.ndof;
        let n1 = n + 1;
        let (m, k) = beam.dense_mass_stiffness();
        let c = beam.dense_damping(&m);
        let chol = beam.mass_cholesky(&m)?;
        let minv_k = chol.solve(&k);
        let minv_c = chol.solve(&c);
        let load = beam.dense_load();
        let minv_l = chol.solve(&load);
        let mut e_theta = DMatrix::zeros(n1, 1);
        e_theta[(n, 0)] = 1.0;
        let minv_e = chol.solve(&e_theta);
        Ok(FirstOrder {
            minv_k,
            minv_c,
            minv_l,
            minv_e,
        })
    }
}

/// out += P w for a column-major P with `rows` rows, four columns per pass
/// over `out`, in the widest SIMD the processor has (chosen at run time),
/// with the same rounding on every processor.
struct MulAdd<'a> {
    p: &'a [f64],
    rows: usize,
    w: &'a [f64],
    out: &'a mut [f64],
}

impl pulp::WithSimd for MulAdd<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let rows = self.rows;
        let p = &self.p[..rows * self.w.len()];
        let (out_v, out_t) = S::as_mut_simd_f64s(self.out);
        let mut cols = p.chunks_exact(4 * rows);
        let mut ws = self.w.chunks_exact(4);
        for (block, x) in (&mut cols).zip(&mut ws) {
            let (c0, rest) = block.split_at(rows);
            let (c1, rest) = rest.split_at(rows);
            let (c2, c3) = rest.split_at(rows);
            let [x0, x1, x2, x3] = [x[0], x[1], x[2], x[3]].map(|v| simd.splat_f64s(v));
            let (v0, t0) = S::as_simd_f64s(c0);
            let (v1, t1) = S::as_simd_f64s(c1);
            let (v2, t2) = S::as_simd_f64s(c2);
            let (v3, t3) = S::as_simd_f64s(c3);
            // Every element, in a vector lane or in the scalar tail, is
            // ((((o + a x0) + b x1) + c x2) + d x3) with each product rounded
            // (no fused multiply-add): the same numbers whatever SIMD width
            // the processor has, so runs agree bit for bit across machines.
            let mad = |o: S::f64s, a: S::f64s, x: S::f64s| simd.add_f64s(o, simd.mul_f64s(a, x));
            for ((((o, a), b), c), d) in out_v.iter_mut().zip(v0).zip(v1).zip(v2).zip(v3) {
                *o = mad(mad(mad(mad(*o, *a, x0), *b, x1), *c, x2), *d, x3);
            }
            for ((((o, a), b), c), d) in out_t.iter_mut().zip(t0).zip(t1).zip(t2).zip(t3) {
                *o = (((*o + a * x[0]) + b * x[1]) + c * x[2]) + d * x[3];
            }
        }
        for (col, &x) in cols.remainder().chunks_exact(rows).zip(ws.remainder()) {
            let xs = simd.splat_f64s(x);
            let (v, t) = S::as_simd_f64s(col);
            for (o, a) in out_v.iter_mut().zip(v) {
                *o = simd.add_f64s(*o, simd.mul_f64s(*a, xs));
            }
            for (o, a) in out_t.iter_mut().zip(t) {
                *o += a * x;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pulp::WithSimd;

    /// The product gives the same bits in the widest SIMD of this processor,
    /// in plain scalar code, and in the 128- and 256-bit scalar emulations:
    /// so a run does not depend on the machine it runs on.
    #[test]
    fn product_is_the_same_on_every_simd_width() {
        let rows = 66;
        let cols = 83;
        let mut seed = 0x2545_F491_4F6C_DD1D_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let p: Vec<f64> = (0..rows * cols).map(|_| next()).collect();
        let w: Vec<f64> = (0..cols).map(|_| next() * 1e3).collect();
        let start: Vec<f64> = (0..rows).map(|_| next()).collect();
        let run = |which: u8| {
            let mut out = start.clone();
            let op = MulAdd {
                p: &p,
                rows,
                w: &w,
                out: &mut out,
            };
            match which {
                0 => pulp::Arch::new().dispatch(op),
                1 => op.with_simd(pulp::Scalar::new()),
                2 => op.with_simd(pulp::Scalar128b),
                _ => op.with_simd(pulp::Scalar256b),
            }
            out
        };
        let reference = run(1);
        for which in [0, 2, 3] {
            let got = run(which);
            assert!(
                got.iter()
                    .zip(&reference)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "width {which} differs"
            );
        }
        // And it is the product: against a plain sum to rounding.
        for (i, r) in reference.iter().enumerate() {
            let exact: f64 = start[i] + (0..cols).map(|j| p[j * rows + i] * w[j]).sum::<f64>();
            assert!((r - exact).abs() <= 1e-9 * exact.abs().max(1.0), "row {i}");
        }
    }

    /// The bound a too-long step is told to stay below, as a number.
    fn suggested_dt(beam: &Beam, dt: f64) -> f64 {
        let msg = match Operators::new(beam, dt) {
            Err(e @ FmError::InvalidParameter { .. }) => e.to_string(),
            other => panic!("dt = {dt}: expected InvalidParameter, got {other:?}"),
        };
        assert!(msg.starts_with("invalid parameter `dt`"), "{msg}");
        let bound = msg
            .rsplit("use dt below ")
            .next()
            .and_then(|t| t.strip_suffix(" s"))
            .and_then(|t| t.parse::<f64>().ok());
        bound.unwrap_or_else(|| panic!("no bound in: {msg}"))
    }

    #[test]
    fn a_too_long_step_is_told_a_finite_bound_that_holds() {
        // Was "use dt below NaN s" for dt = 1e308 (Z's norm overflowed).
        let beam = Beam::new(
            &crate::plant::Plant::paper(),
            8,
            crate::beam::Discretization::Hermite,
        )
        .unwrap();
        let bounds: Vec<f64> = [1e308, f64::MAX, 1e6, 1e3]
            .iter()
            .map(|&dt| suggested_dt(&beam, dt))
            .collect();
        let b = bounds[0];
        assert!(b.is_finite() && b > 0.0, "{bounds:?}");
        // The bound is the grid's, whatever the dt refused.
        assert!(
            bounds.iter().all(|x| (x - b).abs() <= 1e-12 * b),
            "{bounds:?}"
        );
        assert!(Operators::new(&beam, 0.9 * b).is_ok());
        suggested_dt(&beam, 1.1 * b);
    }
}
