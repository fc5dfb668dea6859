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
//! over the two ends). S is a banded block A bordered by one row and column
//! (the hub); it is factored once per (grid, dt) and each step solves it in
//! O(N) through the Schur complement of the border.

use crate::beam::banded::LdlBand;
use crate::beam::Beam;
use crate::disturbance::Disturbance;
use crate::error::{FmError, FmResult, Num};
use crate::integrate::{bordered_mul, State};

#[derive(Debug, Clone)]
pub struct Trapezoid {
    dt: f64,
    ldl: LdlBand,
    /// Border of S: b = sigma m_z.
    border: Vec<f64>,
    /// g = A^{-1} b and the Schur complement d - b.g.
    g: Vec<f64>,
    schur: f64,
    /// F at the nodes z_0..z_N at the start and the end of the step.
    pub(crate) f_now: Vec<f64>,
    f_next: Vec<f64>,
    f_mean: Vec<f64>,
    load: Vec<f64>,
    r: Vec<f64>,
    kq: Vec<f64>,
    /// End of a step from rest, unforced, under unit torque: d_theta =
    /// 2 / schur, d_alpha = -g d_theta, the rates 2/dt times those.
    pub(crate) unit: State,
}

impl Trapezoid {
    pub fn new(beam: &Beam, dt: f64) -> FmResult<Self> {
        let p = &beam.plant;
        let n = beam.ndof;
        // S = K + (2/dt) C + (4/dt^2) M: the beam's mass enters with the factor
        // sigma = 4/dt^2 + 2 c/(rho dt), the hub inertia with 4/dt^2; the
        // border (m_z, m_zz) with sigma, or with 4/dt^2 when the damping is
        // structural (C has no border then).
        let sigma = 4.0 / (dt * dt) + 2.0 * p.c / (p.rho * dt);
        let sigma_border = 4.0 / (dt * dt) + p.damped_hub() * (2.0 * p.c / (p.rho * dt));
        let mut a = beam.k.widened(beam.m.p());
        a.add_scaled(sigma, &beam.m);
        // K + sigma M_b is positive definite in exact arithmetic; a failed pivot
        // means sigma ~ 1/dt^2 swamped K in floating point, i.e. dt is absurdly small.
        let ldl = a.factor().map_err(|_| {
            FmError::invalid(
                "dt",
                Num(dt),
                "too small: the step matrix K + (4/dt^2) M is not positive definite in floating point",
            )
        })?;
        let border: Vec<f64> = beam.mz.iter().map(|m| sigma_border * m).collect();
        let mut g = border.clone();
        ldl.solve_in_place(&mut g);
        let d = 4.0 * p.hub_inertia / (dt * dt) + sigma_border * beam.mzz;
        let bg: f64 = border.iter().zip(&g).map(|(b, g)| b * g).sum();
        let schur = d - bg;
        if schur.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || !schur.is_finite() {
            return Err(FmError::invalid(
                "dt",
                Num(dt),
                "the bordered system is singular to working precision at this step",
            ));
        }
        let nodes = beam.n + 1;
        let d_theta = 2.0 / schur;
        let rate = 2.0 / dt;
        let alpha: Vec<f64> = g.iter().map(|g| -g * d_theta).collect();
        let unit = State {
            alpha_dot: alpha.iter().map(|a| rate * a).collect(),
            alpha,
            theta: d_theta,
            theta_dot: rate * d_theta,
        };
        Ok(Trapezoid {
            dt,
            ldl,
            border,
            g,
            schur,
            f_now: vec![0.0; nodes],
            f_next: vec![0.0; nodes],
            f_mean: vec![0.0; nodes],
            load: vec![0.0; n],
            r: vec![0.0; n],
            kq: vec![0.0; n],
            unit,
        })
    }

    pub fn start(&mut self, dist: &Disturbance, t0: f64) {
        dist.eval(t0, &mut self.f_now);
    }

    pub fn step(&mut self, beam: &Beam, dist: &Disturbance, t: f64, tau: f64, s: &mut State) {
        let p = &beam.plant;
        let dt = self.dt;
        // r = (4/dt) M v ...
        let r_theta_m = bordered_mul(
            beam,
            (1.0, 1.0),
            p.hub_inertia,
            &s.alpha_dot,
            s.theta_dot,
            &mut self.r,
        );
        beam.k.mul(&s.alpha, &mut self.kq);
        // ... + 2 f_bar - 2 K q, f_bar the loads of the mean of F over the step.
        let f_theta = if dist.is_zero() {
            self.f_next.iter_mut().for_each(|f| *f = 0.0);
            self.load.iter_mut().for_each(|g| *g = 0.0);
            0.0
        } else {
            dist.eval(t + dt, &mut self.f_next);
            for ((m, a), b) in self.f_mean.iter_mut().zip(&self.f_now).zip(&self.f_next) {
                *m = 0.5 * (a + b);
            }
            beam.load(&self.f_mean, &mut self.load)
        };
        for ((r, g), kq) in self.r.iter_mut().zip(&self.load).zip(&self.kq) {
            *r = 4.0 / dt * *r + 2.0 * g - 2.0 * kq;
        }
        let r_theta = 4.0 / dt * r_theta_m + 2.0 * (tau + f_theta);
        // Schur elimination of the hub unknown.
        self.ldl.solve_in_place(&mut self.r);
        let by: f64 = self.border.iter().zip(&self.r).map(|(b, y)| b * y).sum();
        let d_theta = (r_theta - by) / self.schur;
        for (((a, v), y), g) in s
            .alpha
            .iter_mut()
            .zip(s.alpha_dot.iter_mut())
            .zip(&self.r)
            .zip(&self.g)
        {
            let da = y - g * d_theta;
            *a += da;
            *v = 2.0 * da / dt - *v;
        }
        s.theta += d_theta;
        s.theta_dot = 2.0 * d_theta / dt - s.theta_dot;
        std::mem::swap(&mut self.f_now, &mut self.f_next);
    }
}
