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
//! linear in time over the step, the step is exact:
//!
//! ```text
//! y_{n+1} = Phi y_n + G0 F_n + G1 F_{n+1} + g_tau tau,
//! ```
//!
//! where Phi = e^{A dt}, G0 + G1 = Int_0^dt e^{A s} ds B_F, G1 = Int_0^dt
//! e^{A (dt - s)} (s/dt) ds B_F and g_tau = Int_0^dt e^{A s} ds B_tau. All
//! four come from one matrix exponential of Van Loan's block matrix, computed
//! once per (grid, dt). The plant then has no time-step error at all for a
//! held torque; the only step error left is the linear interpolation of F in
//! time. The price is a dense step: O(n^2) per step for n unknowns, so the
//! scheme is meant for the small grids that Hermite elements make accurate
//! (its size is capped by [`MAX_UNKNOWNS`]).

use nalgebra::{DMatrix, DVector};

use crate::beam::Beam;
use crate::disturbance::Disturbance;
use crate::error::{FmError, FmResult, Num};
use crate::integrate::State;

/// Most beam unknowns the dense step accepts (64 Hermite elements); its
/// set-up is a matrix exponential of order 2 (ndof + 1) + 2 (N + 2).
pub const MAX_UNKNOWNS: usize = 128;

#[derive(Debug, Clone)]
pub struct Exponential {
    dt: f64,
    /// Beam unknowns plus the hub.
    n1: usize,
    /// [Phi | G0 | G1]: 2 n1 rows, 2 n1 + 2 (N+1) columns.
    p: DMatrix<f64>,
    g_tau: DVector<f64>,
    /// [y; F_n; F_{n+1}] and the product.
    w: DVector<f64>,
    out: DVector<f64>,
    /// F at the nodes z_0..z_N at the current time of the state.
    pub(crate) f_now: Vec<f64>,
}

impl Exponential {
    pub fn new(beam: &Beam, dt: f64) -> FmResult<Self> {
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
                     scheme \"implicit\""
                ),
            ));
        }
        let nf = beam.n + 1;
        let (m, k) = beam.dense_mass_stiffness();
        let p = &beam.plant;
        // C = (c/rho) times the beam part of M (the hub's own inertia is undamped).
        let mut c = m.clone() * (p.c / p.rho);
        c[(n, n)] -= p.c / p.rho * p.hub_inertia;
        let chol = m.clone().cholesky().ok_or_else(|| {
            FmError::invalid(
                "n_nodes",
                beam.n,
                "the mass matrix is not positive definite",
            )
        })?;
        let minv_k = chol.solve(&k);
        let minv_c = chol.solve(&c);
        // Load map L (n1 x nf), column j the loads of a unit F at node j.
        let mut load = DMatrix::zeros(n1, nf);
        let mut unit = vec![0.0; nf];
        let mut g = vec![0.0; n];
        for j in 0..nf {
            unit.iter_mut().for_each(|x| *x = 0.0);
            unit[j] = 1.0;
            let gt = beam.load(&unit, &mut g);
            for (i, gi) in g.iter().enumerate() {
                load[(i, j)] = *gi;
            }
            load[(n, j)] = gt;
        }
        let minv_l = chol.solve(&load);
        let mut e_theta = DMatrix::zeros(n1, 1);
        e_theta[(n, 0)] = 1.0;
        let minv_e = chol.solve(&e_theta);

        // Van Loan: Z = [[A dt, B dt, 0], [0, 0, I], [0, 0, 0]] with the inputs
        // (F, tau); the top blocks of e^Z are [Phi, Int_0^1 e^{A dt (1-u)} B dt du,
        // Int_0^1 e^{A dt (1-u)} B dt u du].
        let ni = nf + 1;
        let nz = ns + 2 * ni;
        let mut z = DMatrix::zeros(nz, nz);
        for i in 0..n1 {
            z[(i, n1 + i)] = dt;
        }
        z.view_mut((n1, 0), (n1, n1)).copy_from(&(-&minv_k * dt));
        z.view_mut((n1, n1), (n1, n1)).copy_from(&(-&minv_c * dt));
        z.view_mut((n1, ns), (n1, nf)).copy_from(&(&minv_l * dt));
        z.view_mut((n1, ns + nf), (n1, 1))
            .copy_from(&(&minv_e * dt));
        for i in 0..ni {
            z[(ns + i, ns + ni + i)] = 1.0;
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
        let psi2 = ez.view((0, ns + ni), (ns, ni));
        // Input F(s) = F_n + (s/dt)(F_{n+1} - F_n): G0 = Psi1 - Psi2, G1 = Psi2.
        let mut pm = DMatrix::zeros(ns, ns + 2 * nf);
        pm.view_mut((0, 0), (ns, ns)).copy_from(&phi);
        pm.view_mut((0, ns), (ns, nf))
            .copy_from(&(psi1.columns(0, nf) - psi2.columns(0, nf)));
        pm.view_mut((0, ns + nf), (ns, nf))
            .copy_from(&psi2.columns(0, nf));
        let g_tau = DVector::from_column_slice(psi1.column(nf).as_slice());
        Ok(Exponential {
            dt,
            n1,
            p: pm,
            g_tau,
            w: DVector::zeros(ns + 2 * nf),
            out: DVector::zeros(ns),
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
            w[ns..ns + nf].copy_from_slice(&self.f_now);
            dist.eval(t + dt, &mut w[ns + nf..]);
            self.f_now.copy_from_slice(&w[ns + nf..]);
            ns + 2 * nf
        };
        let o = self.out.as_mut_slice();
        o.copy_from_slice(self.g_tau.as_slice());
        o.iter_mut().for_each(|x| *x *= tau);
        dense_mul_add(self.p.as_slice(), ns, &w[..cols], o);
        let o = self.out.as_slice();
        s.alpha.copy_from_slice(&o[..n1 - 1]);
        s.theta = o[n1 - 1];
        s.alpha_dot.copy_from_slice(&o[n1..ns - 1]);
        s.theta_dot = o[ns - 1];
    }

    /// Adds `tau` times the unit torque response to a state just stepped.
    pub(crate) fn add_torque(&self, tau: f64, s: &mut State) {
        let n1 = self.n1;
        let g = self.g_tau.as_slice();
        for (x, d) in s.alpha.iter_mut().zip(&g[..n1 - 1]) {
            *x += tau * d;
        }
        s.theta += tau * g[n1 - 1];
        for (x, d) in s.alpha_dot.iter_mut().zip(&g[n1..2 * n1 - 1]) {
            *x += tau * d;
        }
        s.theta_dot += tau * g[2 * n1 - 1];
    }

    /// (theta, theta_dot, tip) of the unit torque response.
    pub(crate) fn unit_response(&self, beam: &Beam) -> [f64; 3] {
        let n1 = self.n1;
        let g = self.g_tau.as_slice();
        [g[n1 - 1], g[2 * n1 - 1], beam.tip(&g[..n1 - 1])]
    }
}

/// out += P w for a column-major P with `rows` rows, four columns at a time
/// (each pass over `out` then carries four products; the loops vectorise).
#[inline]
fn dense_mul_add(p: &[f64], rows: usize, w: &[f64], out: &mut [f64]) {
    let p = &p[..rows * w.len()];
    let mut cols = p.chunks_exact(4 * rows);
    let mut ws = w.chunks_exact(4);
    for (block, x) in (&mut cols).zip(&mut ws) {
        let (c0, rest) = block.split_at(rows);
        let (c1, rest) = rest.split_at(rows);
        let (c2, c3) = rest.split_at(rows);
        for ((((o, a), b), c), d) in out.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            *o += a * x[0] + b * x[1] + c * x[2] + d * x[3];
        }
    }
    for (col, x) in cols.remainder().chunks_exact(rows).zip(ws.remainder()) {
        for (o, a) in out.iter_mut().zip(col) {
            *o += a * x;
        }
    }
}
