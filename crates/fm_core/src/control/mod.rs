//! Controllers and adaptive laws (model.md section 3).
//!
//! Every controller is digital: [`Controller::update`] is called once per
//! control period `ts`, computes the command from the measurement and the
//! internal state *at the instant*, then advances its internal state over the
//! period with the driving signals held (zero-order hold). The adaptive laws
//! are all of the leakage form `x' = a*s - a*b*x`, which has an exact ZOH
//! discretisation ([`leakage_step`]); integrating them exactly means the
//! estimates do not depend on `ts` for held signals, and `ts -> dt` recovers
//! the continuous-time reading of the paper.

use serde::{Deserialize, Serialize};

use crate::error::{check, FmError, FmResult, Num};

mod adaptive;
mod open_loop;
mod pid;
mod proposed;

use adaptive::{AdaptiveController, AdaptiveParams};
use open_loop::{OpenLoopController, ZeroController};
use pid::PidController;
use proposed::{ProposedController, ProposedParams};

/// What the controller measures at a control instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Time of the control instant [s].
    pub t: f64,
    /// Hub angle theta(t) [rad].
    pub theta: f64,
    /// Hub angular velocity theta_t(t) [rad/s].
    pub theta_dot: f64,
    /// Tip deflection alpha(L, t) [m].
    pub tip: f64,
    /// Desired hub angle theta_d [rad].
    pub theta_d: f64,
}

/// What a controller reports at a control instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlSignals {
    /// Designed command u_d (before the actuator chain).
    pub u_d: f64,
    /// u_a = theta_dot + beta*theta_n; NaN for controllers without beta.
    pub u_a: f64,
    /// `[e1_hat, I_hat, r_hat, T_hat]` at the instant, i.e. the values used
    /// to compute `u_d` (before they are advanced); NaN where the controller
    /// has no such estimate.
    pub estimates: [f64; 4],
}

/// A digital boundary controller.
pub trait Controller: Send {
    /// Compute the command from the measurement using the current internal
    /// state, THEN advance the internal states (adaptive estimates, PID
    /// integral) over one control period `ts` with their driving signals held
    /// constant over the period (zero-order hold).
    ///
    /// Fails with [`FmError::InvalidParameter`] naming `ts` unless `ts` is
    /// finite and > 0. A non-finite measurement is not an error here (the
    /// simulator checks its state); it propagates as NaN without panicking.
    fn update(&mut self, m: &Measurement, ts: f64) -> FmResult<ControlSignals>;

    /// The command u_d that [`Controller::update`] would return for `m`, without
    /// changing any state, for a command that depends on the state. `None`
    /// when the controller cannot be evaluated without side effects (a
    /// callback) or ignores the state (no control, open loop): those are
    /// sampled every step, which is exact for the latter. The simulator uses
    /// it to close the continuous-time loop implicitly (see `sim.rs`).
    fn command(&self, _m: &Measurement) -> Option<f64> {
        None
    }

    /// Back to the initial estimates / zero integral.
    fn reset(&mut self);
}

/// Which controller to run, with its gains. The `prefix` given to
/// [`ControllerConfig::validate`] names the fields in errors
/// (`{prefix}.kp`, `{prefix}.mu3`, `{prefix}.torque.dt`, ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControllerConfig {
    /// No control: u_d = 0.
    None,
    /// u_d = torque(t); ignores the measurement.
    OpenLoop { torque: TorqueSource },
    /// u = -kp*theta_n - kd*theta_dot - ki*Int theta_n (paper Section IV).
    Pid { kp: f64, ki: f64, kd: f64 },
    /// Adaptive baseline of ref. [32] (paper Section IV).
    Adaptive {
        k: f64,
        k1: f64,
        beta: f64,
        k_theta: f64,
        a1: f64,
        a2: f64,
        a3: f64,
        a4: f64,
        t_hat0: f64,
        i_hat0: f64,
    },
    /// Proposed adaptive robust quantized control, eqs. (16)-(21).
    /// `mu[i-1]` is the paper's mu_i.
    Proposed {
        k: f64,
        k_theta: f64,
        beta: f64,
        k1: f64,
        o2: f64,
        w: f64,
        mu: [f64; 8],
        e1_hat0: f64,
        i_hat0: f64,
        r_hat0: f64,
        t_hat0: f64,
    },
}

/// An open-loop torque profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TorqueSource {
    /// The same torque at all times.
    Constant { value: f64 },
    /// Sampled series held constant (zero-order hold) over
    /// `[i*dt, (i+1)*dt)`; must cover the run (checked by [`TorqueSource::covers`]).
    Samples { dt: f64, values: Vec<f64> },
}

/// Relative slack when mapping a time onto a sample grid: simulator times are
/// computed as `step*h`, so a time meant to sit exactly on a boundary `i*dt`
/// can land one ulp below it, and plain `floor` would pick sample `i-1`.
const GRID_SNAP: f64 = 1e-9;

/// `t/dt` snapped to the nearest integer when within [`GRID_SNAP`] of it.
fn grid_position(t: f64, dt: f64) -> f64 {
    let q = t / dt;
    let r = q.round();
    if (q - r).abs() <= GRID_SNAP * r.abs().max(1.0) {
        r
    } else {
        q
    }
}

impl TorqueSource {
    /// Torque at time `t`. For `Samples`, `values[i]` holds on
    /// `[i*dt, (i+1)*dt)`; times before 0 use the first sample and times past
    /// the end hold the last one (so a query at exactly the covered `t_end` is
    /// still defined). NaN for a NaN `t` or an empty series (which
    /// [`TorqueSource::validate`] rejects).
    pub fn value_at(&self, t: f64) -> f64 {
        match self {
            TorqueSource::Constant { value } => *value,
            TorqueSource::Samples { dt, values } => {
                if t.is_nan() {
                    return f64::NAN;
                }
                let pos = grid_position(t, *dt).floor();
                // `as usize` saturates (negative -> 0, huge -> usize::MAX), so
                // out-of-range times clamp instead of panicking.
                let i = if pos > 0.0 { pos as usize } else { 0 };
                values
                    .get(i)
                    .or_else(|| values.last())
                    .copied()
                    .unwrap_or(f64::NAN)
            }
        }
    }

    /// Check the source itself. `prefix` is the path of this source, e.g.
    /// `"controller.torque"`, so errors name `controller.torque.dt`.
    pub fn validate(&self, prefix: &str) -> FmResult<()> {
        match self {
            TorqueSource::Constant { value } => {
                check::finite(&format!("{prefix}.value"), *value)?;
            }
            TorqueSource::Samples { dt, values } => {
                check::positive(&format!("{prefix}.dt"), *dt)?;
                let name = format!("{prefix}.values");
                if values.is_empty() {
                    return Err(FmError::invalid(name, "[]", "must not be empty"));
                }
                check::all_finite(&name, values)?;
            }
        }
        Ok(())
    }

    /// Check that the series defines the torque over the whole run `[0, t_end)`,
    /// i.e. `values.len()*dt >= t_end` (up to [`GRID_SNAP`]). `prefix` is the
    /// path of this source, e.g. `"controller.torque"`; a short series is
    /// reported as `{prefix}.values`. Also validates the source.
    pub fn covers(&self, t_end: f64, prefix: &str) -> FmResult<()> {
        check::non_negative("t_end", t_end)?;
        self.validate(prefix)?;
        if let TorqueSource::Samples { dt, values } = self {
            let needed = grid_position(t_end, *dt).ceil();
            // Exact in f64 up to 2^53 samples, far beyond any series in memory.
            let have = values.len() as f64;
            if have < needed {
                return Err(FmError::invalid(
                    format!("{prefix}.values"),
                    format!("{} samples", values.len()),
                    format!(
                        "cover only {:.6e} s at dt = {dt:e} s, but the run lasts \
                         t_end = {t_end:.6e} s; need at least {} samples",
                        have * dt,
                        Num(needed)
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl ControllerConfig {
    /// Proposed control with the paper's gains (Section IV): k = 10,
    /// k_theta = 90, beta = 0.18, k1 = 0.1, o2 = 0.01, w = 0.01.
    ///
    /// The adaptation gains mu1..mu8 and the initial estimates are not given
    /// by the paper; chosen here: mu = [1.0, 0.01, 0.1, 0.1, 0.1, 0.1, 0.1,
    /// 0.1], e1_hat0 = 1.0 (so the command is not identically zero at start,
    /// since u_d is proportional to e1_hat^2, eq. (17)), I_hat0 = r_hat0 =
    /// T_hat0 = 0.
    pub fn paper_proposed() -> Self {
        ControllerConfig::Proposed {
            k: 10.0,
            k_theta: 90.0,
            beta: 0.18,
            k1: 0.1,
            o2: 0.01,
            w: 0.01,
            mu: [1.0, 0.01, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1],
            e1_hat0: 1.0,
            i_hat0: 0.0,
            r_hat0: 0.0,
            t_hat0: 0.0,
        }
    }

    /// PID baseline with the paper's gains (Section IV): kp = 20, ki = 0.01, kd = 5.
    pub fn paper_pid() -> Self {
        ControllerConfig::Pid {
            kp: 20.0,
            ki: 0.01,
            kd: 5.0,
        }
    }

    /// Adaptive baseline (ref. [32]) with the paper's gains (Section IV):
    /// k = 1.8, k1 = 0.01, beta = 0.02, k_theta = 4.7.
    ///
    /// The adaptation gains a1..a4 and the initial estimates are not given by
    /// the paper; chosen here: a1 = a2 = a3 = a4 = 0.1, T_hat0 = I_hat0 = 0.
    pub fn paper_adaptive() -> Self {
        ControllerConfig::Adaptive {
            k: 1.8,
            k1: 0.01,
            beta: 0.02,
            k_theta: 4.7,
            a1: 0.1,
            a2: 0.1,
            a3: 0.1,
            a4: 0.1,
            t_hat0: 0.0,
            i_hat0: 0.0,
        }
    }

    /// Check every field; errors name `{prefix}.{field}` (`{prefix}.mu3` for
    /// the paper's mu_3, `{prefix}.torque.dt` for an open-loop series).
    pub fn validate(&self, prefix: &str) -> FmResult<()> {
        let name = |field: &str| format!("{prefix}.{field}");
        match self {
            ControllerConfig::None => {}
            ControllerConfig::OpenLoop { torque } => torque.validate(&name("torque"))?,
            ControllerConfig::Pid { kp, ki, kd } => {
                check::non_negative(&name("kp"), *kp)?;
                check::non_negative(&name("ki"), *ki)?;
                check::non_negative(&name("kd"), *kd)?;
            }
            ControllerConfig::Adaptive {
                k,
                k1,
                beta,
                k_theta,
                a1,
                a2,
                a3,
                a4,
                t_hat0,
                i_hat0,
            } => {
                check::positive(&name("k"), *k)?;
                check::non_negative(&name("k1"), *k1)?;
                check::positive(&name("beta"), *beta)?;
                check::positive(&name("k_theta"), *k_theta)?;
                check::positive(&name("a1"), *a1)?;
                check::positive(&name("a2"), *a2)?;
                check::positive(&name("a3"), *a3)?;
                check::positive(&name("a4"), *a4)?;
                check::finite(&name("t_hat0"), *t_hat0)?;
                check::finite(&name("i_hat0"), *i_hat0)?;
            }
            ControllerConfig::Proposed {
                k,
                k_theta,
                beta,
                k1,
                o2,
                w,
                mu,
                e1_hat0,
                i_hat0,
                r_hat0,
                t_hat0,
            } => {
                check::positive(&name("k"), *k)?;
                check::positive(&name("k_theta"), *k_theta)?;
                check::positive(&name("beta"), *beta)?;
                check::non_negative(&name("k1"), *k1)?;
                // o2 > 0 keeps tanh(u_a/o2) defined; w > 0 keeps the
                // denominator of eq. (17) away from zero.
                check::positive(&name("o2"), *o2)?;
                check::positive(&name("w"), *w)?;
                // "mu_i > 0, i = 1, 2, ..., 8" (below eq. (21)); 1-based names.
                for (i, m) in mu.iter().enumerate() {
                    check::positive(&name(&format!("mu{}", i + 1)), *m)?;
                }
                check::finite(&name("e1_hat0"), *e1_hat0)?;
                check::finite(&name("i_hat0"), *i_hat0)?;
                check::finite(&name("r_hat0"), *r_hat0)?;
                check::finite(&name("t_hat0"), *t_hat0)?;
            }
        }
        Ok(())
    }

    /// Validate, then build the controller in its initial state.
    pub fn build(&self, prefix: &str) -> FmResult<Box<dyn Controller>> {
        self.validate(prefix)?;
        Ok(match self {
            ControllerConfig::None => Box::new(ZeroController),
            ControllerConfig::OpenLoop { torque } => {
                Box::new(OpenLoopController::new(torque.clone()))
            }
            ControllerConfig::Pid { kp, ki, kd } => Box::new(PidController::new(*kp, *ki, *kd)),
            ControllerConfig::Adaptive {
                k,
                k1,
                beta,
                k_theta,
                a1,
                a2,
                a3,
                a4,
                t_hat0,
                i_hat0,
            } => Box::new(AdaptiveController::new(AdaptiveParams {
                k: *k,
                k1: *k1,
                beta: *beta,
                k_theta: *k_theta,
                a: [*a1, *a2, *a3, *a4],
                t_hat0: *t_hat0,
                i_hat0: *i_hat0,
            })),
            ControllerConfig::Proposed {
                k,
                k_theta,
                beta,
                k1,
                o2,
                w,
                mu,
                e1_hat0,
                i_hat0,
                r_hat0,
                t_hat0,
            } => Box::new(ProposedController::new(ProposedParams {
                k: *k,
                k_theta: *k_theta,
                beta: *beta,
                k1: *k1,
                o2: *o2,
                w: *w,
                mu: *mu,
                e1_hat0: *e1_hat0,
                i_hat0: *i_hat0,
                r_hat0: *r_hat0,
                t_hat0: *t_hat0,
            })),
        })
    }
}

/// Below this |c*ts| the series of phi is used: `c*ts` may underflow to 0 for
/// a subnormal `c`, and then `-exp_m1(-c*ts)/c` would return 0 instead of ts.
const PHI_SERIES_BELOW: f64 = 1e-8;

/// phi(c, ts) = (1 - exp(-c*ts))/c, = ts when c = 0.
fn phi(c: f64, ts: f64) -> f64 {
    let ct = c * ts;
    if ct.abs() < PHI_SERIES_BELOW {
        // ts*(1 - ct/2 + ct^2/6); truncation error ~ ct^3/24 < 1e-24 relative.
        ts * (1.0 - ct * (0.5 - ct / 6.0))
    } else {
        // exp_m1 avoids the cancellation in 1 - exp(-ct) for small ct.
        -(-ct).exp_m1() / c
    }
}

/// Exact zero-order-hold step of the leakage law `x' = a*s - a*b*x` over `ts`
/// with `s` held:
/// `x(ts) = x*exp(-a*b*ts) + a*s*phi(a*b, ts)`,
/// `phi(c, ts) = (1 - exp(-c*ts))/c` (= ts when c = 0), computed with
/// `exp_m1` so it is accurate for small `c*ts`. Never panics; non-finite
/// inputs give non-finite output.
pub fn leakage_step(x: f64, a: f64, b: f64, s: f64, ts: f64) -> f64 {
    Leakage::new(a, b).step(x, s, ts)
}

/// The exact ZOH step of a leakage law (see [`leakage_step`]) with its
/// decay and gain kept for the last period: a controller updated at a fixed
/// period pays the exponentials once, not at every update.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Leakage {
    a: f64,
    b: f64,
    ts: f64,
    decay: f64,
    gain: f64,
}

impl Leakage {
    pub(crate) fn new(a: f64, b: f64) -> Self {
        Leakage {
            a,
            b,
            ts: f64::NAN,
            decay: f64::NAN,
            gain: f64::NAN,
        }
    }

    /// x advanced over `ts` with `s` held.
    pub(crate) fn step(&mut self, x: f64, s: f64, ts: f64) -> f64 {
        if ts != self.ts {
            let c = self.a * self.b;
            self.ts = ts;
            self.decay = (-c * ts).exp();
            self.gain = self.a * phi(c, ts);
        }
        x * self.decay + self.gain * s
    }
}

/// theta_n = theta - theta_d (the tracking error of eq. (16)).
fn tracking_error(m: &Measurement) -> f64 {
    m.theta - m.theta_d
}

/// The control period must be a positive finite number of seconds.
fn check_ts(ts: f64) -> FmResult<f64> {
    check::positive("ts", ts)
}

#[cfg(test)]
pub(crate) mod test_util {
    use super::Measurement;

    /// A measurement at t = 0 with the given signals.
    pub fn meas(theta: f64, theta_dot: f64, tip: f64, theta_d: f64) -> Measurement {
        Measurement {
            t: 0.0,
            theta,
            theta_dot,
            tip,
            theta_d,
        }
    }

    /// |a - b| <= tol * max(|a|, |b|, tiny), so exact zeros compare equal.
    pub fn assert_rel(a: f64, b: f64, tol: f64, what: &str) {
        let scale = a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        assert!(
            (a - b).abs() <= tol * scale,
            "{what}: {a:e} vs {b:e} (rel err {:e})",
            (a - b).abs() / scale
        );
    }

    pub fn expect_invalid<T>(r: crate::FmResult<T>, name: &str) {
        match r {
            Err(crate::FmError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
            Err(e) => panic!("expected InvalidParameter({name}), got {e}"),
            Ok(_) => panic!("expected InvalidParameter({name}), got Ok"),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::test_util::{assert_rel, expect_invalid};
    use super::*;

    /// Closed form of x' = a*s - a*b*x with s constant.
    fn closed(x0: f64, a: f64, b: f64, s: f64, t: f64) -> f64 {
        s / b + (x0 - s / b) * (-a * b * t).exp()
    }

    #[test]
    fn leakage_step_matches_closed_form_one_step_and_chained() {
        let (x0, a, b, s) = (0.3, 2.0, 0.5, 1.5); // equilibrium s/b = 3
        for &t in &[1e-3, 0.1, 1.0, 5.0] {
            let one = leakage_step(x0, a, b, s, t);
            assert_rel(one, closed(x0, a, b, s, t), 1e-12, "one step");
            let n = 1000;
            let h = t / n as f64;
            let mut x = x0;
            for _ in 0..n {
                x = leakage_step(x, a, b, s, h);
            }
            assert_rel(x, closed(x0, a, b, s, t), 1e-12, "chained");
        }
    }

    #[test]
    fn leakage_step_pure_integrator_and_tiny_rate() {
        // b = 0: x' = a*s, so x(ts) = x + a*s*ts = 1 + 2*3*0.5 = 4.
        assert_rel(leakage_step(1.0, 2.0, 0.0, 3.0, 0.5), 4.0, 1e-15, "b = 0");
        // a*b*ts = 1e-14 (series branch of phi): vs x*e^-ct + a*s*ts*(1 - ct/2).
        let (x, a, b, s, ts) = (1.0, 1e-7, 1e-7, 2.0, 1.0);
        let ct = a * b * ts;
        let expect = x * (1.0 - ct + ct * ct / 2.0) + a * s * ts * (1.0 - ct / 2.0);
        assert_rel(leakage_step(x, a, b, s, ts), expect, 1e-15, "tiny a*b");
        // a*b subnormal: c*ts underflows to 0, phi must still be ts.
        let got = leakage_step(0.0, 1.0, 1e-320, 1.0, 1e-5);
        assert_rel(got, 1e-5, 1e-15, "subnormal a*b");
    }

    #[test]
    fn phi_is_accurate_on_both_sides_of_the_series_switch() {
        // Reference: ts*(1 - ct/2 + ct^2/6 - ct^3/24), exact to ~ct^4 relative.
        let series = |c: f64, ts: f64| {
            let ct = c * ts;
            ts * (1.0 - ct / 2.0 + ct * ct / 6.0 - ct * ct * ct / 24.0)
        };
        for &ct in &[1e-12, 0.99e-8, 1.01e-8, 1e-6, 1e-4] {
            let ts = 0.01;
            let c = ct / ts;
            assert_rel(phi(c, ts), series(c, ts), 1e-15, "phi");
        }
        assert_eq!(phi(0.0, 0.25), 0.25);
        // Large c*ts: phi -> 1/c.
        assert_rel(phi(1e3, 1.0), 1e-3, 1e-15, "phi large");
    }

    #[test]
    fn leakage_step_never_panics_on_bad_input() {
        for &v in &[f64::NAN, f64::INFINITY, -f64::INFINITY, -1e308, 0.0] {
            let _ = leakage_step(v, v, v, v, v);
            let _ = leakage_step(1.0, v, 1.0, 1.0, 1.0);
        }
    }

    #[test]
    fn torque_value_at_zoh_boundaries() {
        let src = TorqueSource::Samples {
            dt: 0.1,
            values: vec![1.0, 2.0, 3.0, 4.0],
        };
        assert_eq!(src.value_at(0.0), 1.0);
        assert_eq!(src.value_at(0.0999), 1.0);
        assert_eq!(src.value_at(0.1), 2.0);
        // 0.3/0.1 = 2.9999999999999996 in f64: still the boundary of sample 3.
        assert_eq!(src.value_at(0.3), 4.0);
        assert_eq!(src.value_at(3.0 * 0.1), 4.0);
        assert_eq!(src.value_at(0.25), 3.0);
        // Outside the series: clamp to the ends, never panic.
        assert_eq!(src.value_at(-1.0), 1.0);
        assert_eq!(src.value_at(0.4), 4.0);
        assert_eq!(src.value_at(1e300), 4.0);
        assert_eq!(src.value_at(f64::INFINITY), 4.0);
        assert!(src.value_at(f64::NAN).is_nan());
        let empty = TorqueSource::Samples {
            dt: 0.1,
            values: vec![],
        };
        assert!(empty.value_at(0.0).is_nan());
        assert_eq!(TorqueSource::Constant { value: 2.5 }.value_at(7.0), 2.5);
    }

    #[test]
    fn torque_covers_and_validate() {
        let src = TorqueSource::Samples {
            dt: 0.1,
            values: vec![1.0, 2.0, 3.0],
        };
        src.covers(0.3, "controller.torque").unwrap();
        src.covers(0.25, "controller.torque").unwrap();
        src.covers(0.0, "controller.torque").unwrap();
        expect_invalid(
            src.covers(0.31, "controller.torque"),
            "controller.torque.values",
        );
        expect_invalid(src.covers(-1.0, "controller.torque"), "t_end");
        TorqueSource::Constant { value: 1.0 }
            .covers(1e9, "controller.torque")
            .unwrap();
        let bad_dt = TorqueSource::Samples {
            dt: 0.0,
            values: vec![1.0],
        };
        expect_invalid(
            bad_dt.covers(0.0, "controller.torque"),
            "controller.torque.dt",
        );
        let nan = TorqueSource::Samples {
            dt: 0.1,
            values: vec![1.0, f64::NAN],
        };
        expect_invalid(
            nan.validate("controller.torque"),
            "controller.torque.values[1]",
        );
        let empty = TorqueSource::Samples {
            dt: 0.1,
            values: vec![],
        };
        expect_invalid(
            empty.validate("controller.torque"),
            "controller.torque.values",
        );
    }

    #[test]
    fn paper_configs_validate_and_build() {
        for c in [
            ControllerConfig::paper_proposed(),
            ControllerConfig::paper_pid(),
            ControllerConfig::paper_adaptive(),
            ControllerConfig::None,
            ControllerConfig::OpenLoop {
                torque: TorqueSource::Constant { value: 1.0 },
            },
        ] {
            c.validate("controller").unwrap();
            let mut ctl = c.build("controller").unwrap();
            let m = Measurement {
                t: 0.0,
                theta: 0.0,
                theta_dot: 0.0,
                tip: 0.0,
                theta_d: 1.0,
            };
            let s = ctl.update(&m, 1e-3).unwrap();
            assert!(s.u_d.is_finite());
            expect_invalid(ctl.update(&m, 0.0), "ts");
            expect_invalid(ctl.update(&m, f64::NAN), "ts");
        }
    }

    #[test]
    fn validation_names_the_parameter() {
        let p = "controller";
        expect_invalid(
            ControllerConfig::Pid {
                kp: -1.0,
                ki: 0.0,
                kd: 0.0,
            }
            .validate(p),
            "controller.kp",
        );
        expect_invalid(
            ControllerConfig::Pid {
                kp: 1.0,
                ki: f64::NAN,
                kd: 0.0,
            }
            .build(p),
            "controller.ki",
        );
        let ControllerConfig::Proposed {
            k,
            k_theta,
            beta,
            k1,
            o2,
            w,
            mu,
            e1_hat0,
            i_hat0,
            r_hat0,
            t_hat0,
        } = ControllerConfig::paper_proposed()
        else {
            panic!("paper_proposed is Proposed");
        };
        let mut bad_mu = mu;
        bad_mu[2] = 0.0;
        let bad = ControllerConfig::Proposed {
            k,
            k_theta,
            beta,
            k1,
            o2,
            w,
            mu: bad_mu,
            e1_hat0,
            i_hat0,
            r_hat0,
            t_hat0,
        };
        expect_invalid(bad.validate(p), "controller.mu3");
        let bad = ControllerConfig::Proposed {
            k,
            k_theta,
            beta,
            k1,
            o2,
            w: 0.0,
            mu,
            e1_hat0,
            i_hat0,
            r_hat0,
            t_hat0,
        };
        expect_invalid(bad.build(p), "controller.w");
        let bad = ControllerConfig::Proposed {
            k,
            k_theta,
            beta,
            k1: -0.1,
            o2,
            w,
            mu,
            e1_hat0,
            i_hat0,
            r_hat0,
            t_hat0,
        };
        expect_invalid(bad.validate(p), "controller.k1");
        let bad = ControllerConfig::Proposed {
            k,
            k_theta,
            beta,
            k1,
            o2,
            w,
            mu,
            e1_hat0: f64::INFINITY,
            i_hat0,
            r_hat0,
            t_hat0,
        };
        expect_invalid(bad.validate(p), "controller.e1_hat0");
        let bad = ControllerConfig::Adaptive {
            k: 1.8,
            k1: 0.01,
            beta: 0.02,
            k_theta: 4.7,
            a1: 0.1,
            a2: 0.1,
            a3: -0.1,
            a4: 0.1,
            t_hat0: 0.0,
            i_hat0: 0.0,
        };
        expect_invalid(bad.validate(p), "controller.a3");
        let bad = ControllerConfig::Adaptive {
            k: 1.8,
            k1: 0.01,
            beta: 0.0,
            k_theta: 4.7,
            a1: 0.1,
            a2: 0.1,
            a3: 0.1,
            a4: 0.1,
            t_hat0: 0.0,
            i_hat0: 0.0,
        };
        expect_invalid(bad.validate(p), "controller.beta");
        let bad = ControllerConfig::OpenLoop {
            torque: TorqueSource::Samples {
                dt: -0.1,
                values: vec![1.0],
            },
        };
        expect_invalid(bad.validate(p), "controller.torque.dt");
    }
}
