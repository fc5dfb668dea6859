//! The memoryless logarithmic quantizer: the levels and sector of the
//! hysteresis quantizer of eq. (5) (`levels.rs`) without its memory.

use super::levels::{clamp_index, first_false, Levels};
use super::{signed, Flat, INDEX_CAP};

/// Memoryless logarithmic quantizer with the levels and sector of the
/// hysteresis quantizer: `Q(u) = sign(u) u_i` for
/// `u_i/(1+delta) < |u| <= u_i/(1-delta)`, and 0 for `|u| <= u_min/(1+delta)`.
/// Levels above `f64::MAX` saturate at `f64::MAX`; NaN gives NaN.
#[derive(Debug, Clone, PartialEq)]
pub struct LogarithmicQuantizer {
    pub(super) levels: Levels,
}

impl LogarithmicQuantizer {
    /// Assumes validated parameters (see
    /// [`QuantizerConfig::validate`](super::QuantizerConfig::validate)).
    pub(super) fn new(u_min: f64, eps: f64) -> Self {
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

    /// See [`Quantizer::flat`](super::Quantizer::flat): the band of `u`.
    pub(super) fn flat(&self, u: f64) -> Flat {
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

#[cfg(test)]
mod tests {
    use crate::actuator::quantizer::tests::{close, in_level_set, Rng, EPS, UM};
    use crate::actuator::quantizer::{LogLevels, QuantizerConfig};
    use crate::error::FmError;

    #[test]
    fn logarithmic_levels_and_sector() -> Result<(), FmError> {
        let mut q = (QuantizerConfig::Logarithmic(LogLevels {
            u_min: UM,
            eps: EPS,
        }))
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
            let mut q = (QuantizerConfig::Logarithmic(LogLevels { u_min, eps })).build("q")?;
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
}
