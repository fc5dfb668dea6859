//! A saturated PD law, u = -u_max tanh((kp theta_n + kd theta_t) / u_max):
//! the example of a built-in law added as one struct.

use super::{check_ts, tracking_error, Controller, Measurement, Signals};
use crate::error::FmResult;
use crate::params;
use crate::schema::Rule;

params! {
    /// Saturated PD: u = -u_max tanh((kp theta_n + kd theta_t) / u_max).
    pub struct SatPdParams: Copy {
        /// Proportional gain [N m/rad].
        pub kp: f64 = 20.0, Rule::NonNegative;
        /// Derivative gain [N m s/rad].
        pub kd: f64 = 5.0, Rule::NonNegative;
        /// Largest command [N m], > 0.
        pub u_max: f64 = 2.0, Rule::Positive;
    }
}

builds!(SatPdParams => SatPd);

#[derive(Debug, Clone)]
pub(crate) struct SatPd(SatPdParams);

impl SatPd {
    pub(crate) fn new(p: &SatPdParams) -> Self {
        SatPd(*p)
    }
}

impl Controller for SatPd {
    fn update(&mut self, m: &Measurement, ts: f64, _out: &mut [f64]) -> FmResult<f64> {
        check_ts(ts)?;
        Ok(self.command(m).unwrap_or(f64::NAN))
    }

    fn command(&self, m: &Measurement) -> Option<f64> {
        let p = &self.0;
        let e = p.kp * tracking_error(m) + p.kd * m.theta_dot;
        Some(-p.u_max * (e / p.u_max).tanh())
    }

    fn reads(&self) -> Signals {
        Signals::of(&["theta", "theta_dot"])
    }

    fn reset(&mut self) {}
}
