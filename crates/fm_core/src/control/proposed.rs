//! Proposed adaptive robust quantized control, eqs. (16)-(21).

use super::{
    check_ts, outputs_named, tracking_error, Controller, ExpressionParams, Leakage, Measurement,
    Output, Signals,
};
use crate::error::FmResult;
use crate::params;
use crate::schema::Rule;

params! {
    /// Adaptive robust quantized control, eqs. (16)-(21):
    /// n = k u_a + I_hat beta theta_t + T_hat alpha_L + k1 alpha_L + k_theta theta_n
    /// + tanh(u_a / o2) r_hat, u_d = -e1_hat^2 n^2 u_a / (|e1_hat n u_a| + w),
    /// with the leakage laws (18)-(21) for e1_hat, I_hat, r_hat, T_hat
    /// (rates mu1, mu3, mu5, mu7; leakages mu2, mu4, mu6, mu8).
    /// k, k_theta, beta, k1, o2, w are the paper's (Section IV); mu1..mu8
    /// and the initial estimates are not given by the paper and are chosen
    /// here (e1_hat0 = 1 so that the command, proportional to e1_hat^2, is
    /// not identically zero; see REPRODUCTION.md).
    pub struct ProposedParams: Copy {
        /// Gain on u_a = theta_t + beta theta_n.
        pub k: f64 = 10.0, Rule::Positive;
        /// Gain on theta_n.
        pub k_theta: f64 = 90.0, Rule::Positive;
        /// Weight of theta_n in u_a [1/s].
        pub beta: f64 = 0.18, Rule::Positive;
        /// Gain on the tip deflection.
        pub k1: f64 = 0.1, Rule::NonNegative;
        /// Width of tanh(u_a / o2), > 0 so that it is defined.
        pub o2: f64 = 0.01, Rule::Positive;
        /// Offset in the denominator of eq. (17), > 0 to keep it from 0.
        pub w: f64 = 0.01, Rule::Positive;
        /// The adaptation rates and leakages mu_1..mu_8 (all > 0, below eq. (21)).
        pub mu: [f64; 8] = [1.0, 0.01, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1], Rule::Positive;
        /// Initial e1_hat(0).
        pub e1_hat0: f64 = 1.0, Rule::Finite;
        /// Initial inertia estimate I_hat(0) [kg m^2].
        pub i_hat0: f64 = 0.0, Rule::Finite;
        /// Initial r_hat(0).
        pub r_hat0: f64 = 0.0, Rule::Finite;
        /// Initial tension estimate T_hat(0) [N].
        pub t_hat0: f64 = 0.0, Rule::Finite;
    }
}

/// The estimates, in the order they are recorded.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Estimates {
    e1: f64,
    i: f64,
    r: f64,
    t: f64,
}

builds!(
    ProposedParams => ProposedController,
    /// The proposed law, eqs. (16)-(21), restated as expressions.
    fn restated(&self) -> Option<ExpressionParams> {
        let p = self;
        let mu = p.mu;
        Some(ExpressionParams::with(
            // eq. (17)
            "-e1_hat^2 * n^2 * u_a / (abs(e1_hat*n*u_a) + w)",
            &[
                ("k", p.k),
                ("k_theta", p.k_theta),
                ("beta", p.beta),
                ("k1", p.k1),
                ("o2", p.o2),
                ("w", p.w),
                ("mu1", mu[0]),
                ("mu2", mu[1]),
                ("mu3", mu[2]),
                ("mu4", mu[3]),
                ("mu5", mu[4]),
                ("mu6", mu[5]),
                ("mu7", mu[6]),
                ("mu8", mu[7]),
            ],
            &[
                ("theta_n", "theta - theta_d"),
                ("u_a", "theta_dot + beta*theta_n"),
                // eq. (16)
                (
                    "n",
                    "k*u_a + I_hat*beta*theta_dot + T_hat*tip + k1*tip + k_theta*theta_n \
                     + tanh(u_a/o2)*r_hat",
                ),
            ],
            &[
                ("e1_hat", "mu1*u_a*n - mu1*mu2*e1_hat", p.e1_hat0), // eq. (18)
                ("I_hat", "mu3*u_a*beta*theta_dot - mu3*mu4*I_hat", p.i_hat0), // eq. (19)
                ("r_hat", "mu5*u_a*tanh(u_a/o2) - mu5*mu6*r_hat", p.r_hat0), // eq. (20)
                ("T_hat", "mu7*u_a*tip - mu7*mu8*T_hat", p.t_hat0),  // eq. (21)
            ],
        ))
    }
);

#[derive(Debug, Clone)]
pub(crate) struct ProposedController {
    p: ProposedParams,
    est: Estimates,
    /// The laws (18)-(21).
    laws: [Leakage; 4],
    /// 1 / o2 and 1 / w: products instead of divisions on the law's path.
    inv_o2: f64,
    inv_w: f64,
}

impl ProposedController {
    pub(crate) fn new(p: &ProposedParams) -> Self {
        let mu = p.mu;
        Self {
            p: *p,
            est: Self::initial(p),
            laws: [0, 2, 4, 6].map(|i| Leakage::new(mu[i], mu[i + 1])),
            inv_o2: 1.0 / p.o2,
            inv_w: 1.0 / p.w,
        }
    }

    fn initial(p: &ProposedParams) -> Estimates {
        Estimates {
            e1: p.e1_hat0,
            i: p.i_hat0,
            r: p.r_hat0,
            t: p.t_hat0,
        }
    }

    /// eqs. (16)-(17) at the current estimates.
    fn law(&self, m: &Measurement) -> Law {
        let p = &self.p;
        let e = &self.est;
        let theta_n = tracking_error(m);
        let u_a = m.theta_dot + p.beta * theta_n;
        let sat = tanh(u_a * self.inv_o2);
        // eq. (16)
        let n = p.k * u_a
            + e.i * p.beta * m.theta_dot
            + e.t * m.tip
            + p.k1 * m.tip
            + p.k_theta * theta_n
            + sat * e.r;
        let (u_d, f) = designed_command(e.e1, n, u_a, p.w);
        Law {
            u_d,
            u_a,
            n,
            sat,
            f,
        }
    }

    /// du_d along `dm` (a change of the measurement with theta_d fixed) at
    /// the instant of `law`: eqs. (16)-(17) differentiated, with
    /// d tanh(x) = (1 - tanh^2 x) dx and d(x / (|x| + w)) = w dx / (|x| + w)^2.
    fn slope(&self, law: &Law, dm: &Measurement) -> f64 {
        let p = &self.p;
        let e = &self.est;
        let d_u_a = dm.theta_dot + p.beta * dm.theta;
        let d_sat = (1.0 - law.sat * law.sat) * d_u_a * self.inv_o2;
        let d_n = p.k * d_u_a
            + e.i * p.beta * dm.theta_dot
            + (e.t + p.k1) * dm.tip
            + p.k_theta * dm.theta
            + d_sat * e.r;
        let q = e.e1 * law.n;
        let d_q = e.e1 * d_n;
        let d_qu = d_q * law.u_a + q * d_u_a;
        // d f = w d_qu / (|qu| + w)^2 = (1 - |f|)^2 d_qu / w, without a
        // division on the path of the law's value.
        let f = law.f;
        let d_f = (1.0 - f.abs()).powi(2) * d_qu * self.inv_w;
        -(d_q * f + q * d_f)
    }
}

/// The law's signals at one instant.
struct Law {
    u_d: f64,
    u_a: f64,
    /// n of eq. (16).
    n: f64,
    /// tanh(u_a / o2).
    sat: f64,
    /// e1 n u_a / (|e1 n u_a| + w), so that u_d = -e1 n f.
    f: f64,
}

/// tanh(x) to 2 ulp of the platform's `f64::tanh` (`tests`), at about
/// half its latency. Below |x| = ln(3)/2 (|tanh x| < 1/2), Cody and Waite's
/// rational approximation x + x g P(g)/Q(g), g = x^2 (Software Manual for
/// the Elementary Functions, 1980); above, 1 - 2/(e^{2|x|} + 1), where the
/// cancellation costs at most a factor 2 on rounding. The law evaluates it
/// four times a step, and the platform's took a fifth of a modal sweep's
/// time.
fn tanh(x: f64) -> f64 {
    /// Where tanh is 1/2.
    const LN3_OVER_2: f64 = 0.549_306_144_334_054_8;
    const P: [f64; 3] = [
        -1.613_411_902_399_622_8e3,
        -9.922_592_967_223_608e1,
        -9.643_749_277_722_547e-1,
    ];
    const Q: [f64; 3] = [
        4.840_235_707_198_869e3,
        2.233_772_071_896_231_3e3,
        1.127_447_438_053_495e2,
    ];
    let a = x.abs();
    let t = if a < LN3_OVER_2 {
        let g = a * a;
        let p = (P[2] * g + P[1]) * g + P[0];
        let q = ((g + Q[2]) * g + Q[1]) * g + Q[0];
        a + a * (g * p / q)
    } else {
        1.0 - 2.0 / ((2.0 * a).exp() + 1.0)
    };
    t.copysign(x)
}

/// eq. (17): u_d = -(e1^2 n^2 u_a)/(|e1 n u_a| + w), evaluated as
/// -q * f with q = e1 n and f = (q u_a)/(|q u_a| + w): the same value, but
/// |f| < 1, so e1^2 n^2 u_a is never formed and cannot overflow when u_d
/// itself is finite. w > 0 keeps the denominator away from zero.
fn designed_command(e1_hat: f64, n: f64, u_a: f64, w: f64) -> (f64, f64) {
    let q = e1_hat * n;
    let qu = q * u_a;
    // If q*u_a overflowed, f -> sign(q*u_a) (inf/inf would give NaN).
    let f = if qu.is_infinite() {
        qu.signum()
    } else {
        qu / (qu.abs() + w)
    };
    (-q * f, f)
}

impl Controller for ProposedController {
    fn update(&mut self, m: &Measurement, ts: f64, out: &mut [f64]) -> FmResult<f64> {
        let ts = check_ts(ts)?;
        let p = &self.p;
        let e = self.est;
        let Law {
            u_d, u_a, n, sat, ..
        } = self.law(m);
        let alpha_l = m.tip;

        // Advance with the signals of this instant held over the period.
        let [l1, l2, l3, l4] = &mut self.laws;
        self.est = Estimates {
            e1: l1.step(e.e1, u_a * n, ts),                  // eq. (18)
            i: l2.step(e.i, u_a * p.beta * m.theta_dot, ts), // eq. (19)
            r: l3.step(e.r, u_a * sat, ts),                  // eq. (20)
            t: l4.step(e.t, u_a * alpha_l, ts),              // eq. (21)
        };
        out.copy_from_slice(&[u_a, e.e1, e.i, e.r, e.t]);
        Ok(u_d)
    }

    fn outputs(&self) -> Vec<Output> {
        outputs_named(&["u_a", "e1_hat", "I_hat", "r_hat", "T_hat"])
    }

    fn command(&self, m: &Measurement) -> Option<f64> {
        Some(self.law(m).u_d)
    }

    fn command_slope(&self, m: &Measurement, dm: &Measurement) -> Option<(f64, f64)> {
        let law = self.law(m);
        Some((law.u_d, self.slope(&law, dm)))
    }

    fn reads(&self) -> Signals {
        Signals::of(&["theta", "theta_dot", "tip"])
    }

    fn reset(&mut self) {
        self.est = Self::initial(&self.p);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::test_util::{assert_rel, meas, update};
    use super::*;

    fn params() -> ProposedParams {
        ProposedParams {
            k: 2.0,
            k_theta: 3.0,
            beta: 0.5,
            k1: 0.25,
            o2: 0.1,
            w: 0.5,
            mu: [0.5, 0.2, 0.4, 0.1, 0.3, 0.5, 0.2, 0.3],
            e1_hat0: 2.0,
            i_hat0: 4.0,
            r_hat0: 1.0,
            t_hat0: 0.5,
        }
    }

    #[test]
    fn law_matches_hand_computation() {
        let mut c = ProposedController::new(&params());
        let s = update(&mut c, &meas(0.5, 0.1, 0.2, 0.3), 0.1).unwrap();
        // theta_n = 0.5 - 0.3 = 0.2; u_a = 0.1 + 0.5*0.2 = 0.2
        assert_rel(s.get("u_a"), 0.2, 1e-12, "u_a");
        // tanh(u_a/o2) = tanh(2) = 0.9640275800758169
        // n = 2*0.2 + 4*0.5*0.1 + 0.5*0.2 + 0.25*0.2 + 3*0.2 + 0.9640275800758169*1
        //   = 0.4 + 0.2 + 0.1 + 0.05 + 0.6 + 0.9640275800758169 = 2.314027580075817
        // e1*n = 4.628055160151634; e1*n*u_a = 0.9256110320303268
        // u_d = -(4*2.314027580075817^2*0.2)/(0.9256110320303268 + 0.5)
        //     = -4.283727... /1.4256110320303268 = -3.004872168378468
        assert_rel(s.u_d, -3.004872168378468, 1e-12, "u_d");
        // Reported estimates are those used for u_d (the initial ones).
        assert_eq!(s.estimates(), [2.0, 4.0, 1.0, 0.5]);
        // After one period ts = 0.1, x = x0*E + (s/b)*(1 - E), E = exp(-a*b*ts):
        // e1: s = 0.2*2.314027580075817, E = exp(-0.5*0.2*0.1) -> 2.0031246266291007
        // I:  s = 0.2*0.5*0.1 = 0.01,     E = exp(-0.4*0.1*0.1) -> 3.984431158441567
        // r:  s = 0.2*tanh(2),            E = exp(-0.3*0.5*0.1) -> 0.9908529399376554
        // T:  s = 0.2*0.2 = 0.04,         E = exp(-0.2*0.3*0.1) -> 0.49780658681977624
        let s2 = update(&mut c, &meas(0.5, 0.1, 0.2, 0.3), 0.1).unwrap();
        let want = [
            2.0031246266291007,
            3.984431158441567,
            0.9908529399376554,
            0.49780658681977624,
        ];
        for (g, w) in s2.estimates().iter().zip(want) {
            assert_rel(*g, w, 1e-12, "estimate after one step");
        }
        c.reset();
        let s3 = update(&mut c, &meas(0.5, 0.1, 0.2, 0.3), 0.1).unwrap();
        assert_eq!(s3, s);
    }

    #[test]
    fn the_closed_form_slope_is_the_commands_derivative() {
        // Against central differences (error O(h^2), here below 1e-7 of the
        // slope), on the hand-computation's parameters and on the paper's
        // (o2 = w = 0.01: the steep boundary layer), inside and outside the
        // layer (u_a from -0.3 to 0.3) and with estimates moved away from
        // their initial values.
        let dm = Measurement {
            theta: 0.7,
            theta_dot: -1.3,
            tip: 0.4,
            ..Measurement::ZERO
        };
        for p in [params(), ProposedParams::default()] {
            let mut c = ProposedController::new(&p);
            for k in 0..60 {
                let s = k as f64 / 59.0;
                let m = meas(0.3 * s, 0.6 * s - 0.3, 0.05 * (7.0 * s).sin(), 0.1);
                let (u, d) = c.command_slope(&m, &dm).unwrap();
                assert_eq!(u, c.command(&m).unwrap());
                let h = 1e-7;
                let f = |t: f64| c.command(&m.shifted(&dm, t)).unwrap();
                let fd = (f(h) - f(-h)) / (2.0 * h);
                let scale = d.abs().max(1e-3 * u.abs()).max(1e-12);
                assert!(
                    (d - fd).abs() <= 1e-6 * scale,
                    "u_a = {}: slope {d}, central difference {fd}",
                    m.theta_dot + p.beta * (m.theta - m.theta_d)
                );
                update(&mut c, &m, 0.05).unwrap();
            }
        }
    }

    #[test]
    fn tanh_is_the_platforms_to_two_ulp() {
        let ulps = |a: f64, b: f64| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs();
        let mut worst = (0, 0.0);
        // Log-spaced from 1e-310 (subnormal) to 1e3, both signs, and a fine
        // sweep across the switch at ln(3)/2.
        let logs = (0..200_000).map(|i| 10f64.powf(-310.0 + 313.0 * i as f64 / 2e5));
        let switch = (0..20_000).map(|i| 0.5 + 0.1 * i as f64 / 2e4);
        for a in logs.chain(switch) {
            for x in [a, -a] {
                let d = ulps(tanh(x), x.tanh());
                if d > worst.0 {
                    worst = (d, x);
                }
            }
        }
        assert!(worst.0 <= 2, "{} ulp at x = {:e}", worst.0, worst.1);
        for (x, want) in [
            (0.0, 0.0),
            (-0.0, -0.0),
            (f64::INFINITY, 1.0),
            (-1e300, -1.0),
        ] {
            assert_eq!(tanh(x).to_bits(), f64::to_bits(want), "tanh({x})");
        }
        assert!(tanh(f64::NAN).is_nan());
    }

    #[test]
    fn designed_command_is_bounded_and_finite() {
        // e1^2 n^2 u_a = 1e600 and |e1 n u_a| = 1e300 would overflow, yet
        // u_d = -e1 n * (~1) = -1e200 is representable.
        let u = designed_command(1e100, 1e100, 1e100, 0.01).0;
        assert_rel(u, -1e200, 1e-12, "large");
        // q*u_a = 1e400 overflows on its own: f -> sign = 1.
        let u = designed_command(1e100, 1e100, 1e200, 0.01).0;
        assert_rel(u, -1e200, 1e-12, "overflowing q*u_a");
        let u = designed_command(1e100, 1e100, -1e200, 0.01).0;
        assert_rel(u, 1e200, 1e-12, "overflowing q*u_a, negative");
        // Ordinary values: same as the literal eq. (17).
        let (e1, n, ua, w): (f64, f64, f64, f64) = (0.7, -1.3, 0.4, 0.01);
        let literal = -(e1 * e1 * n * n * ua) / ((e1 * n * ua).abs() + w);
        assert_rel(designed_command(e1, n, ua, w).0, literal, 1e-14, "ordinary");
        assert_eq!(designed_command(0.0, 5.0, 3.0, 0.01).0, 0.0);
        assert_eq!(designed_command(1.0, 5.0, 0.0, 0.01).0, 0.0);
    }

    /// Rates mu_odd*mu_even of order 1, so the estimates move a lot over
    /// [`HORIZON`] and the closed-form checks discriminate.
    const FAST_MU: [f64; 8] = [1.0, 2.0, 1.5, 1.0, 2.0, 0.5, 1.0, 3.0];

    /// Each step multiplies by the rounded exp(-a*b*ts), so n steps carry up to
    /// ~n*eps/2 relative error: 5000 steps at ts = 1e-4 stay below 1e-12.
    const HORIZON: f64 = 0.5;

    /// x' = a*s - a*b*x from x0 with s constant.
    fn closed(x0: f64, a: f64, b: f64, s: f64, t: f64) -> f64 {
        s / b + (x0 - s / b) * (-a * b * t).exp()
    }

    /// Run `t_end/ts` updates at a constant measurement; return the estimates
    /// reached at t_end (reported by the update at t_end).
    fn estimates_at(p: ProposedParams, m: Measurement, ts: f64, t_end: f64) -> [f64; 4] {
        let mut c = ProposedController::new(&p);
        let n = (t_end / ts).round() as usize;
        for _ in 0..n {
            update(&mut c, &m, ts).unwrap();
        }
        update(&mut c, &m, ts).unwrap().estimates()
    }

    #[test]
    fn i_r_t_estimates_follow_closed_form_at_constant_measurement() {
        // theta_dot = 0 and fixed theta: u_a = beta*theta_n = 0.5*0.2 = 0.1, and
        // the driving signals of (19)-(21) are constant: s_I = u_a*beta*0 = 0,
        // s_r = 0.1*tanh(1), s_T = 0.1*0.2 = 0.02.
        let mut p = params();
        p.mu = FAST_MU;
        let m = meas(0.5, 0.0, 0.2, 0.3);
        let u_a = p.beta * (0.5 - 0.3);
        let t_end = HORIZON;
        let mu = p.mu;
        let want = [
            closed(p.i_hat0, mu[2], mu[3], 0.0, t_end),
            closed(p.r_hat0, mu[4], mu[5], u_a * (u_a / p.o2).tanh(), t_end),
            closed(p.t_hat0, mu[6], mu[7], u_a * 0.2, t_end),
        ];
        for ts in [1e-4, 1e-2] {
            let e = estimates_at(p, m, ts, t_end);
            assert_rel(e[1], want[0], 1e-12, "I_hat");
            assert_rel(e[2], want[1], 1e-12, "r_hat");
            assert_rel(e[3], want[2], 1e-12, "T_hat");
        }
    }

    #[test]
    fn e1_estimate_follows_closed_form_at_constant_measurement() {
        // alpha_L = 0 and T_hat0 = 0 keep T_hat = 0; theta_dot = 0 removes the
        // I_hat term; r_hat starts at its equilibrium s_r/mu6 so it stays put.
        // Then n = k*u_a + k_theta*theta_n + tanh(u_a/o2)*r_hat is constant
        // and eq. (18) has a constant driving signal u_a*n.
        let mut p = params();
        p.mu = FAST_MU;
        let m = meas(0.5, 0.0, 0.0, 0.3);
        let theta_n = 0.5 - 0.3;
        let u_a = p.beta * theta_n;
        let sat = (u_a / p.o2).tanh();
        p.t_hat0 = 0.0;
        p.r_hat0 = u_a * sat / p.mu[5];
        let n = p.k * u_a + p.k_theta * theta_n + sat * p.r_hat0;
        let t_end = HORIZON;
        let want = closed(p.e1_hat0, p.mu[0], p.mu[1], u_a * n, t_end);
        let a = estimates_at(p, m, 1e-4, t_end);
        let b = estimates_at(p, m, 1e-2, t_end);
        assert_rel(a[0], want, 1e-12, "e1_hat, ts = 1e-4");
        assert_rel(b[0], want, 1e-12, "e1_hat, ts = 1e-2");
        assert_rel(a[2], p.r_hat0, 1e-12, "r_hat stays at equilibrium");
    }

    #[test]
    fn never_panics_on_non_finite_measurement() {
        let mut c = ProposedController::new(&params());
        let s = update(&mut c, &meas(f64::NAN, f64::INFINITY, 0.0, 0.0), 0.01).unwrap();
        assert!(!s.u_d.is_finite());
    }
}
