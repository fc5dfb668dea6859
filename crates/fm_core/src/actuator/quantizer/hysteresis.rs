//! The hysteresis quantizer of eq. (5): a state machine on `|u|` over the
//! shared level set (`levels.rs`), with each multi-level move computed
//! directly instead of one level at a time.

use std::cell::Cell;

use super::super::memo::{Keyed, Memo};
use super::levels::{clamp_index, first_false, Levels};
use super::{signed, Flat, INDEX_CAP};

/// Hysteresis quantizer of eq. (5) (after Zhou, Wen & Yang).
///
/// State machine on `|u|` with the sign carried separately. State index `s`:
/// `s = 0` outputs 0, `s = 2i-1` outputs `u_i`, `s = 2i` outputs
/// `u_i (1+delta)`. Each state has an up-threshold (left upwards while `|u|`
/// rises above it) and a down-threshold (left downwards while `|u|` falls below
/// it); see `Self::up_threshold` and `Self::down_threshold`.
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
    pub(super) levels: Levels,
    /// State index `s >= 0`, at most [`INDEX_CAP`].
    state: i64,
    /// Sign of the output (`+1.0` or `-1.0`); meaningless while `state == 0`.
    sign: f64,
    /// `|u|` at the previous (non-NaN) update.
    prev_abs: f64,
    /// Flats found, by the state they are of (see [`MemoFlats`]).
    memo: Memo<MemoFlats>,
}

/// States [`MemoFlats`] keeps flats of: a command that slides on a
/// threshold moves between a few states, and one that chatters across a
/// dead band between the same states on either sign (the paper's preset
/// visits eight, states 7-10 of both signs). The first states met are kept;
/// later ones are computed every time: a quantizer far finer than the
/// commands' range would otherwise replace its flats faster than it reads
/// them (measured on the proposed preset with eps = 0.99 and 0.999, while
/// the solve still walked such staircases before its secant steps: 63 and
/// 74 ms a run, against 67 and 84 ms with the oldest state replaced).
const MEMO_STATES: usize = 16;

/// Flats kept per state: more than the levels a loop solve walks across
/// inside a dead band.
const MEMO_FLATS: usize = 64;

/// The state index and the sign's bits a flat is of.
type MemoKey = (i64, u64);

/// The flats [`HysteresisQuantizer::flat`] found, by the state and sign they
/// are of.
///
/// The staircase `u -> Q(u)` from a state depends on the state index and the
/// sign alone: the previous `|u|` lies in the held state's band `[down(s),
/// up(s)]` (an update leaves it there), and inside that band rising and
/// falling both hold the state. So a flat stays valid for as long as the
/// quantizer is in its state, and whenever it comes back to it; a closed
/// loop that solves the same staircases step after step computes each flat
/// once. An input strictly inside a kept flat of the current state gets
/// that flat; the ends (open or closed by the threshold comparisons) are
/// always computed. The numbers are those the computation gives: the memo
/// changes no result (`memo_changes_no_flat` checks it against fresh
/// copies).
type MemoFlats = Keyed<MemoKey, StateFlats, MEMO_STATES>;

/// The flats of one state, in increasing order (they do not overlap).
#[derive(Clone)]
struct StateFlats {
    len: usize,
    flats: [Flat; MEMO_FLATS],
    /// Where the last lookup found its flat: a loop's lookups come back to
    /// the same few flats, so it and its neighbours are tried first.
    last: Cell<usize>,
}

impl Default for StateFlats {
    fn default() -> Self {
        StateFlats {
            len: 0,
            flats: [Flat::default(); MEMO_FLATS],
            last: Cell::new(0),
        }
    }
}

impl StateFlats {
    fn find(&self, u: f64) -> Option<Flat> {
        let flats = &self.flats[..self.len];
        let inside = |f: &Flat| f.lo < u && u < f.hi;
        let last = self.last.get();
        let near = last.saturating_sub(1)..(last + 2).min(self.len);
        let at = match near.into_iter().find(|&i| inside(&flats[i])) {
            Some(i) => i,
            None => {
                let i = flats.partition_point(|f| f.hi <= u);
                if !flats.get(i).is_some_and(inside) {
                    return None;
                }
                i
            }
        };
        self.last.set(at);
        Some(flats[at])
    }

    fn keep(&mut self, f: Flat) {
        let flats = &self.flats[..self.len];
        let at = flats.partition_point(|g| g.hi <= f.lo);
        let free = flats.get(at).is_none_or(|g| g.lo >= f.hi);
        if self.len < MEMO_FLATS && free {
            self.flats.copy_within(at..self.len, at + 1);
            self.flats[at] = f;
            self.len += 1;
        }
    }
}

impl HysteresisQuantizer {
    /// Assumes validated parameters (see
    /// [`QuantizerConfig::validate`](super::QuantizerConfig::validate)).
    pub(super) fn new(u_min: f64, eps: f64) -> Self {
        HysteresisQuantizer {
            levels: Levels::new(u_min, eps),
            state: 0,
            sign: 1.0,
            prev_abs: 0.0,
            memo: Memo::default(),
        }
    }

    /// Sector parameter `delta = (1 - eps)/(1 + eps)`.
    pub fn delta(&self) -> f64 {
        self.levels.delta
    }

    /// What the staircase `u -> Q(u)` depends on: the state index and the
    /// sign's bits (see [`MemoFlats`]).
    pub(super) fn key(&self) -> (i64, u64) {
        (self.state, self.sign.to_bits())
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

    /// `|u|` above which state `s` moves up (table of docs/user_guide/model.md, section 2):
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

    /// See [`Quantizer::flat`](super::Quantizer::flat). From a state `s > 0`
    /// of sign `+`, the output is a staircase in `u`: 0 on
    /// `(-u_min, u_1/(1+delta))`, the levels of `rise(0, |u|)` below that, and
    /// on the `+` side the held state on `[down(s), up(s)]`, the states above
    /// it between consecutive up-thresholds and the states below it between
    /// consecutive down-thresholds.
    pub(super) fn flat(&self, u: f64) -> Flat {
        let key = self.key();
        if let Some(f) = self.memo.read(|m| m.get(key).and_then(|s| s.find(u))) {
            return f;
        }
        let f = self.compute_flat(u);
        if f.lo < u && u < f.hi {
            self.memo.write(|m| {
                if let Some(s) = m.entry_if_room(key) {
                    s.keep(f);
                }
            });
        }
        f
    }

    /// [`Self::flat`] without the memo.
    fn compute_flat(&self, u: f64) -> Flat {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuator::quantizer::tests::{close, hyst, in_level_set, Rng, EPS, UM};
    use crate::actuator::quantizer::Quantizer;
    use crate::error::FmError;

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
    fn nan_input_keeps_state() -> Result<(), FmError> {
        let mut q = hyst(UM, EPS)?;
        let y = q.apply(0.5);
        assert!(q.apply(f64::NAN).is_nan());
        assert_eq!(q.apply(0.5), y);
        Ok(())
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

    /// The memo of flats changes no result: along random input histories
    /// (small moves that keep the state, jumps, sign reversals, exact
    /// thresholds), every flat equals the one a fresh copy computes, whether
    /// the input repeats one already asked, lies inside a kept flat, or sits
    /// on an edge.
    #[test]
    fn memo_changes_no_flat() -> Result<(), FmError> {
        let mut rng = Rng(0x51_7CC1_B727_220A);
        for (u_min, eps) in [(UM, EPS), (0.01, 0.9), (1e-3, 0.2)] {
            let mut q = hyst(u_min, eps)?;
            let mut asked: Vec<f64> = Vec::new();
            for step in 0..3000 {
                let scale = 10f64.powf(4.0 * rng.unit() - 2.5) * u_min * 10.0;
                let sign = if rng.unit() < 0.3 { -1.0 } else { 1.0 };
                let u = match step % 5 {
                    0 => q.up_threshold(q.state) * q.sign,
                    1 => q.down_threshold(q.state.max(1)) * q.sign,
                    _ => sign * scale,
                };
                for _ in 0..8 {
                    let x = match rng.next_u64() % 4 {
                        0 if !asked.is_empty() => {
                            asked[(rng.next_u64() % asked.len() as u64) as usize]
                        }
                        1 => {
                            let f = q.flat(u);
                            if rng.unit() < 0.5 {
                                f.lo
                            } else {
                                f.hi
                            }
                        }
                        _ => u * (1.0 + 0.2 * (rng.unit() - 0.5)),
                    };
                    let got = q.flat(x);
                    let fresh = q.clone().compute_flat(x);
                    assert!(
                        got.out.to_bits() == fresh.out.to_bits()
                            && got.lo.to_bits() == fresh.lo.to_bits()
                            && got.hi.to_bits() == fresh.hi.to_bits(),
                        "u = {x}, state {}: memo {got:?}, fresh {fresh:?}",
                        q.state
                    );
                    asked.push(x);
                    if asked.len() > 64 {
                        asked.remove(0);
                    }
                }
                q.apply(u);
            }
        }
        Ok(())
    }
}
