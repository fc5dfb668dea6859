//! The modal sweep engine: batch runs whose plant steps are taken in the
//! eigenbasis of the first-order system ([`modal`]), with the disturbance's
//! modal forcing computed once for every sample that shares the plant, grid,
//! step, horizon and disturbance, and only t, theta and the tip recorded.
//!
//! Where it applies (per sample, from its configuration alone): the
//! exponential scheme, in every loop mode (continuous-time closed
//! implicitly, sampled every Ts, sampled every step; with or without
//! sensors), a law that does not read the deflection profile, and a plant
//! whose eigenbasis is sound ([`modal::Modal::new`]; not a plant whose hub
//! rate is undamped, such as the rig's link with structural damping on a
//! drive without back-EMF: its rigid mode is a Jordan block).
//!
//! The drive's damping is folded into the basis ([`modal::Modal::new`]): with the
//! motor's back-EMF the rig's hub is damped, and the plant's input is the
//! drive's effort (the torque less the damping's part), which is constant
//! over a hold of the sampled loop wherever the drive is affine in the hub
//! rate. So a sampled loop without disturbance steps over each hold in one
//! exact step (one per control period, not one per plant step) when no
//! instant within it is recorded and the hub rate cannot leave the drive's
//! affine range within it (a bound from the modes' amplitudes,
//! [`modal::Modal::hold`]); other holds are stepped plant step by
//! plant step as the dense path steps them.
//! Every other sample, and every sample whose configuration is refused, runs
//! the present path ([`crate::sweep::run_batch`]'s), so the engine runs every
//! scenario the single run does. The loop is the one of
//! [`crate::Simulation`], by construction: the engine is a plant step
//! (`ModalStep`) and the three-signal recorder (`run_loop::Few`) on the run loop, so
//! the solve, the chain, the controller calls and the guards are the same
//! code; only the plant's numbers differ from the dense step's, by rounding
//! (measured in `tests/batch.rs` and benches/README.md).
//!
//! A sample's result depends only on its configuration: the shared forcing
//! is a function of (plant, grid, dt, steps, disturbance) computed the same
//! way whoever computes it, so not on the batch it lands in nor on the
//! thread count. A single sample's trajectory in these numerics is the row
//! of a batch of one with `keep_trajectory`.

pub mod modal;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::actuator::StepRate;
use crate::beam::Beam;
use crate::cache::Recent;
use crate::control::{HeldSignals, Measurement, Signals};
use crate::disturbance::Disturbance;
use crate::error::{FmError, FmResult};
use crate::integrate::{Scheme, State};
use crate::metrics::MetricSettings;
use crate::run_loop::{Command, Few, Loop, PlantStep, Recorded};
use crate::sensors::SensorSet;
use crate::sim::{Parts, SimConfig};
use crate::sweep::{self, BatchInput, SampleResult};

use modal::{Hold, Modal, ModalState, Reader};

/// Most bytes of one shared forcing table (steps x modes); beyond it each
/// sample computes its forcing step by step (the same numbers).
const MAX_FORCING_BYTES: usize = 64 << 20;

/// Which numerics a batch runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// Every sample as [`crate::Simulation`] runs it (bitwise the single run).
    Dense,
    /// The modal engine where it applies, the dense path elsewhere.
    Modal,
}

/// The names of the engines, as callers write them.
pub const ENGINES: &[&str] = &["dense", "modal"];

impl Engine {
    pub fn from_name(name: &str) -> FmResult<Self> {
        match name {
            "dense" => Ok(Engine::Dense),
            "modal" => Ok(Engine::Modal),
            other => Err(FmError::invalid(
                "engine",
                format!("{other:?}"),
                format!("must be one of {ENGINES:?}"),
            )),
        }
    }
}

/// Like [`sweep::run_batch`], with the numerics of `engine`.
pub fn run_batch<C: BatchInput + Sync>(
    configs: &[C],
    settings: &MetricSettings,
    keep_trajectory: bool,
    threads: Option<usize>,
    engine: Engine,
    cancel: &(dyn Fn() -> bool + Sync),
) -> Vec<SampleResult> {
    if engine == Engine::Dense {
        return sweep::run_batch(configs, settings, keep_trajectory, threads, cancel);
    }
    sweep::run_each(configs, threads, &|index, input, stop| {
        let polled = || sweep::poll(stop, cancel);
        if let Ok(cfg) = input {
            if let Some(r) = run_modal(index, cfg, settings, keep_trajectory, stop, &polled) {
                return r;
            }
        }
        sweep::run_sample(index, input, settings, keep_trajectory, stop, cancel)
    })
}

/// Whether the modal engine can run `cfg`, from its fields alone (the
/// controller and the basis are checked when it is built): the exponential
/// scheme, in any loop mode, with or without sensors.
pub fn applies(cfg: &SimConfig) -> bool {
    cfg.scheme == Scheme::Exponential
}

/// The modal forcing of every step of a run, (re, im) per mode, step after step.
struct Forcing {
    modes: usize,
    values: Vec<f64>,
}

/// A modal step held by its address (two bases are the same key only if
/// they are one).
struct ByAddress(Arc<Modal>);

impl PartialEq for ByAddress {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// What a forcing is of: the modal step, the disturbance, dt, the steps and
/// the grid.
type ForcingKey = (ByAddress, String, u64, usize, usize);

/// Shared forcings of the most recent (plant, grid, dt, steps, disturbance).
static FORCINGS: Recent<ForcingKey, Arc<Forcing>> = Recent::new(4);

/// The nodal load of steps `step..`, one at a time ([`Disturbance::step_mean`]
/// of F at each step's ends): the one computation of it, for a run's own
/// forcing and for the shared load tables alike.
struct LoadStream<'a> {
    dist: &'a Disturbance,
    dt: f64,
    f_now: Vec<f64>,
    f_next: Vec<f64>,
    mean: Vec<f64>,
}

impl<'a> LoadStream<'a> {
    fn new(dist: &'a Disturbance, nf: usize, dt: f64) -> Self {
        let mut f_now = vec![0.0; nf];
        dist.eval(0.0, &mut f_now);
        LoadStream {
            dist,
            dt,
            f_now,
            f_next: vec![0.0; nf],
            mean: vec![0.0; nf],
        }
    }

    /// The load of step `step` (steps are taken in order).
    #[inline(always)]
    fn next(&mut self, step: usize) -> &[f64] {
        let t = step as f64 * self.dt;
        self.dist.eval(t + self.dt, &mut self.f_next);
        Disturbance::step_mean(&self.f_now, &self.f_next, &mut self.mean);
        std::mem::swap(&mut self.f_now, &mut self.f_next);
        &self.mean
    }
}

/// Runs `op` compiled for the widest SIMD the processor has (chosen at run
/// time); the engine's kernels give the same bits on every width.
fn simd<Op: pulp::WithSimd>(op: Op) -> Op::Output {
    #[cfg(test)]
    if tests::BASELINE_ONLY.with(|b| b.get()) {
        return op.with_simd(pulp::Scalar::new());
    }
    pulp::Arch::new().dispatch(op)
}

/// The nodal load of every step ([`LoadStream`]), step after step: what
/// the modal forcing is of, whatever the plant.
struct Loads {
    nodes: usize,
    values: Vec<f64>,
}

/// What a load table is of: the disturbance, the node spacing, dt, the
/// steps and the nodes.
type LoadsKey = (String, u64, u64, usize, usize);

/// Load tables of the most recent (grid, dt, steps, disturbance), shared by
/// the plants of a plant scatter.
static LOADS: Recent<LoadsKey, Arc<Loads>> = Recent::new(4);

fn shared_loads(
    cfg: &SimConfig,
    h: f64,
    dist: &Disturbance,
    nf: usize,
    n_steps: usize,
) -> Arc<Loads> {
    let key: LoadsKey = (
        format!("{:?}", cfg.disturbance),
        h.to_bits(),
        cfg.dt.to_bits(),
        n_steps,
        nf,
    );
    LOADS.get_or(key, || {
        let mut values = vec![0.0; n_steps * nf];
        let mut stream = LoadStream::new(dist, nf, cfg.dt);
        for (step, mean) in values.chunks_exact_mut(nf).enumerate() {
            mean.copy_from_slice(stream.next(step));
        }
        Arc::new(Loads { nodes: nf, values })
    })
}

/// The forcing of every step of `loads` into `values`, as a kernel for
/// `pulp` to compile for the widest SIMD the processor has: the same
/// numbers on any width (every mode's sum is its own lane), as
/// [`ModalStep::free_step`] computes them.
struct Table<'s> {
    modal: &'s Modal,
    loads: &'s Loads,
    values: &'s mut [f64],
}

impl pulp::WithSimd for Table<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let m = self.modal.modes();
        let rows = self.loads.values.chunks_exact(self.loads.nodes);
        for (chunk, mean) in self.values.chunks_exact_mut(2 * m).zip(rows) {
            let (re, im) = chunk.split_at_mut(m);
            self.modal.load_forcing(mean, re, im);
        }
    }
}

fn shared_forcing(
    cfg: &SimConfig,
    modal: &Arc<Modal>,
    parts: &Parts,
    n_steps: usize,
) -> Option<Arc<Forcing>> {
    let m = modal.modes();
    let nf = parts.beam.n + 1;
    if n_steps.saturating_mul(2 * m + nf).saturating_mul(8) > MAX_FORCING_BYTES {
        return None;
    }
    let key: ForcingKey = (
        ByAddress(Arc::clone(modal)),
        format!("{:?}", cfg.disturbance),
        cfg.dt.to_bits(),
        n_steps,
        cfg.n_nodes,
    );
    Some(FORCINGS.get_or(key, || {
        let loads = shared_loads(cfg, parts.beam.h, &parts.dist, nf, n_steps);
        let mut values = vec![0.0; n_steps * 2 * m];
        simd(Table {
            modal,
            loads: &loads,
            values: &mut values,
        });
        Arc::new(Forcing { modes: m, values })
    }))
}

/// Runs one sample on the modal engine, or None where it does not apply
/// (the caller then takes the present path, which also reports a refused
/// configuration).
fn run_modal(
    index: usize,
    cfg: &SimConfig,
    settings: &MetricSettings,
    keep_trajectory: bool,
    stop: &AtomicBool,
    polled: &dyn Fn() -> bool,
) -> Option<SampleResult> {
    if !applies(cfg) {
        return None;
    }
    if stop.load(Ordering::Relaxed) || polled() {
        return Some(SampleResult::cancelled(index));
    }
    let controller = cfg.controller.build("controller").ok()?;
    let mut parts = Parts::new(cfg, controller).ok()?;
    // A law that reads the deflection profile runs on the dense path.
    if parts.controller.reads_profile() {
        return None;
    }
    // The drive's damping taken into the plant (the motor's back-EMF: the
    // hub is damped, and the plant's input is the drive's effort).
    let modal = modal::cached(&parts.beam, cfg.dt, parts.chain.affine_damping())?;
    let start = parts.start_state();
    let shared = if parts.dist.is_zero() {
        None
    } else {
        shared_forcing(cfg, &modal, &parts, parts.n_steps)
    };
    let instants = parts.layout.records;
    let Some(mut rec) = Recorded::try_with_capacity(instants) else {
        // As the dense path reports an output the memory cannot hold.
        let e = FmError::OutOfMemory {
            what: "the recorded output",
            bytes_needed: 24 * instants as u64,
            bytes_limit: cfg.max_output_bytes,
            remedy: "raise the stride, shorten the horizon or coarsen the grid",
        };
        return Some(sweep::finish(
            index,
            cfg.theta_d,
            (&[], &[], &[]),
            Some(e),
            settings,
            keep_trajectory,
        ));
    };

    let err = simd(Steps {
        cfg,
        parts: &mut parts,
        start: &start,
        modal: &modal,
        shared: shared.as_deref(),
        rec: &mut rec,
        cancel: polled,
    })
    .err();
    Some(sweep::finish(
        index,
        cfg.theta_d,
        (&rec.t, &rec.theta, &rec.tip),
        err,
        settings,
        keep_trajectory,
    ))
}

/// The modal engine's plant step: the eigenbasis of the first-order system
/// ([`Modal`]), read through a reader of the signals the run needs, with
/// the disturbance's forcing from a shared table, from the run's own
/// stream of loads, or none.
struct ModalStep<'r, const R: usize> {
    modal: &'r Modal,
    reader: &'r Reader<R>,
    beam: &'r Beam,
    /// The state the run starts from (measured exactly at t = 0).
    start: &'r State,
    shared: Option<&'r Forcing>,
    stream: Option<LoadStream<'r>>,
    /// The forcing of the current step when computed from `stream`.
    own: Vec<f64>,
    /// A sampled loop's hold (its plant steps and its step), where no
    /// disturbance forces the steps within it.
    hold: Option<(usize, Hold)>,
}

impl<const R: usize> PlantStep for ModalStep<'_, R> {
    type State = ModalState;

    #[inline(always)]
    fn unit(&self) -> Measurement {
        self.modal.unit
    }

    #[inline(always)]
    fn measure(&self, w: &ModalState, t: f64, theta_d: f64, held: HeldSignals) -> Measurement {
        self.reader.measure(w, t, theta_d, held)
    }

    /// The exact measurement of the start state, from which `w` was projected.
    fn measure_start(&self, _: &ModalState, theta_d: f64, held: HeldSignals) -> Measurement {
        Measurement::of_state(self.beam, self.start, 0.0, theta_d, held)
    }

    #[inline(always)]
    fn step_held(&mut self, w: &mut ModalState, step: usize, tau: f64) {
        self.free_step(w, step);
        self.modal.add_torque(w, tau);
    }

    #[inline(always)]
    fn free_step(&mut self, w: &mut ModalState, step: usize) {
        let m = self.modal.modes();
        let forcing = match (self.shared, self.stream.as_mut()) {
            (Some(f), _) => {
                let row = &f.values[step * 2 * f.modes..(step + 1) * 2 * f.modes];
                Some(row.split_at(m))
            }
            (None, Some(s)) => {
                let (re, im) = self.own.split_at_mut(m);
                self.modal.load_forcing(s.next(step), re, im);
                Some(self.own.split_at(m))
            }
            (None, None) => None,
        };
        self.modal.free_step(w, forcing);
    }

    #[inline(always)]
    fn add_torque(&mut self, w: &mut ModalState, tau: f64) {
        self.modal.add_torque(w, tau);
    }

    /// `base` shifted by the unit response: the plant is linear in tau.
    #[inline(always)]
    fn after_torque(
        &self,
        _: &ModalState,
        base: &Measurement,
        tau: f64,
        _: f64,
        _: f64,
        _: HeldSignals,
    ) -> Measurement {
        base.shifted(&self.modal.unit, tau)
    }

    #[inline(always)]
    fn guard(&self, w: &ModalState) -> [f64; 3] {
        let m = self.reader.measure(w, 0.0, 0.0, HeldSignals::default());
        [m.theta, m.theta_dot, m.tip]
    }

    fn folded_damping(&self) -> f64 {
        self.modal.damping
    }

    fn hold_steps(&self) -> Option<usize> {
        self.hold.as_ref().map(|(n, _)| *n)
    }

    #[inline(always)]
    fn hold_reach(&self, w: &ModalState, u_abs: f64) -> f64 {
        match &self.hold {
            Some((_, h)) => self.modal.hold_reach(h, w, u_abs),
            None => f64::INFINITY,
        }
    }

    #[inline(always)]
    fn hold(&mut self, w: &mut ModalState, u: f64) -> bool {
        match &self.hold {
            Some((_, h)) => {
                self.modal.hold_step(h, w, u);
                #[cfg(test)]
                tests::HOLDS.with(|c| c.set(c.get() + 1));
                true
            }
            None => false,
        }
    }

    fn push_profile(&self, _: &ModalState, _: &mut Vec<f64>) -> FmResult<()> {
        Err(no_profile())
    }

    fn push_unit_profile(&self, _: &mut Vec<f64>) -> FmResult<()> {
        Err(no_profile())
    }

    fn unknowns(&self) -> usize {
        2 * self.modal.modes()
    }
}

/// Why a law that reads the deflection profile does not run here (such a
/// sample takes the dense path before it gets this far).
fn no_profile() -> FmError {
    FmError::invalid(
        "engine",
        "\"modal\"",
        "has no deflection profile for a law that reads it; such a law runs on \"dense\"",
    )
}

/// A modal run as a kernel for `pulp` to compile for the widest SIMD the
/// processor has (chosen at run time; [`modal`]'s kernels give the same
/// bits on every width).
struct Steps<'r> {
    cfg: &'r SimConfig,
    parts: &'r mut Parts,
    start: &'r State,
    modal: &'r Modal,
    shared: Option<&'r Forcing>,
    rec: &'r mut Recorded,
    cancel: &'r dyn Fn() -> bool,
}

impl pulp::WithSimd for Steps<'_> {
    type Output = FmResult<()>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> FmResult<()> {
        // The signals the controller and the run read: one SIMD vector of
        // them when they fit (the paper's laws read three), all otherwise.
        let reads = self.parts.controller.reads().union(Signals::RUN);
        match self.modal.reader::<4>(reads) {
            Some(r) => self.run(&r),
            None => {
                let full = self.modal.full_reader();
                self.run(full)
            }
        }
    }
}

impl Steps<'_> {
    /// The run loop ([`Loop::run`]) on the modal plant step.
    #[inline(always)]
    fn run<const R: usize>(self, reader: &Reader<R>) -> FmResult<()> {
        let cfg = self.cfg;
        let Parts {
            beam,
            dist,
            controller,
            chain,
            sensors,
            outputs,
            split,
            n_steps,
            period,
            ..
        } = self.parts;
        controller.reset();
        chain.reset();
        chain.set_rate(StepRate::at(self.start.theta_dot));
        let mut w = self.modal.project(self.start);
        let stream = match self.shared {
            None if !dist.is_zero() => Some(LoadStream::new(dist, beam.n + 1, cfg.dt)),
            _ => None,
        };
        let mut plant = ModalStep {
            modal: self.modal,
            reader,
            beam,
            start: self.start,
            shared: self.shared,
            stream,
            own: vec![0.0; 2 * self.modal.modes()],
            hold: match cfg.ts {
                Some(_) if dist.is_zero() && *period > 1 => {
                    Some((*period, self.modal.hold(*period)))
                }
                _ => None,
            },
        };
        let mut few = Few {
            rec: self.rec,
            theta_d: cfg.theta_d,
        };
        let mut cmd = Command::new(chain, *split, outputs.len() - *split);
        Loop {
            controller: &mut **controller,
            chain,
            sensors: sensors.as_mut().map(|s| &mut **s as &mut dyn SensorSet),
            dt: cfg.dt,
            n_steps: *n_steps,
            stride: cfg.stride,
            period: cfg.ts.map(|_| *period),
            theta_d: cfg.theta_d,
            length: cfg.plant.length,
        }
        .run(&mut plant, &mut w, &mut cmd, &mut few, self.cancel)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::presets::{paper, Method};
    use std::cell::Cell;

    thread_local! {
        /// Runs the loop as compiled for the baseline instruction set, not
        /// for the processor's widest SIMD.
        pub(super) static BASELINE_ONLY: Cell<bool> = const { Cell::new(false) };
        /// Holds stepped over in one on this thread.
        pub(super) static HOLDS: Cell<usize> = const { Cell::new(0) };
    }

    /// The rig's sampled loop steps over its holds in one: over 1 s of the
    /// PID preset, all but a few of its 1000 holds; none where the loop has
    /// no hold to take (the paper's continuous-time loop) or where nothing
    /// could be folded into the basis (a structural-damping hub on a drive
    /// without back-EMF runs the dense path).
    #[test]
    fn the_rig_takes_its_holds_in_one_step() {
        let holds = |cfg: &SimConfig| {
            HOLDS.with(|c| c.set(0));
            let stop = AtomicBool::new(false);
            let r = run_modal(0, cfg, &MetricSettings::DEFAULT, false, &stop, &|| false);
            (r.map(|r| r.status), HOLDS.with(|c| c.get()))
        };
        let mut rig = crate::presets::rig(Method::Pid);
        rig.t_end = 1.0;
        let (status, n) = holds(&rig);
        assert_eq!(status, Some(crate::sweep::SampleStatus::Ok));
        assert!((990..=1000).contains(&n), "{n} holds");
        let mut paper = paper(Method::Proposed);
        paper.t_end = 0.2;
        assert_eq!(holds(&paper).1, 0);
        rig.drive = crate::actuator::DriveConfig::Gain(crate::actuator::GainDrive { k: 0.1284 });
        assert_eq!(holds(&rig), (None, 0));
    }

    /// A reader of some signals gives them with the bits of the reader of
    /// every signal, and NaN for the others; it refuses more signals than
    /// it has lanes.
    #[test]
    fn a_reader_of_some_signals_reads_them_as_the_full_one() {
        let cfg = paper(Method::Proposed);
        let beam = crate::beam::Beam::new(&cfg.plant, cfg.n_nodes, cfg.discretization).unwrap();
        let modal = modal::cached(&beam, cfg.dt, 0.0).unwrap();
        let mut s = crate::integrate::State::zeros(beam.ndof);
        for (i, a) in s.alpha.iter_mut().chain(s.alpha_dot.iter_mut()).enumerate() {
            *a = 1e-3 * (i as f64).cos();
        }
        (s.theta, s.theta_dot) = (0.3, -0.2);
        let w = modal.project(&s);
        let held = HeldSignals { tau: 0.5 };
        let all = modal.measure(&w, 1.0, 0.2, held);
        let four = modal.reader::<4>(Signals::RUN).unwrap();
        let some = four.measure(&w, 1.0, 0.2, held);
        for (i, info) in crate::control::MEASURED.iter().enumerate() {
            let (a, b) = (all.signal(i), some.signal(i));
            if Signals::RUN.contains(i) || info.held {
                assert_eq!(a.to_bits(), b.to_bits(), "{}", info.name);
            } else {
                assert!(b.is_nan(), "{}", info.name);
            }
        }
        assert!(modal.reader::<4>(Signals::ALL).is_none());
    }

    /// The loop gives the same bits compiled for this processor's widest
    /// SIMD and for the baseline instruction set, so a sample's result does
    /// not depend on the machine that runs it.
    #[test]
    fn the_loop_is_the_same_on_every_simd_width() {
        let mut cfg = paper(Method::Proposed);
        cfg.t_end = 1.0;
        let run = |baseline: bool| {
            BASELINE_ONLY.with(|b| b.set(baseline));
            // The shared forcing is computed again, in this width.
            FORCINGS.clear();
            let stop = AtomicBool::new(false);
            let r = run_modal(0, &cfg, &MetricSettings::DEFAULT, true, &stop, &|| false);
            BASELINE_ONLY.with(|b| b.set(false));
            r.expect("the modal engine applies to the paper's preset")
        };
        let (wide, base) = (run(false), run(true));
        assert!(wide.status.is_ok(), "{:?}", wide.status);
        let tr = |r: &SampleResult| r.trajectory.clone().expect("kept");
        let (a, b) = (tr(&wide), tr(&base));
        assert!(a.t.len() > 400);
        for (x, y) in [(&a.t, &b.t), (&a.theta, &b.theta), (&a.tip, &b.tip)] {
            assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()));
        }
        assert_eq!(format!("{:?}", wide.metrics), format!("{:?}", base.metrics));
    }
}
