//! The modal sweep engine: batch runs whose plant steps are taken in the
//! eigenbasis of the first-order system ([`modal`]), with the disturbance's
//! modal forcing computed once for every sample that shares the plant, grid,
//! step, horizon and disturbance, and only t, theta and the tip recorded.
//!
//! Where it applies (per sample, from its configuration alone): the
//! exponential scheme, the continuous-time loop (`ts = None`) closed
//! implicitly (a controller with [`Controller::command`]), a plant whose
//! eigenbasis is sound ([`modal::Modal::new`]; not a plant without damping).
//! Every other sample, and every sample whose configuration is refused, runs
//! the present path ([`crate::sweep::run_batch`]'s), so the engine runs every
//! scenario the single run does. The loop is the one of
//! [`crate::Simulation`]: the same [`coupling::Loop`] solve, the same
//! [`ActuatorChain`] (quantizer state, rate-dependent drive), the same
//! controller calls in the same order; only the plant's numbers differ from
//! the dense step's, by rounding (measured in `tests/batch.rs` and
//! benches/README.md).
//!
//! A sample's result depends only on its configuration: the shared forcing
//! is a function of (plant, grid, dt, steps, disturbance) computed the same
//! way whoever computes it, so not on the batch it lands in nor on the
//! thread count. A single sample's trajectory in these numerics is the row
//! of a batch of one with `keep_trajectory`.

pub mod modal;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::actuator::{ActuatorChain, ActuatorOutput, StepRate};
use crate::cache::Recent;
use crate::control::{Controller, HeldSignals, Measurement, Signals};
use crate::coupling;
use crate::disturbance::Disturbance;
use crate::error::{FmError, FmResult, Num};
use crate::integrate::Scheme;
use crate::metrics::MetricSettings;
use crate::sim::{Parts, SimConfig, DIVERGENCE_TIP_LENGTHS, POLL_STEPS};
use crate::sweep::{self, BatchInput, SampleResult};

use modal::{Modal, Reader};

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
/// controller and the basis are checked when it is built).
pub fn applies(cfg: &SimConfig) -> bool {
    cfg.scheme == Scheme::Exponential && cfg.ts.is_none() && cfg.sensors.is_none()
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
/// [`Run::steps`] computes them.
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
    let parts = Parts::new(cfg, controller).ok()?;
    // A law that reads the deflection profile runs on the dense path.
    if parts.controller.reads_profile() {
        return None;
    }
    let modal = modal::cached(&parts.beam, cfg.dt)?;
    let start = parts.start_state();
    let m0 = Measurement::of_state(
        &parts.beam,
        &start,
        0.0,
        cfg.theta_d,
        HeldSignals::default(),
    );
    parts.controller.command(&m0)?;
    let shared = if parts.dist.is_zero() {
        None
    } else {
        shared_forcing(cfg, &modal, &parts, parts.n_steps)
    };
    let instants = parts.n_steps / cfg.stride + 2;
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
    let err = Run {
        cfg,
        parts,
        modal: &modal,
        shared: shared.as_deref(),
    }
    .run(m0, &mut rec, polled)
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

/// The recorded instants of a run.
struct Recorded {
    t: Vec<f64>,
    theta: Vec<f64>,
    tip: Vec<f64>,
}

impl Recorded {
    /// Room for `n` instants, or None when the memory cannot hold them.
    fn try_with_capacity(n: usize) -> Option<Self> {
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

/// [`Run::steps`] as a kernel for `pulp` to compile per SIMD width.
struct Steps<'r, 'a> {
    run: &'r mut Run<'a>,
    m0: Measurement,
    rec: &'r mut Recorded,
    cancel: &'r dyn Fn() -> bool,
}

impl pulp::WithSimd for Steps<'_, '_> {
    type Output = FmResult<()>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> FmResult<()> {
        // The signals the controller and the run read: one SIMD vector of
        // them when they fit (the paper's laws read three), all otherwise.
        let reads = self.run.parts.controller.reads().union(Signals::RUN);
        match self.run.modal.reader::<4>(reads) {
            Some(r) => self.run.steps(&r, self.m0, self.rec, self.cancel),
            None => {
                let r = self.run.modal.full_reader();
                self.run.steps(r, self.m0, self.rec, self.cancel)
            }
        }
    }
}

struct Run<'a> {
    cfg: &'a SimConfig,
    parts: Parts,
    modal: &'a Modal,
    shared: Option<&'a Forcing>,
}

impl Run<'_> {
    /// The loop of [`crate::Simulation`] in its implicit mode, from the
    /// measurement `m0` of the initial state, compiled for the widest SIMD
    /// the processor has (chosen at run time; [`modal`]'s kernels give the
    /// same bits on every width).
    fn run(
        &mut self,
        m0: Measurement,
        rec: &mut Recorded,
        cancel: &dyn Fn() -> bool,
    ) -> FmResult<()> {
        simd(Steps {
            run: self,
            m0,
            rec,
            cancel,
        })
    }

    #[inline(always)]
    fn steps<const R: usize>(
        &mut self,
        reader: &Reader<R>,
        m0: Measurement,
        rec: &mut Recorded,
        cancel: &dyn Fn() -> bool,
    ) -> FmResult<()> {
        let dt = self.cfg.dt;
        let stride = self.cfg.stride;
        let theta_d = self.cfg.theta_d;
        let n_steps = self.parts.n_steps;
        let length = self.cfg.plant.length;
        let modal = self.modal;
        let unit = modal.unit;
        let start = self.parts.start_state();
        let mut w = modal.project(&start);
        let controller: &mut dyn Controller = &mut *self.parts.controller;
        let chain: &mut ActuatorChain = &mut self.parts.chain;
        controller.reset();
        chain.reset();
        chain.set_rate(StepRate::at(start.theta_dot));

        // The control update at t = 0, as `Simulation::sample` makes it.
        let signals = controller.update(&m0, dt)?;
        let u_d = signals.u_d;
        if !u_d.is_finite() {
            return Err(FmError::Diverged {
                t: 0.0,
                step: 0,
                what: format!("the controller's command u_d = {}", Num(u_d)),
            });
        }
        let mut act = chain.apply(u_d);
        if !act.tau.is_finite() {
            return Err(FmError::Diverged {
                t: 0.0,
                step: 0,
                what: format!("the actuator's torque tau = {}", Num(act.tau)),
            });
        }
        rec.push(0.0, &m0);

        let m = modal.modes();
        let mut stream = match self.shared {
            Some(_) => None,
            None if self.parts.dist.is_zero() => None,
            None => Some(LoadStream::new(&self.parts.dist, self.parts.beam.n + 1, dt)),
        };
        let mut own = vec![0.0; 2 * m];
        let rate_dependent = chain.rate_dependent();
        let mut warm = coupling::Warm::NONE;
        let mut rate = m0.theta_dot;
        for step in 0..n_steps {
            let t = step as f64 * dt;
            if step % POLL_STEPS == 0 && step > 0 && cancel() {
                return Err(FmError::Cancelled { t });
            }
            let forcing = match (self.shared, stream.as_mut()) {
                (Some(f), _) => {
                    let row = &f.values[step * 2 * f.modes..(step + 1) * 2 * f.modes];
                    Some(row.split_at(m))
                }
                (None, Some(s)) => {
                    let (re, im) = own.split_at_mut(m);
                    modal.load_forcing(s.next(step), re, im);
                    Some(own.split_at(m))
                }
                (None, None) => None,
            };
            modal.free_step(&mut w, forcing);
            let base = reader.measure(&w, t + dt, theta_d, HeldSignals { tau: act.tau });
            if rate_dependent {
                chain.set_rate(StepRate {
                    start: rate,
                    end0: base.theta_dot,
                    unit: unit.theta_dot,
                });
            }
            let (sol, next) = coupling::Loop {
                controller: &*controller,
                chain,
                base,
                unit,
                step: step + 1,
                profile: None,
            }
            .solve(&warm)?;
            modal.add_torque(&mut w, sol.tau);
            let end = base.shifted(&unit, sol.tau);
            warm = coupling::Warm {
                reach: 2.0 * (sol.tau - act.tau).abs(),
                rates: [warm.rates[1], end.theta_dot],
                ..next
            };
            let signals = controller.update(&end, dt)?;
            chain.apply(sol.threshold.unwrap_or(signals.u_d));
            act = ActuatorOutput {
                u_d: signals.u_d,
                v: sol.v,
                tau: sol.tau,
            };
            rate = end.theta_dot;
            if !(end.theta.is_finite() && end.theta_dot.is_finite() && end.tip.is_finite())
                || end.tip.abs() > DIVERGENCE_TIP_LENGTHS * length
            {
                return Err(FmError::Diverged {
                    t: t + dt,
                    step: step + 1,
                    what: format!(
                        "theta = {}, theta_dot = {}, alpha(L) = {}",
                        Num(end.theta),
                        Num(end.theta_dot),
                        Num(end.tip)
                    ),
                });
            }
            if (step + 1) % stride == 0 || step + 1 == n_steps {
                rec.push((step + 1) as f64 * dt, &end);
            }
        }
        Ok(())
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
    }

    /// A reader of some signals gives them with the bits of the reader of
    /// every signal, and NaN for the others; it refuses more signals than
    /// it has lanes.
    #[test]
    fn a_reader_of_some_signals_reads_them_as_the_full_one() {
        let cfg = paper(Method::Proposed);
        let beam = crate::beam::Beam::new(&cfg.plant, cfg.n_nodes, cfg.discretization).unwrap();
        let modal = modal::cached(&beam, cfg.dt).unwrap();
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
