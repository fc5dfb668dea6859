//! The `rounding` sensors: each sensed signal rounded to a multiple of one
//! step; the example of a sensors kind added as one struct.

use super::{only_sensed, SensorSet, SensorsKind};
use crate::control::Measurement;
use crate::params;
use crate::schema::Rule;
use crate::signals::Output;

const SENSED: &[&str] = &["theta", "theta_dot", "tip"];

params! {
    /// theta, theta_t and the tip, each rounded to a multiple of `step`.
    pub struct Rounding: Copy {
        /// The resolution of every reading, > 0.
        pub step: f64 = 1e-3, Rule::Positive;
    }
}

impl SensorsKind for Rounding {
    fn build(&self, _ts: f64, _length: f64) -> Box<dyn SensorSet> {
        Box::new(RoundingSensors(self.step))
    }

    fn senses(&self) -> &'static [&'static str] {
        SENSED
    }
}

#[derive(Debug)]
struct RoundingSensors(f64);

impl SensorSet for RoundingSensors {
    fn read(&mut self, m: &Measurement, out: &mut [f64]) -> Measurement {
        let round = |x: f64| (x / self.0).round() * self.0;
        let read = Measurement {
            theta: round(m.theta),
            theta_dot: round(m.theta_dot),
            tip: round(m.tip),
            ..*m
        };
        out[0] = read.theta;
        only_sensed(&read, SENSED)
    }

    fn reset(&mut self) {}

    fn outputs(&self) -> Vec<Output> {
        vec![Output::new(
            "theta_rounded",
            "rad",
            "The rounded hub angle the controller read",
        )]
    }
}
