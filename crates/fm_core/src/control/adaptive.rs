//! Adaptive baseline of ref. [32] (paper Section IV):
//! u = -k*u_a - (k1 + T_hat)*alpha_L - I_hat*beta*theta_dot - k_theta*theta_n,
//! T_hat' = a1*alpha_L*u_a - a1*a2*T_hat, I_hat' = a3*beta*theta_dot*u_a - a3*a4*I_hat.

use super::{
    check_ts, outputs_named, tracking_error, Controller, ExpressionParams, Leakage, Measurement,
    Output, Signals,
};
use crate::error::FmResult;
use crate::params;
use crate::schema::Rule;

params! {
    /// Adaptive baseline of the paper's ref. [32]:
    /// u = -k u_a - (k1 + T_hat) alpha_L - I_hat beta theta_t - k_theta theta_n,
    /// T_hat' = a1 alpha_L u_a - a1 a2 T_hat, I_hat' = a3 beta theta_t u_a - a3 a4 I_hat.
    /// k, k1, beta, k_theta are the paper's; a1..a4 and the initial
    /// estimates are not given there and are chosen here.
    pub struct AdaptiveParams: Copy {
        /// Gain on u_a = theta_t + beta theta_n.
        pub k: f64 = 1.8, Rule::Positive;
        /// Gain on the tip deflection.
        pub k1: f64 = 0.01, Rule::NonNegative;
        /// Weight of theta_n in u_a [1/s].
        pub beta: f64 = 0.02, Rule::Positive;
        /// Gain on theta_n.
        pub k_theta: f64 = 4.7, Rule::Positive;
        /// Rate of the T_hat law.
        pub a1: f64 = 0.1, Rule::Positive;
        /// Leakage of the T_hat law.
        pub a2: f64 = 0.1, Rule::Positive;
        /// Rate of the I_hat law.
        pub a3: f64 = 0.1, Rule::Positive;
        /// Leakage of the I_hat law.
        pub a4: f64 = 0.1, Rule::Positive;
        /// Initial tension estimate T_hat(0) [N].
        pub t_hat0: f64 = 0.0, Rule::Finite;
        /// Initial inertia estimate I_hat(0) [kg m^2].
        pub i_hat0: f64 = 0.0, Rule::Finite;
    }
}

builds!(
    AdaptiveParams => AdaptiveController,
    /// The adaptive baseline of ref. \[32\] restated as expressions.
    fn restated(&self) -> Option<ExpressionParams> {
        let p = self;
        Some(ExpressionParams::with(
            "-k*u_a - (k1 + T_hat)*tip - I_hat*beta*theta_dot - k_theta*theta_n",
            &[
                ("k", p.k),
                ("k1", p.k1),
                ("beta", p.beta),
                ("k_theta", p.k_theta),
                ("a1", p.a1),
                ("a2", p.a2),
                ("a3", p.a3),
                ("a4", p.a4),
            ],
            &[
                ("theta_n", "theta - theta_d"),
                ("u_a", "theta_dot + beta*theta_n"),
            ],
            &[
                ("T_hat", "a1*tip*u_a - a1*a2*T_hat", p.t_hat0),
                ("I_hat", "a3*beta*theta_dot*u_a - a3*a4*I_hat", p.i_hat0),
            ],
        ))
    }
);

#[derive(Debug, Clone)]
pub(crate) struct AdaptiveController {
    p: AdaptiveParams,
    t_hat: f64,
    i_hat: f64,
    /// The T_hat and I_hat laws.
    laws: [Leakage; 2],
}

impl AdaptiveController {
    pub(crate) fn new(p: &AdaptiveParams) -> Self {
        Self {
            p: *p,
            t_hat: p.t_hat0,
            i_hat: p.i_hat0,
            laws: [Leakage::new(p.a1, p.a2), Leakage::new(p.a3, p.a4)],
        }
    }

    /// (u_d, u_a) at the current estimates.
    fn law(&self, m: &Measurement) -> (f64, f64) {
        let p = &self.p;
        let theta_n = tracking_error(m);
        // This controller's own beta (0.02 in the paper, not the proposed 0.18).
        let u_a = m.theta_dot + p.beta * theta_n;
        let u_d = -p.k * u_a
            - (p.k1 + self.t_hat) * m.tip
            - self.i_hat * p.beta * m.theta_dot
            - p.k_theta * theta_n;
        (u_d, u_a)
    }
}

impl Controller for AdaptiveController {
    fn update(&mut self, m: &Measurement, ts: f64, out: &mut [f64]) -> FmResult<f64> {
        let ts = check_ts(ts)?;
        let p = &self.p;
        let (t_hat, i_hat) = (self.t_hat, self.i_hat);
        let (u_d, u_a) = self.law(m);
        let alpha_l = m.tip;
        // Advance with the signals of this instant held over the period.
        let [lt, li] = &mut self.laws;
        self.t_hat = lt.step(t_hat, alpha_l * u_a, ts);
        self.i_hat = li.step(i_hat, p.beta * m.theta_dot * u_a, ts);
        out.copy_from_slice(&[u_a, t_hat, i_hat]);
        Ok(u_d)
    }

    fn outputs(&self) -> Vec<Output> {
        outputs_named(&["u_a", "T_hat", "I_hat"])
    }

    fn command(&self, m: &Measurement) -> Option<f64> {
        Some(self.law(m).0)
    }

    fn reads(&self) -> Signals {
        Signals::of(&["theta", "theta_dot", "tip"])
    }

    fn reset(&mut self) {
        self.t_hat = self.p.t_hat0;
        self.i_hat = self.p.i_hat0;
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::test_util::{assert_rel, meas, update};
    use super::*;

    fn params() -> AdaptiveParams {
        AdaptiveParams {
            k: 2.0,
            k1: 0.25,
            beta: 0.5,
            k_theta: 3.0,
            a1: 0.5,
            a2: 0.2,
            a3: 0.4,
            a4: 0.1,
            t_hat0: 0.5,
            i_hat0: 4.0,
        }
    }

    #[test]
    fn law_matches_hand_computation() {
        let mut c = AdaptiveController::new(&params());
        let m = meas(0.5, 0.1, 0.2, 0.3);
        let s = update(&mut c, &m, 0.1).unwrap();
        // theta_n = 0.2; u_a = 0.1 + 0.5*0.2 = 0.2
        assert_rel(s.get("u_a"), 0.2, 1e-12, "u_a");
        // u = -2*0.2 - (0.25 + 0.5)*0.2 - 4*0.5*0.1 - 3*0.2
        //   = -0.4 - 0.15 - 0.2 - 0.6 = -1.35
        assert_rel(s.u_d, -1.35, 1e-12, "u_d");
        assert!(s.get("e1_hat").is_nan() && s.get("r_hat").is_nan());
        assert_eq!([s.get("I_hat"), s.get("T_hat")], [4.0, 0.5]);
        // After ts = 0.1, x = s/b + (x0 - s/b)*exp(-a*b*ts):
        // T: s = 0.2*0.2 = 0.04, s/a2 = 0.2: 0.2 + 0.3*exp(-0.01)  = 0.49701495012475044
        // I: s = 0.5*0.1*0.2 = 0.01, s/a4 = 0.1: 0.1 + 3.9*exp(-0.004) = 3.984431158441567
        let s2 = update(&mut c, &m, 0.1).unwrap();
        assert_rel(s2.get("T_hat"), 0.49701495012475044, 1e-12, "T_hat");
        assert_rel(s2.get("I_hat"), 3.984431158441567, 1e-12, "I_hat");
        c.reset();
        let s3 = update(&mut c, &m, 0.1).unwrap();
        // NaN slots compare unequal, so compare the meaningful fields.
        assert_eq!(
            (s3.u_d, s3.get("u_a"), s3.get("I_hat"), s3.get("T_hat")),
            (s.u_d, s.get("u_a"), s.get("I_hat"), s.get("T_hat"))
        );
    }

    fn closed(x0: f64, a: f64, b: f64, s: f64, t: f64) -> f64 {
        s / b + (x0 - s / b) * (-a * b * t).exp()
    }

    #[test]
    fn estimates_follow_closed_form_independent_of_ts() {
        // theta_dot = 0 and fixed theta, tip: u_a = 0.5*0.2 = 0.1, so
        // s_T = alpha_L*u_a = 0.3*0.1 = 0.03 and s_I = 0 are constant.
        // Rates a1*a2 = 2 and a3*a4 = 1.5 so the estimates move a lot by t_end.
        // Each step multiplies by the rounded exp(-a*b*ts), so n steps carry up
        // to ~n*eps/2 relative error: 5000 steps at ts = 1e-4 stay below 1e-12.
        let mut p = params();
        (p.a1, p.a2, p.a3, p.a4) = (1.0, 2.0, 1.5, 1.0);
        let m = meas(0.5, 0.0, 0.3, 0.3);
        let u_a = p.beta * (0.5 - 0.3);
        let t_end = 0.5;
        let want_t = closed(p.t_hat0, p.a1, p.a2, 0.3 * u_a, t_end);
        let want_i = closed(p.i_hat0, p.a3, p.a4, 0.0, t_end);
        for ts in [1e-4, 1e-2] {
            let mut c = AdaptiveController::new(&p);
            for _ in 0..(t_end / ts).round() as usize {
                update(&mut c, &m, ts).unwrap();
            }
            let e = update(&mut c, &m, ts).unwrap().estimates();
            assert_rel(e[3], want_t, 1e-12, "T_hat");
            assert_rel(e[1], want_i, 1e-12, "I_hat");
        }
    }
}
