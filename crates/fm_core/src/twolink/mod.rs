//! Two flexible links in series (beyond the paper: its future work), after
//! docs/background/two_link.md: the arm's equations in [`model`], its
//! configuration here ([`TwoLinkConfig`]: two [`Joint`]s, each a link with
//! its own actuator chain and controller, and the elbow and payload), and
//! the sampled-data loop that runs it in [`mod@run`].

pub mod batch;
pub mod law;
pub mod model;
pub mod run;

pub use law::{ArmControllerConfig, ArmExpression, ArmFeedback, ArmLinear, ARM_READS};
pub use model::{Bodies, StepInput, TwoLink};
pub use run::{run, run_with, JointLaws, TwoLinkOutput, SIGNALS};

use crate::actuator::{
    ActuatorConfig, DeadZoneConfig, DriveConfig, QuantizerConfig, SaturationConfig, StageOrder,
    CHAIN_NAMES,
};
use crate::control::{ControllerConfig, RunContext};
use crate::disturbance::DisturbanceConfig;
use crate::error::{FmError, FmResult, Num};
use crate::initial::InitialConfig;
use crate::params;
use crate::plant::Plant;
use crate::schema::{join, Params, Rule};
use crate::sensors::SensorsConfig;

/// Elements per link: at least the single link's [`crate::beam::MIN_NODES`],
/// at most 32 (the dense step's cost grows as the cube of the unknowns).
pub const ELEMENTS_RANGE: (usize, usize) = (crate::beam::MIN_NODES, 32);

const BODY: Rule = Rule::Range {
    lo: 1e-12,
    hi: 1e12,
    zero_ok: true,
    unit: "(SI units; 0: no body)",
};

params! {
    /// One joint of the arm with the link it turns: the link's parameters
    /// and initial state, the load on it, the joint's controller and its
    /// actuator chain (the single link's stages, in the order of `chain`).
    pub struct Joint {
        /// The link's physical parameters (its `I` is the joint's hub).
        pub link: Plant = Plant::paper(), Rule::Any;
        /// The joint's angle and rate and the link's deflection at t = 0
        /// (joint 2's angle relative to link 1's tip section).
        pub initial: InitialConfig = InitialConfig::rest(), Rule::Any;
        /// Distributed load F on the link, in its own frame.
        pub disturbance: DisturbanceConfig = DisturbanceConfig::None(Default::default()), Rule::Any;
        /// The joint's controller: it reads this joint's angle and rate and
        /// this link's deflections, as the single link's controller reads
        /// its own.
        pub controller: ControllerConfig = ControllerConfig::None(Default::default()), Rule::Any;
        /// Factor from the law's output to the chain's command.
        pub command_gain: f64 = 1.0, Rule::Positive;
        /// The order of the joint's actuator stages (as a scenario's `chain`).
        pub chain: Vec<String> = StageOrder::default().names(), Rule::OneOf { names: &CHAIN_NAMES };
        /// Saturation of the command; absent: none.
        pub saturation: Option<SaturationConfig> = None, Rule::Any;
        /// Quantizer stage; absent: none.
        pub quantizer: Option<QuantizerConfig> = None, Rule::Any;
        /// Dead-zone stage; absent: none.
        pub dead_zone: Option<DeadZoneConfig> = None, Rule::Any;
        /// Drive stage, to the joint's torque.
        pub drive: DriveConfig = DriveConfig::default(), Rule::Any;
        /// Desired joint angle [rad].
        pub theta_d: f64 = 0.0, Rule::Finite;
        /// Sensors the joint's law reads (its encoder, its link's gauge, a
        /// rate filter) instead of the exact state, at the arm's ts; absent:
        /// the exact state.
        pub sensors: Option<SensorsConfig> = None, Rule::Any;
    }
    check(j, path) {
        StageOrder::parse(&j.chain, &join(path, "chain")).map(|_| ())
    }
}

impl Joint {
    /// The joint's actuator chain.
    pub fn actuator(&self, path: &str) -> FmResult<ActuatorConfig> {
        Ok(ActuatorConfig {
            saturation: self.saturation,
            quantizer: self.quantizer,
            dead_zone: self.dead_zone,
            drive: self.drive,
            order: StageOrder::parse(&self.chain, &join(path, "chain"))?,
        })
    }
}

params! {
    /// A planar arm of two flexible links in series (no gravity): joint 1
    /// on a fixed base turns link 1, the elbow (joint 2's motor) rides on
    /// link 1's tip and turns link 2, which carries the payload. A sampled
    /// loop: every `ts` each joint's controller reads its own joint and
    /// link and sets its chain's command, held until the next instant.
    pub struct TwoLinkConfig {
        /// The two joints, from the base out.
        pub joints: Vec<Joint> = vec![Joint::default(), Joint::default()], Rule::Any;
        /// A law across both joints; absent: each joint's own controller.
        pub arm_controller: Option<ArmControllerConfig> = None, Rule::Any;
        /// Elbow mass (joint 2's motor and housing) at link 1's tip [kg].
        pub elbow_mass: f64 = 0.0, BODY;
        /// Elbow housing inertia, turning with link 1's tip section [kg m^2].
        pub elbow_inertia: f64 = 0.0, BODY;
        /// Payload mass at link 2's tip [kg].
        pub payload_mass: f64 = 0.0, BODY;
        /// Payload inertia, turning with link 2's tip section [kg m^2].
        pub payload_inertia: f64 = 0.0, BODY;
        /// Hermite elements per link.
        pub n_nodes: usize = 8, Rule::Int { lo: ELEMENTS_RANGE.0 as u64, hi: ELEMENTS_RANGE.1 as u64 };
        /// Flexible modes kept per link: each link's own modes, clamped at
        /// its hub with the bodies it carries, the joints held (at most
        /// 2 n_nodes); absent: every unknown of the grid. Fewer unknowns
        /// make each step cheaper; the linearisation and the frequencies
        /// are always the full grid's.
        pub modes: Option<usize> = None, Rule::Int { lo: 1, hi: 2 * ELEMENTS_RANGE.1 as u64 };
        /// Plant step [s] (the implicit midpoint rule).
        pub dt: f64 = 1e-4, Rule::Positive;
        /// Control period Ts [s], a multiple of dt.
        pub ts: f64 = 1e-3, Rule::Positive;
        /// Horizon [s].
        pub t_end: f64 = 10.0, Rule::NonNegative;
        /// Record every `stride` plant steps (and the last step).
        pub stride: usize = 10, Rule::Int { lo: 1, hi: u64::MAX };
        /// Store both links' deflection profiles at the recorded instants.
        pub store_profile: bool = true, Rule::Any;
        /// Refuse runs whose recorded output would exceed this many bytes.
        pub max_output_bytes: u64 = crate::sim::DEFAULT_MAX_OUTPUT_BYTES, Rule::Any;
        /// A label for the run (not used by the simulation).
        pub name: String = String::new(), Rule::Any;
    }
}

/// Exactly two joints, each checked at `joints.1`, `joints.2`.
impl crate::schema::Checked for Vec<Joint> {
    fn check(&self, name: &str, _: &Rule) -> FmResult<()> {
        if self.len() != 2 {
            return Err(FmError::invalid(
                name,
                format!("{} joints", self.len()),
                "must list exactly two joints, from the base out",
            ));
        }
        for (i, j) in self.iter().enumerate() {
            Params::validate(j, &join(name, &(i + 1).to_string()))?;
        }
        Ok(())
    }
}

/// What a run of a [`TwoLinkConfig`] is built from, each part checked:
/// its step count and steps per control period, the arm's operators, and
/// per joint its actuator chain, its load (None when there is none) and
/// its initial state on the grid.
pub(crate) struct Checked {
    pub steps: usize,
    pub period: usize,
    pub arm: TwoLink,
    pub chains: Vec<crate::actuator::ActuatorChain>,
    pub loads: Vec<Option<crate::disturbance::Disturbance>>,
    pub initial: Vec<crate::initial::InitialState>,
    /// Each joint's configured controller and sensors, and the law across
    /// the joints, in their initial states.
    pub controllers: Vec<Box<dyn crate::control::Controller>>,
    pub sensors: Vec<Option<Box<dyn crate::sensors::SensorSet>>>,
    pub across: Option<Box<dyn law::ArmController>>,
}

impl TwoLinkConfig {
    /// The path of joint `i` (0 or 1) in errors: `joints.1`, `joints.2`.
    pub fn joint_path(i: usize) -> String {
        format!("joints.{}", i + 1)
    }

    /// The arm's operators ([`TwoLink`]) of this configuration.
    pub fn arm(&self) -> FmResult<TwoLink> {
        TwoLink::new(
            &self.joints[0].link,
            &self.joints[1].link,
            self.bodies(),
            self.n_nodes,
        )
    }

    /// The bodies besides the links.
    pub fn bodies(&self) -> Bodies {
        Bodies {
            elbow_mass: self.elbow_mass,
            elbow_inertia: self.elbow_inertia,
            payload_mass: self.payload_mass,
            payload_inertia: self.payload_inertia,
        }
    }

    /// Checks the whole configuration as a run would before it starts:
    /// every field's rule, both links' grids and initial states, the step
    /// count, `ts`, each controller against the run.
    pub fn validate(&self) -> FmResult<()> {
        self.checked().map(|_| ())
    }

    /// What a run is built from ([`Checked`]), after checking the output's
    /// size: the checks of [`TwoLinkConfig::validate`] are these builds.
    pub(crate) fn checked(&self) -> FmResult<Checked> {
        Params::validate(self, "")?;
        let steps = crate::sim::step_count(self.t_end, self.dt)?;
        let period = crate::sim::control_period(self.ts, self.dt)?;
        if self.arm_controller.is_some() {
            if let Some(i) = self
                .joints
                .iter()
                .position(|j| !matches!(j.controller, ControllerConfig::None(_)))
            {
                return Err(FmError::invalid(
                    format!("joints.{}.controller", i + 1),
                    "(set)",
                    "must be none with an arm_controller, which commands both joints",
                ));
            }
        }
        let horizon = steps as f64 * self.dt;
        let arm = match self.modes {
            Some(k) => self.arm()?.reduced(k)?,
            None => self.arm()?,
        };
        let (mut chains, mut loads, mut initial) = (Vec::new(), Vec::new(), Vec::new());
        for (i, j) in self.joints.iter().enumerate() {
            let path = Self::joint_path(i);
            let init = j
                .initial
                .on_grid(self.n_nodes, j.link.length)
                .map_err(|e| e.under(&path))?;
            if !(init.theta - j.theta_d).is_finite() {
                return Err(FmError::invalid(
                    join(&path, "theta_d"),
                    Num(j.theta_d),
                    format!(
                        "the tracking error initial.theta - theta_d overflows (initial.theta = {})",
                        Num(init.theta)
                    ),
                ));
            }
            chains.push(
                crate::actuator::ActuatorChain::new(&j.actuator(&path)?)
                    .map_err(|e| e.under(&path))?,
            );
            let load = crate::disturbance::Disturbance::new(
                &j.disturbance,
                self.n_nodes,
                j.link.length / self.n_nodes as f64,
                horizon,
            )
            .map_err(|e| e.under(&path))?;
            loads.push((!load.is_zero()).then_some(load));
            initial.push(init);
            j.controller.validate(&join(&path, "controller"))?;
            if let Some(c) = &j.sensors {
                c.check_loop(&join(&path, "sensors"), Some(self.ts))?;
            }
            j.controller.as_dyn().check_run(
                &RunContext {
                    t_end: horizon,
                    ts: Some(self.ts),
                    sensed: j.sensors.as_ref().map(SensorsConfig::senses),
                },
                &join(&path, "controller"),
            )?;
        }
        if let Some(law) = &self.arm_controller {
            self.check_sensed(law)?;
            law.as_dyn().check_ts(self.ts)?;
        }
        // The record's columns, each name checked: the arm's table and what
        // the joints' laws, their sensors and the law across them declare.
        let (mut controllers, mut sensors, mut declared) = (Vec::new(), Vec::new(), Vec::new());
        for (i, j) in self.joints.iter().enumerate() {
            let path = join(&Self::joint_path(i), "controller");
            let controller = j.controller.build(&path)?;
            let set = j.sensors.as_ref().map(|c| c.build(self.ts, j.link.length));
            let read = set.as_ref().map(|s| s.outputs()).unwrap_or_default();
            declared.push((controller.outputs(), read));
            controllers.push(controller);
            sensors.push(set);
        }
        let across = self.arm_controller.as_ref().map(ArmControllerConfig::build);
        let across_outputs = across.as_ref().map(|l| l.outputs()).unwrap_or_default();
        let columns = run::table(declared, across_outputs)?.len();
        let records = steps / self.stride + 2;
        let per_record = 1
            + columns
            + if self.store_profile {
                2 * (self.n_nodes + 1)
            } else {
                0
            };
        let bytes = (records as u64).saturating_mul(per_record as u64 * 8);
        if bytes > self.max_output_bytes {
            return Err(FmError::OutputTooLarge {
                bytes_needed: bytes,
                bytes_limit: self.max_output_bytes,
            });
        }
        Ok(Checked {
            steps,
            period,
            arm,
            chains,
            loads,
            initial,
            controllers,
            sensors,
            across,
        })
    }
}

impl TwoLinkConfig {
    /// Refuses a law across the joints that reads a signal of a joint
    /// whose sensors do not give it (it would read NaN).
    fn check_sensed(&self, law: &ArmControllerConfig) -> FmResult<()> {
        for (j, name, field) in law.as_dyn().reads() {
            let Some(sensors) = &self.joints[j].sensors else {
                continue;
            };
            let sensed = sensors.senses();
            if sensed.contains(&name) {
                continue;
            }
            let given: Vec<String> = sensed.iter().map(|s| format!("{s}_{}", j + 1)).collect();
            return Err(FmError::invalid(
                join("arm_controller", &field),
                format!("(reads {name}_{})", j + 1),
                format!(
                    "reads `{name}_{}`, which no sensor of joint {} gives: with its sensors \
                     a law reads {} (and t, theta_d_{})",
                    j + 1,
                    j + 1,
                    given.join(", "),
                    j + 1
                ),
            ));
        }
        Ok(())
    }
}

/// The arm's linear model about the straight arm at rest with the elbow at
/// `theta_2`: M q'' + C q' + K q = F u on Q = (theta_1, theta_2, q_1, q_2),
/// u the joints' law outputs (through each joint's `command_gain` and its
/// drive's slope at rest; a drive's damping on the joint's rate into C;
/// the quantizer, saturation and dead zone are left out, as they are the
/// nonlinearity), and the rows of Q that give the arm's positions.
#[derive(Debug, Clone)]
pub struct Linearised {
    pub mass: nalgebra::DMatrix<f64>,
    pub damping: nalgebra::DMatrix<f64>,
    pub stiffness: nalgebra::DMatrix<f64>,
    pub forces: nalgebra::DMatrix<f64>,
    /// Q's names: theta_1, theta_2, then each link's `w{node}_{link}` and
    /// `s{node}_{link}` (deflection and slope of node 1..N).
    pub coordinates: Vec<String>,
    /// (name, row over Q) of theta_i, tip_i and tip_slope_i.
    pub positions: Vec<(String, Vec<f64>)>,
}

impl TwoLinkConfig {
    /// The linear model of the arm about the elbow angle `theta_2` \[rad\]
    /// ([`Linearised`]); errors name the configuration's fields or
    /// `theta_2`.
    pub fn linearised(&self, theta_2: f64) -> FmResult<Linearised> {
        if !theta_2.is_finite() {
            return Err(FmError::invalid(
                "theta_2",
                Num(theta_2),
                "must be a finite angle [rad]",
            ));
        }
        // The full grid's model, whatever `modes` says.
        let full = TwoLinkConfig {
            modes: None,
            ..self.clone()
        };
        let arm = full.checked()?.arm;
        let (mass, mut damping, stiffness) = arm.linear_at(theta_2);
        let dim = arm.dim();
        let mut forces = nalgebra::DMatrix::zeros(dim, 2);
        for (i, j) in self.joints.iter().enumerate() {
            let (gain, rate) = j.drive.as_dyn().linearised();
            forces[(i, i)] = gain * j.command_gain;
            damping[(i, i)] -= rate;
        }
        let mut coordinates = vec!["theta_1".to_string(), "theta_2".to_string()];
        let mut positions = Vec::new();
        let unit = |k: usize| {
            let mut r = vec![0.0; dim];
            r[k] = 1.0;
            r
        };
        for i in 0..2 {
            let beam = &arm.links[i];
            for node in 1..=beam.n {
                coordinates.push(format!("w{node}_{}", i + 1));
                coordinates.push(format!("s{node}_{}", i + 1));
            }
            let tip = arm.offset(i) + beam.ndof - 2;
            positions.push((format!("theta_{}", i + 1), unit(i)));
            positions.push((format!("tip_{}", i + 1), unit(tip)));
            positions.push((format!("tip_slope_{}", i + 1), unit(tip + 1)));
        }
        Ok(Linearised {
            mass,
            damping,
            stiffness,
            forces,
            coordinates,
            positions,
        })
    }
}
