//! Trapezoidal rule (Newmark average acceleration) in incremental form.
//!
//! With dq = q_{n+1} - q_n and (v_n + v_{n+1})/2 = dq/dt the scheme is
//!
//! ```text
//! S dq = 2 f_bar - 2 K q_n + (4/dt) M v_n,   S = K + (2/dt) C + (4/dt^2) M,
//! v_{n+1} = 2 dq/dt - v_n,
//! ```
//!
//! with f_bar the mean load over the step (torque held, disturbance averaged
//! over the two ends). S is a pentadiagonal block A bordered by one row and
//! column (the hub); it is factored once per (grid, dt) and each step solves it
//! in O(N) through the Schur complement of the border.

use crate::beam::banded::{LdlBand5, SymBand5};
use crate::beam::Beam;
use crate::disturbance::Disturbance;
use crate::error::{FmError, FmResult, Num};
use crate::integrate::{bordered_mul, State};

#[derive(Debug, Clone)]
pub struct Trapezoid {
    dt: f64,
    ldl: LdlBand5,
    /// Border of S: b = sigma W z.
    border: Vec<f64>,
    /// g = A^{-1} b and the Schur complement d - b.g.
    g: Vec<f64>,
    schur: f64,
    pub(crate) f_now: Vec<f64>,
    f_next: Vec<f64>,
    r: Vec<f64>,
    kq: Vec<f64>,
}

impl Trapezoid {
    pub fn new(beam: &Beam, dt: f64) -> FmResult<Self> {
        let p = &beam.plant;
        let n = beam.n;
        let sigma = 4.0 * p.rho / (dt * dt) + 2.0 * p.c / dt;
        let mut a: SymBand5 = beam.k.clone();
        for j in 0..n {
            a.d0[j] += sigma * beam.w[j];
        }
        // K + sigma W is positive definite in exact arithmetic; a failed pivot
        // means sigma ~ 1/dt^2 swamped K in floating point, i.e. dt is absurdly small.
        let ldl = a.factor().map_err(|_| {
            FmError::invalid(
                "dt",
                Num(dt),
                "too small: the step matrix K + (4/dt^2) M is not positive definite in floating point",
            )
        })?;
        let border: Vec<f64> = (0..n).map(|j| sigma * beam.w[j] * beam.z[j]).collect();
        let mut g = border.clone();
        ldl.solve_in_place(&mut g);
        let d = 4.0 * p.hub_inertia / (dt * dt) + sigma * beam.wzz;
        let bg: f64 = border.iter().zip(&g).map(|(b, g)| b * g).sum();
        let schur = d - bg;
        if schur.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || !schur.is_finite() {
            return Err(FmError::invalid(
                "dt",
                Num(dt),
                "the bordered system is singular to working precision at this step",
            ));
        }
        Ok(Trapezoid {
            dt,
            ldl,
            border,
            g,
            schur,
            f_now: vec![0.0; n],
            f_next: vec![0.0; n],
            r: vec![0.0; n],
            kq: vec![0.0; n],
        })
    }

    pub fn start(&mut self, dist: &Disturbance, t0: f64) {
        dist.eval(t0, &mut self.f_now);
    }

    pub fn step(&mut self, beam: &Beam, dist: &Disturbance, t: f64, tau: f64, s: &mut State) {
        let p = &beam.plant;
        let n = beam.n;
        let dt = self.dt;
        if dist.is_zero() {
            self.f_next.iter_mut().for_each(|f| *f = 0.0);
        } else {
            dist.eval(t + dt, &mut self.f_next);
        }
        // r = (4/dt) M v  ...
        let r_theta_m = bordered_mul(
            beam,
            p.rho,
            p.hub_inertia,
            &s.alpha_dot,
            s.theta_dot,
            &mut self.r,
        );
        beam.k.mul(&s.alpha, &mut self.kq);
        // ... + 2 f_bar - 2 K q.
        let mut f_theta = 0.0;
        for j in 0..n {
            let fbar = 0.5 * beam.w[j] * (self.f_now[j] + self.f_next[j]);
            f_theta += beam.z[j] * fbar;
            self.r[j] = 4.0 / dt * self.r[j] + 2.0 * fbar - 2.0 * self.kq[j];
        }
        let r_theta = 4.0 / dt * r_theta_m + 2.0 * (tau + f_theta);
        // Schur elimination of the hub unknown.
        self.ldl.solve_in_place(&mut self.r);
        let by: f64 = self.border.iter().zip(&self.r).map(|(b, y)| b * y).sum();
        let d_theta = (r_theta - by) / self.schur;
        for j in 0..n {
            let da = self.r[j] - self.g[j] * d_theta;
            s.alpha[j] += da;
            s.alpha_dot[j] = 2.0 * da / dt - s.alpha_dot[j];
        }
        s.theta += d_theta;
        s.theta_dot = 2.0 * d_theta / dt - s.theta_dot;
        std::mem::swap(&mut self.f_now, &mut self.f_next);
    }
}
