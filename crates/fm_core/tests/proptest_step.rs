//! Property tests of the run loop over arbitrary configurations: plant
//! parameters, grid sizes, steps, horizons, strides, control periods, initial
//! states, disturbances, actuator chains and controller gains, inside and far
//! outside their valid ranges (NaN, infinities, 1e300, subnormals, negative).
//!
//! `Simulation::new` and `run` either succeed with every recorded value finite
//! or return one of the documented errors: `InvalidParameter` naming a config
//! field, `UnstableStep` (explicit scheme, with `dt >= dt_max`), `Diverged`
//! (with a time on the step grid) or `OutputTooLarge`. Never a panic. A config
//! made only of plausible values is never rejected, and a parameter error
//! never blames the paper's initial shape for the plant's fault.
//!
//! Grids and horizons are small so that the cases run in seconds in a debug
//! build; runs that would take more than a bounded number of node-steps are
//! only constructed, not run.

use fm_core::actuator::{
    ActuatorConfig, DeadZoneConfig, LogLevels, QuantizerConfig, UniformParams,
};
use fm_core::beam::Discretization;
use fm_core::control::{
    AdaptiveParams, ControllerConfig, OpenLoopParams, PidParams, ProposedParams, Torque,
};
use fm_core::disturbance::DisturbanceConfig;
use fm_core::disturbance::{Separable, SineSeries};
use fm_core::plant::Damping;
use fm_core::signals::{Layout, Signal};
use fm_core::sim::InitialState;
use fm_core::{FmError, Plant, Scheme, SimConfig, SimOutput, Simulation};
mod common;

use common::config;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Largest run actually stepped, in steps times nodes.
const RUN_BUDGET: usize = 60_000;

const SPECIAL: [f64; 14] = [
    0.0,
    -0.0,
    5e-324,
    f64::MIN_POSITIVE,
    1e-300,
    -1.0,
    1e300,
    -1e300,
    f64::MAX,
    -f64::MAX,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
    1e13,
];

/// Any magnitude with either sign, and the IEEE specials.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => (-323.5..308.25f64, any::<bool>()).prop_map(|(e, neg)| {
            let x = 10f64.powf(e);
            if neg { -x } else { x }
        }),
        2 => prop::sample::select(SPECIAL.to_vec()),
    ]
}

/// `good` with weight `odds` and `bad` with weight 1; only `good` when `tame`.
fn pick<T: std::fmt::Debug + 'static>(
    tame: bool,
    odds: u32,
    good: BoxedStrategy<T>,
    bad: BoxedStrategy<T>,
) -> BoxedStrategy<T> {
    if tame {
        good
    } else {
        prop_oneof![odds => good, 1 => bad].boxed()
    }
}

/// A value near `nominal` (within a factor 10 either way), or, one time in
/// `1 + odds` unless `tame`, anything at all. Gives the value and whether it
/// is plausible.
fn around(tame: bool, nominal: f64, odds: u32) -> BoxedStrategy<(f64, bool)> {
    pick(
        tame,
        odds,
        (-1.0..1.0f64)
            .prop_map(move |e| (nominal * 10f64.powf(e), true))
            .boxed(),
        wild().prop_map(|x| (x, false)).boxed(),
    )
}

/// A gain: usually near its nominal value, sometimes wild.
fn gain(tame: bool, nominal: f64) -> BoxedStrategy<(f64, bool)> {
    around(tame, nominal, 10)
}

/// Plant parameters: wild rarely, since any of six wild ones ends the case at
/// construction.
const PLANT_ODDS: u32 = 24;

/// `nominal`-ish, or exactly 0 (valid for the parameters that allow it).
fn or_zero(tame: bool, nominal: f64) -> BoxedStrategy<(f64, bool)> {
    prop_oneof![4 => around(tame, nominal, PLANT_ODDS), 1 => Just((0.0, true))].boxed()
}

#[derive(Debug, Clone)]
struct Case {
    cfg: SimConfig,
    /// Every value drawn from its plausible range.
    plausible: bool,
    /// The initial state is the paper's shape on this plant's grid.
    paper_initial: bool,
}

fn plant(tame: bool) -> BoxedStrategy<(Plant, bool)> {
    (
        around(tame, 0.419, PLANT_ODDS),
        around(tame, 0.157, PLANT_ODDS),
        or_zero(tame, 0.01),
        around(tame, 0.0038, PLANT_ODDS),
        or_zero(tame, 0.02),
        around(tame, 0.1, PLANT_ODDS),
        any::<bool>(),
    )
        .prop_map(|(l, ei, t, i, c, rho, structural)| {
            let ok = l.1 && ei.1 && t.1 && i.1 && c.1 && rho.1;
            let plant = Plant {
                length: l.0,
                ei: ei.0,
                tension: t.0,
                hub_inertia: i.0,
                c: c.0,
                rho: rho.0,
                damping: if structural {
                    Damping::Structural
                } else {
                    Damping::Absolute
                },
            };
            (plant, ok)
        })
        .boxed()
}

fn controller(tame: bool) -> BoxedStrategy<(ControllerConfig, bool)> {
    let g = |x| gain(tame, x);
    let pid = (g(20.0), g(0.01), g(5.0))
        .prop_map(|(kp, ki, kd)| {
            let c = ControllerConfig::Pid(PidParams {
                kp: kp.0,
                ki: ki.0,
                kd: kd.0,
            });
            (c, kp.1 && ki.1 && kd.1)
        })
        .boxed();
    let adaptive = (g(1.8), g(0.01), g(0.02), g(4.7), g(0.1), g(0.1))
        .prop_map(|(k, k1, beta, k_theta, a, t0)| {
            let c = ControllerConfig::Adaptive(AdaptiveParams {
                k: k.0,
                k1: k1.0,
                beta: beta.0,
                k_theta: k_theta.0,
                a1: a.0,
                a2: a.0,
                a3: 0.1,
                a4: 0.1,
                t_hat0: t0.0,
                i_hat0: 0.0,
            });
            (c, k.1 && k1.1 && beta.1 && k_theta.1 && a.1 && t0.1)
        })
        .boxed();
    let proposed = (g(10.0), g(90.0), g(0.18), g(0.01), g(0.01), g(0.1), g(1.0))
        .prop_map(|(k, k_theta, beta, o2, w, mu, e1)| {
            let c = ControllerConfig::Proposed(ProposedParams {
                k: k.0,
                k_theta: k_theta.0,
                beta: beta.0,
                k1: 0.1,
                o2: o2.0,
                w: w.0,
                mu: [1.0, 0.01, mu.0, 0.1, 0.1, mu.0, 0.1, 0.1],
                e1_hat0: e1.0,
                i_hat0: 0.0,
                r_hat0: 0.0,
                t_hat0: 0.0,
            });
            (c, k.1 && k_theta.1 && beta.1 && o2.1 && w.1 && mu.1 && e1.1)
        })
        .boxed();
    let constant = g(0.5)
        .prop_map(|v| {
            let torque = Torque::Constant(v.0);
            (
                ControllerConfig::OpenLoop(OpenLoopParams { torque, dt: None }),
                v.1,
            )
        })
        .boxed();
    let good = prop_oneof![
        Just((ControllerConfig::None(Default::default()), true)),
        pid,
        adaptive,
        proposed,
        constant
    ]
    .boxed();
    // A sampled series may be too short for the horizon: a legitimate error,
    // so never plausible.
    let samples = (g(1e-3), prop::collection::vec(-1.0..1.0f64, 0..40))
        .prop_map(|(dt, values)| {
            let torque = Torque::Samples(values);
            (
                ControllerConfig::OpenLoop(OpenLoopParams {
                    torque,
                    dt: Some(dt.0),
                }),
                false,
            )
        })
        .boxed();
    pick(tame, 5, good, samples)
}

fn actuator(tame: bool) -> BoxedStrategy<(ActuatorConfig, bool)> {
    let eps = pick(
        tame,
        4,
        (0.05..0.95f64).prop_map(|e| (e, true)).boxed(),
        wild().prop_map(|e| (e, false)).boxed(),
    );
    let quantizer = prop_oneof![
        2 => Just((None, true)),
        2 => (around(tame, 0.02, 6), eps).prop_map(|(u, e)| {
            let q = QuantizerConfig::Hysteresis(LogLevels { u_min: u.0, eps: e.0 });
            (Some(q), u.1 && e.1)
        }),
        1 => (around(tame, 0.02, 6), 0.05..0.95f64).prop_map(|(u, eps)| {
            (Some(QuantizerConfig::Logarithmic(LogLevels { u_min: u.0, eps })), u.1)
        }),
        1 => around(tame, 0.01, 6)
            .prop_map(|s| (Some(QuantizerConfig::Uniform(UniformParams { step: s.0 })), s.1)),
    ];
    let dead_zone = prop_oneof![
        2 => Just((None, true)),
        2 => (around(tame, 1.0, 6), around(tame, 0.2, 6), around(tame, 0.2, 6)).prop_map(
            |(g, l1, l2)| {
                let d = DeadZoneConfig { g: g.0, l1: l1.0, l2: -l2.0, one_sided: false };
                (Some(d), g.1 && l1.1 && l2.1)
            }
        ),
    ];
    (quantizer, dead_zone)
        .prop_map(|(q, d)| {
            let a = ActuatorConfig {
                quantizer: q.0,
                dead_zone: d.0,
                ..Default::default()
            };
            (a, q.1 && d.1)
        })
        .boxed()
}

fn disturbance(tame: bool) -> BoxedStrategy<(DisturbanceConfig, bool)> {
    let good = prop_oneof![
        2 => Just((DisturbanceConfig::paper(), true)),
        1 => Just((DisturbanceConfig::None(Default::default()), true)),
    ]
    .boxed();
    let sines = (wild(), wild(), wild()).prop_map(|(offset, omega, scale)| {
        let amplitudes = vec![1.0, omega];
        let d = DisturbanceConfig::SineSeries(SineSeries {
            offset,
            amplitudes,
            omega,
            scale,
        });
        (d, false)
    });
    let series = || prop::collection::vec(-1.0..1.0f64, 0..30);
    let separable = (series(), gain(false, 1e-3), series()).prop_map(|(profile, dt, series)| {
        (
            DisturbanceConfig::Separable(Separable {
                profile,
                dt: dt.0,
                series,
            }),
            false,
        )
    });
    pick(tame, 3, good, prop_oneof![sines, separable].boxed())
}

fn initial(tame: bool, plant: Plant, n: usize) -> BoxedStrategy<(InitialState, bool)> {
    let paper = Just((InitialState::paper(&plant, n.min(1 << 16)), true)).boxed();
    let len = n.saturating_add(1).min(64);
    let values = |lo: f64| prop::collection::vec(prop_oneof![3 => lo..-lo, 1 => wild()], len);
    let any_state = (values(-0.1), values(-1.0), wild(), wild(), any::<bool>())
        .prop_map(|(mut alpha, mut alpha_dot, theta, theta_dot, clamp)| {
            if clamp {
                alpha[0] = 0.0;
                alpha_dot[0] = 0.0;
            }
            let s = InitialState {
                alpha,
                alpha_dot,
                theta,
                theta_dot,
                alpha_z: None,
                alpha_dot_z: None,
            };
            (s, false)
        })
        .boxed();
    pick(tame, 4, paper, any_state)
}

fn case(tame: bool) -> BoxedStrategy<Case> {
    let grid = pick(
        tame,
        8,
        (4usize..24).prop_map(|n| (n, true)).boxed(),
        prop_oneof![
            (0usize..4).prop_map(|n| (n, false)),
            prop::sample::select(vec![1_000_001usize, usize::MAX]).prop_map(|n| (n, false)),
        ]
        .boxed(),
    );
    let dt = around(tame, 1e-4, 6);
    // The horizon as a step count, or as anything at all.
    let horizon = pick(
        tame,
        6,
        (0usize..300).prop_map(|k| (Some(k), f64::NAN)).boxed(),
        wild().prop_map(|t| (None, t)).boxed(),
    );
    let stride = pick(
        tame,
        6,
        (1usize..40).boxed(),
        prop::sample::select(vec![0, usize::MAX]).boxed(),
    );
    // A control period as a multiple of dt, or anything at all.
    let ts = pick(
        tame,
        5,
        prop_oneof![
            Just((None, true)),
            (1usize..20).prop_map(|m| (Some(m as f64), true))
        ]
        .boxed(),
        wild().prop_map(|x| (Some(x), false)).boxed(),
    );
    let scheme = pick(
        tame,
        4,
        Just(Scheme::Implicit).boxed(),
        prop_oneof![Just(Scheme::Explicit), Just(Scheme::Exponential)].boxed(),
    );
    let theta_d = pick(
        tame,
        5,
        (-1.0..1.0f64).prop_map(|x| (x, true)).boxed(),
        wild().prop_map(|x| (x, false)).boxed(),
    );
    let max_bytes = pick(tame, 8, Just(2u64 << 30).boxed(), (0u64..100_000).boxed());
    let misc = (
        scheme,
        theta_d,
        any::<bool>(),
        any::<bool>(),
        max_bytes,
        any::<bool>(),
    );
    (plant(tame), grid, dt, horizon, stride, ts, misc)
        .prop_flat_map(move |(plant, grid, dt, horizon, stride, ts, misc)| {
            (
                Just((plant, grid, dt, horizon, stride, ts, misc)),
                initial(tame, plant.0, grid.0),
                disturbance(tame),
                controller(tame),
                actuator(tame),
            )
        })
        .prop_map(
            |((plant, grid, dt, horizon, stride, ts, misc), init, dist, ctl, act)| {
                let (scheme, theta_d, energy_balance, store_profile, max_output_bytes, hermite) =
                    misc;
                let t_end = match horizon.0 {
                    Some(k) => k as f64 * dt.0,
                    None => horizon.1,
                };
                let ts_value = match ts {
                    (Some(m), true) => Some(m * dt.0),
                    (other, _) => other,
                };
                let plausible = plant.1
                    && grid.1
                    && dt.1
                    && horizon.0.is_some()
                    && (1..40).contains(&stride)
                    && ts.1
                    && theta_d.1
                    && init.1
                    && dist.1
                    && ctl.1
                    && act.1
                    && max_output_bytes == 2 << 30
                    && scheme == Scheme::Implicit;
                let cfg = SimConfig {
                    plant: plant.0,
                    n_nodes: grid.0,
                    dt: dt.0,
                    t_end,
                    scheme,
                    discretization: if hermite {
                        Discretization::Hermite
                    } else {
                        Discretization::FiniteDifference
                    },
                    stride,
                    initial: init.0.into(),
                    disturbance: dist.0,
                    controller: ctl.0,
                    // The rig's stages are checked by their own tests
                    // (sensors.rs, drive.rs, saturation.rs, tests/scenarios/test_rig.py).
                    command_gain: 1.0,
                    chain: act.0.order.names(),
                    saturation: None,
                    sensors: None,
                    quantizer: act.0.quantizer,
                    dead_zone: act.0.dead_zone,
                    drive: act.0.drive,
                    theta_d: theta_d.0,
                    ts: ts_value,
                    energy_balance,
                    store_profile,
                    max_output_bytes,
                    name: String::new(),
                };
                Case {
                    cfg,
                    plausible,
                    paper_initial: init.1,
                }
            },
        )
        .boxed()
}

/// Top-level fields of `SimConfig` a parameter error may name.
const FIELDS: [&str; 10] = [
    "plant.",
    "n_nodes",
    "dt",
    "t_end",
    "stride",
    "initial.",
    "disturbance.",
    "controller.",
    "theta_d",
    "ts",
];

fn names_a_field(name: &str) -> bool {
    FIELDS
        .iter()
        .any(|f| name == f.trim_end_matches('.') || (f.ends_with('.') && name.starts_with(f)))
        || name.starts_with("quantizer.")
        || name.starts_with("dead_zone.")
}

fn check_construction_error(c: &Case, e: &FmError) -> Result<(), TestCaseError> {
    let cfg = &c.cfg;
    match e {
        FmError::InvalidParameter {
            name,
            value,
            reason,
        } => {
            prop_assert!(names_a_field(name), "unknown field `{}`: {}", name, e);
            // A message is for reading: numbers in it are short.
            prop_assert!(
                value.len() <= 80 && reason.len() <= 400,
                "overlong message: {}",
                e
            );
            if c.paper_initial {
                prop_assert!(
                    !name.starts_with("initial."),
                    "blames the paper's initial shape for the plant {:?}: {}",
                    cfg.plant,
                    e
                );
            }
        }
        FmError::UnstableStep { dt, dt_max } => {
            prop_assert_eq!(cfg.scheme, Scheme::Explicit);
            prop_assert!(
                dt_max.is_finite() && *dt_max > 0.0 && *dt >= *dt_max,
                "{}",
                e
            );
        }
        FmError::OutputTooLarge {
            bytes_needed,
            bytes_limit,
        } => {
            prop_assert_eq!(*bytes_limit, cfg.max_output_bytes);
            prop_assert!(bytes_needed > bytes_limit);
        }
        other => return Err(TestCaseError::fail(format!("at construction: {other}"))),
    }
    if c.plausible {
        return Err(TestCaseError::fail(format!(
            "a plausible config was rejected: {e}"
        )));
    }
    Ok(())
}

/// Every recorded signal of the core's table, as (signal, values).
fn signals(o: &SimOutput) -> Vec<(&'static Signal, &[f64])> {
    o.columns()
}

fn check_recorded(c: &Case, o: &SimOutput) -> Result<(), TestCaseError> {
    for (s, v) in signals(o) {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(TestCaseError::fail(format!(
                "recorded {}[{i}] = {} for {:?}",
                s.name, v[i], c.cfg
            )));
        }
    }
    let rows = o.t.len();
    prop_assert!(o.t.windows(2).all(|w| w[0] < w[1]), "times not increasing");
    let layout = Layout::new(
        o.n_steps,
        c.cfg.stride,
        c.cfg.n_nodes,
        c.cfg.store_profile,
        c.cfg.energy_balance,
    );
    for (s, v) in o.columns() {
        prop_assert_eq!(
            v.len(),
            rows * layout.width(s),
            "{} has the wrong length",
            s.name
        );
    }
    Ok(())
}

fn check_case(c: &Case) -> Result<(), TestCaseError> {
    let cfg = &c.cfg;
    let mut sim = match Simulation::new(cfg) {
        Ok(s) => s,
        Err(e) => return check_construction_error(c, &e),
    };
    if sim.n_steps().saturating_mul(cfg.n_nodes + 1) > RUN_BUDGET {
        return Ok(());
    }
    let n_steps = sim.n_steps();
    let (out, err) = sim.run_keep(&|| false);
    check_recorded(c, &out)?;
    match err {
        None => {
            prop_assert_eq!(out.n_steps, n_steps);
            let last = out.t.last().copied().unwrap_or(f64::NAN);
            prop_assert!((last - n_steps as f64 * cfg.dt).abs() <= 1e-12 * last.abs());
        }
        Some(FmError::Diverged { t, step, .. }) => {
            prop_assert!(c.cfg.plant.length.is_finite());
            prop_assert!(step <= n_steps, "step {} of {}", step, n_steps);
            let at = step as f64 * cfg.dt;
            prop_assert!((t - at).abs() <= 1e-12 * at, "t = {} at step {}", t, step);
        }
        Some(e) => return Err(TestCaseError::fail(format!("while running: {e}"))),
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(2048))]

    #[test]
    fn any_config_runs_finite_or_fails_with_a_documented_error(c in case(false)) {
        check_case(&c)?;
    }
}

proptest! {
    #![proptest_config(config(256))]

    /// Plausible configs only: never rejected, always finite.
    #[test]
    fn plausible_configs_are_accepted(c in case(true)) {
        prop_assert!(c.plausible);
        check_case(&c)?;
        prop_assert!(Simulation::new(&c.cfg).is_ok());
    }
}
