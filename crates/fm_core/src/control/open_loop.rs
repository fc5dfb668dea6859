//! Controllers that ignore the measurement: no control, and an open-loop torque profile.

use super::{check_ts, Controller, Measurement, TorqueSource};
use crate::error::FmResult;

/// `ControllerConfig::None(Default::default())`: u_d = 0.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ZeroController;

impl Controller for ZeroController {
    fn update(&mut self, _m: &Measurement, ts: f64, _out: &mut [f64]) -> FmResult<f64> {
        // Checked anyway so every controller rejects the same bad periods.
        check_ts(ts)?;
        Ok(0.0)
    }

    fn reset(&mut self) {}
}

/// `ControllerConfig::OpenLoop`: u_d = torque(t).
#[derive(Debug, Clone)]
pub(crate) struct OpenLoopController {
    torque: TorqueSource,
}

impl OpenLoopController {
    pub(crate) fn new(torque: TorqueSource) -> Self {
        Self { torque }
    }
}

impl Controller for OpenLoopController {
    fn update(&mut self, m: &Measurement, ts: f64, _out: &mut [f64]) -> FmResult<f64> {
        check_ts(ts)?;
        Ok(self.torque.value_at(m.t))
    }

    fn reset(&mut self) {}
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::test_util::update;
    use super::*;

    fn at(t: f64) -> Measurement {
        Measurement {
            t,
            theta: 1.0,
            theta_dot: 2.0,
            tip: 3.0,
            theta_d: 0.0,
            ..Measurement::ZERO
        }
    }

    #[test]
    fn zero_and_open_loop() {
        let s = update(&mut ZeroController, &at(0.5), 0.01).unwrap();
        assert_eq!(s.u_d, 0.0);
        assert!(s.get("u_a").is_nan());
        let mut c = OpenLoopController::new(TorqueSource::Samples {
            dt: 0.5,
            values: vec![1.0, -2.0],
        });
        assert_eq!(update(&mut c, &at(0.0), 0.01).unwrap().u_d, 1.0);
        assert_eq!(update(&mut c, &at(0.5), 0.01).unwrap().u_d, -2.0);
        assert!(update(&mut c, &at(0.5), 0.0).is_err());
    }
}
