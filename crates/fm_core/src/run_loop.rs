//! The one run loop: every run, whatever its plant step and whatever it
//! records, goes through [`Loop::run`].
//!
//! The loop owns the order of a run (see [`crate::sim`]'s module docs): the
//! control updates (sampled, every step, or closed implicitly through
//! [`coupling::Loop`]), the actuator chain, the sensors, the divergence
//! guards, the warm start of the implicit solve and the polls of the cancel
//! hook. What differs between runs is behind two traits:
//! - [`PlantStep`]: the plant in some coordinates (the dense schemes of
//!   [`crate::integrate`] on the grid's unknowns, or the modal engine's
//!   eigenbasis), stepped over a held torque and measured;
//! - [`Recorder`]: what a recorded instant keeps (the full
//!   [`crate::SimOutput`], or the sweep's t, theta and tip).
//!
//! A new plant step is one implementation of [`PlantStep`]; it then runs
//! every loop mode, controller and chain the single run does.

use crate::actuator::{ActuatorChain, ActuatorOutput, StepRate};
use crate::control::{Controller, HeldSignals, Measurement, Profile, Signals, MEASURED};
use crate::coupling;
use crate::error::{FmError, FmResult, Num};
use crate::sensors::SensorSet;

/// Divergence guard: |alpha(L)| beyond this many link lengths is not a
/// deflection any Euler-Bernoulli model describes.
pub const DIVERGENCE_TIP_LENGTHS: f64 = 1e4;

/// Most plant steps between polls of the cancel hook.
pub const POLL_STEPS: usize = 512;

/// Unknowns times plant steps between polls of the cancel hook at the start
/// of a run: [`POLL_STEPS`] on plants of up to 32 unknowns (the paper's 16
/// Hermite elements), every step from 16384 unknowns on.
pub const POLL_WORK: usize = 1 << 14;

/// Wall time aimed at between polls of the cancel hook; the step budget
/// between polls adapts to it, whatever the cost of a step.
pub const POLL_INTERVAL: std::time::Duration = std::time::Duration::from_millis(10);

/// The plant of a run in some coordinates: its state, stepped over a held
/// torque and measured. The plant is linear in the torque, so a step with
/// torque tau is the step with torque 0 plus tau times [`PlantStep::unit`].
pub(crate) trait PlantStep {
    type State;

    /// The measurement of the change of a step's end state per unit torque
    /// held over it (t, theta_d and the held signals 0).
    fn unit(&self) -> Measurement;

    /// The measurement of `s` at time `t`, with `held` the values held over
    /// the step before.
    fn measure(&self, s: &Self::State, t: f64, theta_d: f64, held: HeldSignals) -> Measurement;

    /// The measurement of the run's first state (at t = 0): by default
    /// [`PlantStep::measure`].
    fn measure_start(&self, s: &Self::State, theta_d: f64, held: HeldSignals) -> Measurement {
        self.measure(s, 0.0, theta_d, held)
    }

    /// Advances `s` over plant step `step` with the torque `tau` held.
    fn step_held(&mut self, s: &mut Self::State, step: usize, tau: f64);

    /// Advances `s` over plant step `step` with torque 0.
    fn free_step(&mut self, s: &mut Self::State, step: usize) {
        self.step_held(s, step, 0.0);
    }

    /// Turns the end of a step taken with torque 0 into the end of the same
    /// step taken with torque `tau`.
    fn add_torque(&mut self, s: &mut Self::State, tau: f64);

    /// The measurement at time `t` of `s` after [`PlantStep::add_torque`]
    /// with `tau`, where `base` measured it before: by default measured
    /// again; a plant may shift `base` by the unit response instead (the
    /// same numbers to rounding).
    fn after_torque(
        &self,
        s: &Self::State,
        base: &Measurement,
        tau: f64,
        t: f64,
        theta_d: f64,
        held: HeldSignals,
    ) -> Measurement {
        let _ = (base, tau);
        self.measure(s, t, theta_d, held)
    }

    /// The damping b the plant step has taken in from the drive's affine
    /// part ([`ActuatorChain::affine_damping`]): its input u is then the
    /// drive's effort, the torque on the hub being u - b theta_dot. 0: its
    /// input is the torque.
    fn folded_damping(&self) -> f64 {
        0.0
    }

    /// The plant steps of a hold the plant steps over in one
    /// ([`PlantStep::hold`]), if it does.
    fn hold_steps(&self) -> Option<usize> {
        None
    }

    /// A bound on how far the hub rate moves from its value at `s` within
    /// a hold with an input of magnitude `u_abs` held.
    fn hold_reach(&self, s: &Self::State, u_abs: f64) -> f64 {
        let _ = (s, u_abs);
        f64::INFINITY
    }

    /// Advances `s` over a hold of [`PlantStep::hold_steps`] plant steps
    /// with the input `u` held; false (and `s` unchanged) if it does not.
    fn hold(&mut self, s: &mut Self::State, u: f64) -> bool {
        let _ = (s, u);
        false
    }

    /// theta, theta_dot and alpha(L) of `s`, for the divergence guard.
    fn guard(&self, s: &Self::State) -> [f64; 3];

    /// Appends the nodal deflection profile of `s`, for a law that reads
    /// it; a plant step without nodal deflections refuses.
    fn push_profile(&self, s: &Self::State, out: &mut Vec<f64>) -> FmResult<()>;

    /// Appends the profile of the unit response ([`PlantStep::unit`]); a
    /// plant step without nodal deflections refuses.
    fn push_unit_profile(&self, out: &mut Vec<f64>) -> FmResult<()>;

    /// The size of a step's work, for the first budget between polls.
    fn unknowns(&self) -> usize;
}

/// What a run keeps of its instants.
pub(crate) trait Recorder<P: PlantStep> {
    /// Whether it sees every plant step ([`Recorder::before_step`],
    /// [`Recorder::after_step`]); if not, the loop may step over a whole
    /// hold in one ([`PlantStep::hold`]).
    const PER_STEP: bool;

    /// Records the instant of plant step `step` (time `t`, state `s`; `m`
    /// its measurement where the loop has one).
    fn record(
        &mut self,
        plant: &P,
        s: &P::State,
        step: usize,
        t: f64,
        m: Option<&Measurement>,
        cmd: &Command,
    ) -> FmResult<()>;

    /// Before each plant step, from its start state.
    #[inline(always)]
    fn before_step(&mut self, plant: &P, s: &P::State) {
        let _ = (plant, s);
    }

    /// After each plant step that passed the divergence guard, with the
    /// step's output in `cmd.act`.
    #[inline(always)]
    fn after_step(&mut self, plant: &P, s: &P::State, cmd: &Command) {
        let _ = (plant, s, cmd);
    }
}

/// The controller's side of the loop: its last command, the chain's
/// output it gave (the torque of the next step when held), the declared
/// outputs at the last control instant (the controller's, then the
/// sensors'), the counts of updates and quantizer switches.
pub(crate) struct Command {
    pub u_d: f64,
    pub act: ActuatorOutput,
    last_v: f64,
    /// The controller's outputs, then the sensors'; NaN before the first
    /// update.
    pub outputs: Vec<f64>,
    /// Where the sensors' outputs start.
    split: usize,
    pub n_updates: usize,
    pub n_switches: usize,
}

impl Command {
    /// Before the first update: the chain's output for a zero command, with
    /// room for `controller` and then `sensors` declared outputs.
    pub fn new(chain: &mut ActuatorChain, controller: usize, sensors: usize) -> Self {
        Command {
            u_d: 0.0,
            act: chain.apply(0.0),
            last_v: f64::NAN,
            outputs: vec![f64::NAN; controller + sensors],
            split: controller,
            n_updates: 0,
            n_switches: 0,
        }
    }

    /// The controller's outputs and the sensors', to be written.
    fn outputs_mut(&mut self) -> (&mut [f64], &mut [f64]) {
        self.outputs.split_at_mut(self.split)
    }

    /// Counts one control update whose quantizer output is `v`.
    fn count_update(&mut self, v: f64) {
        if v != self.last_v {
            self.n_switches += 1;
            self.last_v = v;
        }
        self.n_updates += 1;
    }
}

/// When the run loop polls its cancel hook: every `every` steps, a budget
/// that starts from the plant's size ([`POLL_WORK`]) and is rescaled at each
/// poll from the wall time the last budget took, so that polls come about
/// every [`POLL_INTERVAL`] (at most every [`POLL_STEPS`] steps, at least
/// every step). The clock is read only at the polls.
pub(crate) struct Poll {
    pub every: usize,
    next: usize,
    last: std::time::Instant,
}

impl Poll {
    pub fn new(unknowns: usize) -> Self {
        let every = (POLL_WORK / unknowns.max(1)).clamp(1, POLL_STEPS);
        Poll {
            every,
            next: every,
            last: std::time::Instant::now(),
        }
    }

    /// Whether `step` is a poll point; if so, the next budget is set.
    #[inline]
    fn due(&mut self, step: usize) -> bool {
        if step < self.next {
            return false;
        }
        let now = std::time::Instant::now();
        self.rescale(now.duration_since(self.last).as_secs_f64());
        self.last = now;
        self.next = step + self.every;
        true
    }

    /// The next budget, from the `took` seconds the last one took.
    pub fn rescale(&mut self, took: f64) {
        let target = POLL_INTERVAL.as_secs_f64();
        if took > target {
            self.every = ((self.every as f64 * target / took) as usize).max(1);
        } else if took < 0.25 * target {
            self.every = (self.every * 2).min(POLL_STEPS);
        }
    }
}

/// How the control loop is closed over the plant steps (see
/// [`crate::sim`]'s module docs).
enum Mode {
    /// Continuous-time (`ts = None`) with a controller that can be evaluated
    /// without side effects: each step's torque is solved together with the
    /// state it produces ([`coupling`]).
    Implicit {
        /// Where the last step's solve ended (the next one's start).
        warm: coupling::Warm,
        /// For a controller that reads the deflection profile: the profile
        /// at the end of the step with torque 0 (refilled each step) and
        /// the unit response's.
        profiles: Option<(Vec<f64>, Vec<f64>)>,
    },
    /// A digital controller: updated every `period` = Ts/dt plant steps, its
    /// torque held in between; `next` is the step of the next update.
    Sampled { period: usize, next: usize },
    /// Continuous-time with a controller sampled at every plant step: a
    /// callback (which cannot be evaluated without side effects) or a
    /// controller that ignores the state (no control, open loop), for which
    /// that is exact.
    EveryStep,
}

impl Mode {
    /// Whether the controller is sampled at the start of plant step `step`
    /// (before the instant is recorded), asked in order of the steps, of
    /// every step but those a hold steps over (a hold ends on the next
    /// sample). Every mode samples at step 0.
    #[inline(always)]
    fn samples_at(&mut self, step: usize) -> bool {
        match self {
            Mode::Implicit { .. } => step == 0,
            Mode::Sampled { period, next } => {
                let due = step == *next;
                if due {
                    *next = next.saturating_add(*period);
                }
                due
            }
            Mode::EveryStep => true,
        }
    }
}

/// One run's loop: the controller, the chain and the sensors it closes
/// around a [`PlantStep`], and the run's numbers.
pub(crate) struct Loop<'a> {
    pub controller: &'a mut dyn Controller,
    pub chain: &'a mut ActuatorChain,
    pub sensors: Option<&'a mut dyn SensorSet>,
    /// Plant step [s].
    pub dt: f64,
    pub n_steps: usize,
    pub stride: usize,
    /// Plant steps per control update with `ts` set; None: continuous-time.
    pub period: Option<usize>,
    pub theta_d: f64,
    /// The link's length (for the divergence guard).
    pub length: f64,
}

impl Loop<'_> {
    /// Runs from `s` (the state at t = 0) to the horizon, recording into
    /// `rec`; `cmd` (from [`Command::new`] on this loop's chain, which the
    /// caller resets with the controller and sensors) holds the loop's
    /// last command and counts when it returns, also on an error.
    #[inline(always)]
    pub fn run<P: PlantStep, R: Recorder<P>>(
        &mut self,
        plant: &mut P,
        s: &mut P::State,
        cmd: &mut Command,
        rec: &mut R,
        cancel: &dyn Fn() -> bool,
    ) -> FmResult<()> {
        let (dt, stride, n_steps) = (self.dt, self.stride, self.n_steps);
        let unit = plant.unit();
        let mut mode = self.mode(plant, s)?;
        let mut poll = Poll::new(plant.unknowns());
        // The measurement of the state the loop is at, when it has one, and
        // the state's hub rate (from that measurement or the last guard).
        let mut at: Option<Measurement> = None;
        let mut rate = f64::NAN;
        // The next step recorded on the stride (the last one is recorded too).
        let mut next_record = 0;
        // No holds where a step is recorded one by one, nor for a law that
        // reads what was held over the last plant step (in a hold, the torque
        // is e - b theta' throughout, not one number).
        let reads_held = Signals::matching(|i| MEASURED[i].held);
        let holds = if R::PER_STEP || self.controller.reads().intersects(reads_held) {
            None
        } else {
            plant.hold_steps()
        };
        let mut step = 0;
        while step <= n_steps {
            let t = step as f64 * dt;
            let sampled = mode.samples_at(step);
            if sampled {
                let held = HeldSignals { tau: cmd.act.tau };
                let m = if step == 0 {
                    plant.measure_start(s, self.theta_d, held)
                } else {
                    plant.measure(s, t, self.theta_d, held)
                };
                self.sample(plant, s, &m, cmd, step, t)?;
                rate = m.theta_dot;
                at = Some(m);
            }
            let on_stride = step == next_record;
            if on_stride {
                next_record = next_record.saturating_add(stride);
            }
            if on_stride || step == n_steps {
                rec.record(plant, s, step, t, at.as_ref(), cmd)?;
            }
            if step == n_steps {
                break;
            }
            if poll.due(step) && cancel() {
                return Err(FmError::Cancelled { t });
            }
            // A hold the plant steps over in one: from a control update to
            // the next, none recorded in between, the drive affine in the
            // hub rate throughout.
            let held = match (holds, &mode, &at) {
                (Some(n), Mode::Sampled { next, .. }, Some(m))
                    if sampled
                        && *next == step + n
                        && next_record >= step + n
                        && step + n <= n_steps =>
                {
                    self.hold(plant, s, cmd, m).then_some((n, m.theta))
                }
                _ => None,
            };
            let span = match held {
                Some((n, _)) => {
                    at = None;
                    n
                }
                None => {
                    rec.before_step(plant, s);
                    at = self.advance(plant, &mut mode, &unit, rate, cmd, s, step, t)?;
                    1
                }
            };
            let [theta, theta_dot, tip] = match &at {
                Some(m) => [m.theta, m.theta_dot, m.tip],
                None => plant.guard(s),
            };
            rate = theta_dot;
            if let Some((n, theta_start)) = held {
                // The torque held over the hold, on average: the effort less
                // the damping times the mean rate.
                let b = plant.folded_damping();
                if b != 0.0 {
                    cmd.act.tau -= b * (theta - theta_start) / (n as f64 * dt);
                }
            }
            if !(theta.is_finite() && theta_dot.is_finite() && tip.is_finite())
                || tip.abs() > DIVERGENCE_TIP_LENGTHS * self.length
            {
                return Err(FmError::Diverged {
                    t: t + span as f64 * dt,
                    step: step + span,
                    what: format!(
                        "theta = {}, theta_dot = {}, alpha(L) = {}",
                        Num(theta),
                        Num(theta_dot),
                        Num(tip)
                    ),
                });
            }
            if span == 1 {
                rec.after_step(plant, s, cmd);
            }
            step += span;
        }
        Ok(())
    }

    /// Steps over the hold from a control update (the state `s`, measured
    /// exactly as `exact`) to the next in one, when the plant can and the
    /// drive is affine in the hub rate over every rate the hold can reach:
    /// its input, the drive's effort for the held command, is then constant
    /// and the plant's step exact. `cmd.act.tau` becomes that effort (the
    /// caller takes the damping's part off). False, with nothing changed,
    /// where it cannot.
    fn hold<P: PlantStep>(
        &self,
        plant: &mut P,
        s: &mut P::State,
        cmd: &mut Command,
        exact: &Measurement,
    ) -> bool {
        let u = if self.chain.rate_dependent() {
            // The effort at the start's rate, for the bound; then the drive
            // must give that same effort over every rate within it.
            let w = exact.theta_dot;
            let Some(e) = self.chain.affine(cmd.act.v, w, w) else {
                return false;
            };
            let reach = plant.hold_reach(s, e.abs());
            if self.chain.affine(cmd.act.v, w - reach, w + reach) != Some(e) {
                return false;
            }
            e
        } else {
            cmd.act.tau
        };
        debug_assert_eq!(plant.folded_damping(), self.chain.affine_damping());
        if !plant.hold(s, u) {
            return false;
        }
        cmd.act.tau = u;
        true
    }

    /// The loop mode of this run, from the state it starts in.
    fn mode<P: PlantStep>(&self, plant: &P, s: &P::State) -> FmResult<Mode> {
        if let Some(period) = self.period {
            return Ok(Mode::Sampled { period, next: 0 });
        }
        let m0 = plant.measure_start(s, self.theta_d, HeldSignals::default());
        if self.controller.command(&m0).is_none() {
            return Ok(Mode::EveryStep);
        }
        let profiles = if self.controller.reads_profile() {
            let mut unit = Vec::new();
            plant.push_unit_profile(&mut unit)?;
            Some((Vec::new(), unit))
        } else {
            None
        };
        Ok(Mode::Implicit {
            warm: coupling::Warm::NONE,
            profiles,
        })
    }

    /// A control update from the state `s` (measured exactly as `exact`) at
    /// the start of step `step`: the command passes the chain and its
    /// torque is held over the next step(s).
    fn sample<P: PlantStep>(
        &mut self,
        plant: &P,
        s: &P::State,
        exact: &Measurement,
        cmd: &mut Command,
        step: usize,
        t: f64,
    ) -> FmResult<()> {
        let ts = self.period.unwrap_or(1) as f64 * self.dt;
        let (out, read) = cmd.outputs_mut();
        let meas = match self.sensors.as_deref_mut() {
            Some(sensors) => sensors.read(exact, read),
            None => *exact,
        };
        cmd.u_d = if self.controller.reads_profile() {
            let mut base = Vec::new();
            plant.push_profile(s, &mut base)?;
            let profile = Profile {
                base: &base,
                unit: &base,
                tau: 0.0,
            };
            self.controller.update_with(&meas, profile, ts, out)?
        } else {
            self.controller.update(&meas, ts, out)?
        };
        let u_d = cmd.u_d;
        if !u_d.is_finite() {
            return Err(FmError::Diverged {
                t,
                step,
                what: format!("the controller's command u_d = {}", Num(u_d)),
            });
        }
        // The torque at this instant, at its hub rate.
        self.chain.set_rate(StepRate::at(exact.theta_dot));
        cmd.act = self.chain.apply(u_d);
        if !cmd.act.tau.is_finite() {
            return Err(FmError::Diverged {
                t,
                step,
                what: format!(
                    "the actuator's torque tau = {} for u_d = {}",
                    Num(cmd.act.tau),
                    Num(u_d)
                ),
            });
        }
        cmd.count_update(cmd.act.v);
        Ok(())
    }

    /// Advances the plant from t to t + dt: with the held torque, or, closed
    /// implicitly, with the torque solved together with the state it
    /// produces (after which the controller and the quantizer's state
    /// advance from that state). `cmd.act` is then the step's output. The
    /// implicit step returns the measurement of its end state. `unit` is the
    /// plant's unit response, `rate` the hub rate at the step's start.
    ///
    /// A rate-dependent drive (a motor's back-EMF) sees the step's mean hub
    /// rate, (w_n + w_{n+1}) / 2, which is affine in the step's torque: the
    /// held command then fixes the voltage, and the step's torque is solved
    /// with the rate it produces ([`ActuatorChain::set_rate`]); in the
    /// implicit loop the same rate enters the solve of the law's torque.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn advance<P: PlantStep>(
        &mut self,
        plant: &mut P,
        mode: &mut Mode,
        unit: &Measurement,
        rate: f64,
        cmd: &mut Command,
        s: &mut P::State,
        step: usize,
        t: f64,
    ) -> FmResult<Option<Measurement>> {
        let dt = self.dt;
        let theta_d = self.theta_d;
        let rate_dependent = self.chain.rate_dependent();
        let b = plant.folded_damping();
        let Mode::Implicit { warm, profiles } = mode else {
            if !rate_dependent {
                // A plant folds only a rate-dependent drive's damping.
                debug_assert_eq!(b, 0.0);
                plant.step_held(s, step, cmd.act.tau);
                return Ok(None);
            }
            plant.free_step(s, step);
            let fold = TorqueInput::of(b, rate, plant.guard(s)[1], unit.theta_dot);
            self.chain.set_rate(fold.rate);
            cmd.act.tau = self.chain.torque(cmd.act.v);
            plant.add_torque(s, fold.input(cmd.act.tau));
            return Ok(None);
        };
        let held = HeldSignals { tau: cmd.act.tau };
        plant.free_step(s, step);
        let base = plant.measure(s, t + dt, theta_d, held);
        // With a folded damping, what the solve sees: the step's end as a
        // function of the torque.
        let fold = TorqueInput::of(b, rate, base.theta_dot, unit.theta_dot);
        if rate_dependent {
            self.chain.set_rate(fold.rate);
        }
        debug_assert!(fold.folded.is_none() || profiles.is_none());
        if let Some((b, _)) = profiles.as_mut() {
            b.clear();
            plant.push_profile(s, b)?;
        }
        let profile = profiles.as_ref().map(|(b, u)| (b.as_slice(), u.as_slice()));
        let (base_tau, unit_tau) = fold.in_torque(&base, unit);
        let (sol, next) = coupling::Loop {
            controller: &*self.controller,
            chain: self.chain,
            base: base_tau,
            unit: unit_tau,
            step: step + 1,
            profile,
        }
        .solve(warm)?;
        let u = fold.input(sol.tau);
        plant.add_torque(s, u);
        let end = plant.after_torque(s, &base, u, t + dt, theta_d, held);
        *warm = coupling::Warm {
            reach: 2.0 * (sol.tau - cmd.act.tau).abs(),
            rates: [warm.rates[1], end.theta_dot],
            ..next
        };
        let (out, _) = cmd.outputs_mut();
        cmd.u_d = match profile {
            Some((base, unit)) => {
                let tau = sol.tau;
                self.controller
                    .update_with(&end, Profile { base, unit, tau }, dt, out)?
            }
            None => self.controller.update(&end, dt, out)?,
        };
        let committed = self.chain.apply(sol.threshold.unwrap_or(cmd.u_d));
        cmd.count_update(committed.v);
        cmd.act = ActuatorOutput {
            u_d: cmd.u_d,
            v: sol.v,
            tau: sol.tau,
        };
        Ok(Some(end))
    }
}

/// A plant step's input as a function of the torque, where the plant has
/// taken in the drive's damping b ([`PlantStep::folded_damping`]): the
/// drive sees the step's mean rate w = (start + end) / 2 and gives the
/// torque tau = u - b w, with the end rate end0 + unit u affine in the
/// input u, so u = shift + scale tau, and the rates are affine in tau too
/// ([`TorqueInput::rate`]). Without damping (b = 0) the input is the torque.
#[derive(Debug, Clone, Copy)]
struct TorqueInput {
    /// (shift, scale); None: no damping folded in.
    folded: Option<(f64, f64)>,
    /// The rates the drive sees, affine in the torque.
    rate: StepRate,
}

impl TorqueInput {
    #[inline(always)]
    fn of(b: f64, start: f64, end0: f64, unit: f64) -> TorqueInput {
        if b == 0.0 {
            return TorqueInput {
                folded: None,
                rate: StepRate { start, end0, unit },
            };
        }
        // u = tau + b (m0 + m1 u), m0 + m1 u the mean rate. b m1 < 1/2:
        // the hub's rate responds to a unit input held over a step by less
        // than 1/b (its damping b alone would bring it to 1/b).
        let (m0, m1) = (0.5 * (start + end0), 0.5 * unit);
        debug_assert!(b * m1 < 1.0, "b m1 = {}", b * m1);
        let scale = 1.0 / (1.0 - b * m1);
        let shift = b * m0 * scale;
        TorqueInput {
            folded: Some((shift, scale)),
            rate: StepRate {
                start,
                end0: end0 + unit * shift,
                unit: unit * scale,
            },
        }
    }

    /// The input that gives the torque `tau`.
    #[inline(always)]
    fn input(&self, tau: f64) -> f64 {
        match self.folded {
            None => tau,
            Some((shift, scale)) => shift + scale * tau,
        }
    }

    /// The measurements of a step's end at torque 0 and per unit torque,
    /// from those at input 0 (`base`) and per unit input (`unit`).
    #[inline(always)]
    fn in_torque(&self, base: &Measurement, unit: &Measurement) -> (Measurement, Measurement) {
        match self.folded {
            None => (*base, *unit),
            Some((shift, scale)) => (
                base.shifted(unit, shift),
                Measurement::ZERO.shifted(unit, scale),
            ),
        }
    }
}

/// The recorded instants of a run.
pub(crate) struct Recorded {
    pub t: Vec<f64>,
    pub theta: Vec<f64>,
    pub tip: Vec<f64>,
}

impl Recorded {
    /// Room for `n` instants, or None when the memory cannot hold them.
    pub fn try_with_capacity(n: usize) -> Option<Self> {
        let column = || {
            let mut v = Vec::new();
            v.try_reserve_exact(n).ok().map(|_| v)
        };
        Some(Recorded {
            t: column()?,
            theta: column()?,
            tip: column()?,
        })
    }

    fn push(&mut self, t: f64, m: &Measurement) {
        self.t.push(t);
        self.theta.push(m.theta);
        self.tip.push(m.tip);
    }
}

/// The sweep's record: t, theta and the tip of each recorded instant.
pub(crate) struct Few<'r> {
    pub rec: &'r mut Recorded,
    pub theta_d: f64,
}

impl<P: PlantStep> Recorder<P> for Few<'_> {
    const PER_STEP: bool = false;

    #[inline(always)]
    fn record(
        &mut self,
        plant: &P,
        s: &P::State,
        _: usize,
        t: f64,
        m: Option<&Measurement>,
        cmd: &Command,
    ) -> FmResult<()> {
        let held = HeldSignals { tau: cmd.act.tau };
        let m = m
            .copied()
            .unwrap_or_else(|| plant.measure(s, t, self.theta_d, held));
        self.rec.push(t, &m);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::actuator::{ActuatorConfig, DeadZoneConfig};
    use crate::control::{ControllerConfig, PidParams};

    /// A plant step that is not a beam: a rigid hub of inertia `inertia`
    /// under the held torque, stepped exactly (theta += w dt + tau dt^2 /
    /// (2 I), w += tau dt / I). It is the whole of what the loop needs.
    struct Rigid {
        inertia: f64,
        dt: f64,
    }

    impl PlantStep for Rigid {
        type State = [f64; 2];

        fn unit(&self) -> Measurement {
            let (dt, i) = (self.dt, self.inertia);
            Measurement {
                theta: dt * dt / (2.0 * i),
                theta_dot: dt / i,
                ..Measurement::ZERO
            }
        }

        fn measure(&self, s: &[f64; 2], t: f64, theta_d: f64, held: HeldSignals) -> Measurement {
            Measurement {
                t,
                theta_d,
                theta: s[0],
                theta_dot: s[1],
                ..Measurement::ZERO
            }
            .with_held(held)
        }

        fn step_held(&mut self, s: &mut [f64; 2], _: usize, tau: f64) {
            let (dt, i) = (self.dt, self.inertia);
            s[0] += s[1] * dt + tau * dt * dt / (2.0 * i);
            s[1] += tau * dt / i;
        }

        fn add_torque(&mut self, s: &mut [f64; 2], tau: f64) {
            let u = self.unit();
            s[0] += tau * u.theta;
            s[1] += tau * u.theta_dot;
        }

        fn guard(&self, s: &[f64; 2]) -> [f64; 3] {
            [s[0], s[1], 0.0]
        }

        fn push_profile(&self, _: &[f64; 2], _: &mut Vec<f64>) -> FmResult<()> {
            Err(FmError::invalid("plant", "rigid", "has no profile"))
        }

        fn push_unit_profile(&self, _: &mut Vec<f64>) -> FmResult<()> {
            Err(FmError::invalid("plant", "rigid", "has no profile"))
        }

        fn unknowns(&self) -> usize {
            2
        }
    }

    const I: f64 = 0.01;
    const DT: f64 = 1e-3;
    const KP: f64 = 2.0;
    const KD: f64 = 0.3;
    const THETA_D: f64 = 0.5;

    /// A PD law on the rigid hub through the loop, recording every step.
    fn run(
        period: Option<usize>,
        dead_zone: Option<DeadZoneConfig>,
        n: usize,
    ) -> FmResult<Vec<f64>> {
        let pd = ControllerConfig::Pid(PidParams {
            kp: KP,
            ki: 0.0,
            kd: KD,
        });
        let mut controller = pd.build("controller")?;
        let mut chain = ActuatorChain::new(&ActuatorConfig {
            dead_zone,
            ..Default::default()
        })?;
        let mut cmd = Command::new(&mut chain, controller.outputs().len(), 0);
        let mut recorded = Recorded::try_with_capacity(n + 2).unwrap();
        let mut rec = Few {
            rec: &mut recorded,
            theta_d: THETA_D,
        };
        let mut plant = Rigid { inertia: I, dt: DT };
        Loop {
            controller: &mut *controller,
            chain: &mut chain,
            sensors: None,
            dt: DT,
            n_steps: n,
            stride: 1,
            period,
            theta_d: THETA_D,
            length: 1.0,
        }
        .run(&mut plant, &mut [0.0, 0.0], &mut cmd, &mut rec, &|| false)?;
        // Sampled: at every multiple of the period up to step n included;
        // implicit: at t = 0 and after every step.
        let updates = period.map_or(n + 1, |p| n / p + 1);
        assert_eq!(cmd.n_updates, updates);
        Ok(recorded.theta)
    }

    /// Closed implicitly, a step's torque is the law at the state it
    /// produces: tau (1 + kp dt^2 / (2 I) + kd dt / I) = -kp (theta + w dt -
    /// theta_d) - kd w, solved by hand here; the loop's solve agrees to
    /// its tolerance (1e-9 of the torque), and the hub settles on theta_d.
    #[test]
    fn the_implicit_loop_on_a_rigid_hub_is_the_backward_euler_recurrence() {
        let n = 4000;
        let got = run(None, None, n).unwrap();
        let (mut th, mut w) = (0.0, 0.0);
        let mut want = vec![th];
        for _ in 0..n {
            let tau = (-KP * (th + w * DT - THETA_D) - KD * w)
                / (1.0 + KP * DT * DT / (2.0 * I) + KD * DT / I);
            th += w * DT + tau * DT * DT / (2.0 * I);
            w += tau * DT / I;
            want.push(th);
        }
        assert_eq!(got.len(), want.len());
        let worst = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9 * THETA_D, "largest difference {worst:e}");
        assert!((got[n] - THETA_D).abs() < 1e-3, "theta(4 s) = {}", got[n]);
    }

    /// Sampled every 5 steps, the torque is the law at the sampled state,
    /// held: the zero-order-hold recurrence, to rounding.
    #[test]
    fn the_sampled_loop_on_a_rigid_hub_is_the_zero_order_hold_recurrence() {
        let (n, p) = (1000, 5);
        let got = run(Some(p), None, n).unwrap();
        let (mut th, mut w, mut tau) = (0.0, 0.0, 0.0);
        let mut want = vec![th];
        for k in 0..n {
            if k % p == 0 {
                tau = -KP * (th - THETA_D) - KD * w;
            }
            th += w * DT + tau * DT * DT / (2.0 * I);
            w += tau * DT / I;
            want.push(th);
        }
        let worst = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-12, "largest difference {worst:e}");
    }

    /// With a dead zone (band [-0.2, 0.2]) the implicitly closed hub comes
    /// to rest where the command kp (theta_d - theta) is inside the band,
    /// not on its target: the dead band's steady error, at most 0.2 / kp =
    /// 0.1 rad here.
    #[test]
    fn a_dead_zone_stops_the_rigid_hub_off_its_target() {
        let dz = DeadZoneConfig::SIMULATION;
        let got = run(None, Some(dz), 20_000).unwrap();
        let (end, before) = (got[got.len() - 1], got[got.len() - 1000]);
        assert_eq!(end, before, "still moving in the last second");
        let error = (end - THETA_D).abs();
        assert!(
            error > 1e-3,
            "theta = {end}: on target despite the dead zone"
        );
        assert!(
            error <= dz.l1 / KP + 1e-12,
            "theta = {end}: beyond the band"
        );
    }

    #[test]
    fn the_poll_budget_follows_the_grid_and_the_clock() {
        assert_eq!(Poll::new(32).every, POLL_STEPS);
        assert_eq!(Poll::new(1).every, POLL_STEPS);
        assert_eq!(Poll::new(2_000_000).every, 1);
        assert_eq!(Poll::new(4096).every, 4);
        // A budget that took 10x the interval is cut 10x, one that took
        // 1000x to one step; a fast one doubles, up to POLL_STEPS.
        let target = POLL_INTERVAL.as_secs_f64();
        let mut p = Poll::new(32);
        p.rescale(10.0 * target);
        assert_eq!(p.every, POLL_STEPS / 10);
        p.rescale(0.5 * target);
        assert_eq!(p.every, POLL_STEPS / 10);
        p.rescale(0.1 * target);
        assert_eq!(p.every, POLL_STEPS / 5);
        p.rescale(1000.0 * target);
        assert_eq!(p.every, 1);
        for _ in 0..20 {
            p.rescale(0.0);
        }
        assert_eq!(p.every, POLL_STEPS);
        // The poll points: every `every` steps from the last one.
        assert!(!p.due(POLL_STEPS - 1));
        assert!(p.due(POLL_STEPS));
        assert_eq!(p.next, POLL_STEPS + p.every);
        assert!(!p.due(p.next - 1));
    }
}
