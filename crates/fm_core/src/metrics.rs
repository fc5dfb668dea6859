//! Table I metrics of a hub-angle step response and its tip deflection.
//!
//! The one implementation behind `flexquant.metrics`, the batch runner and the
//! Python bindings. Definitions (the paper fixes neither the band nor the window):
//!
//! - the step is `s = theta_d - theta(t_0)`, the initial angle error (for the
//!   paper's runs from theta = 0, `s = theta_d`); a regulation run
//!   (`theta_d = 0`) from a nonzero angle is a step of `-theta(t_0)`. An
//!   initial error within `settle_band` of the run's largest error
//!   `max |theta - theta_d|` is no step (`s = 0`): the run starts at its
//!   target (to rounding) and is a disturbance rejection;
//! - overshoot: `100 max(sign(s) (theta - theta_d)) / |s|`, how far theta
//!   passes the target in the step's direction, clipped at 0; NaN when
//!   `s == 0` (no step, so nothing to overshoot);
//! - settling time: the first recorded instant after which
//!   `|theta - theta_d| <= settle_band |s|` holds to the end; when `s == 0`
//!   the band is relative to the largest error of the run,
//!   `settle_band max |theta - theta_d|`; `t[0]` if it always holds, NaN if
//!   the last instant is still outside the band;
//! - steady-state error: mean `|theta - theta_d|` over the instants with
//!   `t >= t_last - steady_window_s`;
//! - tip max `max |tip|`, tip peak-to-peak `max tip - min tip`, tip steady
//!   `max |tip|` over the steady window.
//!
//! NaN samples propagate into the maxima and means as in NumPy; a NaN sample
//! of theta counts as inside the settling band (NumPy's `nan > tol` is false).

use serde::{Deserialize, Serialize};

use crate::error::{FmError, FmResult, Num};

/// The two free choices of the Table I metrics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricSettings {
    /// Settling band, as a fraction of the step |theta_d - theta(t_0)|; in (0, 1).
    pub settle_band: f64,
    /// Length of the steady-state window at the end of the run \[s\]; > 0.
    pub steady_window_s: f64,
}

impl Default for MetricSettings {
    fn default() -> Self {
        MetricSettings::DEFAULT
    }
}

impl MetricSettings {
    /// The defaults (a 2% band, a 1 s window); the Python layer takes them
    /// from here (`_core.METRIC_DEFAULTS`).
    pub const DEFAULT: MetricSettings = MetricSettings {
        settle_band: 0.02,
        steady_window_s: 1.0,
    };

    /// Checks both settings; the error names the offending one.
    pub fn validate(&self) -> FmResult<()> {
        // Same acceptance as the Python reference: NaN fails both, +inf is a valid window.
        if !(self.settle_band > 0.0 && self.settle_band < 1.0) {
            return Err(FmError::invalid(
                "settle_band",
                Num(self.settle_band),
                "must lie in (0, 1)",
            ));
        }
        if self.steady_window_s.is_nan() || self.steady_window_s <= 0.0 {
            return Err(FmError::invalid(
                "steady_window_s",
                Num(self.steady_window_s),
                "must be > 0",
            ));
        }
        Ok(())
    }
}

/// The six Table I columns (NaN where a metric is undefined).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepMetrics {
    pub overshoot_pct: f64,
    pub settling_time_s: f64,
    pub steady_state_error_rad: f64,
    pub tip_max_m: f64,
    pub tip_peak_to_peak_m: f64,
    pub tip_steady_m: f64,
}

impl StepMetrics {
    /// Column names, in the paper's order (the keys of `TABLE1_KEYS` in Python).
    pub const KEYS: [&'static str; 6] = [
        "overshoot_pct",
        "settling_time_s",
        "steady_state_error_rad",
        "tip_max_m",
        "tip_peak_to_peak_m",
        "tip_steady_m",
    ];

    /// Values in the order of [`StepMetrics::KEYS`].
    pub fn values(&self) -> [f64; 6] {
        [
            self.overshoot_pct,
            self.settling_time_s,
            self.steady_state_error_rad,
            self.tip_max_m,
            self.tip_peak_to_peak_m,
            self.tip_steady_m,
        ]
    }

    /// All six NaN (the metrics of a sample that produced none).
    pub const NAN: StepMetrics = StepMetrics {
        overshoot_pct: f64::NAN,
        settling_time_s: f64::NAN,
        steady_state_error_rad: f64::NAN,
        tip_max_m: f64::NAN,
        tip_peak_to_peak_m: f64::NAN,
        tip_steady_m: f64::NAN,
    };
}

/// NaN-propagating max/min (NumPy's `max`/`min`); NaN for an empty input.
fn nan_max(xs: impl Iterator<Item = f64>) -> f64 {
    let mut m = f64::NEG_INFINITY;
    let mut any = false;
    for x in xs {
        any = true;
        if x.is_nan() {
            return f64::NAN;
        }
        if x > m {
            m = x;
        }
    }
    if any {
        m
    } else {
        f64::NAN
    }
}

fn nan_min(xs: impl Iterator<Item = f64>) -> f64 {
    -nan_max(xs.map(|x| -x))
}

/// First time after which `|y - target| <= band |target|` holds to the end
/// (`band` absolute when `target == 0`); `t[0]` if it always holds, NaN if the
/// last sample is outside. `t` and `y` must have the same, nonzero length.
pub fn settling_time(t: &[f64], y: &[f64], target: f64, band: f64) -> f64 {
    let tol = if target != 0.0 {
        band * target.abs()
    } else {
        band
    };
    settling_within(t, y, target, tol)
}

/// First time after which `|y - target| <= tol` holds to the end; `t[0]` if
/// it always holds, NaN if the last sample is outside.
fn settling_within(t: &[f64], y: &[f64], target: f64, tol: f64) -> f64 {
    match y.iter().rposition(|&v| (v - target).abs() > tol) {
        None => t.first().copied().unwrap_or(f64::NAN),
        Some(last) if last + 1 >= t.len() => f64::NAN,
        Some(last) => t[last + 1],
    }
}

/// Table I metrics of recorded signals (see the module documentation).
pub fn step_metrics(
    t: &[f64],
    theta: &[f64],
    tip: &[f64],
    theta_d: f64,
    s: &MetricSettings,
) -> FmResult<StepMetrics> {
    s.validate()?;
    if t.len() < 2 {
        return Err(FmError::invalid(
            "t",
            format!("{} instants", t.len()),
            "metrics need at least two recorded instants",
        ));
    }
    for (name, v) in [("theta", theta), ("tip", tip)] {
        if v.len() != t.len() {
            return Err(FmError::invalid(
                name,
                format!("{} values", v.len()),
                format!("must have one value per instant of t ({})", t.len()),
            ));
        }
    }
    let t_last = t[t.len() - 1];
    let steady = |i: &usize| t[*i] >= t_last - s.steady_window_s;

    // A step is an initial error above the band of the run's largest error;
    // a smaller one (a run that starts at, or within rounding of, its
    // target) has no step to overshoot or to settle relative to.
    let peak = nan_max(theta.iter().map(|v| (v - theta_d).abs()));
    let initial = theta_d - theta[0];
    let step = if initial.abs() > s.settle_band * peak {
        initial
    } else {
        0.0
    };
    let overshoot_pct = if step != 0.0 {
        let excess = if step > 0.0 {
            nan_max(theta.iter().copied()) - theta_d
        } else {
            theta_d - nan_min(theta.iter().copied())
        };
        let pct = 100.0 * excess / step.abs();
        // Python's max(0.0, pct): 0 unless pct > 0 (so NaN gives 0).
        if pct > 0.0 {
            pct
        } else {
            0.0
        }
    } else {
        f64::NAN
    };
    let scale = if step != 0.0 { step.abs() } else { peak };

    let (mut sum, mut count) = (0.0, 0usize);
    for i in (0..t.len()).filter(steady) {
        sum += (theta[i] - theta_d).abs();
        count += 1;
    }
    let steady_state_error_rad = if count > 0 {
        sum / count as f64
    } else {
        f64::NAN
    };

    Ok(StepMetrics {
        overshoot_pct,
        settling_time_s: settling_within(t, theta, theta_d, s.settle_band * scale),
        steady_state_error_rad,
        tip_max_m: nan_max(tip.iter().map(|x| x.abs())),
        tip_peak_to_peak_m: nan_max(tip.iter().copied()) - nan_min(tip.iter().copied()),
        tip_steady_m: nan_max((0..t.len()).filter(steady).map(|i| tip[i].abs())),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect()
    }

    fn second_order_step(zeta: f64, wn: f64, t: f64, yf: f64) -> f64 {
        let r = (1.0 - zeta * zeta).sqrt();
        yf * (1.0 - (-zeta * wn * t).exp() * (wn * r * t + zeta.acos()).sin() / r)
    }

    #[test]
    fn first_order_lag_settles_at_ln_50_without_overshoot() -> FmResult<()> {
        let t = linspace(0.0, 10.0, 10_001);
        let y: Vec<f64> = t.iter().map(|&x| 1.0 - (-x).exp()).collect();
        let tip: Vec<f64> = t.iter().map(|&x| 0.1 * x.cos()).collect();
        let m = step_metrics(&t, &y, &tip, 1.0, &MetricSettings::default())?;
        assert_eq!(m.overshoot_pct, 0.0);
        // 2% band is left for good at t = ln 50; the recorded instant is the next grid point.
        let ln50 = 50f64.ln();
        assert!(m.settling_time_s >= ln50 && m.settling_time_s <= ln50 + 1e-3 + 1e-12);
        assert!((m.tip_max_m - 0.1).abs() < 1e-15);
        assert!((m.tip_peak_to_peak_m - 0.2).abs() < 2e-5);
        let tail: Vec<f64> = t
            .iter()
            .filter(|&&x| x >= 9.0)
            .map(|&x| (-x).exp())
            .collect();
        let mean = tail.iter().sum::<f64>() / tail.len() as f64;
        assert!((m.steady_state_error_rad - mean).abs() <= 1e-12 * mean);
        let steady_tip = t
            .iter()
            .filter(|&&x| x >= 9.0)
            .map(|&x| (0.1 * x.cos()).abs())
            .fold(0.0, f64::max);
        assert_eq!(m.tip_steady_m, steady_tip);
        Ok(())
    }

    #[test]
    fn underdamped_second_order_overshoot_matches_closed_form() -> FmResult<()> {
        let (zeta, wn, yf) = (0.5, 10.0, 0.3);
        let t = linspace(0.0, 10.0, 200_001);
        let y: Vec<f64> = t
            .iter()
            .map(|&x| second_order_step(zeta, wn, x, yf))
            .collect();
        let m = step_metrics(&t, &y, &vec![0.0; t.len()], yf, &MetricSettings::default())?;
        let exact = 100.0 * (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!((m.overshoot_pct - exact).abs() < 1e-6 * exact, "{m:?}");
        // The 2% envelope bound exp(-zeta wn t)/sqrt(1-zeta^2) = 0.02 is an upper
        // bound of the last exit; the last exit lies within half a period below it.
        let r = (1.0 - zeta * zeta).sqrt();
        let t_env = -(0.02 * r).ln() / (zeta * wn);
        let half = std::f64::consts::PI / (wn * r);
        assert!(m.settling_time_s <= t_env + 5e-5 && m.settling_time_s >= t_env - half);
        assert!(m.steady_state_error_rad < 1e-12);
        assert_eq!(m.tip_max_m, 0.0);
        Ok(())
    }

    #[test]
    fn negative_target_and_zero_target() -> FmResult<()> {
        let t = linspace(0.0, 5.0, 501);
        let y: Vec<f64> = t
            .iter()
            .map(|&x| -second_order_step(0.5, 10.0, x, 0.3))
            .collect();
        let pos: Vec<f64> = y.iter().map(|v| -v).collect();
        let s = MetricSettings::default();
        let a = step_metrics(&t, &y, &y, -0.3, &s)?;
        let b = step_metrics(&t, &pos, &pos, 0.3, &s)?;
        assert_eq!(a.overshoot_pct, b.overshoot_pct);
        assert_eq!(a.settling_time_s, b.settling_time_s);
        let z = step_metrics(&t, &y, &y, 0.0, &s)?;
        assert!(z.overshoot_pct.is_nan());
        Ok(())
    }

    #[test]
    fn regulation_to_zero_is_the_step_from_the_initial_angle() -> FmResult<()> {
        // theta from 0.3 to 0 is the step response to 0.3 mirrored and shifted:
        // the same overshoot and settling time.
        let t = linspace(0.0, 5.0, 5001);
        let up: Vec<f64> = t
            .iter()
            .map(|&x| second_order_step(0.5, 10.0, x, 0.3))
            .collect();
        let down: Vec<f64> = up.iter().map(|v| 0.3 - v).collect();
        let s = MetricSettings::default();
        let a = step_metrics(&t, &up, &up, 0.3, &s)?;
        let b = step_metrics(&t, &down, &down, 0.0, &s)?;
        assert!(a.overshoot_pct > 10.0);
        assert!((a.overshoot_pct - b.overshoot_pct).abs() <= 1e-9 * a.overshoot_pct);
        assert_eq!(a.settling_time_s, b.settling_time_s);
        Ok(())
    }

    #[test]
    fn without_a_step_the_band_is_relative_to_the_largest_error() -> FmResult<()> {
        // theta(0) = theta_d = 0, a decaying disturbance 0.1 e^-t sin(20 t):
        // settled once the envelope is below 2% of the peak error.
        let t = linspace(0.0, 10.0, 10_001);
        let y: Vec<f64> = t
            .iter()
            .map(|&x| 0.1 * (-x).exp() * (20.0 * x).sin())
            .collect();
        let m = step_metrics(&t, &y, &y, 0.0, &MetricSettings::default())?;
        assert!(m.overshoot_pct.is_nan());
        let peak = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let tol = 0.02 * peak;
        let last_out = y.iter().rposition(|v| v.abs() > tol).unwrap();
        assert_eq!(m.settling_time_s, t[last_out + 1]);
        // The envelope 0.1 e^-t falls below the band near t = ln(0.1 / tol).
        let t_env = (0.1 / tol).ln();
        assert!(m.settling_time_s <= t_env && m.settling_time_s > t_env - 0.2);
        Ok(())
    }

    #[test]
    fn unsettled_response_has_nan_settling_time() {
        let t = linspace(0.0, 10.0, 10_001);
        let slow: Vec<f64> = t.iter().map(|&x| 1.0 - (-0.1 * x).exp()).collect();
        assert!(settling_time(&t, &slow, 1.0, 0.02).is_nan());
        // Always inside: the first instant.
        assert_eq!(settling_time(&t, &vec![1.0; t.len()], 1.0, 0.02), 0.0);
    }

    #[test]
    fn nan_propagates_into_tip_maxima() -> FmResult<()> {
        let t = [0.0, 1.0, 2.0];
        let tip = [0.0, f64::NAN, 0.1];
        let m = step_metrics(&t, &[0.0, 1.0, 1.0], &tip, 1.0, &MetricSettings::default())?;
        assert!(m.tip_max_m.is_nan() && m.tip_peak_to_peak_m.is_nan() && m.tip_steady_m.is_nan());
        assert_eq!(m.overshoot_pct, 0.0);
        Ok(())
    }

    fn invalid_name(r: FmResult<StepMetrics>) -> String {
        match r {
            Err(FmError::InvalidParameter { name, .. }) => name,
            other => panic!("expected InvalidParameter, got {other:?}"),
        }
    }

    #[test]
    fn invalid_inputs_name_the_parameter() {
        let t = [0.0, 1.0];
        let ok = MetricSettings::default();
        for band in [0.0, 1.0, 1.5, -0.1, f64::NAN] {
            let s = MetricSettings {
                settle_band: band,
                ..ok
            };
            assert_eq!(
                invalid_name(step_metrics(&t, &t, &t, 1.0, &s)),
                "settle_band"
            );
        }
        for w in [0.0, -1.0, f64::NAN] {
            let s = MetricSettings {
                steady_window_s: w,
                ..ok
            };
            assert_eq!(
                invalid_name(step_metrics(&t, &t, &t, 1.0, &s)),
                "steady_window_s"
            );
        }
        let inf = MetricSettings {
            steady_window_s: f64::INFINITY,
            ..ok
        };
        assert!(step_metrics(&t, &t, &t, 1.0, &inf).is_ok());
        assert_eq!(
            invalid_name(step_metrics(&[0.0], &[0.0], &[0.0], 1.0, &ok)),
            "t"
        );
        assert_eq!(
            invalid_name(step_metrics(&t, &[0.0], &t, 1.0, &ok)),
            "theta"
        );
        assert_eq!(invalid_name(step_metrics(&t, &t, &[0.0], 1.0, &ok)), "tip");
    }
}
