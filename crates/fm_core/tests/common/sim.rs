//! The one place where the physics tests build a [`SimConfig`]: every run of
//! `physics_*.rs` is described by a [`Run`] and turned into a config by
//! [`Run::config`], so a change of `SimConfig`'s fields (its initial state,
//! controller or actuator) is one edit here.

// Each test target uses a different subset of these helpers.
#![allow(dead_code)]

use fm_core::actuator::ActuatorConfig;
use fm_core::beam::{Beam, Discretization};
use fm_core::control::{ControllerConfig, OpenLoopParams, Torque};
use fm_core::disturbance::{DisturbanceConfig, Separable};
use fm_core::integrate::explicit::CentralDifference;
use fm_core::sim::InitialState;
use fm_core::{FmResult, Plant, Scheme, SimConfig, SimOutput, Simulation};

pub const FD: Discretization = Discretization::FiniteDifference;
pub const HERMITE: Discretization = Discretization::Hermite;

/// Hub inertia that emulates a clamped hub (with theta(0) = theta_t(0) = 0).
pub const CLAMP_I: f64 = 1e8;

/// Initial state of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// The paper's alpha(z, 0) = 0.5 z^2 (exact nodal slopes z for Hermite
    /// elements), at rest, theta = 0.
    Paper,
    /// The paper's shape given by its nodal values only: Hermite elements
    /// then estimate the slopes by differences.
    PaperNodalOnly,
    /// Straight and at rest.
    Rest,
}

/// What drives the hub.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// No controller: tau = 0.
    Free,
    /// A constant open-loop torque [N m].
    Torque(f64),
}

/// The distributed load F(z, t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Load {
    None,
    /// The paper's F(z, t) = [0.6 + sum_k sin(k pi z t)] z / 100.
    Paper,
    /// A uniform load q [N/m], constant in time.
    Uniform(f64),
}

/// One run, in the terms the physics tests use.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub plant: Plant,
    pub kind: Discretization,
    pub n: usize,
    pub scheme: Scheme,
    pub dt: f64,
    pub t_end: f64,
    pub stride: usize,
    pub start: Start,
    pub drive: Drive,
    pub load: Load,
    /// With the actuator chain of the paper (hysteresis quantizer and the
    /// dead zone) instead of the ideal actuator.
    pub paper_chain: bool,
    pub energy_balance: bool,
    pub store_profile: bool,
}

impl Run {
    /// The paper's plant, shape and load, no control, on `n` intervals of
    /// `kind`, implicit scheme, dt = 1e-4 s to 10 s, every 10th step recorded.
    pub fn new(kind: Discretization, n: usize) -> Self {
        Run {
            plant: Plant::paper(),
            kind,
            n,
            scheme: Scheme::Implicit,
            dt: 1e-4,
            t_end: 10.0,
            stride: 10,
            start: Start::Paper,
            drive: Drive::Free,
            load: Load::Paper,
            paper_chain: false,
            energy_balance: false,
            store_profile: true,
        }
    }

    /// The config of this run.
    pub fn config(&self) -> SimConfig {
        let controller = match self.drive {
            Drive::Free => ControllerConfig::None(Default::default()),
            Drive::Torque(value) => ControllerConfig::OpenLoop(OpenLoopParams {
                torque: Torque::Constant(value),
                dt: None,
            }),
        };
        let actuator = if self.paper_chain {
            paper_chain()
        } else {
            ActuatorConfig::default()
        };
        let mut c = SimConfig::paper(controller, actuator);
        let n = self.n;
        c.plant = self.plant;
        c.n_nodes = n;
        c.discretization = self.kind;
        c.scheme = self.scheme;
        c.dt = self.dt;
        c.t_end = self.t_end;
        c.stride = self.stride;
        c.initial = match self.start {
            Start::Paper => InitialState::paper(&self.plant, n).into(),
            Start::PaperNodalOnly => InitialState {
                alpha_z: None,
                ..InitialState::paper(&self.plant, n)
            }
            .into(),
            Start::Rest => InitialState {
                alpha: vec![0.0; n + 1],
                alpha_dot: vec![0.0; n + 1],
                theta: 0.0,
                theta_dot: 0.0,
                alpha_z: Some(vec![0.0; n + 1]),
                alpha_dot_z: Some(vec![0.0; n + 1]),
            }
            .into(),
        };
        c.disturbance = match self.load {
            Load::None => DisturbanceConfig::None(Default::default()),
            Load::Paper => DisturbanceConfig::paper(),
            Load::Uniform(q) => DisturbanceConfig::Separable(Separable {
                profile: vec![q; n + 1],
                dt: self.t_end,
                series: vec![1.0, 1.0],
            }),
        };
        c.energy_balance = self.energy_balance;
        c.store_profile = self.store_profile;
        c
    }

    /// Validates and runs it.
    pub fn run(&self) -> FmResult<SimOutput> {
        Simulation::new(&self.config())?.run(&|| false)
    }

    /// The grid of this run.
    pub fn beam(&self) -> FmResult<Beam> {
        Beam::new(&self.plant, self.n, self.kind)
    }

    /// The explicit scheme's stability limit 2 / omega_max on this grid.
    pub fn explicit_dt_max(&self) -> FmResult<f64> {
        CentralDifference::dt_max(&self.beam()?)
    }
}

/// The actuator chain of the paper's simulation (docs/user_guide/model.md, section 2).
pub fn paper_chain() -> ActuatorConfig {
    ActuatorConfig {
        quantizer: Some(Default::default()),
        dead_zone: Some(fm_core::actuator::DeadZoneConfig::SIMULATION),
        ..Default::default()
    }
}

/// The paper's default set-up as the core ships it (its grid, discretisation
/// and step are the documented accuracy defaults).
pub fn paper_defaults() -> SimConfig {
    SimConfig::paper(
        ControllerConfig::None(Default::default()),
        ActuatorConfig::default(),
    )
}

/// A plant with some of the paper's values changed.
pub fn plant(f: impl FnOnce(&mut Plant)) -> Plant {
    let mut p = Plant::paper();
    f(&mut p);
    p
}
