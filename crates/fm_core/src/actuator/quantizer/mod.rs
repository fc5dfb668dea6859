//! Quantizers of the control channel: hysteresis (eq. 5), logarithmic and
//! uniform.
//!
//! The hysteresis and logarithmic quantizers share the level set
//! `u_i = eps^(1-i) * u_min`, `i = 1, 2, ...`, and the sector parameter
//! `delta = (1 - eps)/(1 + eps)`. Level indices are found in closed form from a
//! logarithm and then confirmed against the exact threshold comparisons, so the
//! cost per update does not depend on how many levels an input step crosses.

use serde::{Deserialize, Serialize};

use crate::error::{check, FmError, FmResult, Num};

use super::param_name;

/// Default smallest quantization level `u_min` (N·m). The paper gives no value;
/// 0.02 keeps the quantizer dead band well inside the dead zone of the
/// simulation (`l1 = 0.2`), so the dead zone stays the dominant nonlinearity.
pub const DEFAULT_U_MIN: f64 = 0.02;

/// Default level ratio `eps` (so `delta = 1/3`). The paper gives no value; 0.5
/// gives a coarse channel (a factor 2 between levels) in which the quantization
/// is clearly visible.
pub const DEFAULT_EPS: f64 = 0.5;

/// Largest accepted `eps`. Closer to 1 the levels are closer than 1e-12
/// relative, which is no quantization at all, and near 1 - 1e-15 the grid
/// would need more levels than an index can count to reach `f64::MAX` (the
/// output would stall at a finite level far below `|u|`). At this bound a
/// grid from the smallest subnormal to `f64::MAX` has about 1.4e15 levels.
pub const MAX_EPS: f64 = 1.0 - 1e-12;

/// Largest state / level index ever used, so `index ± 1` never overflows.
/// With `eps <= MAX_EPS` the levels overflow to infinity long before it.
const INDEX_CAP: i64 = 1 << 62;

/// Quantizer configurations. Dict form: `{"kind": "hysteresis", "u_min": 0.02, "eps": 0.5}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum QuantizerConfig {
    /// Hysteresis quantizer of eq. (5).
    Hysteresis { u_min: f64, eps: f64 },
    /// Memoryless logarithmic quantizer with the same levels and sector.
    Logarithmic { u_min: f64, eps: f64 },
    /// Midtread uniform quantizer with resolution `step`.
    Uniform { step: f64 },
}

impl Default for QuantizerConfig {
    /// The hysteresis quantizer of the paper with the documented defaults
    /// [`DEFAULT_U_MIN`] and [`DEFAULT_EPS`].
    fn default() -> Self {
        QuantizerConfig::Hysteresis {
            u_min: DEFAULT_U_MIN,
            eps: DEFAULT_EPS,
        }
    }
}

impl QuantizerConfig {
    /// Checks the parameter ranges. `prefix` is prepended to the parameter
    /// names in errors, e.g. `"quantizer"` gives `"quantizer.u_min"`.
    pub fn validate(&self, prefix: &str) -> FmResult<()> {
        match *self {
            QuantizerConfig::Hysteresis { u_min, eps }
            | QuantizerConfig::Logarithmic { u_min, eps } => {
                check::positive(&param_name(prefix, "u_min"), u_min)?;
                // eps = 1 would make every level equal (delta = 0, no quantization
                // grid); eps = 0 would put all levels but u_1 at infinity.
                let name = param_name(prefix, "eps");
                check::open_interval(&name, eps, 0.0, 1.0)?;
                if eps > MAX_EPS {
                    return Err(FmError::invalid(
                        name,
                        Num(eps),
                        "must be <= 1 - 1e-12: closer to 1 the levels are finer than the \
                         float resolution of the level grid",
                    ));
                }
            }
            QuantizerConfig::Uniform { step } => {
                check::positive(&param_name(prefix, "step"), step)?;
            }
        }
        Ok(())
    }

    /// Validates and builds the quantizer in its initial state (output 0,
    /// previous input 0).
    pub fn build(&self, prefix: &str) -> FmResult<Quantizer> {
        self.validate(prefix)?;
        Ok(match *self {
            QuantizerConfig::Hysteresis { u_min, eps } => {
                Quantizer::Hysteresis(HysteresisQuantizer::new(u_min, eps))
            }
            QuantizerConfig::Logarithmic { u_min, eps } => {
                Quantizer::Logarithmic(LogarithmicQuantizer::new(u_min, eps))
            }
            QuantizerConfig::Uniform { step } => Quantizer::Uniform(UniformQuantizer::new(step)),
        })
    }
}

/// A built quantizer of any kind.
#[derive(Debug, Clone, PartialEq)]
pub enum Quantizer {
    Hysteresis(HysteresisQuantizer),
    Logarithmic(LogarithmicQuantizer),
    Uniform(UniformQuantizer),
}

impl Quantizer {
    /// One control update: quantizes `u`.
    pub fn apply(&mut self, u: f64) -> f64 {
        match self {
            Quantizer::Hysteresis(q) => q.apply(u),
            Quantizer::Logarithmic(q) => q.apply(u),
            Quantizer::Uniform(q) => q.apply(u),
        }
    }

    /// What [`Quantizer::apply`] would return for `u`, without changing the
    /// state, and the interval from `lo` to `hi` around `u` of inputs that
    /// would return the same output from the current state (the quantizer is
    /// a staircase in its input for a fixed state). Each end is open or
    /// closed as the threshold comparisons make it (a flat reached by rising
    /// is (lo, hi], by falling [lo, hi)); the uniform and logarithmic edges
    /// can be a few ulps off the ones `apply` compares with. NaN gives
    /// `(NaN, u, u)`.
    pub fn flat(&self, u: f64) -> Flat {
        if u.is_nan() {
            return Flat {
                out: f64::NAN,
                lo: u,
                hi: u,
            };
        }
        match self {
            Quantizer::Hysteresis(q) => q.flat(u),
            Quantizer::Logarithmic(q) => q.flat(u),
            Quantizer::Uniform(q) => q.flat(u),
        }
    }

    /// Back to the initial state (output 0, previous input 0).
    pub fn reset(&mut self) {
        if let Quantizer::Hysteresis(q) = self {
            q.reset();
        }
    }

    /// Sector parameter `delta` (`|Q(u) - u| <= delta |u|` above the dead band)
    /// for the hysteresis and logarithmic quantizers; `None` for the uniform
    /// one, whose error bound is absolute (`step / 2`).
    pub fn delta(&self) -> Option<f64> {
        match self {
            Quantizer::Hysteresis(q) => Some(q.levels.delta),
            Quantizer::Logarithmic(q) => Some(q.levels.delta),
            Quantizer::Uniform(_) => None,
        }
    }
}

/// The geometric level set `u_i = eps^(1-i) u_min` shared by the hysteresis and
/// logarithmic quantizers, with the logarithms needed to invert it.
#[derive(Debug, Clone, PartialEq)]
struct Levels {
    u_min: f64,
    eps: f64,
    delta: f64,
    ln_u_min: f64,
    /// `ln(1/eps) > 0`, the spacing of the levels on a log scale.
    ln_r: f64,
    /// `ln(1/(1-delta)) / ln(1/eps)` in (0, 1): where `u_i/(1-delta)` sits
    /// between `u_i` and `u_{i+1}` on the log scale.
    c_up: f64,
    /// `ln(1+delta) / ln(1/eps)` in (0, 1): where `u_i/(1+delta)` sits below
    /// `u_i` on the log scale.
    c_down: f64,
    /// `u_1 .. u_TABLE`, the same numbers [`Levels::u`] computes, looked up
    /// instead of raised to a power on every threshold test.
    table: [f64; TABLE],
}

/// Levels kept in [`Levels::table`]; with eps = 0.5 they reach 2^63 u_min.
const TABLE: usize = 64;

impl Levels {
    /// Assumes validated parameters: `u_min > 0` finite, `0 < eps < 1`.
    fn new(u_min: f64, eps: f64) -> Self {
        let delta = (1.0 - eps) / (1.0 + eps);
        // ln_1p keeps ln(1/eps) accurate when eps is close to 1 (eps - 1 is
        // exact there); for small eps, eps - 1 would round to -1 and lose eps.
        let ln_r = if eps < 0.5 {
            -eps.ln()
        } else {
            -(eps - 1.0).ln_1p()
        };
        let mut levels = Levels {
            u_min,
            eps,
            delta,
            ln_u_min: u_min.ln(),
            ln_r,
            c_up: -(-delta).ln_1p() / ln_r,
            c_down: delta.ln_1p() / ln_r,
            table: [0.0; TABLE],
        };
        for (k, x) in levels.table.iter_mut().enumerate() {
            *x = Self::compute(u_min, eps, ln_r, k as i64);
        }
        levels
    }

    /// `u_i = eps^(1-i) u_min` for `i >= 1`; may be `+inf` when the true value
    /// exceeds `f64::MAX`.
    fn u(&self, i: i64) -> f64 {
        match usize::try_from(i - 1) {
            Ok(k) if k < TABLE => self.table[k],
            _ => Self::compute(self.u_min, self.eps, self.ln_r, i - 1),
        }
    }

    /// `u_min eps^-k`, `k >= 0`.
    fn compute(u_min: f64, eps: f64, ln_r: f64, k: i64) -> f64 {
        if k < EXACT_INT {
            let p = eps.powf(-(k as f64));
            if p.is_finite() {
                return u_min * p;
            }
        }
        Self::u_by_parts(u_min, eps, ln_r, k)
    }

    /// `u_min eps^-k` as `u_min` divided by a few factors `eps^n`, each at
    /// least about `2^-256` (or `eps` itself) and each with an exponent `n`
    /// that is exact in f64. Used where the one-power form fails: `eps^-k`
    /// alone overflows although the level is finite (tiny `u_min`), or
    /// `k >= 2^53` (`eps` within ~1e-13 of 1), where `k as f64` rounds and
    /// would merge neighbouring levels. Going through
    /// `exp(ln u_min + k ln(1/eps))` instead loses ~1e-13 of relative accuracy
    /// to the rounding of the exponent, more than the level spacing when `eps`
    /// is that close to 1. A finite level has `k ln(1/eps) <= ln(f64::MAX /
    /// 5e-324) ~ 1420`, so this takes about a dozen factors at most, each
    /// within an ulp or two.
    fn u_by_parts(u_min: f64, eps: f64, ln_r: f64, k: i64) -> f64 {
        // Largest exponent per factor: eps^per >= e^-177 ~ 2^-256, a normal
        // number; at least 1 (then the factor is eps, exact even if subnormal).
        let per = (177.0 / ln_r).floor().clamp(1.0, INDEX_CAP as f64) as i64;
        let mut x = u_min;
        let mut left = k;
        while left > 0 && x.is_finite() {
            let n = exact_part(left.min(per));
            x /= eps.powf(n as f64);
            left -= n;
        }
        x
    }

    /// Position of `a > 0` on the level scale: `ln(a/u_min)/ln(1/eps)`, so
    /// that `u_i` sits at `i - 1`. Computed as a difference of logarithms
    /// because `a/u_min` itself may overflow.
    fn log_position(&self, a: f64) -> f64 {
        (a.ln() - self.ln_u_min) / self.ln_r
    }
}

/// Integers below this are exact in f64.
const EXACT_INT: i64 = 1 << 53;

/// The largest integer `<= m` (`m >= 1`) that is exact in f64: `m` with the
/// bits below its 53 leading ones cleared.
fn exact_part(m: i64) -> i64 {
    let bits = 64 - m.leading_zeros() as i64;
    let drop = (bits - 53).max(0);
    (m >> drop) << drop
}

/// Converts a real-valued index estimate to a valid index in `[lo, hi]`.
fn clamp_index(x: f64, lo: i64, hi: i64) -> i64 {
    if x.is_nan() {
        return lo;
    }
    // The float clamp keeps the cast in range; `as` would saturate anyway.
    x.clamp(lo as f64, hi as f64) as i64
}

/// Smallest `x` in `[lo, hi]` with `!pred(x)`, or `hi` if `pred` holds on the
/// whole range (saturation). `pred` must be monotone (true then false).
/// Starts at `guess` and gallops outwards, then bisects, so a good guess costs
/// one or two evaluations and a bad one only `O(log |error|)`.
fn first_false(lo: i64, hi: i64, guess: i64, pred: impl Fn(i64) -> bool) -> i64 {
    let g = guess.clamp(lo, hi);
    // Bracket [a, b]: pred(a - 1) is true (or a == lo), pred(b) is false.
    let (mut a, mut b);
    if pred(g) {
        if g == hi {
            return hi;
        }
        a = g + 1;
        let mut step: i64 = 1;
        loop {
            let probe = g.saturating_add(step).min(hi);
            if !pred(probe) {
                b = probe;
                break;
            }
            if probe == hi {
                return hi;
            }
            a = probe + 1;
            step = step.saturating_mul(2);
        }
    } else {
        b = g;
        a = lo;
        let mut step: i64 = 1;
        while b > lo {
            let probe = g.saturating_sub(step).max(lo);
            if pred(probe) {
                a = probe + 1;
                break;
            }
            b = probe;
            step = step.saturating_mul(2);
        }
        if b == lo {
            return lo;
        }
    }
    while a < b {
        let mid = a + (b - a) / 2;
        if pred(mid) {
            a = mid + 1;
        } else {
            b = mid;
        }
    }
    a
}

/// An output and the interval of inputs that give it (see [`Quantizer::flat`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flat {
    pub out: f64,
    pub lo: f64,
    pub hi: f64,
}

/// The signed interval of `|u|` in `[a_lo, a_hi]` on the side `sign`.
fn signed(sign: f64, a_lo: f64, a_hi: f64) -> (f64, f64) {
    if sign > 0.0 {
        (a_lo, a_hi)
    } else {
        (-a_hi, -a_lo)
    }
}

/// Hysteresis quantizer of eq. (5) (after Zhou, Wen & Yang).
///
/// State machine on `|u|` with the sign carried separately. State index `s`:
/// `s = 0` outputs 0, `s = 2i-1` outputs `u_i`, `s = 2i` outputs
/// `u_i (1+delta)`. Each state has an up-threshold (left upwards while `|u|`
/// rises above it) and a down-threshold (left downwards while `|u|` falls below
/// it); see [`Self::up_threshold`] and [`Self::down_threshold`].
///
/// Choices where eq. (5) is silent, stated here:
/// * "rising"/"falling" is the change of `|u|` since the previous update; an
///   unchanged `|u|` holds the output (`u_dot = 0` in eq. (5));
/// * when the sign of `u` differs from the sign of a non-zero output, the output
///   passes through 0 and the new sign's levels are entered from below (rising
///   from state 0 with the new `|u|`); `u = 0` gives output 0;
/// * a NaN input gives a NaN output and leaves the state untouched, so the next
///   finite input is compared with the last finite one;
/// * levels above `f64::MAX` saturate at `f64::MAX`.
#[derive(Debug, Clone, PartialEq)]
pub struct HysteresisQuantizer {
    levels: Levels,
    /// State index `s >= 0`, at most [`INDEX_CAP`].
    state: i64,
    /// Sign of the output (`+1.0` or `-1.0`); meaningless while `state == 0`.
    sign: f64,
    /// `|u|` at the previous (non-NaN) update.
    prev_abs: f64,
}

impl HysteresisQuantizer {
    /// Assumes validated parameters (see [`QuantizerConfig::validate`]).
    fn new(u_min: f64, eps: f64) -> Self {
        HysteresisQuantizer {
            levels: Levels::new(u_min, eps),
            state: 0,
            sign: 1.0,
            prev_abs: 0.0,
        }
    }

    /// Sector parameter `delta = (1 - eps)/(1 + eps)`.
    pub fn delta(&self) -> f64 {
        self.levels.delta
    }

    /// Current state index (0 for output 0, `2i-1` for `u_i`, `2i` for `u_i(1+delta)`).
    pub fn state_index(&self) -> i64 {
        self.state
    }

    /// Back to output 0, previous input 0.
    pub fn reset(&mut self) {
        self.state = 0;
        self.sign = 1.0;
        self.prev_abs = 0.0;
    }

    /// Output magnitude of state `s`, saturated at `f64::MAX`.
    fn level(&self, s: i64) -> f64 {
        if s <= 0 {
            return 0.0;
        }
        let i = (s + 1) / 2;
        let u_i = self.levels.u(i);
        let m = if s % 2 == 1 {
            u_i
        } else {
            u_i * (1.0 + self.levels.delta)
        };
        m.min(f64::MAX)
    }

    /// `|u|` above which state `s` moves up (table of model.md section 2):
    /// 0 -> `u_min`; `u_i` -> `u_i/(1-delta)`; `u_i(1+delta)` -> `u_{i+1}`.
    fn up_threshold(&self, s: i64) -> f64 {
        if s <= 0 {
            return self.levels.u_min;
        }
        let i = (s + 1) / 2;
        if s % 2 == 1 {
            self.levels.u(i) / (1.0 - self.levels.delta)
        } else {
            self.levels.u(i + 1)
        }
    }

    /// `|u|` below which state `s` moves down: 0 -> never; `u_i` ->
    /// `u_i/(1+delta)`; `u_i(1+delta)` -> `u_i`.
    fn down_threshold(&self, s: i64) -> f64 {
        if s <= 0 {
            return f64::NEG_INFINITY;
        }
        let i = (s + 1) / 2;
        if s % 2 == 1 {
            self.levels.u(i) / (1.0 + self.levels.delta)
        } else {
            self.levels.u(i)
        }
    }

    /// Whether a rising `|u| = a` leaves state `s` upwards. From 0 the test is
    /// `>=` so that the sector bound already holds at `|u| = u_min`.
    fn crosses_up(&self, s: i64, a: f64) -> bool {
        if s <= 0 {
            a >= self.levels.u_min
        } else {
            a > self.up_threshold(s)
        }
    }

    /// Log-scale estimate of `N(a)`, the number of up-thresholds a rising
    /// `|u| = a` crosses (exact up to rounding at the thresholds). Up-thresholds
    /// sit at 0, c, 1, 1+c, 2, ... for states 0, 1, 2, 3, 4, ... (c = c_up).
    fn rise_estimate(&self, a: f64) -> f64 {
        let t = self.levels.log_position(a);
        if t < 0.0 {
            return 0.0;
        }
        let odd = if t > self.levels.c_up {
            (t - self.levels.c_up).floor() + 1.0
        } else {
            0.0
        };
        t.floor() + 1.0 + odd
    }

    /// Log-scale estimate of `M(a)`, the highest state whose down-threshold is
    /// `<= a`. Down-thresholds sit at -d, 0, 1-d, 1, 2-d, ... for states 1, 2,
    /// 3, 4, 5, ... (d = c_down), so `M = floor(t+1) + floor(t+d+1)` for `t >= -d`.
    fn fall_estimate(&self, a: f64) -> f64 {
        let t = self.levels.log_position(a);
        if t < -self.levels.c_down {
            return 0.0;
        }
        (t + 1.0).floor() + (t + self.levels.c_down + 1.0).floor()
    }

    /// State reached from `s` by a rising `|u| = a`: the repeated single up
    /// moves, computed directly. Because the up-thresholds increase with the
    /// state, this is `max(s, N(a))` with `N(a)` the number of thresholds `a`
    /// crosses.
    fn rise(&self, s: i64, a: f64) -> i64 {
        if s >= INDEX_CAP || !self.crosses_up(s, a) {
            return s;
        }
        // One level up, the common small move, without the logarithm.
        if s + 1 >= INDEX_CAP || !self.crosses_up(s + 1, a) {
            return s + 1;
        }
        let guess = clamp_index(self.rise_estimate(a), s + 1, INDEX_CAP);
        first_false(s + 1, INDEX_CAP, guess, |x| self.crosses_up(x, a))
    }

    /// State reached from `s` by a falling `|u| = a`: `min(s, M(a))` with
    /// `M(a)` the highest state whose down-threshold is `<= a`.
    fn fall(&self, s: i64, a: f64) -> i64 {
        if s <= 0 || a >= self.down_threshold(s) {
            return s;
        }
        // One level down, the common small move, without the logarithm.
        if s == 1 || a >= self.down_threshold(s - 1) {
            return s - 1;
        }
        // first_false finds M(a) + 1: the lowest state whose down-threshold
        // exceeds a. State s is such a state, so the search range ends there.
        let guess = clamp_index(self.fall_estimate(a) + 1.0, 1, s);
        first_false(1, s, guess, |x| a >= self.down_threshold(x)) - 1
    }

    /// State and sign an update with a non-NaN `u` moves to, and whether it
    /// entered its side from 0 (`u = 0`, a sign reversal, or state 0).
    fn next(&self, u: f64) -> (i64, f64, bool) {
        let a = u.abs();
        let sign = if u > 0.0 { 1.0 } else { -1.0 };
        if u == 0.0 {
            (0, self.sign, true)
        } else if self.state == 0 || sign != self.sign {
            // Sign reversal: pass through 0, enter the new sign's levels from
            // below (from state 0 rising and falling both give rise(0, a)
            // because its previous input lies below u_min).
            (self.rise(0, a), sign, true)
        } else if a > self.prev_abs {
            (self.rise(self.state, a), sign, false)
        } else if a < self.prev_abs {
            (self.fall(self.state, a), sign, false)
        } else {
            // a == prev_abs: held, as eq. (5) holds the output for u_dot = 0.
            (self.state, sign, false)
        }
    }

    /// One control update, eq. (5).
    pub fn apply(&mut self, u: f64) -> f64 {
        if u.is_nan() {
            return f64::NAN;
        }
        let (state, sign, _) = self.next(u);
        self.state = state;
        if state != 0 {
            self.sign = sign;
        }
        self.prev_abs = u.abs();
        self.output()
    }

    /// See [`Quantizer::flat`]. From a state `s > 0` of sign `+`, the output is
    /// a staircase in `u`: 0 on `(-u_min, u_1/(1+delta))`, the levels of
    /// `rise(0, |u|)` below that, and on the `+` side the held state on
    /// `[down(s), up(s)]`, the states above it between consecutive
    /// up-thresholds and the states below it between consecutive
    /// down-thresholds.
    fn flat(&self, u: f64) -> Flat {
        let (s1, sign, from_zero) = self.next(u);
        let out = if s1 == 0 { 0.0 } else { sign * self.level(s1) };
        let u_min = self.levels.u_min;
        let (lo, hi) = if s1 == 0 {
            // The zero band: |u| < u_min on a side entered from 0; below the
            // first down-threshold on the side of a non-zero state.
            let (minus, plus) = if self.state == 0 {
                (u_min, u_min)
            } else if self.sign > 0.0 {
                (u_min, self.down_threshold(1))
            } else {
                (self.down_threshold(1), u_min)
            };
            (-minus, plus)
        } else if from_zero || s1 > self.state {
            // Reached by rising: between the up-thresholds around s1.
            let below = if s1 == 1 {
                u_min
            } else {
                self.up_threshold(s1 - 1)
            };
            signed(sign, below, self.up_threshold(s1))
        } else if s1 == self.state {
            signed(sign, self.down_threshold(s1), self.up_threshold(s1))
        } else {
            // Reached by falling: between the down-thresholds around s1.
            signed(sign, self.down_threshold(s1), self.down_threshold(s1 + 1))
        };
        Flat { out, lo, hi }
    }

    /// Current output `Q(u)`.
    pub fn output(&self) -> f64 {
        if self.state == 0 {
            0.0
        } else {
            self.sign * self.level(self.state)
        }
    }
}

/// Memoryless logarithmic quantizer with the levels and sector of the
/// hysteresis quantizer: `Q(u) = sign(u) u_i` for
/// `u_i/(1+delta) < |u| <= u_i/(1-delta)`, and 0 for `|u| <= u_min/(1+delta)`.
/// Levels above `f64::MAX` saturate at `f64::MAX`; NaN gives NaN.
#[derive(Debug, Clone, PartialEq)]
pub struct LogarithmicQuantizer {
    levels: Levels,
}

impl LogarithmicQuantizer {
    /// Assumes validated parameters (see [`QuantizerConfig::validate`]).
    fn new(u_min: f64, eps: f64) -> Self {
        LogarithmicQuantizer {
            levels: Levels::new(u_min, eps),
        }
    }

    /// Sector parameter `delta = (1 - eps)/(1 + eps)`.
    pub fn delta(&self) -> f64 {
        self.levels.delta
    }

    /// `Q(u)`.
    pub fn apply(&self, u: f64) -> f64 {
        if u.is_nan() {
            return f64::NAN;
        }
        match self.band(u.abs()) {
            None => 0.0,
            Some(i) => u.signum() * self.levels.u(i).min(f64::MAX),
        }
    }

    /// The level index i whose band `(u_i/(1+delta), u_i/(1-delta)]` holds
    /// `a >= 0`, or None inside the zero band.
    fn band(&self, a: f64) -> Option<i64> {
        let delta = self.levels.delta;
        if a <= self.levels.u_min / (1.0 + delta) {
            return None;
        }
        // The bands tile (u_min/(1+delta), inf) because u_{i+1}/(1+delta) =
        // u_i/(1-delta); i is the first level whose band top reaches a. Band
        // tops sit at i - 1 + c_up on the log scale.
        let above = |i: i64| a > self.levels.u(i) / (1.0 - delta);
        let t = self.levels.log_position(a);
        let guess = clamp_index((t - self.levels.c_up).ceil() + 1.0, 1, INDEX_CAP);
        Some(first_false(1, INDEX_CAP, guess, above))
    }

    /// See [`Quantizer::flat`]: the band of `u`.
    fn flat(&self, u: f64) -> Flat {
        let delta = self.levels.delta;
        match self.band(u.abs()) {
            None => {
                let a = self.levels.u_min / (1.0 + delta);
                Flat {
                    out: 0.0,
                    lo: -a,
                    hi: a,
                }
            }
            Some(i) => {
                let u_i = self.levels.u(i);
                let (lo, hi) = signed(u.signum(), u_i / (1.0 + delta), u_i / (1.0 - delta));
                Flat {
                    out: u.signum() * u_i.min(f64::MAX),
                    lo,
                    hi,
                }
            }
        }
    }
}

/// Midtread uniform quantizer `Q(u) = step * round(u/step)` (round half away
/// from zero), so `|Q(u) - u| <= step/2`. A grid value beyond `f64::MAX`
/// saturates at `±f64::MAX` (still within `step/2` of `u`).
#[derive(Debug, Clone, PartialEq)]
pub struct UniformQuantizer {
    step: f64,
}

impl UniformQuantizer {
    /// Assumes a validated `step > 0` finite.
    fn new(step: f64) -> Self {
        UniformQuantizer { step }
    }

    /// Resolution of the grid.
    pub fn step(&self) -> f64 {
        self.step
    }

    /// `Q(u)`.
    pub fn apply(&self, u: f64) -> f64 {
        let q = u / self.step;
        // Beyond 2^52 every f64 is an integer: the grid is finer than the float
        // resolution at |u|, so u itself is the best representable grid value.
        // This also keeps a huge u / tiny step from turning into inf.
        if q.is_nan() || q.abs() >= 4_503_599_627_370_496.0 {
            return u;
        }
        // Rounding up may step past f64::MAX (u near it, step a sizeable
        // fraction of it); the true grid value lies beyond u, so f64::MAX is
        // between the two and keeps the half-step bound.
        (self.step * q.round()).clamp(-f64::MAX, f64::MAX)
    }

    /// See [`Quantizer::flat`]: the cell of `u`, or `[u, u]` where the grid
    /// is finer than the float resolution.
    fn flat(&self, u: f64) -> Flat {
        let out = self.apply(u);
        let q = u / self.step;
        if q.abs() >= 4_503_599_627_370_496.0 {
            return Flat { out, lo: u, hi: u };
        }
        let k = q.round();
        Flat {
            out,
            lo: (k - 0.5) * self.step,
            hi: (k + 0.5) * self.step,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::FmError;

    /// Small deterministic xorshift64* generator (no rand crate).
    struct Rng(u64);
    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
        /// Uniform in [0, 1).
        fn unit(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// `flat(u)` is what `apply(u)` would return from the same state, and the
    /// interval it gives is exactly the set of inputs with that output:
    /// inputs inside give it, inputs just outside do not. For all three
    /// kinds, from states reached by random input histories.
    #[test]
    fn flat_is_the_output_and_its_input_interval() -> Result<(), FmError> {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let configs = [
            QuantizerConfig::Hysteresis {
                u_min: 0.02,
                eps: 0.5,
            },
            QuantizerConfig::Hysteresis {
                u_min: 1e-3,
                eps: 0.9,
            },
            QuantizerConfig::Logarithmic {
                u_min: 0.02,
                eps: 0.5,
            },
            QuantizerConfig::Uniform { step: 0.05 },
        ];
        for cfg in configs {
            let mut q = cfg.build("q")?;
            for _ in 0..3000 {
                // Log-uniform magnitudes over 1e-4..1e2, random sign.
                let mag = 10f64.powf(-4.0 + 6.0 * rng.unit());
                let u = if rng.unit() < 0.5 { -mag } else { mag };
                let f = q.flat(u);
                assert_eq!(f.out, q.clone().apply(u), "{cfg:?} u = {u}");
                assert!(
                    f.lo <= u && u <= f.hi,
                    "{cfg:?} u = {u} not in [{}, {}]",
                    f.lo,
                    f.hi
                );
                for r in [0.001, 0.3, 0.999] {
                    let x = f.lo + r * (f.hi - f.lo);
                    if x.is_finite() {
                        assert_eq!(q.clone().apply(x), f.out, "{cfg:?} inside at {x} (u = {u})");
                    }
                }
                for x in [f.lo - 1e-9 * f.lo.abs(), f.hi + 1e-9 * f.hi.abs()] {
                    if x.is_finite() && x != 0.0 {
                        assert_ne!(
                            q.clone().apply(x),
                            f.out,
                            "{cfg:?} outside at {x} (u = {u})"
                        );
                    }
                }
                q.apply(u);
            }
        }
        Ok(())
    }

    fn hyst(u_min: f64, eps: f64) -> Result<HysteresisQuantizer, FmError> {
        match (QuantizerConfig::Hysteresis { u_min, eps }).build("quantizer")? {
            Quantizer::Hysteresis(q) => Ok(q),
            other => Err(FmError::invalid(
                "kind",
                format!("{other:?}"),
                "expected hysteresis",
            )),
        }
    }

    /// Reference: one single move at a time, exactly as the threshold table reads.
    struct LoopRef {
        state: i64,
        sign: f64,
        prev_abs: f64,
    }
    impl LoopRef {
        fn new() -> Self {
            LoopRef {
                state: 0,
                sign: 1.0,
                prev_abs: 0.0,
            }
        }
        fn apply(&mut self, q: &HysteresisQuantizer, u: f64) -> f64 {
            let a = u.abs();
            let sign = if u > 0.0 { 1.0 } else { -1.0 };
            let rise = |mut s: i64| {
                while q.crosses_up(s, a) {
                    s += 1;
                }
                s
            };
            if u == 0.0 {
                self.state = 0;
            } else if self.state != 0 && sign != self.sign {
                self.sign = sign;
                self.state = rise(0);
            } else {
                self.sign = sign;
                if a > self.prev_abs {
                    self.state = rise(self.state);
                } else if a < self.prev_abs {
                    while self.state > 0 && a < q.down_threshold(self.state) {
                        self.state -= 1;
                    }
                }
            }
            self.prev_abs = a;
            if self.state == 0 {
                0.0
            } else {
                self.sign * q.level(self.state)
            }
        }
    }

    /// Independent level-set membership: |y| = u_min eps^(1-i) or that times
    /// (1+delta), for some integer i >= 1, up to rounding.
    fn in_level_set(y: f64, u_min: f64, eps: f64) -> bool {
        if y == 0.0 {
            return true;
        }
        let delta = (1.0 - eps) / (1.0 + eps);
        let a = y.abs();
        let close = |x: f64| (x - a).abs() <= 1e-12 * a;
        let t = (a / u_min).ln() / (1.0 / eps).ln();
        let base = t.floor() as i64;
        (base - 1..=base + 1).filter(|k| *k >= 0).any(|k| {
            let u_i = u_min * (1.0 / eps).powi(k as i32);
            close(u_i) || close(u_i * (1.0 + delta))
        })
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
    }

    // u_min = 0.02, eps = 0.5: delta = 1/3, u_1 = 0.02, u_1(1+delta) = 0.02667,
    // u_1/(1-delta) = 0.03, u_1/(1+delta) = 0.015, u_2 = 0.04, u_3 = 0.08.
    const UM: f64 = 0.02;
    const EPS: f64 = 0.5;

    #[test]
    fn levels_and_delta() -> Result<(), FmError> {
        let q = hyst(UM, EPS)?;
        assert!(close(q.delta(), 1.0 / 3.0));
        assert!(close(q.level(1), 0.02));
        assert!(close(q.level(2), 0.02 * 4.0 / 3.0));
        assert!(close(q.level(3), 0.04));
        assert!(close(q.level(5), 0.08));
        // u_i (1+delta)/(1-delta) = u_{i+1}
        for i in 1..20 {
            let u_i = q.levels.u(i);
            assert!(close(
                u_i * (1.0 + q.delta()) / (1.0 - q.delta()),
                q.levels.u(i + 1)
            ));
        }
        Ok(())
    }

    #[test]
    fn from_zero_enters_u1_at_u_min() -> Result<(), FmError> {
        let mut q = hyst(UM, EPS)?;
        assert_eq!(q.apply(0.019), 0.0);
        assert_eq!(q.apply(0.02), 0.02); // >= at u_min
        assert_eq!(q.state_index(), 1);
        Ok(())
    }

    #[test]
    fn single_up_and_down_moves() -> Result<(), FmError> {
        let mut q = hyst(UM, EPS)?;
        q.apply(0.021);
        assert_eq!(q.state_index(), 1);
        // u_1 -> u_1(1+delta) only above u_1/(1-delta) = 0.03
        q.apply(0.0299);
        assert_eq!(q.state_index(), 1);
        q.apply(0.0301);
        assert_eq!(q.state_index(), 2);
        assert!(close(q.output(), 0.02 * 4.0 / 3.0));
        // u_1(1+delta) -> u_2 above u_2 = 0.04
        q.apply(0.0399);
        assert_eq!(q.state_index(), 2);
        q.apply(0.0401);
        assert_eq!(q.state_index(), 3);
        // down: u_2 -> u_1(1+delta) below u_2/(1+delta) = 0.03
        q.apply(0.0301);
        assert_eq!(q.state_index(), 3);
        q.apply(0.0299);
        assert_eq!(q.state_index(), 2);
        // u_1(1+delta) -> u_1 below u_1 = 0.02
        q.apply(0.0201);
        assert_eq!(q.state_index(), 2);
        q.apply(0.0199);
        assert_eq!(q.state_index(), 1);
        assert_eq!(q.output(), 0.02);
        // u_1 -> 0 below u_1/(1+delta) = 0.015
        q.apply(0.0151);
        assert_eq!(q.state_index(), 1);
        q.apply(0.0149);
        assert_eq!(q.state_index(), 0);
        assert_eq!(q.output(), 0.0);
        Ok(())
    }

    #[test]
    fn held_input_holds_output() -> Result<(), FmError> {
        let mut q = hyst(UM, EPS)?;
        let y = q.apply(0.035);
        for _ in 0..10 {
            assert_eq!(q.apply(0.035), y);
        }
        let y = q.apply(-0.5);
        for _ in 0..10 {
            assert_eq!(q.apply(-0.5), y);
        }
        Ok(())
    }

    #[test]
    fn multi_level_jumps() -> Result<(), FmError> {
        let mut q = hyst(UM, EPS)?;
        // 0 -> far up in one update: 10 lies in (u_9/(1-delta), u_10] = (7.68, 10.24]
        let y = q.apply(10.0);
        assert_eq!(q.state_index(), 18);
        assert!(close(y, 0.02 * 256.0 * 4.0 / 3.0));
        // far down to 0 in one update
        assert_eq!(q.apply(0.001), 0.0);
        assert_eq!(q.state_index(), 0);
        // far up, then far down but not to 0: 0.05 in [u_2, u_3] -> u_2(1+delta)
        q.apply(10.0);
        let y = q.apply(0.05);
        assert_eq!(q.state_index(), 4);
        assert!(close(y, 0.04 * 4.0 / 3.0));
        Ok(())
    }

    #[test]
    fn sign_reversal_passes_through_zero() -> Result<(), FmError> {
        let mut q = hyst(UM, EPS)?;
        assert!(q.apply(10.0) > 0.0);
        // -0.025 entered from below: rising from 0 reaches u_1 only (0.025 < 0.03)
        assert_eq!(q.apply(-0.025), -0.02);
        // reversal to below u_min gives 0
        q.apply(10.0);
        assert_eq!(q.apply(-0.01), 0.0);
        // exact zero resets to 0
        q.apply(-10.0);
        assert_eq!(q.apply(0.0), 0.0);
        assert_eq!(q.state_index(), 0);
        Ok(())
    }

    #[test]
    fn oscillation_inside_band_never_switches() -> Result<(), FmError> {
        let mut q = hyst(UM, EPS)?;
        q.apply(0.035); // state 2, band [u_1, u_2] = [0.02, 0.04]
        let y = q.output();
        for k in 0..1000 {
            let u = 0.03 + 0.0099 * if k % 2 == 0 { 1.0 } else { -1.0 };
            assert_eq!(q.apply(u), y);
        }
        Ok(())
    }

    #[test]
    fn reset_returns_to_initial_state() -> Result<(), FmError> {
        let mut q = Quantizer::Hysteresis(hyst(UM, EPS)?);
        q.apply(5.0);
        q.reset();
        // previous input is 0 again, so 0.02 is rising and enters u_1
        assert_eq!(q.apply(0.02), 0.02);
        Ok(())
    }

    /// Pseudo-random walk over many decades, with occasional sign flips, jumps
    /// and held inputs.
    fn walk(rng: &mut Rng, n: usize, lo_exp: f64, hi_exp: f64) -> Vec<f64> {
        let mut out = Vec::with_capacity(n);
        let mut x: f64 = 0.5 * (lo_exp + hi_exp);
        let mut sign = 1.0;
        for _ in 0..n {
            let r = rng.unit();
            if r < 0.05 {
                x = lo_exp + (hi_exp - lo_exp) * rng.unit(); // jump
            } else if r < 0.10 {
                sign = -sign;
            } else if r < 0.13 {
                // held input: repeat the previous value
            } else if r < 0.15 {
                out.push(0.0);
                continue;
            } else {
                x = (x + 0.2 * (rng.unit() - 0.5)).clamp(lo_exp, hi_exp);
            }
            out.push(sign * 10f64.powf(x));
        }
        out
    }

    #[test]
    fn invariants_on_random_walk() -> Result<(), FmError> {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for &(u_min, eps) in &[(0.02, 0.5), (1e-3, 0.9), (0.3, 0.1), (1.0, 0.99)] {
            let mut q = hyst(u_min, eps)?;
            let delta = q.delta();
            let mut prev: Option<(f64, f64)> = None;
            for u in walk(&mut rng, 20_000, (u_min * 0.1).log10(), 3.0) {
                let y = q.apply(u);
                assert!(in_level_set(y, u_min, eps), "y = {y} not a level");
                assert!(
                    y == 0.0 || y.signum() == u.signum(),
                    "sign: u = {u}, y = {y}"
                );
                if u.abs() >= u_min {
                    assert!(
                        (y - u).abs() <= delta * u.abs() * (1.0 + 1e-12),
                        "sector: u = {u}, y = {y}, delta = {delta}"
                    );
                } else {
                    assert!(
                        y == 0.0 || close(y.abs(), u_min),
                        "below u_min: u = {u}, y = {y}"
                    );
                }
                if let Some((pu, py)) = prev {
                    if pu == u {
                        assert_eq!(y, py, "held input changed the output");
                    }
                }
                prev = Some((u, y));
            }
        }
        Ok(())
    }

    #[test]
    fn direct_equals_reference_loop() -> Result<(), FmError> {
        let mut rng = Rng(12345);
        for &(u_min, eps) in &[
            (0.02, 0.5),
            (1e-3, 0.9),
            (0.3, 0.1),
            (1.0, 0.999),
            (1e-5, 0.7),
        ] {
            let mut q = hyst(u_min, eps)?;
            let mut r = LoopRef::new();
            for u in walk(&mut rng, 20_000, (u_min * 0.1).log10(), 2.0) {
                let y = q.apply(u);
                let yr = r.apply(&q, u);
                assert_eq!(q.state_index(), r.state, "u = {u}, eps = {eps}");
                assert_eq!(y, yr);
            }
        }
        Ok(())
    }

    #[test]
    fn direct_equals_loop_at_exact_thresholds() -> Result<(), FmError> {
        // Inputs placed exactly on thresholds (and one ulp either side) stress
        // the ±1 correction after the logarithm.
        let q0 = hyst(UM, EPS)?;
        let mut inputs = Vec::new();
        for s in 0..40 {
            for t in [q0.up_threshold(s), q0.down_threshold(s).max(0.0)] {
                inputs.extend([t, t.next_up_compat(), t.next_down_compat()]);
            }
        }
        let mut rng = Rng(777);
        let mut q = q0.clone();
        let mut r = LoopRef::new();
        for _ in 0..20_000 {
            let k = (rng.next_u64() % inputs.len() as u64) as usize;
            let u = inputs[k];
            assert_eq!(q.apply(u), r.apply(&q, u), "u = {u}");
        }
        Ok(())
    }

    /// `f64::next_up`/`next_down` are newer than the crate's MSRV.
    trait NextCompat {
        fn next_up_compat(self) -> Self;
        fn next_down_compat(self) -> Self;
    }
    impl NextCompat for f64 {
        fn next_up_compat(self) -> f64 {
            if self > 0.0 && self.is_finite() {
                f64::from_bits(self.to_bits() + 1)
            } else {
                self
            }
        }
        fn next_down_compat(self) -> f64 {
            if self > 0.0 && self.is_finite() {
                f64::from_bits(self.to_bits() - 1)
            } else {
                self
            }
        }
    }

    #[test]
    fn extreme_inputs_do_not_hang_or_panic() -> Result<(), FmError> {
        let mut q = hyst(0.02, 0.999_999)?;
        let y = q.apply(1e300);
        assert!(y.is_finite() && (y - 1e300).abs() <= q.delta() * 1e300 * (1.0 + 1e-9));
        let y = q.apply(f64::MAX);
        assert!(y.is_finite() && y > 0.0);
        let y = q.apply(f64::INFINITY);
        assert!(y > 0.0 && !y.is_nan());
        assert!(q.apply(f64::NAN).is_nan());
        let y = q.apply(-1e300);
        assert!(y < 0.0 && y.is_finite());
        assert!(q.apply(1e-300) == 0.0);

        let mut q = hyst(1e-300, 0.5)?;
        let y = q.apply(1e300);
        assert!(y.is_finite() && (y - 1e300).abs() <= q.delta() * 1e300 * (1.0 + 1e-9));
        assert!(q.apply(f64::MAX).is_finite());
        q.reset();
        assert_eq!(q.apply(1e-300), 1e-300);
        q.apply(1e300);
        assert_eq!(q.apply(f64::MIN_POSITIVE * 1e-10), 0.0);

        // the finest accepted grid, from the smallest normal level to f64::MAX
        let mut q = hyst(f64::MIN_POSITIVE, MAX_EPS)?;
        let y = q.apply(f64::MAX);
        assert!(
            y.is_finite() && (y - f64::MAX).abs() <= 1e-9 * f64::MAX,
            "y = {y}"
        );

        // largest u_min with huge levels saturates at f64::MAX
        let mut q = hyst(f64::MAX, 1e-300)?;
        assert_eq!(q.apply(f64::MAX), f64::MAX);
        assert_eq!(q.apply(f64::INFINITY), f64::MAX);

        let mut l = LogarithmicQuantizer::new(0.02, 0.999_999);
        assert!(l.apply(1e300).is_finite());
        assert!(l.apply(f64::MAX).is_finite());
        assert!(l.apply(f64::NAN).is_nan());
        l = LogarithmicQuantizer::new(1e-300, 0.5);
        assert!(l.apply(f64::INFINITY) > 0.0);
        Ok(())
    }

    #[test]
    fn nan_input_keeps_state() -> Result<(), FmError> {
        let mut q = hyst(UM, EPS)?;
        let y = q.apply(0.5);
        assert!(q.apply(f64::NAN).is_nan());
        assert_eq!(q.apply(0.5), y);
        Ok(())
    }

    #[test]
    fn logarithmic_levels_and_sector() -> Result<(), FmError> {
        let mut q = (QuantizerConfig::Logarithmic {
            u_min: UM,
            eps: EPS,
        })
        .build("q")?;
        let delta = q.delta().unwrap_or(f64::NAN);
        assert!(close(delta, 1.0 / 3.0));
        // bands (u_i/(1+delta), u_i/(1-delta)]: (0.015, 0.03] -> 0.02, (0.03, 0.06] -> 0.04
        assert_eq!(q.apply(0.015), 0.0);
        assert_eq!(q.apply(0.0151), 0.02);
        assert_eq!(q.apply(-0.029), -0.02);
        assert!(close(q.apply(0.031), 0.04));
        assert!(close(q.apply(0.06), 0.04));
        assert_eq!(q.apply(0.0), 0.0);
        let mut rng = Rng(99);
        for &(u_min, eps) in &[(0.02, 0.5), (1e-3, 0.9), (0.3, 0.1)] {
            let mut q = (QuantizerConfig::Logarithmic { u_min, eps }).build("q")?;
            let delta = q.delta().unwrap_or(f64::NAN);
            for _ in 0..20_000 {
                let u = (if rng.unit() < 0.5 { -1.0 } else { 1.0 })
                    * 10f64.powf(-6.0 + 10.0 * rng.unit());
                let y = q.apply(u);
                assert!(y == 0.0 || (in_level_set(y, u_min, eps) && y.signum() == u.signum()));
                // memoryless: same input, same output
                assert_eq!(q.apply(u), y);
                if u.abs() > u_min / (1.0 + delta) {
                    assert!(
                        (y - u).abs() <= delta * u.abs() * (1.0 + 1e-12),
                        "u = {u}, y = {y}"
                    );
                    assert!(y != 0.0 && (y.abs() - u_min) >= -1e-12 * u_min);
                } else {
                    assert_eq!(y, 0.0);
                }
            }
        }
        Ok(())
    }

    #[test]
    fn uniform_grid_and_error_bound() -> Result<(), FmError> {
        let mut q = (QuantizerConfig::Uniform { step: 0.1 }).build("q")?;
        assert_eq!(q.delta(), None);
        assert_eq!(q.apply(0.0), 0.0);
        assert_eq!(q.apply(0.04), 0.0);
        assert!(close(q.apply(0.06), 0.1));
        assert!(close(q.apply(-0.26), -0.3));
        // round half away from zero: 0.25/0.25-grid
        let mut h = (QuantizerConfig::Uniform { step: 0.5 }).build("q")?;
        assert_eq!(h.apply(0.25), 0.5);
        assert_eq!(h.apply(-0.25), -0.5);
        let mut rng = Rng(5);
        for _ in 0..20_000 {
            let u = 200.0 * (rng.unit() - 0.5);
            let y = q.apply(u);
            assert!((y - u).abs() <= 0.05 * (1.0 + 1e-9) + 1e-12 * u.abs());
            let k = (y / 0.1).round();
            assert!(close(y, k * 0.1) || y == 0.0);
        }
        let mut tiny = (QuantizerConfig::Uniform { step: 1e-300 }).build("q")?;
        assert_eq!(tiny.apply(1e300), 1e300);
        assert_eq!(tiny.apply(f64::MAX), f64::MAX);
        assert!(tiny.apply(f64::NAN).is_nan());
        Ok(())
    }

    #[test]
    fn validation_names_parameters() {
        let err = |c: QuantizerConfig| match c.build("quantizer") {
            Err(FmError::InvalidParameter { name, .. }) => name,
            _ => String::new(),
        };
        assert_eq!(
            err(QuantizerConfig::Hysteresis {
                u_min: 0.0,
                eps: 0.5
            }),
            "quantizer.u_min"
        );
        assert_eq!(
            err(QuantizerConfig::Hysteresis {
                u_min: f64::INFINITY,
                eps: 0.5
            }),
            "quantizer.u_min"
        );
        assert_eq!(
            err(QuantizerConfig::Hysteresis {
                u_min: 0.1,
                eps: 1.0
            }),
            "quantizer.eps"
        );
        assert_eq!(
            err(QuantizerConfig::Logarithmic {
                u_min: 0.1,
                eps: 0.0
            }),
            "quantizer.eps"
        );
        assert_eq!(
            err(QuantizerConfig::Logarithmic {
                u_min: f64::NAN,
                eps: 0.5
            }),
            "quantizer.u_min"
        );
        assert_eq!(
            err(QuantizerConfig::Uniform { step: -1.0 }),
            "quantizer.step"
        );
        assert!(QuantizerConfig::default().validate("").is_ok());
        match (QuantizerConfig::Uniform { step: 0.0 }).validate("") {
            Err(FmError::InvalidParameter { name, .. }) => assert_eq!(name, "step"),
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn log_estimates_are_within_one_of_exact() -> Result<(), FmError> {
        // The logarithm alone should land on the exact index or next to it, so
        // the threshold comparisons only correct by ±1.
        let mut rng = Rng(4242);
        for &(u_min, eps) in &[
            (0.02, 0.5),
            (1e-3, 0.9),
            (0.3, 0.1),
            (1.0, 0.999),
            (1e-200, 0.999_999),
        ] {
            let q = hyst(u_min, eps)?;
            for _ in 0..5000 {
                let a = u_min * 10f64.powf(-1.0 + 6.0 * rng.unit());
                let n = q.rise(0, a);
                assert!((q.rise_estimate(a) - n as f64).abs() <= 1.0, "a = {a}");
                let m = q.fall(INDEX_CAP, a);
                assert!((q.fall_estimate(a) - m as f64).abs() <= 1.0, "a = {a}");
            }
        }
        Ok(())
    }

    #[test]
    fn first_false_search() {
        for n in 0..=40i64 {
            for guess in [-5, 0, 1, 7, 20, 39, 40, 100] {
                let got = first_false(0, 40, guess, |x| x < n);
                assert_eq!(got, n.min(40), "n = {n}, guess = {guess}");
            }
        }
        assert_eq!(
            first_false(0, INDEX_CAP, 0, |x| x < 1_000_000_007),
            1_000_000_007
        );
        assert_eq!(first_false(0, INDEX_CAP, INDEX_CAP, |x| x < 3), 3);
        assert_eq!(first_false(0, INDEX_CAP, 5, |_| true), INDEX_CAP);
    }

    // Regressions found by tests/proptest_actuator.rs.

    #[test]
    fn eps_within_1e_12_of_one_is_refused() {
        // Accepted before: with eps = 1 - 1.8e-15 the level index passes 2^53,
        // neighbouring levels merged and Q(9.4e185) was off by 2.9e-14 relative
        // (delta = 8.9e-16); with eps = 1 - 1.1e-16 the index ran out and
        // Q(1e300) stalled at 2.3e218.
        for eps in [
            0.999_999_999_999_998_2,
            1.0 - f64::EPSILON / 2.0,
            1.0 - 1e-13,
        ] {
            for cfg in [
                QuantizerConfig::Hysteresis { u_min: 1e-4, eps },
                QuantizerConfig::Logarithmic { u_min: 1e-4, eps },
            ] {
                match cfg.build("q") {
                    Err(FmError::InvalidParameter { name, reason, .. }) => {
                        assert_eq!(name, "q.eps");
                        assert!(reason.contains("1 - 1e-12"), "{reason}");
                    }
                    other => panic!("eps = {eps}: {other:?}"),
                }
            }
        }
        assert!((QuantizerConfig::Hysteresis {
            u_min: 1e-4,
            eps: MAX_EPS
        })
        .validate("q")
        .is_ok());
    }

    #[test]
    fn fine_grid_from_tiny_u_min_keeps_the_sector_far_up() -> Result<(), FmError> {
        // eps^-k overflows long before these levels do (u_min = 1e-300); the
        // former exp(ln u_min + k ln(1/eps)) fallback was off by ~1e-13
        // relative, a fifth of the level spacing at eps = 1 - 1e-12.
        let (u_min, eps) = (1e-300, MAX_EPS);
        let delta = (1.0 - eps) / (1.0 + eps);
        let mut q = hyst(u_min, eps)?;
        let l = LogarithmicQuantizer::new(u_min, eps);
        let mut rng = Rng(31337);
        for _ in 0..2000 {
            let u = 10f64.powf(10.0 + 298.0 * rng.unit());
            for y in [q.apply(u), l.apply(u)] {
                let err = (y - u).abs() / u;
                assert!(
                    err <= delta + 64.0 * f64::EPSILON,
                    "u = {u:e}: {err:e} > {delta:e}"
                );
            }
        }
        Ok(())
    }

    #[test]
    fn uniform_grid_value_past_max_saturates() -> Result<(), FmError> {
        // Was inf: round(MAX / 2.58e295) * 2.58e295 > f64::MAX.
        let step = 2.582_980_637_258_741_5e295;
        let mut q = (QuantizerConfig::Uniform { step }).build("q")?;
        for u in [f64::MAX, -f64::MAX, 0.999_999 * f64::MAX] {
            let y = q.apply(u);
            assert!(
                y.is_finite() && (y - u).abs() <= 0.5 * step,
                "u = {u:e}, y = {y:e}"
            );
        }
        Ok(())
    }
}
