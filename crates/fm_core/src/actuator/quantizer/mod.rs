//! Quantizers of the control channel: hysteresis (eq. 5), logarithmic and
//! uniform.
//!
//! The hysteresis and logarithmic quantizers share the level set
//! `u_i = eps^(1-i) * u_min`, `i = 1, 2, ...`, and the sector parameter
//! `delta = (1 - eps)/(1 + eps)`. Level indices are found in closed form from a
//! logarithm and then confirmed against the exact threshold comparisons, so the
//! cost per update does not depend on how many levels an input step crosses.
//!
//! This file holds the configuration ([`QuantizerConfig`]), the dispatch type
//! [`Quantizer`], the [`Flat`] interval returned by [`Quantizer::flat`] and
//! the constants shared by the kinds. The kinds live in `levels.rs` (the
//! shared level set and its lookups), `hysteresis.rs` (the state machine of
//! eq. (5)), `logarithmic.rs` and `uniform.rs`.

mod hysteresis;
mod levels;
mod logarithmic;
mod uniform;

use crate::error::FmResult;
use crate::schema::Rule;
use crate::{kinds, params};

pub use hysteresis::HysteresisQuantizer;
pub use logarithmic::LogarithmicQuantizer;
pub use uniform::UniformQuantizer;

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

kinds! {
    /// Which quantizer the chain has; at `quantizer` in a scenario, e.g.
    /// `{kind = "hysteresis", u_min = 0.02, eps = 0.5}`.
    pub enum QuantizerConfig: Copy {
        /// The hysteresis quantizer of eq. (5) on the logarithmic levels
        /// u_i = eps^(1-i) u_min and u_i (1 + delta), delta = (1 - eps)/(1 +
        /// eps), sign kept: it holds its output while the input stays within
        /// a level's band and switches only when |u| crosses a threshold in
        /// the direction it moves (a sign reversal passes through 0). Sector
        /// |Q(u) - u| <= delta |u| outside its dead band. The paper gives
        /// neither u_min nor eps.
        Hysteresis(LogLevels) = "hysteresis",
        /// A memoryless logarithmic quantizer on the hysteresis quantizer's
        /// levels u_i = eps^(1-i) u_min: Q(u) = sign(u) u_i for u_i/(1 +
        /// delta) < |u| <= u_i/(1 - delta), delta = (1 - eps)/(1 + eps), and
        /// 0 for |u| <= u_min/(1 + delta); the same sector |Q(u) - u| <=
        /// delta |u| outside that band.
        Logarithmic(LogLevels) = "logarithmic",
        Uniform(UniformParams) = "uniform",
    }
}

params! {
    /// The logarithmic level set u_i = eps^(1-i) u_min of the hysteresis and
    /// the logarithmic quantizer (each kind's doc says how it uses it).
    pub struct LogLevels: Copy {
        /// Smallest level u_min [N m], the quantizer's dead band.
        pub u_min: f64 = DEFAULT_U_MIN, Rule::Positive;
        /// Level ratio eps.
        pub eps: f64 = DEFAULT_EPS, Rule::AboveUpTo {
            lo: 0.0,
            hi: MAX_EPS,
            hi_text: "1 - 1e-12",
            why: ": closer to 1 the levels are finer than the float resolution of the level grid",
        };
    }
}

params! {
    /// Mid-tread uniform quantizer Q(u) = step round(u / step), |Q(u) - u| <= step / 2.
    pub struct UniformParams: Copy {
        /// Resolution [N m].
        pub step: f64 = 0.01, Rule::Positive;
    }
}

impl Default for QuantizerConfig {
    /// The hysteresis quantizer of the paper with the documented defaults
    /// [`DEFAULT_U_MIN`] and [`DEFAULT_EPS`].
    fn default() -> Self {
        QuantizerConfig::Hysteresis(LogLevels::default())
    }
}

impl QuantizerConfig {
    /// Validates and builds the quantizer in its initial state (output 0,
    /// previous input 0).
    pub fn build(&self, prefix: &str) -> FmResult<Quantizer> {
        self.validate(prefix)?;
        Ok(match *self {
            QuantizerConfig::Hysteresis(p) => {
                Quantizer::Hysteresis(HysteresisQuantizer::new(p.u_min, p.eps))
            }
            QuantizerConfig::Logarithmic(p) => {
                Quantizer::Logarithmic(LogarithmicQuantizer::new(p.u_min, p.eps))
            }
            QuantizerConfig::Uniform(p) => Quantizer::Uniform(UniformQuantizer::new(p.step)),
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

    /// What the staircase `u -> Q(u)` ([`Quantizer::flat`]) depends on: the
    /// hysteresis quantizer's state and sign; the memoryless kinds have one
    /// staircase.
    pub fn staircase_key(&self) -> (i64, u64) {
        match self {
            Quantizer::Hysteresis(q) => q.key(),
            Quantizer::Logarithmic(_) | Quantizer::Uniform(_) => (0, 0),
        }
    }

    /// About how many flats of one sign the staircase has with outputs of
    /// magnitude at most `a` (from any state; an upper bound up to one):
    /// two per level `u_i <= a` for the hysteresis quantizer (`u_i` and
    /// `u_i (1 + delta)`), one for the logarithmic one, `a / step` for the
    /// uniform one.
    pub fn flats_within(&self, a: f64) -> f64 {
        let levels = |l: &levels::Levels| (l.log_position(a) + 1.0).max(0.0);
        match self {
            Quantizer::Hysteresis(q) => 2.0 * levels(&q.levels),
            Quantizer::Logarithmic(q) => levels(&q.levels),
            Quantizer::Uniform(q) => a / q.step(),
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

/// An output and the interval of inputs that give it (see [`Quantizer::flat`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Flat {
    pub out: f64,
    pub lo: f64,
    pub hi: f64,
}

/// The signed interval of `|u|` in `[a_lo, a_hi]` on the side `sign`.
pub(super) fn signed(sign: f64, a_lo: f64, a_hi: f64) -> (f64, f64) {
    if sign > 0.0 {
        (a_lo, a_hi)
    } else {
        (-a_hi, -a_lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::FmError;

    /// The two kinds on one params struct each carry their own doc in the
    /// catalogue (the schema, Python's classes); a kind without one carries
    /// its params struct's.
    #[test]
    fn kinds_that_share_their_params_have_their_own_docs() {
        let catalog = QuantizerConfig::catalog();
        let doc = |kind: &str| catalog.iter().find(|k| k.kind == kind).map(|k| k.doc);
        let (hyst, log) = (doc("hysteresis").unwrap(), doc("logarithmic").unwrap());
        assert!(hyst.contains("hysteresis quantizer of eq. (5)"), "{hyst}");
        assert!(
            log.contains("memoryless") && !log.contains("eq. (5)"),
            "{log}"
        );
        assert_eq!(
            doc("uniform"),
            Some(<UniformParams as crate::schema::Params>::DOC)
        );
    }

    // Helpers up to `EPS` are shared with the test modules of the kinds; the
    // tests here cover the configuration and more than one kind.

    /// Small deterministic xorshift64* generator (no rand crate).
    pub(super) struct Rng(pub(super) u64);
    impl Rng {
        pub(super) fn next_u64(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
        /// Uniform in [0, 1).
        pub(super) fn unit(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    pub(super) fn hyst(u_min: f64, eps: f64) -> Result<HysteresisQuantizer, FmError> {
        match (QuantizerConfig::Hysteresis(LogLevels { u_min, eps })).build("quantizer")? {
            Quantizer::Hysteresis(q) => Ok(q),
            other => Err(FmError::invalid(
                "kind",
                format!("{other:?}"),
                "expected hysteresis",
            )),
        }
    }

    /// Independent level-set membership: |y| = u_min eps^(1-i) or that times
    /// (1+delta), for some integer i >= 1, up to rounding.
    pub(super) fn in_level_set(y: f64, u_min: f64, eps: f64) -> bool {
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

    pub(super) fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
    }

    // u_min = 0.02, eps = 0.5: delta = 1/3, u_1 = 0.02, u_1(1+delta) = 0.02667,
    // u_1/(1-delta) = 0.03, u_1/(1+delta) = 0.015, u_2 = 0.04, u_3 = 0.08.
    pub(super) const UM: f64 = 0.02;
    pub(super) const EPS: f64 = 0.5;

    /// `flat(u)` is what `apply(u)` would return from the same state, and the
    /// interval it gives is exactly the set of inputs with that output:
    /// inputs inside give it, inputs just outside do not. For all three
    /// kinds, from states reached by random input histories.
    #[test]
    fn flat_is_the_output_and_its_input_interval() -> Result<(), FmError> {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        let configs = [
            QuantizerConfig::Hysteresis(LogLevels {
                u_min: 0.02,
                eps: 0.5,
            }),
            QuantizerConfig::Hysteresis(LogLevels {
                u_min: 1e-3,
                eps: 0.9,
            }),
            QuantizerConfig::Logarithmic(LogLevels {
                u_min: 0.02,
                eps: 0.5,
            }),
            QuantizerConfig::Uniform(UniformParams { step: 0.05 }),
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
    fn validation_names_parameters() {
        let err = |c: QuantizerConfig| match c.build("quantizer") {
            Err(FmError::InvalidParameter { name, .. }) => name,
            _ => String::new(),
        };
        let hyst = |u_min, eps| QuantizerConfig::Hysteresis(LogLevels { u_min, eps });
        let log = |u_min, eps| QuantizerConfig::Logarithmic(LogLevels { u_min, eps });
        for (cfg, name) in [
            (hyst(0.0, 0.5), "quantizer.u_min"),
            (hyst(f64::INFINITY, 0.5), "quantizer.u_min"),
            (hyst(0.1, 1.0), "quantizer.eps"),
            (log(0.1, 0.0), "quantizer.eps"),
            (log(f64::NAN, 0.5), "quantizer.u_min"),
            (
                QuantizerConfig::Uniform(UniformParams { step: -1.0 }),
                "quantizer.step",
            ),
        ] {
            assert_eq!(err(cfg), name, "{cfg:?}");
        }
        assert!(QuantizerConfig::default().validate("").is_ok());
        match (QuantizerConfig::Uniform(UniformParams { step: 0.0 })).validate("") {
            Err(FmError::InvalidParameter { name, .. }) => assert_eq!(name, "step"),
            other => panic!("unexpected {other:?}"),
        }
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
                QuantizerConfig::Hysteresis(LogLevels { u_min: 1e-4, eps }),
                QuantizerConfig::Logarithmic(LogLevels { u_min: 1e-4, eps }),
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
        assert!((QuantizerConfig::Hysteresis(LogLevels {
            u_min: 1e-4,
            eps: MAX_EPS
        }))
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
}
