//! Central differences as velocity Verlet, with the damping term centred:
//!
//! ```text
//! (M + dt/2 C) v_{n+1/2} = M v_n + dt/2 (f_n - K q_n)
//! q_{n+1} = q_n + dt v_{n+1/2}
//! M v_{n+1} = (M - dt/2 C) v_{n+1/2} + dt/2 (f_{n+1} - K q_{n+1})
//! ```
//!
//! The torque is held over the step (its impulse dt tau is split evenly over
//! the two half kicks). Stable exactly when dt < 2 / omega_max, omega_max the
//! largest natural frequency of the undamped grid; centring the damping keeps
//! that bound independent of c. The bordered mass and M +- dt/2 C are inverted in
//! closed form, O(N).

use crate::beam::Beam;
use crate::disturbance::Disturbance;
use crate::error::{FmError, FmResult};
use crate::integrate::{bordered_mul, State};
use crate::modes;

#[derive(Debug, Clone)]
pub struct CentralDifference {
    dt: f64,
    pub(crate) f_now: Vec<f64>,
    kq: Vec<f64>,
    r: Vec<f64>,
}

/// Solves [[m W, m W z], [m z^T W, hub + m z^T W z]] (x, x_theta) = (r, r_theta).
/// In kappa = alpha + z theta coordinates the matrix is diagonal, which gives
/// x_theta = (r_theta - z.r) / hub and x = r / (m w) - z x_theta.
fn bordered_solve(beam: &Beam, m: f64, hub: f64, r: &mut [f64], r_theta: f64) -> f64 {
    let zr: f64 = beam.z.iter().zip(r.iter()).map(|(z, r)| z * r).sum();
    let x_theta = (r_theta - zr) / hub;
    for j in 0..beam.n {
        r[j] = r[j] / (m * beam.w[j]) - beam.z[j] * x_theta;
    }
    x_theta
}

impl CentralDifference {
    /// Largest stable step 2 / omega_max of a grid.
    pub fn dt_max(beam: &Beam) -> FmResult<f64> {
        let w = modes::omega_max(beam)?;
        Ok(2.0 / w)
    }

    pub fn new(beam: &Beam, dt: f64) -> FmResult<Self> {
        let dt_max = Self::dt_max(beam)?;
        if dt >= dt_max {
            return Err(FmError::UnstableStep { dt, dt_max });
        }
        let n = beam.n;
        Ok(CentralDifference {
            dt,
            f_now: vec![0.0; n],
            kq: vec![0.0; n],
            r: vec![0.0; n],
        })
    }

    pub fn start(&mut self, beam: &Beam, dist: &Disturbance, t0: f64, s: &State) {
        dist.eval(t0, &mut self.f_now);
        beam.k.mul(&s.alpha, &mut self.kq);
    }

    /// Half kick: writes into `s` the solution v of
    /// (M + a C) v = (M + b C) v_s + dt/2 (f - K q), with f, K q cached.
    fn kick(&mut self, beam: &Beam, tau: f64, a: f64, b: f64, s: &mut State) {
        let p = &beam.plant;
        let h = 0.5 * self.dt;
        let ratio = p.c / p.rho;
        let rt = bordered_mul(
            beam,
            p.rho * (1.0 + b * ratio),
            p.hub_inertia,
            &s.alpha_dot,
            s.theta_dot,
            &mut self.r,
        );
        let mut ft = 0.0;
        for j in 0..beam.n {
            let fj = beam.w[j] * self.f_now[j];
            ft += beam.z[j] * fj;
            self.r[j] += h * (fj - self.kq[j]);
        }
        let rt = rt + h * (tau + ft);
        s.theta_dot = bordered_solve(
            beam,
            p.rho * (1.0 + a * ratio),
            p.hub_inertia,
            &mut self.r,
            rt,
        );
        s.alpha_dot.copy_from_slice(&self.r);
    }

    pub fn step(&mut self, beam: &Beam, dist: &Disturbance, t: f64, tau: f64, s: &mut State) {
        let dt = self.dt;
        let h = 0.5 * dt;
        self.kick(beam, tau, h, 0.0, s);
        for j in 0..beam.n {
            s.alpha[j] += dt * s.alpha_dot[j];
        }
        s.theta += dt * s.theta_dot;
        if dist.is_zero() {
            self.f_now.iter_mut().for_each(|f| *f = 0.0);
        } else {
            dist.eval(t + dt, &mut self.f_now);
        }
        beam.k.mul(&s.alpha, &mut self.kq);
        self.kick(beam, tau, 0.0, -h, s);
    }
}
