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
        Gain(GainDrive) = "gain",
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

params! {
    /// A linear drive: the hub torque is k times the dead zone's output
    /// (an amplifier and motor torque constant lumped into one gain).
    pub struct GainDrive: Copy {
        /// Gain k from the dead zone's output to the hub torque, > 0.
        pub k: f64 = 1.0, Rule::Positive;
    }
}

impl DriveStage for GainDrive {
    fn torque(&self, x: f64) -> f64 {
        self.k * x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FmError;

    #[test]
    fn gain_scales_the_torque_and_names_its_parameter() {
        let d = DriveConfig::Gain(GainDrive { k: 2.5 });
        assert_eq!(d.as_dyn().torque(0.4), 1.0);
        assert_eq!(d.as_dyn().torque(-2.0), -5.0);
        for k in [0.0, -1.0, f64::NAN] {
            let bad = DriveConfig::Gain(GainDrive { k });
            assert!(matches!(
                bad.validate("drive"),
                Err(FmError::InvalidParameter { name, .. }) if name == "drive.k"
            ));
        }
    }
}
