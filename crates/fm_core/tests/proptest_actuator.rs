//! Property tests of the actuator chain, eqs. (5)-(6), over arbitrary
//! parameters and input sequences, extreme values included (subnormals,
//! 1e300, f64::MAX, negative values, infinities, NaN; the Rust API accepts all
//! of them, the Python one refuses non-finite inputs).
//!
//! Construction either succeeds or returns `InvalidParameter` naming the
//! offending parameter; a built stage never panics, never hangs (every
//! sequence runs under a watchdog) and keeps the properties of docs/user_guide/model.md
//! section 2.
//!
//! The sector bound checked for the hysteresis quantizer is the one eq. (5) is
//! built for: `|Q(u) - u| <= delta |u|` whenever `|u| >= u_min`, with
//! `delta = (1 - eps)/(1 + eps)`, i.e. `(1 - delta)|u| <= |Q(u)| <= (1 + delta)|u|`
//! with the sign of `u`. (Since `delta < 1 - eps`, this is tighter than the
//! same statement with `eps` in place of `delta`.) It follows from the
//! threshold table: every non-zero output `y` is held exactly while
//! `|y|/(1 + delta) <= |u| <= |y|/(1 - delta)`, which is also checked.

use std::sync::mpsc;
use std::thread;
use std::time::Duration;

use fm_core::actuator::{
    ActuatorChain, ActuatorConfig, DeadZone, DeadZoneConfig, HysteresisQuantizer, LogLevels,
    Quantizer, QuantizerConfig, UniformParams, MAX_EPS,
};
use fm_core::FmError;
mod common;

use common::config;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Relative slack for rounding in the computed levels and thresholds. A level
/// far up the grid is a product of up to a dozen rounded factors (see
/// `Levels::u_by_parts`), so a few tens of ulps; this only matters when `eps`
/// is within ~1e-13 of 1, where `delta` itself is that small.
const ROUND: f64 = 64.0 * f64::EPSILON;

/// Absolute slack for values in the subnormal range, which carry fewer bits.
const TINY: f64 = 4.0 * 5e-324;

/// A sequence that has not finished by then is taken to hang. A sequence is at
/// most a few hundred O(log)-cost updates, microseconds even in a debug build.
const WATCHDOG: Duration = Duration::from_secs(20);

const SPECIAL: [f64; 19] = [
    0.0,
    -0.0,
    5e-324,
    -5e-324,
    f64::MIN_POSITIVE,
    1e-300,
    0.5,
    1.0,
    -1.0,
    1.0 - f64::EPSILON / 2.0,
    1.0 - f64::EPSILON,
    1.0 + f64::EPSILON,
    2.0,
    1e300,
    f64::MAX,
    -f64::MAX,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
];

/// Any magnitude from subnormal to f64::MAX with either sign, the IEEE
/// specials, values next to 0 and 1, and proptest's own mix of classes.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => (-323.5..308.25f64, any::<bool>()).prop_map(|(e, neg)| {
            let x = 10f64.powf(e);
            if neg { -x } else { x }
        }),
        2 => prop::sample::select(SPECIAL.to_vec()),
        1 => any::<f64>(),
    ]
}

/// A smallest level: mostly plausible, often extreme or invalid.
fn u_min() -> impl Strategy<Value = f64> {
    prop_oneof![2 => 1e-4..10.0f64, 2 => wild()]
}

/// A level ratio: mostly valid (including within 1e-300 of 0 and 1e-12 of 1),
/// often not (within 1e-12 of 1, and wild values).
fn eps() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => 0.01..0.99f64,
        1 => (-12.0..-1.0f64).prop_map(|e| 1.0 - 10f64.powf(e)),
        1 => Just(MAX_EPS),
        1 => (-16.5..-12.0f64).prop_map(|e| 1.0 - 10f64.powf(e)),
        1 => (-320.0..-1.0f64).prop_map(|e| 10f64.powf(e)),
        2 => wild(),
    ]
}

/// One input of a sequence, before scaling to the quantizer's levels.
#[derive(Debug, Clone, Copy)]
enum Input {
    /// Any value, independent of the parameters.
    Raw(f64),
    /// `sign * u_min * 10^x`: near the quantizer's own levels and thresholds.
    Scaled(f64, bool),
    /// The previous input again.
    Repeat,
}

fn input() -> impl Strategy<Value = Input> {
    prop_oneof![
        2 => wild().prop_map(Input::Raw),
        5 => (-2.0..6.0f64, any::<bool>()).prop_map(|(x, neg)| Input::Scaled(x, neg)),
        1 => Just(Input::Repeat),
    ]
}

fn inputs() -> impl Strategy<Value = Vec<Input>> {
    prop::collection::vec(input(), 1..64)
}

fn materialise(inputs: &[Input], scale: f64) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(inputs.len());
    for i in inputs {
        let u = match *i {
            Input::Raw(x) => x,
            Input::Scaled(x, neg) => {
                let a = scale * 10f64.powf(x);
                if neg {
                    -a
                } else {
                    a
                }
            }
            Input::Repeat => out.last().copied().unwrap_or(0.0),
        };
        out.push(u);
    }
    out
}

/// Runs `f` on a worker thread; a panic or a hang is a test failure.
fn watched<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Result<T, TestCaseError> {
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(WATCHDOG).map_err(|e| match e {
        mpsc::RecvTimeoutError::Timeout => {
            TestCaseError::fail(format!("no result within {WATCHDOG:?}: hangs"))
        }
        mpsc::RecvTimeoutError::Disconnected => TestCaseError::fail("panicked"),
    })
}

fn invalid_name<T>(r: &Result<T, FmError>) -> Option<&str> {
    match r {
        Err(FmError::InvalidParameter { name, .. }) => Some(name),
        _ => None,
    }
}

/// The documented ranges: `u_min > 0` finite, `0 < eps <= MAX_EPS = 1 - 1e-12`;
/// the first bad parameter is the one named.
fn expected_level_error(u_min: f64, eps: f64) -> Option<&'static str> {
    if !(u_min.is_finite() && u_min > 0.0) {
        Some("q.u_min")
    } else if !(eps.is_finite() && eps > 0.0 && eps <= MAX_EPS) {
        Some("q.eps")
    } else {
        None
    }
}

fn check_construction<T: std::fmt::Debug>(
    r: &Result<T, FmError>,
    expected: Option<&str>,
) -> Result<(), TestCaseError> {
    match (r, expected) {
        (Ok(_), None) => Ok(()),
        (Err(_), Some(want)) => {
            prop_assert_eq!(invalid_name(r), Some(want), "got {:?}", r);
            Ok(())
        }
        (Ok(q), Some(want)) => Err(TestCaseError::fail(format!(
            "accepted although `{want}` is out of range: {q:?}"
        ))),
        (Err(e), None) => Err(TestCaseError::fail(format!(
            "rejected valid parameters: {e}"
        ))),
    }
}

fn delta_of(eps: f64) -> f64 {
    (1.0 - eps) / (1.0 + eps)
}

/// `ln` of the magnitude of state `s` of the hysteresis quantizer, computed
/// independently of the crate from the level set: `u_i = eps^(1-i) u_min` for
/// `s = 2i - 1`, `u_i (1 + delta)` for `s = 2i`.
fn ln_level(u_min: f64, eps: f64, s: i64) -> f64 {
    let i = (s + 1) / 2;
    let base = u_min.ln() - (i - 1) as f64 * eps.ln();
    if s % 2 == 1 {
        base
    } else {
        base + delta_of(eps).ln_1p()
    }
}

/// One update of a hysteresis quantizer, as observed from outside.
#[derive(Debug, Clone, Copy)]
struct Obs {
    u: f64,
    y: f64,
    state: i64,
}

fn trace(q: HysteresisQuantizer, us: Vec<f64>) -> Result<Vec<Obs>, TestCaseError> {
    watched(move || {
        let mut q = q;
        us.iter()
            .map(|&u| {
                let y = q.apply(u);
                Obs {
                    u,
                    y,
                    state: q.state_index(),
                }
            })
            .collect()
    })
}

fn build_hysteresis(u_min: f64, eps: f64) -> Result<Option<HysteresisQuantizer>, TestCaseError> {
    let r = (QuantizerConfig::Hysteresis(LogLevels { u_min, eps })).build("q");
    check_construction(&r, expected_level_error(u_min, eps))?;
    Ok(match r {
        Ok(Quantizer::Hysteresis(q)) => Some(q),
        Ok(other) => return Err(TestCaseError::fail(format!("wrong kind {other:?}"))),
        Err(_) => None,
    })
}

/// The invariants of docs/user_guide/model.md, section 2 along one observed sequence.
fn check_hysteresis_trace(u_min: f64, eps: f64, obs: &[Obs]) -> Result<(), TestCaseError> {
    let delta = delta_of(eps);
    let mut prev_state = 0_i64;
    let mut prev_finite: Option<Obs> = None;
    for o in obs {
        let Obs { u, y, state } = *o;
        if u.is_nan() {
            prop_assert!(y.is_nan(), "NaN input gave {}", y);
            prop_assert_eq!(state, prev_state, "NaN input moved the state");
            continue;
        }
        prop_assert!(y.is_finite(), "u = {:e} gave non-finite {}", u, y);
        prop_assert!(
            y == 0.0 || y.signum() == u.signum(),
            "sign: u = {:e}, y = {:e}",
            u,
            y
        );
        prop_assert!(state >= 0);
        prop_assert_eq!(state == 0, y == 0.0, "state {} but y = {:e}", state, y);
        let a = u.abs();
        if a >= u_min && a.is_finite() {
            // eq. (5)'s sector: |Q(u) - u| <= delta |u|.
            let err = (y - u).abs();
            prop_assert!(
                err <= delta * a * (1.0 + 1e-9) + ROUND * a + TINY,
                "sector: u = {:e}, y = {:e}, |y-u|/|u| = {:e} > delta = {:e}",
                u,
                y,
                err / a,
                delta
            );
        } else if a < u_min {
            prop_assert!(
                y == 0.0 || y.abs() == u_min,
                "below u_min: u = {:e}, y = {:e}",
                u,
                y
            );
        }
        if y != 0.0 {
            // The output is the level of its state (saturated at f64::MAX).
            let want = ln_level(u_min, eps, state);
            let got = y.abs();
            if got == f64::MAX {
                prop_assert!(want >= f64::MAX.ln() - 1e-9 * want.abs(), "saturated early");
            } else if got < 1e-290 {
                // Few significant bits down here: compare values, not logarithms
                // (exp of the logarithm is good to ~1e-13).
                let w = want.exp();
                prop_assert!(
                    (got - w).abs() <= 1e-12 * w + TINY,
                    "state {} has level {:e} but output {:e}",
                    state,
                    w,
                    got
                );
            } else {
                prop_assert!(
                    (got.ln() - want).abs() <= 1e-9 * want.abs().max(1.0),
                    "state {} has level e^{} but output e^{}",
                    state,
                    want,
                    got.ln()
                );
            }
        }
        if let Some(p) = prev_finite {
            if p.u == u {
                prop_assert_eq!(y, p.y, "held input {:e} changed the output", u);
            }
            if u.signum() == p.u.signum() && p.y != 0.0 {
                // Monotone in the state: rising |u| never lowers it, falling never raises it.
                if a > p.u.abs() {
                    prop_assert!(state >= p.state, "rising |u| lowered the state");
                } else if a < p.u.abs() {
                    prop_assert!(state <= p.state, "falling |u| raised the state");
                }
            }
        }
        prev_state = state;
        prev_finite = Some(*o);
    }
    Ok(())
}

/// Inputs strictly inside the holding band of a non-zero output `y`, or None
/// when the band is below float resolution (eps near 1, or levels near the
/// subnormal range, where its edges round onto the thresholds) or saturated.
fn band(y: f64, delta: f64) -> Option<(f64, f64)> {
    let a = y.abs();
    if a < 1e-290 {
        return None;
    }
    let lo = a / (1.0 + delta) * (1.0 + 4.0 * ROUND);
    let hi = a / (1.0 - delta) * (1.0 - 4.0 * ROUND);
    (a < f64::MAX && hi.is_finite() && lo < hi).then_some((lo, hi))
}

proptest! {
    #![proptest_config(config(768))]

    #[test]
    fn hysteresis_is_valid_or_named_and_keeps_its_invariants(
        u_min in u_min(),
        eps in eps(),
        seq in inputs(),
    ) {
        if let Some(q) = build_hysteresis(u_min, eps)? {
            prop_assert!((q.delta() - delta_of(eps)).abs() <= ROUND * delta_of(eps));
            let us = materialise(&seq, u_min);
            let obs = trace(q, us)?;
            check_hysteresis_trace(u_min, eps, &obs)?;
        }
    }

    #[test]
    fn hysteresis_never_chatters_inside_a_band(
        u_min in u_min(),
        eps in eps(),
        prefix in inputs(),
        wiggle in prop::collection::vec(0.0..=1.0f64, 1..64),
    ) {
        let Some(q) = build_hysteresis(u_min, eps)? else { return Ok(()) };
        let delta = q.delta();
        let us = materialise(&prefix, u_min);
        let mut q2 = q;
        for &u in &us {
            q2.apply(u);
        }
        let y = q2.output();
        let Some((lo, hi)) = band(y, delta) else { return Ok(()) };
        let state = q2.state_index();
        // Log-spaced points across the band, in any order: rises and falls.
        let wig: Vec<f64> = wiggle
            .iter()
            .map(|w| y.signum() * (lo.ln() + w * (hi.ln() - lo.ln())).exp().clamp(lo, hi))
            .collect();
        let obs = trace(q2, wig)?;
        for o in &obs {
            prop_assert_eq!(o.y, y, "u = {:e} inside [{:e}, {:e}] switched the output", o.u, lo, hi);
            prop_assert_eq!(o.state, state);
        }
    }

    #[test]
    fn hysteresis_monotone_input_gives_monotone_output(
        u_min in u_min(),
        eps in eps(),
        mut xs in prop::collection::vec(-2.0..8.0f64, 1..64),
        falling in any::<bool>(),
        neg in any::<bool>(),
    ) {
        let Some(q) = build_hysteresis(u_min, eps)? else { return Ok(()) };
        xs.sort_by(|a, b| a.total_cmp(b));
        if falling {
            xs.reverse();
        }
        let s = if neg { -1.0 } else { 1.0 };
        let us: Vec<f64> = xs.iter().map(|x| s * u_min * 10f64.powf(*x)).collect();
        let obs = trace(q, us)?;
        for w in obs.windows(2) {
            let (p, o) = (w[0], w[1]);
            if falling {
                prop_assert!(o.state <= p.state);
                prop_assert!(o.y.abs() <= p.y.abs() * (1.0 + ROUND));
            } else {
                prop_assert!(o.state >= p.state);
                prop_assert!(o.y.abs() >= p.y.abs() * (1.0 - ROUND));
            }
        }
    }

    #[test]
    fn hysteresis_reset_restores_the_initial_state(
        u_min in u_min(),
        eps in eps(),
        seq in inputs(),
    ) {
        let Some(fresh) = build_hysteresis(u_min, eps)? else { return Ok(()) };
        let us = materialise(&seq, u_min);
        let mut q = Quantizer::Hysteresis(fresh.clone());
        for &u in &us {
            q.apply(u);
        }
        q.reset();
        prop_assert_eq!(&q, &Quantizer::Hysteresis(fresh.clone()));
        let again: Vec<f64> = us.iter().map(|&u| q.apply(u)).collect();
        let mut f = fresh;
        let first: Vec<f64> = us.iter().map(|&u| f.apply(u)).collect();
        prop_assert_eq!(format!("{again:?}"), format!("{first:?}"));
    }

    #[test]
    fn logarithmic_is_valid_or_named_memoryless_monotone_and_in_sector(
        u_min in u_min(),
        eps in eps(),
        seq in inputs(),
    ) {
        let r = (QuantizerConfig::Logarithmic(LogLevels { u_min, eps })).build("q");
        check_construction(&r, expected_level_error(u_min, eps))?;
        let Ok(mut q) = r else { return Ok(()) };
        let delta = delta_of(eps);
        let us = materialise(&seq, u_min);
        let ys = watched({
            let mut q = q.clone();
            let us = us.clone();
            move || us.iter().map(|&u| q.apply(u)).collect::<Vec<f64>>()
        })?;
        for (&u, &y) in us.iter().zip(&ys) {
            if u.is_nan() {
                prop_assert!(y.is_nan());
                continue;
            }
            prop_assert!(y.is_finite(), "u = {:e} gave {}", u, y);
            prop_assert_eq!(q.apply(u), y, "not memoryless at u = {:e}", u);
            let a = u.abs();
            if a <= u_min / (1.0 + delta) {
                prop_assert_eq!(y, 0.0, "u = {:e} is in the dead band", u);
                continue;
            }
            prop_assert!(y.signum() == u.signum() && y != 0.0, "u = {:e}, y = {:e}", u, y);
            prop_assert!(y.abs() >= u_min * (1.0 - ROUND), "u = {:e}, y = {:e} below u_min", u, y);
            if a.is_finite() {
                let err = (y - u).abs();
                prop_assert!(
                    err <= delta * a * (1.0 + 1e-9) + ROUND * a + TINY,
                    "sector: u = {:e}, y = {:e}, |y-u|/|u| = {:e} > delta = {:e}",
                    u, y, err / a, delta
                );
            }
        }
        // Monotone non-decreasing in u.
        let mut pairs: Vec<(f64, f64)> =
            us.iter().copied().zip(ys.iter().copied()).filter(|(u, _)| !u.is_nan()).collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in pairs.windows(2) {
            if w[0].0 < w[1].0 {
                prop_assert!(w[0].1 <= w[1].1, "Q({:e}) = {:e} > Q({:e}) = {:e}", w[0].0, w[0].1, w[1].0, w[1].1);
            }
        }
    }

    #[test]
    fn uniform_is_valid_or_named_odd_monotone_and_within_half_a_step(
        step in prop_oneof![2 => 1e-4..10.0f64, 3 => wild()],
        seq in inputs(),
    ) {
        let r = (QuantizerConfig::Uniform(UniformParams { step })).build("q");
        let expected = (!(step.is_finite() && step > 0.0)).then_some("q.step");
        check_construction(&r, expected)?;
        let Ok(q) = r else { return Ok(()) };
        let us = materialise(&seq, step);
        let ys = watched({
            let mut q = q.clone();
            let us = us.clone();
            move || us.iter().map(|&u| q.apply(u)).collect::<Vec<f64>>()
        })?;
        let mut q = q;
        for (&u, &y) in us.iter().zip(&ys) {
            if u.is_nan() {
                prop_assert!(y.is_nan());
                continue;
            }
            prop_assert_eq!(q.apply(-u), -y, "not odd at u = {:e}", u);
            if !u.is_finite() {
                prop_assert_eq!(y, u);
                continue;
            }
            prop_assert!(y.is_finite(), "u = {:e}, step = {:e} gave {}", u, step, y);
            prop_assert!(y == 0.0 || y.signum() == u.signum());
            // Half a step, plus one rounding of u/step and one of the product.
            let bound = 0.5 * step + 4.0 * f64::EPSILON * (u.abs() + step);
            prop_assert!((y - u).abs() <= bound, "u = {:e}, y = {:e}, step = {:e}", u, y, step);
        }
        let mut pairs: Vec<(f64, f64)> =
            us.iter().copied().zip(ys.iter().copied()).filter(|(u, _)| u.is_finite()).collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in pairs.windows(2) {
            // Monotone up to one rounding: where the grid is finer than the
            // floats (|u/step| >= 2^52) the output is u itself.
            let slack = 4.0 * f64::EPSILON * w[1].1.abs().max(w[0].1.abs());
            prop_assert!(w[0].1 <= w[1].1 + slack, "Q({:e}) = {:e} > Q({:e}) = {:e}", w[0].0, w[0].1, w[1].0, w[1].1);
        }
    }
}

/// The documented ranges of eq. (6): `g > 0`; two-sided `l1 > 0 > l2`,
/// one-sided `l1 >= 0 >= l2`; all finite. First bad parameter named.
fn expected_dead_zone_error(c: &DeadZoneConfig) -> Option<&'static str> {
    let fin = |x: f64| x.is_finite();
    if !(fin(c.g) && c.g > 0.0) {
        Some("dz.g")
    } else if !(fin(c.l1) && if c.one_sided { c.l1 >= 0.0 } else { c.l1 > 0.0 }) {
        Some("dz.l1")
    } else if !(fin(c.l2) && if c.one_sided { c.l2 <= 0.0 } else { c.l2 < 0.0 }) {
        Some("dz.l2")
    } else {
        None
    }
}

fn dead_zone_config() -> impl Strategy<Value = DeadZoneConfig> {
    (
        prop_oneof![2 => 0.1..10.0f64, 1 => wild()],
        prop_oneof![2 => 0.0..1.0f64, 1 => wild()],
        prop_oneof![2 => -1.0..=0.0f64, 1 => wild()],
        any::<bool>(),
    )
        .prop_map(|(g, l1, l2, one_sided)| DeadZoneConfig {
            g,
            l1,
            l2,
            one_sided,
        })
}

proptest! {
    #![proptest_config(config(768))]

    #[test]
    fn dead_zone_is_valid_or_named_monotone_zero_in_band_slope_g_outside(
        cfg in dead_zone_config(),
        raw in prop::collection::vec(prop_oneof![3 => -3.0..3.0f64, 1 => wild()], 1..64),
    ) {
        let r = DeadZone::new(&cfg, "dz");
        check_construction(&r, expected_dead_zone_error(&cfg))?;
        let Ok(d) = r else { return Ok(()) };
        let DeadZoneConfig { g, l1, l2, .. } = cfg;
        // The band edges themselves, and points next to them.
        let mut vs = raw;
        vs.extend([l1, l2, l1 + l1.abs() * 1e-9, l2 - l2.abs() * 1e-9, 0.0, -0.0]);
        let mut pts = Vec::with_capacity(vs.len());
        for &v in &vs {
            let y = d.apply(v);
            if v.is_nan() {
                prop_assert!(y.is_nan());
                continue;
            }
            prop_assert!(!y.is_nan(), "D({:e}) is NaN", v);
            if (l2..=l1).contains(&v) {
                prop_assert_eq!(y, 0.0, "D({:e}) inside [{:e}, {:e}]", v, l2, l1);
            } else if v > l1 {
                prop_assert!(y >= 0.0);
                let want = g * (v - l1);
                prop_assert!((y - want).abs() <= 2.0 * f64::EPSILON * want.abs() + TINY || y == want);
            } else {
                prop_assert!(y <= 0.0);
                let want = g * (v - l2);
                prop_assert!((y - want).abs() <= 2.0 * f64::EPSILON * want.abs() + TINY || y == want);
            }
            pts.push((v, y));
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in pts.windows(2) {
            prop_assert!(w[0].1 <= w[1].1, "D({:e}) = {:e} > D({:e}) = {:e}", w[0].0, w[0].1, w[1].0, w[1].1);
            // Slope g on each side: the chord between two points on one side.
            let (v0, y0, v1, y1) = (w[0].0, w[0].1, w[1].0, w[1].1);
            let same_side = (v0 > l1 && v1 > l1) || (v0 < l2 && v1 < l2);
            if same_side && v1 > v0 && [v0, v1, y0, y1].iter().all(|x| x.is_finite()) {
                let dv = v1 - v0;
                let dy = y1 - y0;
                let scale = y0.abs().max(y1.abs());
                prop_assert!(
                    (dy - g * dv).abs()
                        <= 8.0 * f64::EPSILON * (scale + g * (v0.abs() + v1.abs() + l1.abs() + l2.abs()))
                            + TINY,
                    "slope between {:e} and {:e}: {:e} vs g = {:e}", v0, v1, dy / dv, g
                );
            }
        }
    }

    #[test]
    fn chain_is_dead_zone_of_quantizer(
        q in prop::option::of((u_min(), eps(), 0..3u8)),
        dz in prop::option::of(dead_zone_config()),
        seq in inputs(),
    ) {
        let qcfg = q.map(|(u_min, eps, kind)| match kind {
            0 => QuantizerConfig::Hysteresis(LogLevels { u_min, eps }),
            1 => QuantizerConfig::Logarithmic(LogLevels { u_min, eps }),
            _ => QuantizerConfig::Uniform(UniformParams { step: u_min }),
        });
        let cfg = ActuatorConfig { quantizer: qcfg, dead_zone: dz, ..Default::default() };
        let chain = ActuatorChain::new(&cfg);
        let qs = qcfg.map(|c| c.build("quantizer")).transpose();
        let ds = dz.map(|c| DeadZone::new(&c, "dead_zone")).transpose();
        let (mut chain, mut qs, ds) = match (chain, qs, ds) {
            (Ok(c), Ok(q), Ok(d)) => (c, q, d),
            (Err(FmError::InvalidParameter { name, .. }), qr, dr) => {
                // The first failing stage is named, with its prefix.
                let want = match (qr, dr) {
                    (Err(FmError::InvalidParameter { name, .. }), _) => name,
                    (Ok(_), Err(FmError::InvalidParameter { name, .. })) => name,
                    other => return Err(TestCaseError::fail(format!("stages disagree: {other:?}"))),
                };
                prop_assert_eq!(name, want);
                return Ok(());
            }
            other => return Err(TestCaseError::fail(format!("chain and stages disagree: {other:?}"))),
        };
        let scale = q.map_or(1.0, |t| t.0);
        for u in materialise(&seq, scale) {
            let out = chain.apply(u);
            let v = qs.as_mut().map_or(u, |q| q.apply(u));
            let tau = ds.as_ref().map_or(v, |d| d.apply(v));
            prop_assert_eq!(out.u_d.to_bits(), u.to_bits());
            prop_assert!(out.v == v || (out.v.is_nan() && v.is_nan()));
            prop_assert!(out.tau == tau || (out.tau.is_nan() && tau.is_nan()));
        }
    }
}
