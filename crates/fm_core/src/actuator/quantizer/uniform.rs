//! The midtread uniform quantizer: a fixed grid of resolution `step`, with an
//! absolute error bound instead of the sector of eq. (5).

use super::Flat;

/// Midtread uniform quantizer `Q(u) = step * round(u/step)` (round half away
/// from zero), so `|Q(u) - u| <= step/2`. A grid value beyond `f64::MAX`
/// saturates at `±f64::MAX` (still within `step/2` of `u`).
#[derive(Debug, Clone, PartialEq)]
pub struct UniformQuantizer {
    step: f64,
}

impl UniformQuantizer {
    /// Assumes a validated `step > 0` finite.
    pub(super) fn new(step: f64) -> Self {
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

    /// See [`Quantizer::flat`](super::Quantizer::flat): the cell of `u`, or
    /// `[u, u]` where the grid is finer than the float resolution.
    pub(super) fn flat(&self, u: f64) -> Flat {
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
    use crate::actuator::quantizer::tests::{close, Rng};
    use crate::actuator::quantizer::{QuantizerConfig, UniformParams};
    use crate::error::FmError;

    #[test]
    fn uniform_grid_and_error_bound() -> Result<(), FmError> {
        let mut q = (QuantizerConfig::Uniform(UniformParams { step: 0.1 })).build("q")?;
        assert_eq!(q.delta(), None);
        assert_eq!(q.apply(0.0), 0.0);
        assert_eq!(q.apply(0.04), 0.0);
        assert!(close(q.apply(0.06), 0.1));
        assert!(close(q.apply(-0.26), -0.3));
        // round half away from zero: 0.25/0.25-grid
        let mut h = (QuantizerConfig::Uniform(UniformParams { step: 0.5 })).build("q")?;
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
        let mut tiny = (QuantizerConfig::Uniform(UniformParams { step: 1e-300 })).build("q")?;
        assert_eq!(tiny.apply(1e300), 1e300);
        assert_eq!(tiny.apply(f64::MAX), f64::MAX);
        assert!(tiny.apply(f64::NAN).is_nan());
        Ok(())
    }

    // Regressions found by tests/proptest_actuator.rs.

    #[test]
    fn uniform_grid_value_past_max_saturates() -> Result<(), FmError> {
        // Was inf: round(MAX / 2.58e295) * 2.58e295 > f64::MAX.
        let step = 2.582_980_637_258_741_5e295;
        let mut q = (QuantizerConfig::Uniform(UniformParams { step })).build("q")?;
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
