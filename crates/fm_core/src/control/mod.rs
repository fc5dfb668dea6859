//! Controllers and adaptive laws (docs/user_guide/model.md, section 3).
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
use crate::schema::{join, Rule};
use crate::signals::Output;
use crate::{kinds, params};

/// `$params` builds `$controller::new(&params)`.
macro_rules! builds {
    ($params:ty => $controller:ident $(, $item:item)*) => {
        impl super::ControllerKind for $params {
            fn build(&self) -> Box<dyn Controller> {
                Box::new($controller::new(self))
            }
            $($item)*
        }
    };
}

mod adaptive;
mod expression;
mod law;
mod linear;
mod measurement;
mod open_loop;
mod pid;
mod proposed;

pub use adaptive::AdaptiveParams;
pub(crate) use expression::Source;
pub use expression::{
    ExprError, ExpressionParams, Program, StateSpec, MAX_DEPTH as MAX_EXPRESSION_DEPTH,
};
pub(crate) use law::States;
pub use law::{Law, LawController};
pub use linear::LinearParams;
pub(crate) use linear::{check_period, check_state_space, StateSpace};
pub use measurement::{HeldSignals, MeasuredInfo, Measurement, Signals, MEASURED, N_MEASURED};
use open_loop::{OpenLoopController, ZeroController};
pub use pid::PidParams;
pub use proposed::ProposedParams;

/// The signals the paper's laws record, by name: a law's state or def of
/// one of these names (an expression law's, a Python law's) is recorded
/// with this unit and doc; any other state with its own name, unit "" and
/// a generic doc.
pub const KNOWN_OUTPUTS: &[(&str, &str, &str)] = &[
    (
        "u_a",
        "rad/s",
        "u_a = theta_t + beta theta_n at the last control instant",
    ),
    (
        "e1_hat",
        "",
        "Estimate e1_hat of the dead zone's inverse slope, eq. (18)",
    ),
    (
        "I_hat",
        "kg m^2",
        "Estimate I_hat of the hub inertia, eqs. (19) and ref. [32]",
    ),
    (
        "r_hat",
        "N m",
        "Estimate r_hat of the bound of the lumped disturbance, eq. (20)",
    ),
    (
        "T_hat",
        "N",
        "Estimate T_hat of the tension, eqs. (21) and ref. [32]",
    ),
];

/// The recorded output of a law's state or def named `name`
/// (the paper's names have their units).
pub fn output_named(name: &str) -> Output {
    match KNOWN_OUTPUTS.iter().find(|(n, _, _)| *n == name) {
        Some((n, unit, doc)) => Output::new(*n, *unit, *doc),
        None => Output::new(
            name,
            "",
            format!("The law's state {name} at the last control instant"),
        ),
    }
}

/// The recorded outputs named `names`, in order ([`output_named`]).
fn outputs_named(names: &[&str]) -> Vec<Output> {
    names.iter().map(|n| output_named(n)).collect()
}

/// A digital boundary controller.
pub trait Controller: Send {
    /// Compute the command u_d from the measurement using the current
    /// internal state, write the declared outputs at this instant to `out`
    /// (one value per [`Controller::outputs`], in order: of a state, the
    /// value the command was computed from), THEN advance the internal
    /// states (adaptive estimates, PID integral) over one control period
    /// `ts` with their driving signals held constant over the period
    /// (zero-order hold).
    ///
    /// Fails with [`FmError::InvalidParameter`] naming `ts` unless `ts` is
    /// finite and > 0. A non-finite measurement is not an error here (the
    /// simulator checks its state); it propagates as NaN without panicking.
    fn update(&mut self, m: &Measurement, ts: f64, out: &mut [f64]) -> FmResult<f64>;

    /// The signals it records besides the plant's ([`Output`]): its states,
    /// its u_a. Fixed when it is built; none unless it says otherwise.
    fn outputs(&self) -> Vec<Output> {
        Vec::new()
    }

    /// The command u_d that [`Controller::update`] would return for `m`, without
    /// changing any state, for a command that depends on the state. `None`
    /// when the controller cannot be evaluated without side effects (a
    /// callback) or ignores the state (no control, open loop): those are
    /// sampled every step, which is exact for the latter. The simulator uses
    /// it to close the continuous-time loop implicitly (see `sim.rs`).
    fn command(&self, _m: &Measurement) -> Option<f64> {
        None
    }

    /// [`Controller::command`] at `m` and its derivative along `dm`, the
    /// change of the measurement per unit torque: du_d/dtau, with which the
    /// implicit loop takes Newton steps. The derivative is NaN where the
    /// controller does not give it in closed form (the loop then estimates
    /// it from secant steps).
    fn command_slope(&self, m: &Measurement, _dm: &Measurement) -> Option<(f64, f64)> {
        self.command(m).map(|u| (u, f64::NAN))
    }

    /// Back to the initial estimates / zero integral.
    fn reset(&mut self);

    /// The signals of the measurement the controller reads (every one
    /// unless it says otherwise); an engine may give the others as NaN.
    fn reads(&self) -> Signals {
        Signals::ALL
    }

    /// Whether the controller reads the deflection profile; the loop then
    /// calls [`Controller::command_with`] and [`Controller::update_with`].
    fn reads_profile(&self) -> bool {
        false
    }

    /// [`Controller::command`] with the deflection profile at the same state.
    fn command_with(&self, m: &Measurement, _profile: Profile<'_>) -> Option<f64> {
        self.command(m)
    }

    /// [`Controller::update`] with the deflection profile at the same state.
    fn update_with(
        &mut self,
        m: &Measurement,
        _profile: Profile<'_>,
        ts: f64,
        out: &mut [f64],
    ) -> FmResult<f64> {
        self.update(m, ts, out)
    }
}

/// The deflection profile alpha(z_0..z_N) a controller reads on request:
/// `base + tau * unit`, nodal values (linear in the state, like the
/// measured signals, so the implicit loop shifts it by its trial torque).
#[derive(Debug, Clone, Copy)]
pub struct Profile<'a> {
    pub base: &'a [f64],
    pub unit: &'a [f64],
    pub tau: f64,
}

impl Profile<'_> {
    /// The nodal deflections, z_0 first.
    pub fn values(&self) -> impl ExactSizeIterator<Item = f64> + '_ {
        let tau = self.tau;
        self.base
            .iter()
            .zip(self.unit)
            .map(move |(b, u)| b + tau * u)
    }
}

/// What a kind is checked against before a run
/// ([`ControllerKind::check_run`]): the parts of the scenario outside the
/// controller's own table.
#[derive(Debug, Clone, Copy)]
pub struct RunContext {
    /// The run's length \[s\] (its steps times dt).
    pub t_end: f64,
    /// The control period \[s\]; `None` for the continuous-time loop.
    pub ts: Option<f64>,
    /// With sensors, the signals of [`MEASURED`] they give (every other
    /// one reads NaN); `None` without sensors.
    pub sensed: Option<&'static [&'static str]>,
}

impl RunContext {
    /// Refuses a law that reads the signal `name` (at `path` of the
    /// scenario) when the run's sensors do not give it: it would read NaN.
    /// Names outside [`MEASURED`] (`t`, `theta_d`, a law's own) pass.
    pub fn check_sensed(&self, path: &str, name: &str) -> FmResult<()> {
        let Some(sensed) = self.sensed else {
            return Ok(());
        };
        if !MEASURED.iter().any(|s| s.name == name) || sensed.contains(&name) {
            return Ok(());
        }
        Err(FmError::invalid(
            path,
            format!("(reads {name})"),
            format!(
                "reads `{name}`, which no sensor gives: with sensors a law reads {} \
                 (and t, theta_d)",
                sensed.join(", ")
            ),
        ))
    }
}

/// What every controller's params struct knows of itself: how to build the
/// controller, what it needs of the run, and how it reads as an expression
/// law. A new kind implements this and joins [`ControllerConfig`].
pub trait ControllerKind {
    /// The controller in its initial state (the params are validated).
    fn build(&self) -> Box<dyn Controller>;

    /// The checks against the rest of the scenario (the run's length, its
    /// control period, its sensors); errors name `{path}.{field}`. The
    /// built-in laws read theta, theta_dot and tip, which every sensor set
    /// gives, and need nothing of the run.
    fn check_run(&self, _run: &RunContext, _path: &str) -> FmResult<()> {
        Ok(())
    }

    /// The same law restated as an expression law, where one exists (the
    /// paper's laws): it runs as the built-in does, to the solve's tolerance.
    fn restated(&self) -> Option<ExpressionParams> {
        None
    }
}

kinds! {
    /// Which controller to run, with its gains; at `controller` in a
    /// scenario, e.g. `{kind = "pid", kp = 20.0}`.
    pub enum ControllerConfig => dyn ControllerKind {
        None(NoControlParams) = "none",
        OpenLoop(OpenLoopParams) = "open_loop",
        Pid(PidParams) = "pid",
        Adaptive(AdaptiveParams) = "adaptive",
        Proposed(ProposedParams) = "proposed",
        Linear(LinearParams) = "linear",
        Expression(ExpressionParams) = "expression",
    }
}

/// An open-loop torque: one value for all times, or a series.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Torque {
    Constant(f64),
    Samples(Vec<f64>),
}

impl<'de> Deserialize<'de> for Torque {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Torque;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or a list of numbers")
            }
            fn visit_f64<E>(self, x: f64) -> Result<Torque, E> {
                Ok(Torque::Constant(x))
            }
            fn visit_i64<E>(self, x: i64) -> Result<Torque, E> {
                Ok(Torque::Constant(x as f64))
            }
            fn visit_u64<E>(self, x: u64) -> Result<Torque, E> {
                Ok(Torque::Constant(x as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Torque, A::Error> {
                let mut v = Vec::with_capacity(a.size_hint().unwrap_or(0));
                while let Some(x) = a.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Torque::Samples(v))
            }
        }
        d.deserialize_any(V)
    }
}

impl crate::schema::Checked for Torque {
    fn check(&self, name: &str, rule: &Rule) -> FmResult<()> {
        match self {
            Torque::Constant(x) => rule.check(name, *x),
            Torque::Samples(v) => v.check(name, rule),
        }
    }
}

params! {
    /// No control: u_d = 0.
    pub struct NoControlParams {}
}

params! {
    /// Open-loop command u_d = torque(t), ignoring the measurement: a
    /// constant, or samples every `dt` held (zero-order hold) over
    /// [k dt, (k+1) dt), which must cover the run.
    pub struct OpenLoopParams {
        /// The command [N m]: one number, or one sample per `dt`.
        pub torque: Torque = Torque::Constant(0.0), Rule::Finite;
        /// Sample period of a series [s]; absent for a constant.
        pub dt: Option<f64> = None, Rule::Positive;
    }
    check(p, path) {
        if let (Torque::Samples(v), None) = (&p.torque, p.dt) {
            return Err(FmError::invalid(
                join(path, "dt"),
                "(absent)",
                format!("must be given with a series of {} torque samples", v.len()),
            ));
        }
        if matches!(&p.torque, Torque::Samples(v) if v.is_empty()) {
            return Err(FmError::invalid(join(path, "torque"), "[]", "must not be empty"));
        }
        Ok(())
    }
}

impl ControllerKind for NoControlParams {
    fn build(&self) -> Box<dyn Controller> {
        Box::new(ZeroController)
    }
}

impl ControllerKind for OpenLoopParams {
    fn build(&self) -> Box<dyn Controller> {
        Box::new(OpenLoopController::new(self.source()))
    }

    /// A series must cover the run.
    fn check_run(&self, run: &RunContext, path: &str) -> FmResult<()> {
        self.source().covers(run.t_end, &join(path, "torque"))
    }
}

impl OpenLoopParams {
    /// The profile as the controller evaluates it.
    pub fn source(&self) -> TorqueSource {
        match (&self.torque, self.dt) {
            (Torque::Constant(x), None) => TorqueSource::Constant { value: *x },
            (Torque::Constant(x), Some(dt)) => TorqueSource::Samples {
                dt,
                values: vec![*x],
            },
            (Torque::Samples(v), dt) => TorqueSource::Samples {
                dt: dt.unwrap_or(f64::NAN),
                values: v.clone(),
            },
        }
    }
}

/// An open-loop torque profile as evaluated in a run.
#[derive(Debug, Clone, PartialEq)]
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
    /// [`OpenLoopParams`] rejects).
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

    /// Check that the series defines the torque over the whole run `[0, t_end)`,
    /// i.e. `values.len()*dt >= t_end` (up to `GRID_SNAP`); a short series
    /// is reported under `name` (`"controller.torque"`).
    pub fn covers(&self, t_end: f64, name: &str) -> FmResult<()> {
        check::non_negative("t_end", t_end)?;
        if let TorqueSource::Samples { dt, values } = self {
            let needed = grid_position(t_end, *dt).ceil();
            // Exact in f64 up to 2^53 samples, far beyond any series in memory.
            let have = values.len() as f64;
            if have < needed {
                return Err(FmError::invalid(
                    name,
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
    /// Proposed control with the paper's gains ([`ProposedParams`] defaults).
    pub fn paper_proposed() -> Self {
        ControllerConfig::Proposed(ProposedParams::default())
    }

    /// PID baseline with the paper's gains ([`PidParams`] defaults).
    pub fn paper_pid() -> Self {
        ControllerConfig::Pid(PidParams::default())
    }

    /// Adaptive baseline with the paper's gains ([`AdaptiveParams`] defaults).
    pub fn paper_adaptive() -> Self {
        ControllerConfig::Adaptive(AdaptiveParams::default())
    }

    /// The kind's checks against the run ([`ControllerKind::check_run`]),
    /// its errors under `controller`.
    pub fn check_run(&self, run: &RunContext) -> FmResult<()> {
        self.as_dyn().check_run(run, "controller")
    }

    /// The law restated as an expression law ([`ControllerKind::restated`]).
    pub fn restated(&self) -> Option<ExpressionParams> {
        self.as_dyn().restated()
    }

    /// Validate, then build the controller in its initial state.
    pub fn build(&self, prefix: &str) -> FmResult<Box<dyn Controller>> {
        self.validate(prefix)?;
        Ok(self.as_dyn().build())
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

/// A controller whose command is `k` times `inner`'s (`inner` itself for
/// k = 1): a law designed in one unit (N m) driving a chain in another (V).
pub fn scaled(inner: Box<dyn Controller>, k: f64) -> Box<dyn Controller> {
    if k == 1.0 {
        inner
    } else {
        Box::new(Scaled { inner, k })
    }
}

struct Scaled {
    inner: Box<dyn Controller>,
    k: f64,
}

impl Controller for Scaled {
    fn update(&mut self, m: &Measurement, ts: f64, out: &mut [f64]) -> FmResult<f64> {
        Ok(self.k * self.inner.update(m, ts, out)?)
    }

    fn outputs(&self) -> Vec<Output> {
        self.inner.outputs()
    }

    fn command(&self, m: &Measurement) -> Option<f64> {
        self.inner.command(m).map(|u| self.k * u)
    }

    fn command_slope(&self, m: &Measurement, dm: &Measurement) -> Option<(f64, f64)> {
        let (u, s) = self.inner.command_slope(m, dm)?;
        Some((self.k * u, self.k * s))
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    fn reads(&self) -> Signals {
        self.inner.reads()
    }

    fn reads_profile(&self) -> bool {
        self.inner.reads_profile()
    }

    fn command_with(&self, m: &Measurement, profile: Profile<'_>) -> Option<f64> {
        self.inner.command_with(m, profile).map(|u| self.k * u)
    }

    fn update_with(
        &mut self,
        m: &Measurement,
        profile: Profile<'_>,
        ts: f64,
        out: &mut [f64],
    ) -> FmResult<f64> {
        Ok(self.k * self.inner.update_with(m, profile, ts, out)?)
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
    use super::{Controller, Measurement, Signals, MEASURED, N_MEASURED};

    /// The names of the signals of `s`, in [`MEASURED`]'s order.
    pub fn signal_names(s: Signals) -> Vec<&'static str> {
        (0..MEASURED.len())
            .filter(|&i| s.contains(i))
            .map(|i| MEASURED[i].name)
            .collect()
    }

    /// Runs `full` on varied measurements and `part` on the same with NaN
    /// for every signal `part` does not declare it reads, and checks that
    /// their commands and updates are the same bits.
    pub fn reads_only_what_it_declares(
        full: &mut dyn Controller,
        part: &mut dyn Controller,
        what: &str,
    ) {
        let reads = part.reads();
        for k in 0..50 {
            let mut v = [0.0; N_MEASURED];
            for (i, x) in v.iter_mut().enumerate() {
                *x = (0.1 * k as f64 + i as f64).sin();
            }
            let m = Measurement::from_values(&v);
            for (i, x) in v[2..].iter_mut().enumerate() {
                if !reads.contains(i) {
                    *x = f64::NAN;
                }
            }
            let n = Measurement::from_values(&v);
            let (a, b) = (full.command(&m), part.command(&n));
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "{what}: command");
            let width = full.outputs().len();
            assert_eq!(part.outputs(), full.outputs(), "{what}: outputs");
            let (mut x, mut y) = (vec![0.0; width], vec![0.0; width]);
            let (a, b) = (full.update(&m, 0.01, &mut x), part.update(&n, 0.01, &mut y));
            let (a, b) = (a.expect(what), b.expect(what));
            assert_eq!(a.to_bits(), b.to_bits(), "{what}: u_d");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&x), bits(&y), "{what}: outputs");
        }
    }

    /// What one update gave: the command and the declared outputs.
    #[derive(Debug, PartialEq)]
    pub struct Updated {
        pub u_d: f64,
        pub outputs: Vec<crate::signals::Output>,
        pub values: Vec<f64>,
    }

    impl Updated {
        /// The output named `name`; NaN where the controller has none.
        pub fn get(&self, name: &str) -> f64 {
            self.outputs
                .iter()
                .position(|o| o.name == name)
                .map_or(f64::NAN, |i| self.values[i])
        }

        /// The paper's estimates [e1_hat, I_hat, r_hat, T_hat], NaN where
        /// the controller has none.
        pub fn estimates(&self) -> [f64; 4] {
            ["e1_hat", "I_hat", "r_hat", "T_hat"].map(|n| self.get(n))
        }
    }

    /// [`Controller::update`] with room for its outputs.
    pub fn update(c: &mut dyn Controller, m: &Measurement, ts: f64) -> crate::FmResult<Updated> {
        let outputs = c.outputs();
        let mut values = vec![f64::NAN; outputs.len()];
        let u_d = c.update(m, ts, &mut values)?;
        Ok(Updated {
            u_d,
            outputs,
            values,
        })
    }

    /// Owned names from string literals.
    pub fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    /// A measurement at t = 0 with the given signals.
    pub fn meas(theta: f64, theta_dot: f64, tip: f64, theta_d: f64) -> Measurement {
        Measurement {
            t: 0.0,
            theta,
            theta_dot,
            tip,
            theta_d,
            ..Measurement::ZERO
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

    use super::test_util::{assert_rel, expect_invalid, update};
    use super::*;
    use crate::schema::Params;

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
        expect_invalid(src.covers(0.31, "controller.torque"), "controller.torque");
        expect_invalid(src.covers(-1.0, "controller.torque"), "t_end");
        TorqueSource::Constant { value: 1.0 }
            .covers(1e9, "controller.torque")
            .unwrap();
        let series = |dt: Option<f64>, v: Vec<f64>| OpenLoopParams {
            torque: Torque::Samples(v),
            dt,
        };
        expect_invalid(
            series(Some(0.0), vec![1.0]).validate("controller"),
            "controller.dt",
        );
        expect_invalid(
            series(None, vec![1.0]).validate("controller"),
            "controller.dt",
        );
        expect_invalid(
            series(Some(0.1), vec![1.0, f64::NAN]).validate("controller"),
            "controller.torque.2",
        );
        expect_invalid(
            series(Some(0.1), vec![]).validate("controller"),
            "controller.torque",
        );
        // A constant with a period is a one-sample series.
        let one = OpenLoopParams {
            torque: Torque::Constant(2.0),
            dt: Some(0.5),
        };
        assert_eq!(
            one.source(),
            TorqueSource::Samples {
                dt: 0.5,
                values: vec![2.0]
            }
        );
    }

    #[test]
    fn paper_configs_validate_and_build() {
        for c in [
            ControllerConfig::paper_proposed(),
            ControllerConfig::paper_pid(),
            ControllerConfig::paper_adaptive(),
            ControllerConfig::None(NoControlParams {}),
            ControllerConfig::OpenLoop(OpenLoopParams {
                torque: Torque::Constant(1.0),
                dt: None,
            }),
        ] {
            c.validate("controller").unwrap();
            let mut ctl = c.build("controller").unwrap();
            let m = Measurement {
                t: 0.0,
                theta: 0.0,
                theta_dot: 0.0,
                tip: 0.0,
                theta_d: 1.0,
                ..Measurement::ZERO
            };
            let s = update(&mut *ctl, &m, 1e-3).unwrap();
            assert!(s.u_d.is_finite());
            expect_invalid(update(&mut *ctl, &m, 0.0), "ts");
            expect_invalid(update(&mut *ctl, &m, f64::NAN), "ts");
        }
    }

    /// A controller reads no signal beyond those it declares: with every
    /// other signal NaN, its commands and updates are the same bits.
    #[test]
    fn controllers_read_only_the_signals_they_declare() {
        for c in [
            ControllerConfig::paper_proposed(),
            ControllerConfig::paper_pid(),
            ControllerConfig::paper_adaptive(),
        ] {
            let (mut full, mut part) = (c.build("c").unwrap(), c.build("c").unwrap());
            assert_ne!(part.reads(), Signals::ALL, "{c:?} declares what it reads");
            test_util::reads_only_what_it_declares(&mut *full, &mut *part, &format!("{c:?}"));
        }
        // The set of names, and a name it does not have.
        let s = Signals::of(&["tip", "theta"]);
        assert_eq!(test_util::signal_names(s), ["theta", "tip"]);
        assert!((0..MEASURED.len()).all(|i| Signals::ALL.contains(i)));
        assert!(!Signals::ALL.contains(MEASURED.len()));
        assert!(std::panic::catch_unwind(|| Signals::of(&["tip_rate"])).is_err());
    }

    #[test]
    fn validation_names_the_parameter() {
        let p = "controller";
        let pid = |kp, ki| ControllerConfig::Pid(PidParams { kp, ki, kd: 0.0 });
        expect_invalid(pid(-1.0, 0.0).validate(p), "controller.kp");
        expect_invalid(pid(1.0, f64::NAN).build(p), "controller.ki");
        let proposed = |f: &dyn Fn(&mut ProposedParams)| {
            let mut q = ProposedParams::default();
            f(&mut q);
            ControllerConfig::Proposed(q)
        };
        // mu_3 of the paper is the third element, named 1-based as Scenario.set takes it.
        expect_invalid(proposed(&|q| q.mu[2] = 0.0).validate(p), "controller.mu.3");
        expect_invalid(proposed(&|q| q.w = 0.0).build(p), "controller.w");
        expect_invalid(proposed(&|q| q.k1 = -0.1).validate(p), "controller.k1");
        expect_invalid(
            proposed(&|q| q.e1_hat0 = f64::INFINITY).validate(p),
            "controller.e1_hat0",
        );
        let adaptive = |f: &dyn Fn(&mut AdaptiveParams)| {
            let mut q = AdaptiveParams::default();
            f(&mut q);
            ControllerConfig::Adaptive(q)
        };
        expect_invalid(adaptive(&|q| q.a3 = -0.1).validate(p), "controller.a3");
        expect_invalid(adaptive(&|q| q.beta = 0.0).validate(p), "controller.beta");
        let bad = ControllerConfig::OpenLoop(OpenLoopParams {
            torque: Torque::Samples(vec![1.0]),
            dt: Some(-0.1),
        });
        expect_invalid(bad.validate(p), "controller.dt");
    }
}
