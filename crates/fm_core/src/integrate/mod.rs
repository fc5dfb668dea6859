//! Time integration of the semi-discrete system
//! M x'' + C x' + K x = f(t),  x = (q, theta),
//! with M the bordered mass, C = (c/rho) times its beam part and K the banded
//! stiffness (see [`crate::beam`]).

pub mod explicit;
pub mod exponential;
pub mod implicit;

use serde::{Deserialize, Serialize};

use crate::beam::Beam;
use crate::disturbance::Disturbance;
use crate::error::FmResult;

/// The names of the schemes, as configs write them.
pub const SCHEMES: &[&str] = &["implicit", "explicit", "exponential"];

impl crate::schema::Checked for Scheme {
    fn check(&self, _: &str, _: &crate::schema::Rule) -> FmResult<()> {
        Ok(())
    }
}

/// Time-stepping scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Trapezoidal rule (Newmark average acceleration): unconditionally stable,
    /// second order, conserves the discrete energy exactly when undamped.
    Implicit,
    /// Central differences (velocity Verlet, damping centred): second order,
    /// stable only for dt < 2 / omega_max.
    Explicit,
    /// Exact integration over the step for a held torque (matrix exponential,
    /// dense: O(n^2) per step, small grids only); see [`exponential`].
    Exponential,
}

/// State of the semi-discrete system: the beam unknowns q (nodal deflections
/// of nodes 1..N, or deflection and slope pairs for Hermite elements; see
/// [`Beam::tip`] and [`Beam::push_profile`] for the deflections) and the hub.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    pub alpha: Vec<f64>,
    pub theta: f64,
    pub alpha_dot: Vec<f64>,
    pub theta_dot: f64,
}

impl State {
    /// self += k * d, every component.
    pub(crate) fn add_scaled(&mut self, k: f64, d: &State) {
        for (x, y) in self.alpha.iter_mut().zip(&d.alpha) {
            *x += k * y;
        }
        for (x, y) in self.alpha_dot.iter_mut().zip(&d.alpha_dot) {
            *x += k * y;
        }
        self.theta += k * d.theta;
        self.theta_dot += k * d.theta_dot;
    }

    pub fn zeros(ndof: usize) -> Self {
        State {
            alpha: vec![0.0; ndof],
            theta: 0.0,
            alpha_dot: vec![0.0; ndof],
            theta_dot: 0.0,
        }
    }
}

/// One of the two schemes, set up for one (grid, dt).
#[derive(Debug, Clone)]
pub enum Stepper {
    Implicit(implicit::Trapezoid),
    Explicit(explicit::CentralDifference),
    Exponential(exponential::Exponential),
}

impl Stepper {
    pub fn new(scheme: Scheme, beam: &Beam, dt: f64) -> FmResult<Self> {
        Ok(match scheme {
            Scheme::Implicit => Stepper::Implicit(implicit::Trapezoid::new(beam, dt)?),
            Scheme::Explicit => Stepper::Explicit(explicit::CentralDifference::new(beam, dt)?),
            Scheme::Exponential => Stepper::Exponential(exponential::Exponential::new(beam, dt)?),
        })
    }

    /// Prepares the stepper for a run starting at `t0` from `state`.
    pub fn start(&mut self, beam: &Beam, dist: &Disturbance, t0: f64, state: &State) {
        match self {
            Stepper::Implicit(s) => s.start(dist, t0),
            Stepper::Explicit(s) => s.start(beam, dist, t0, state),
            Stepper::Exponential(s) => s.start(dist, t0),
        }
    }

    /// Advances `state` from t to t + dt with hub torque `tau` held over the step.
    /// On return `f_new()` holds F(z, t + dt).
    pub fn step(&mut self, beam: &Beam, dist: &Disturbance, t: f64, tau: f64, state: &mut State) {
        match self {
            Stepper::Implicit(s) => s.step(beam, dist, t, tau, state),
            Stepper::Explicit(s) => s.step(beam, dist, t, tau, state),
            Stepper::Exponential(s) => s.step(dist, t, tau, state),
        }
    }

    /// The end of a step from rest, unforced, under unit torque: the system
    /// is linear, so the end of a step taken with torque tau is the end of
    /// the same step taken with torque 0 plus tau times this.
    /// The change of a step's end state per unit torque held over it.
    pub fn unit(&self) -> &State {
        match self {
            Stepper::Implicit(s) => &s.unit,
            Stepper::Explicit(s) => &s.unit,
            Stepper::Exponential(s) => &s.unit,
        }
    }

    /// Turns the end of a step taken with torque 0 into the end of the same
    /// step taken with torque `tau`.
    pub fn add_torque(&mut self, tau: f64, state: &mut State) {
        state.add_scaled(tau, self.unit());
        if let Stepper::Explicit(s) = self {
            // The next step starts from the cached K q of this one's end.
            s.add_torque_kq(tau);
        }
    }

    /// F at the nodes z_0..z_N at the current time of the state.
    pub fn f_now(&self) -> &[f64] {
        match self {
            Stepper::Implicit(s) => &s.f_now,
            Stepper::Explicit(s) => &s.f_now,
            Stepper::Exponential(s) => &s.f_now,
        }
    }
}

/// The bordered product [[s M_b, b m_z], [b m_z^T, hub + b m_zz]] (x, x_theta):
/// writes the beam part into `out` and returns the hub part. `s` scales the
/// beam's mass (1 for M, 1 +- dt c/(2 rho) for M +- dt/2 C), `b` its border
/// (`s` again with damping on the absolute velocity, 1 with structural
/// damping, whose C has no border).
#[inline]
pub(crate) fn bordered_mul(
    beam: &Beam,
    (s, b): (f64, f64),
    hub: f64,
    x: &[f64],
    x_theta: f64,
    out: &mut [f64],
) -> f64 {
    beam.m.mul(x, out);
    let mut acc = 0.0;
    if s == b {
        // One factor for the whole beam part.
        for ((o, mz), xj) in out.iter_mut().zip(&beam.mz).zip(x) {
            *o = s * (*o + mz * x_theta);
            acc += mz * xj;
        }
        s * (acc + beam.mzz * x_theta) + hub * x_theta
    } else {
        for ((o, mz), xj) in out.iter_mut().zip(&beam.mz).zip(x) {
            *o = s * *o + b * mz * x_theta;
            acc += mz * xj;
        }
        b * (acc + beam.mzz * x_theta) + hub * x_theta
    }
}
