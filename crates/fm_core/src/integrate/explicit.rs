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
//! that bound independent of c. The bordered mass and M +- dt/2 C (the same
//! matrix up to the scale of its beam part) are inverted through the banded
//! LDL^T of M_b, factored once, and the Schur complement of the hub, O(N).

use crate::beam::banded::LdlBand;
use crate::beam::Beam;
use crate::disturbance::{Disturbance, DisturbanceConfig};
use crate::error::{FmError, FmResult};
use crate::integrate::{bordered_mul, State};
use crate::modes;
use crate::plant::Damping;

#[derive(Debug, Clone)]
pub struct CentralDifference {
    dt: f64,
    /// M_b = L D L^T and g = M_b^{-1} m_z, m_z . g (for the bordered solves).
    mass: LdlBand,
    g: Vec<f64>,
    mz_g: f64,
    pub(crate) f_now: Vec<f64>,
    load: Vec<f64>,
    load_theta: f64,
    kq: Vec<f64>,
    r: Vec<f64>,
    /// End of a step from rest, unforced, under unit torque, and K q of it:
    /// a step with torque tau is the step with torque 0 plus tau times this.
    pub(crate) unit: State,
    unit_kq: Vec<f64>,
}

impl CentralDifference {
    /// Largest stable step 2 / omega_max of a grid, from the certified upper
    /// bound of omega_max ([`modes::omega_max`]): never above the true limit
    /// (up to rounding), below it by at most 5e-11 relative; O(N) on any grid.
    pub fn dt_max(beam: &Beam) -> FmResult<f64> {
        let w = modes::omega_max(beam)?;
        Ok(2.0 / w)
    }

    pub fn new(beam: &Beam, dt: f64) -> FmResult<Self> {
        let dt_max = Self::dt_max(beam)?;
        if dt >= dt_max {
            return Err(FmError::UnstableStep { dt, dt_max });
        }
        let n = beam.ndof;
        let mass = beam.m.factor()?;
        let mut g = beam.mz.clone();
        mass.solve_in_place(&mut g);
        let mz_g = beam.mz.iter().zip(&g).map(|(a, b)| a * b).sum();
        let mut cd = CentralDifference {
            dt,
            mass,
            g,
            mz_g,
            f_now: vec![0.0; beam.n + 1],
            load: vec![0.0; n],
            load_theta: 0.0,
            kq: vec![0.0; n],
            r: vec![0.0; n],
            unit: State::zeros(n),
            unit_kq: vec![0.0; n],
        };
        let quiet = Disturbance::new(
            &DisturbanceConfig::None(Default::default()),
            beam.n,
            beam.h,
            0.0,
        )?;
        let mut unit = State::zeros(n);
        cd.start(beam, &quiet, 0.0, &unit);
        cd.step(beam, &quiet, 0.0, 1.0, &mut unit);
        cd.unit_kq.copy_from_slice(&cd.kq);
        cd.unit = unit;
        Ok(cd)
    }

    /// Adds `tau` times K q of the unit torque response to the cached K q
    /// (the state itself is corrected by `Stepper::add_torque`).
    pub(crate) fn add_torque_kq(&mut self, tau: f64) {
        for (x, d) in self.kq.iter_mut().zip(&self.unit_kq) {
            *x += tau * d;
        }
    }

    pub fn start(&mut self, beam: &Beam, dist: &Disturbance, t0: f64, s: &State) {
        dist.eval(t0, &mut self.f_now);
        self.load_theta = beam.load(&self.f_now, &mut self.load);
        beam.k.mul(&s.alpha, &mut self.kq);
    }

    /// Solves [[s M_b, s m_z], [s m_z^T, hub + s m_zz]] (x, x_theta) = (r, r_theta)
    /// in place of `r` through the factored M_b: with y = M_b^{-1} r,
    /// x_theta = (r_theta - m_z.y) / (hub + s (m_zz - m_z.g)) and x = y/s - g x_theta.
    /// With structural damping the border is unscaled,
    /// [[s M_b, m_z], [m_z^T, hub + m_zz]]: x = (y - g x_theta) / s and
    /// x_theta = (s r_theta - m_z.y) / (s hub + (s - 1) m_zz + (m_zz - m_z.g)).
    fn bordered_solve(&mut self, beam: &Beam, s: f64, hub: f64, r_theta: f64) -> f64 {
        self.mass.solve_in_place(&mut self.r);
        let mzy: f64 = beam.mz.iter().zip(&self.r).map(|(a, b)| a * b).sum();
        // m_zz - m_z.g is a Schur complement of the positive semi-definite
        // beam block, zero in exact arithmetic for the lumped FD mass (which
        // carries a rigid rotation exactly): clamp its rounding at 0.
        let schur = (beam.mzz - self.mz_g).max(0.0);
        if beam.plant.damping == Damping::Structural {
            let x_theta = (s * r_theta - mzy) / (s * hub + (s - 1.0) * beam.mzz + schur);
            for (x, g) in self.r.iter_mut().zip(&self.g) {
                *x = (*x - g * x_theta) / s;
            }
            return x_theta;
        }
        let x_theta = (r_theta - mzy) / (hub + s * schur);
        for (x, g) in self.r.iter_mut().zip(&self.g) {
            *x = *x / s - g * x_theta;
        }
        x_theta
    }

    /// Half kick: writes into `s` the solution v of
    /// (M + a C) v = (M + b C) v_s + dt/2 (f - K q), with f, K q cached.
    fn kick(&mut self, beam: &Beam, tau: f64, a: f64, b: f64, s: &mut State) {
        let p = &beam.plant;
        let h = 0.5 * self.dt;
        let ratio = p.c / p.rho;
        let scale = 1.0 + b * ratio;
        let rt = bordered_mul(
            beam,
            (scale, 1.0 + p.damped_hub() * b * ratio),
            p.hub_inertia,
            &s.alpha_dot,
            s.theta_dot,
            &mut self.r,
        );
        for ((r, g), kq) in self.r.iter_mut().zip(&self.load).zip(&self.kq) {
            *r += h * (g - kq);
        }
        let rt = rt + h * (tau + self.load_theta);
        s.theta_dot = self.bordered_solve(beam, 1.0 + a * ratio, p.hub_inertia, rt);
        s.alpha_dot.copy_from_slice(&self.r);
    }

    pub fn step(&mut self, beam: &Beam, dist: &Disturbance, t: f64, tau: f64, s: &mut State) {
        let dt = self.dt;
        let h = 0.5 * dt;
        self.kick(beam, tau, h, 0.0, s);
        for (a, v) in s.alpha.iter_mut().zip(&s.alpha_dot) {
            *a += dt * v;
        }
        s.theta += dt * s.theta_dot;
        if dist.is_zero() {
            self.f_now.iter_mut().for_each(|f| *f = 0.0);
            self.load.iter_mut().for_each(|g| *g = 0.0);
            self.load_theta = 0.0;
        } else {
            dist.eval(t + dt, &mut self.f_now);
            self.load_theta = beam.load(&self.f_now, &mut self.load);
        }
        beam.k.mul(&s.alpha, &mut self.kq);
        self.kick(beam, tau, 0.0, -h, s);
    }
}
