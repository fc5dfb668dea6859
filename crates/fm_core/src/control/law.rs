//! A control law given as a pure command of the measurement and of the
//! law's own states, with the states' rates: [`LawController`] closes it
//! like the built-in laws and advances its states.
//!
//! The built-in laws are of this form (an algebraic command plus adaptive
//! ODEs); expression laws ([`super::expression`]) and Python laws (the glue)
//! are written in it. Because [`Law::command`] has no side effects, the
//! continuous-time loop evaluates it at trial torques and closes each step
//! implicitly, as it does the built-in laws.
//!
//! The states advance over a control period ts (a plant step when closed
//! implicitly) from the measurement at the instant, by the exponential
//! Euler rule on each state's own rate:
//!
//! ```text
//! x_i <- x_i + phi(-J_i, ts) f_i(m, x),  J_i = d f_i / d x_i,
//! phi(c, ts) = (1 - exp(-c ts)) / c  (= ts for c = 0)
//! ```
//!
//! For a rate affine in its own state, f_i = a s - c x_i with s free of x_i
//! (every adaptive law of the paper, the PID integral), this is the exact
//! zero-order-hold step the built-in laws take ([`super::leakage_step`]);
//! otherwise it is first order, and stable for any decay rate.

use super::{check_ts, output_named, phi, Controller, Measurement, Output, Profile, Signals};
use crate::error::FmResult;

/// A control law: a pure command and the rates of its states.
pub trait Law: Send {
    /// The names of the states, in the order of `x`.
    fn state_names(&self) -> Vec<String>;

    /// The states at the start of a run.
    fn initial(&self) -> Vec<f64>;

    /// The command u_d at the measurement `m` and the states `x`, without
    /// side effects.
    fn command(&self, m: &Measurement, x: &[f64]) -> FmResult<f64>;

    /// The rates dx/dt at (m, x), written to `out` (one per state).
    fn rates(&self, m: &Measurement, x: &[f64], out: &mut [f64]) -> FmResult<()>;

    /// The signals the command, the rates and u_a read (every one unless
    /// the law says otherwise; [`Controller::reads`]).
    fn reads(&self) -> Signals {
        Signals::ALL
    }

    /// d rate_i / d x_i at (m, x), written to `out`; `rates` holds the
    /// rates there. By forward differences unless the law knows them.
    fn slopes(&self, m: &Measurement, x: &[f64], rates: &[f64], out: &mut [f64]) -> FmResult<()> {
        let mut moved = x.to_vec();
        let mut r = vec![0.0; x.len()];
        for i in 0..x.len() {
            // A power of two times |x_i| keeps x_i + d exact in most cases;
            // for a rate affine in x_i the slope is then exact to the
            // rounding of the rates over d.
            let d = SLOPE_STEP * x[i].abs().max(1.0);
            moved[i] = x[i] + d;
            self.rates(m, &moved, &mut r)?;
            out[i] = (r[i] - rates[i]) / (moved[i] - x[i]);
            moved[i] = x[i];
        }
        Ok(())
    }

    /// Whether the command reads the deflection profile (then
    /// [`Law::command_with`] is called instead of [`Law::command`]).
    fn reads_profile(&self) -> bool {
        false
    }

    /// [`Law::command`] with the deflection profile at the same state.
    fn command_with(&self, m: &Measurement, x: &[f64], _profile: Profile<'_>) -> FmResult<f64> {
        self.command(m, x)
    }

    /// Whether the law has a u_a ([`Law::u_a`]), recorded as the output `u_a`.
    fn has_u_a(&self) -> bool {
        false
    }

    /// u_a of the law at (m, x); NaN when the law has none.
    fn u_a(&self, _m: &Measurement, _x: &[f64]) -> f64 {
        f64::NAN
    }
}

/// Relative step of the forward differences of [`Law::slopes`].
const SLOPE_STEP: f64 = 1.0 / (1u64 << 20) as f64;

/// A law's states and their exponential Euler step (module docs), for
/// any law that gives its rates and their slopes.
pub(crate) struct States {
    x0: Vec<f64>,
    x: Vec<f64>,
    rates: Vec<f64>,
    slopes: Vec<f64>,
    /// Per state, the last (slope, ts, phi(-slope, ts)): a rate affine in
    /// its state keeps its slope, and the exponential is paid once.
    phis: Vec<[f64; 3]>,
}

impl States {
    pub(crate) fn new(x0: Vec<f64>) -> Self {
        let n = x0.len();
        States {
            x: x0.clone(),
            x0,
            rates: vec![0.0; n],
            slopes: vec![0.0; n],
            phis: vec![[f64::NAN; 3]; n],
        }
    }

    /// The current states.
    pub(crate) fn x(&self) -> &[f64] {
        &self.x
    }

    /// Back to the states at the start.
    pub(crate) fn reset(&mut self) {
        self.x.clone_from(&self.x0);
    }

    /// Advances the states over `ts` by the rates and slopes `eval` writes
    /// at the current states (`eval(x, rates, slopes)`).
    pub(crate) fn advance(
        &mut self,
        ts: f64,
        eval: impl FnOnce(&[f64], &mut [f64], &mut [f64]) -> FmResult<()>,
    ) -> FmResult<()> {
        if self.x.is_empty() {
            return Ok(());
        }
        eval(&self.x, &mut self.rates, &mut self.slopes)?;
        let steps = self.x.iter_mut().zip(&self.rates).zip(&self.slopes);
        for (((x, r), &j), cached) in steps.zip(&mut self.phis) {
            if cached[0] != j || cached[1] != ts {
                *cached = [j, ts, phi(-j, ts)];
            }
            *x += cached[2] * r;
        }
        Ok(())
    }
}

/// A [`Law`] run as a [`Controller`]: its states, advanced by the
/// exponential Euler rule (module docs).
pub struct LawController<L: Law> {
    law: L,
    states: States,
    /// Whether u_a is recorded, before the states.
    u_a: bool,
}

impl<L: Law> LawController<L> {
    pub fn new(law: L) -> Self {
        let states = States::new(law.initial());
        let u_a = law.has_u_a();
        LawController { law, states, u_a }
    }

    /// The law.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// The current states.
    pub fn states(&self) -> &[f64] {
        self.states.x()
    }
}

impl<L: Law> LawController<L> {
    /// The update with the command `u_d` at (m, x): the outputs at the
    /// instant (u_a, then the states), then the states advanced over `ts`.
    fn advance(&mut self, m: &Measurement, u_d: f64, ts: f64, out: &mut [f64]) -> FmResult<f64> {
        let states = if self.u_a {
            out[0] = self.law.u_a(m, self.states.x());
            &mut out[1..]
        } else {
            out
        };
        states.copy_from_slice(self.states.x());
        let law = &self.law;
        self.states.advance(ts, |x, rates, slopes| {
            law.rates(m, x, rates)?;
            law.slopes(m, x, rates, slopes)
        })?;
        Ok(u_d)
    }
}

impl<L: Law> Controller for LawController<L> {
    fn update(&mut self, m: &Measurement, ts: f64, out: &mut [f64]) -> FmResult<f64> {
        let ts = check_ts(ts)?;
        let u_d = self.law.command(m, self.states.x())?;
        self.advance(m, u_d, ts, out)
    }

    fn outputs(&self) -> Vec<Output> {
        let u_a = self.u_a.then(|| output_named("u_a"));
        u_a.into_iter()
            .chain(self.law.state_names().iter().map(|n| output_named(n)))
            .collect()
    }

    fn command(&self, m: &Measurement) -> Option<f64> {
        Some(self.law.command(m, self.states.x()).unwrap_or(f64::NAN))
    }

    fn reads(&self) -> Signals {
        self.law.reads()
    }

    fn reads_profile(&self) -> bool {
        self.law.reads_profile()
    }

    fn command_with(&self, m: &Measurement, profile: Profile<'_>) -> Option<f64> {
        Some(
            self.law
                .command_with(m, self.states.x(), profile)
                .unwrap_or(f64::NAN),
        )
    }

    fn update_with(
        &mut self,
        m: &Measurement,
        profile: Profile<'_>,
        ts: f64,
        out: &mut [f64],
    ) -> FmResult<f64> {
        let ts = check_ts(ts)?;
        let u_d = self.law.command_with(m, self.states.x(), profile)?;
        self.advance(m, u_d, ts, out)
    }

    fn reset(&mut self) {
        self.states.reset();
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::test_util::{assert_rel, meas};
    use super::super::{AdaptiveParams, ControllerKind, PidParams};
    use super::*;

    /// The PID baseline and the adaptive baseline written as laws.
    struct Pid(PidParams);
    impl Law for Pid {
        fn state_names(&self) -> Vec<String> {
            vec!["integral".into()]
        }
        fn initial(&self) -> Vec<f64> {
            vec![0.0]
        }
        fn command(&self, m: &Measurement, x: &[f64]) -> FmResult<f64> {
            let p = &self.0;
            Ok(-p.kp * (m.theta - m.theta_d) - p.kd * m.theta_dot - p.ki * x[0])
        }
        fn rates(&self, m: &Measurement, _x: &[f64], out: &mut [f64]) -> FmResult<()> {
            out[0] = m.theta - m.theta_d;
            Ok(())
        }
    }

    struct Adaptive(AdaptiveParams);
    impl Law for Adaptive {
        fn state_names(&self) -> Vec<String> {
            vec!["T_hat".into(), "I_hat".into()]
        }
        fn initial(&self) -> Vec<f64> {
            vec![self.0.t_hat0, self.0.i_hat0]
        }
        fn command(&self, m: &Measurement, x: &[f64]) -> FmResult<f64> {
            let p = &self.0;
            let th = m.theta - m.theta_d;
            let ua = m.theta_dot + p.beta * th;
            Ok(-p.k * ua - (p.k1 + x[0]) * m.tip - x[1] * p.beta * m.theta_dot - p.k_theta * th)
        }
        fn rates(&self, m: &Measurement, x: &[f64], out: &mut [f64]) -> FmResult<()> {
            let p = &self.0;
            let ua = m.theta_dot + p.beta * (m.theta - m.theta_d);
            out[0] = p.a1 * m.tip * ua - p.a1 * p.a2 * x[0];
            out[1] = p.a3 * p.beta * m.theta_dot * ua - p.a3 * p.a4 * x[1];
            Ok(())
        }
    }

    /// Runs `a` and `b` through the same varying measurements.
    fn compare(mut a: Box<dyn Controller>, mut b: Box<dyn Controller>, tol: f64) {
        for k in 0..400 {
            let s = k as f64 * 0.05;
            let m = meas(s.sin(), s.cos(), 0.1 * (2.0 * s).sin(), 0.2);
            assert_rel(
                a.command(&m).unwrap(),
                b.command(&m).unwrap(),
                tol,
                "command",
            );
            let (na, nb) = (a.outputs(), b.outputs());
            let (mut x, mut y) = (vec![0.0; na.len()], vec![0.0; nb.len()]);
            let (u, v) = (
                a.update(&m, 0.01, &mut x).unwrap(),
                b.update(&m, 0.01, &mut y).unwrap(),
            );
            assert_rel(u, v, tol, "u_d");
            // Each state of the law is the built-in's output of its name.
            for (o, e) in na.iter().zip(&x) {
                let k = nb
                    .iter()
                    .position(|p| p.name == o.name)
                    .expect("the built-in records it");
                assert_rel(*e, y[k], tol, &o.name);
            }
        }
    }

    #[test]
    fn a_law_with_leakage_rates_steps_as_the_built_in_laws() {
        // Rates affine in their own state: the exponential Euler step is
        // the built-ins' exact leakage step, to rounding (1e-12 over 400
        // steps of large rates a*b = 1 and 2).
        let mut p = AdaptiveParams::default();
        (p.a1, p.a2, p.a3, p.a4) = (1.0, 2.0, 2.0, 0.5);
        p.i_hat0 = 0.3;
        compare(Box::new(LawController::new(Adaptive(p))), p.build(), 1e-12);
        let q = PidParams {
            kp: 20.0,
            ki: 3.0,
            kd: 5.0,
        };
        compare(Box::new(LawController::new(Pid(q))), q.build(), 1e-12);
    }

    #[test]
    fn reset_restores_the_initial_states_and_bad_ts_is_refused() {
        let mut c = LawController::new(Pid(PidParams::default()));
        let m = meas(1.0, 0.0, 0.0, 0.0);
        let mut out = [f64::NAN];
        c.update(&m, 0.5, &mut out).unwrap();
        assert_eq!((c.states(), out), (&[0.5][..], [0.0]));
        c.reset();
        assert_eq!(c.states(), [0.0]);
        assert!(c.update(&m, 0.0, &mut out).is_err());
        assert!(c.update(&m, f64::NAN, &mut out).is_err());
    }

    #[test]
    fn a_stiff_nonlinear_rate_decays_without_overshoot() {
        // x' = -1e6 x^3 from 1 over ts = 1: explicit Euler would jump to
        // -1e6; the exponential step with the local slope stays in (0, 1).
        struct Cubic;
        impl Law for Cubic {
            fn state_names(&self) -> Vec<String> {
                vec!["x".into()]
            }
            fn initial(&self) -> Vec<f64> {
                vec![1.0]
            }
            fn command(&self, _: &Measurement, x: &[f64]) -> FmResult<f64> {
                Ok(x[0])
            }
            fn rates(&self, _: &Measurement, x: &[f64], out: &mut [f64]) -> FmResult<()> {
                out[0] = -1e6 * x[0].powi(3);
                Ok(())
            }
        }
        let mut c = LawController::new(Cubic);
        let m = meas(0.0, 0.0, 0.0, 0.0);
        for _ in 0..5 {
            c.update(&m, 1.0, &mut [0.0]).unwrap();
            let x = c.states()[0];
            assert!(x > 0.0 && x < 1.0, "{x}");
        }
    }
}
