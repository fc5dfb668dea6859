//! PID baseline (paper Section IV):
//! u = -kp*theta_n - kd*theta_dot - ki*Int theta_n.

use super::{check_ts, tracking_error, Controller, ExpressionParams, Measurement, Output, Signals};
use crate::error::FmResult;
use crate::params;
use crate::schema::Rule;

params! {
    /// PID baseline (paper Section IV): u = -kp theta_n - kd theta_t - ki Int theta_n.
    /// The defaults are the paper's gains.
    pub struct PidParams: Copy {
        /// Proportional gain [N m/rad].
        pub kp: f64 = 20.0, Rule::NonNegative;
        /// Integral gain [N m/(rad s)].
        pub ki: f64 = 0.01, Rule::NonNegative;
        /// Derivative gain [N m s/rad].
        pub kd: f64 = 5.0, Rule::NonNegative;
    }
}

builds!(
    PidParams => PidController,
    /// The PID baseline restated as expressions.
    fn restated(&self) -> Option<ExpressionParams> {
        let p = self;
        Some(ExpressionParams::with(
            "-kp*theta_n - kd*theta_dot - ki*integral",
            &[("kp", p.kp), ("ki", p.ki), ("kd", p.kd)],
            &[("theta_n", "theta - theta_d")],
            &[("integral", "theta_n", 0.0)],
        ))
    }
);

#[derive(Debug, Clone)]
pub(crate) struct PidController {
    kp: f64,
    ki: f64,
    kd: f64,
    /// Int_0^t theta_n, over the control instants already processed.
    integral: f64,
}

impl PidController {
    pub(crate) fn new(p: &PidParams) -> Self {
        Self {
            kp: p.kp,
            ki: p.ki,
            kd: p.kd,
            integral: 0.0,
        }
    }

    /// The law at the current integral.
    fn law(&self, m: &Measurement) -> f64 {
        -self.kp * tracking_error(m) - self.kd * m.theta_dot - self.ki * self.integral
    }
}

impl Controller for PidController {
    fn update(&mut self, m: &Measurement, ts: f64, out: &mut [f64]) -> FmResult<f64> {
        let ts = check_ts(ts)?;
        let theta_n = tracking_error(m);
        let u_d = self.law(m);
        out[0] = self.integral;
        // theta_n is held over the period, so the rectangle rule is its exact integral.
        self.integral += theta_n * ts;
        Ok(u_d)
    }

    fn outputs(&self) -> Vec<Output> {
        vec![Output::new(
            "integral",
            "rad s",
            "The PID's integral Int theta_n dt at the last control instant",
        )]
    }

    fn command(&self, m: &Measurement) -> Option<f64> {
        Some(self.law(m))
    }

    fn reads(&self) -> Signals {
        Signals::of(&["theta", "theta_dot"])
    }

    fn reset(&mut self) {
        self.integral = 0.0;
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::test_util::{assert_rel, update};
    use super::*;

    fn meas(theta: f64, theta_dot: f64, theta_d: f64) -> Measurement {
        super::super::test_util::meas(theta, theta_dot, 0.3, theta_d)
    }

    #[test]
    fn law_and_integral_match_hand_computation() {
        let mut c = PidController::new(&PidParams {
            kp: 20.0,
            ki: 0.5,
            kd: 5.0,
        });
        let m = meas(0.25, 0.5, 1.0); // theta_n = -0.75
                                      // First instant, integral 0: u = -20*(-0.75) - 5*0.5 - 0 = 15 - 2.5 = 12.5
        let s = update(&mut c, &m, 0.1).unwrap();
        assert_rel(s.u_d, 12.5, 1e-12, "u first");
        assert!(s.get("u_a").is_nan() && s.estimates().iter().all(|e| e.is_nan()));
        // integral = -0.75*0.1 = -0.075: u = 12.5 - 0.5*(-0.075) = 12.5375
        assert_rel(
            update(&mut c, &m, 0.1).unwrap().u_d,
            12.5375,
            1e-12,
            "u second",
        );
        // integral = -0.15, then a period of 0.2 s: u = 12.5 + 0.5*0.15 = 12.575
        assert_rel(
            update(&mut c, &m, 0.2).unwrap().u_d,
            12.575,
            1e-12,
            "u third",
        );
        // integral = -0.15 - 0.75*0.2 = -0.3
        assert_rel(c.integral, -0.3, 1e-12, "integral");
        c.reset();
        assert_eq!(c.integral, 0.0);
        assert_rel(
            update(&mut c, &m, 0.1).unwrap().u_d,
            12.5,
            1e-12,
            "after reset",
        );
    }

    #[test]
    fn rejects_bad_ts() {
        let mut c = PidController::new(&PidParams {
            kp: 1.0,
            ki: 1.0,
            kd: 1.0,
        });
        assert!(update(&mut c, &meas(0.0, 0.0, 0.0), -1.0).is_err());
        assert_eq!(c.integral, 0.0);
    }
}
