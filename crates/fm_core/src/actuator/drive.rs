//! The drive: the last stage of the actuator chain, from the dead zone's
//! output to the torque on the hub.
//!
//! A drive stage is memoryless, continuous and non-decreasing in its input
//! and does not depend on the state, so that the implicitly closed loop
//! (`coupling.rs`) keeps its bracket and the chain's flat intervals stay
//! those of the quantizer and the dead zone. (A stage whose torque depends
//! on the hub rate, like a motor with back-EMF, needs the step's solve to
//! include that rate.)

use crate::schema::Rule;
use crate::{kinds, params};

/// What every drive stage does: turn the dead zone's output into hub torque.
pub trait DriveStage {
    /// Hub torque [N m] for the dead zone's output `x`.
    fn torque(&self, x: f64) -> f64;
}

kinds! {
    /// The drive stage; at `drive` in a scenario, e.g. `{kind = "direct"}`.
    pub enum DriveConfig: Copy => dyn DriveStage {
        Direct(DirectDrive) = "direct",
    }
}

impl Default for DriveConfig {
    /// The paper's chain: the dead zone's output is the hub torque.
    fn default() -> Self {
        DriveConfig::Direct(DirectDrive {})
    }
}

params! {
    /// The dead zone's output is the hub torque [N m], as in the paper.
    pub struct DirectDrive: Copy {}
}

impl DriveStage for DirectDrive {
    fn torque(&self, x: f64) -> f64 {
        x
    }
}

/// Keeps `Rule` in scope for the kinds declared here.
const _: Rule = Rule::Any;
