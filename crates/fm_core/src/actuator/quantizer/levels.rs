//! The logarithmic level set shared by the hysteresis quantizer of eq. (5)
//! and the logarithmic quantizer: `u_i = eps^(1-i) u_min`, `i = 1, 2, ...`,
//! with `delta = (1 - eps)/(1 + eps)`, the logarithms that invert it, and the
//! index lookups (an estimate from the logarithm, confirmed by a galloping
//! search over the exact threshold comparisons).

use super::INDEX_CAP;

/// The geometric level set `u_i = eps^(1-i) u_min` shared by the hysteresis and
/// logarithmic quantizers, with the logarithms needed to invert it.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Levels {
    pub(super) u_min: f64,
    eps: f64,
    pub(super) delta: f64,
    ln_u_min: f64,
    /// `ln(1/eps) > 0`, the spacing of the levels on a log scale.
    ln_r: f64,
    /// `ln(1/(1-delta)) / ln(1/eps)` in (0, 1): where `u_i/(1-delta)` sits
    /// between `u_i` and `u_{i+1}` on the log scale.
    pub(super) c_up: f64,
    /// `ln(1+delta) / ln(1/eps)` in (0, 1): where `u_i/(1+delta)` sits below
    /// `u_i` on the log scale.
    pub(super) c_down: f64,
    /// `u_1 .. u_TABLE`, the same numbers [`Levels::u`] computes, looked up
    /// instead of raised to a power on every threshold test.
    table: [f64; TABLE],
}

/// Levels kept in [`Levels::table`]; with eps = 0.5 they reach 2^63 u_min.
const TABLE: usize = 64;

impl Levels {
    /// Assumes validated parameters: `u_min > 0` finite, `0 < eps < 1`.
    pub(super) fn new(u_min: f64, eps: f64) -> Self {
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
    pub(super) fn u(&self, i: i64) -> f64 {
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
    pub(super) fn log_position(&self, a: f64) -> f64 {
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
pub(super) fn clamp_index(x: f64, lo: i64, hi: i64) -> i64 {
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
pub(super) fn first_false(lo: i64, hi: i64, guess: i64, pred: impl Fn(i64) -> bool) -> i64 {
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
