//! Time integration of the semi-discrete system
//! M q'' + C q' + K q = f(t),  q = (alpha_1..alpha_N, theta),
//! with M the bordered mass, C = (c/rho) times its beam part and K the banded
//! stiffness (see [`crate::beam`]).

pub mod explicit;
pub mod implicit;

use serde::{Deserialize, Serialize};

use crate::beam::Beam;
use crate::disturbance::Disturbance;
use crate::error::FmResult;

/// Time-stepping scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Trapezoidal rule (Newmark average acceleration): unconditionally stable,
    /// second order, conserves the discrete energy exactly when undamped.
    #[default]
    Implicit,
    /// Central differences (velocity Verlet, damping centred): second order,
    /// stable only for dt < 2 / omega_max.
    Explicit,
}

/// State of the semi-discrete system: deflections of nodes 1..N and the hub.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    pub alpha: Vec<f64>,
    pub theta: f64,
    pub alpha_dot: Vec<f64>,
    pub theta_dot: f64,
}

impl State {
    pub fn zeros(n: usize) -> Self {
        State {
            alpha: vec![0.0; n],
            theta: 0.0,
            alpha_dot: vec![0.0; n],
            theta_dot: 0.0,
        }
    }

    pub fn tip(&self) -> f64 {
        self.alpha.last().copied().unwrap_or(0.0)
    }
}

/// One of the two schemes, set up for one (grid, dt).
#[derive(Debug, Clone)]
pub enum Stepper {
    Implicit(implicit::Trapezoid),
    Explicit(explicit::CentralDifference),
}

impl Stepper {
    pub fn new(scheme: Scheme, beam: &Beam, dt: f64) -> FmResult<Self> {
        Ok(match scheme {
            Scheme::Implicit => Stepper::Implicit(implicit::Trapezoid::new(beam, dt)?),
            Scheme::Explicit => Stepper::Explicit(explicit::CentralDifference::new(beam, dt)?),
        })
    }

    /// Prepares the stepper for a run starting at `t0` from `state`.
    pub fn start(&mut self, beam: &Beam, dist: &Disturbance, t0: f64, state: &State) {
        match self {
            Stepper::Implicit(s) => s.start(dist, t0),
            Stepper::Explicit(s) => s.start(beam, dist, t0, state),
        }
    }

    /// Advances `state` from t to t + dt with hub torque `tau` held over the step.
    /// On return `f_new()` holds F(z, t + dt).
    pub fn step(&mut self, beam: &Beam, dist: &Disturbance, t: f64, tau: f64, state: &mut State) {
        match self {
            Stepper::Implicit(s) => s.step(beam, dist, t, tau, state),
            Stepper::Explicit(s) => s.step(beam, dist, t, tau, state),
        }
    }

    /// F at the nodes at the current time of the state.
    pub fn f_now(&self) -> &[f64] {
        match self {
            Stepper::Implicit(s) => &s.f_now,
            Stepper::Explicit(s) => &s.f_now,
        }
    }
}

/// Writes the bordered product (alpha, theta) part of M x for beam density `m`
/// (rho for M, rho +- dt c/2 for M +- dt/2 C) and hub inertia `hub`.
#[inline]
pub(crate) fn bordered_mul(
    beam: &Beam,
    m: f64,
    hub: f64,
    x: &[f64],
    x_theta: f64,
    out: &mut [f64],
) -> f64 {
    let mut acc = 0.0;
    for j in 0..beam.n {
        let p = m * beam.w[j] * (x[j] + beam.z[j] * x_theta);
        out[j] = p;
        acc += beam.z[j] * p;
    }
    hub * x_theta + acc
}
