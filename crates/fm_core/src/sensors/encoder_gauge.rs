//! The `encoder_gauge` sensors: the Quanser rig's hub encoder, root strain
//! gauge and the filtered derivatives that estimate the rates.
//!
//! At each control instant the exact [`Measurement`] is replaced by:
//! * `theta`: the hub encoder's reading, a whole number of counts
//!   (2 pi / counts rad each, rounded to the nearest count);
//! * `theta_dot`: the encoder reading passed through the filtered
//!   derivative wc^2 s / (s^2 + 2 zeta wc s + wc^2), discretised exactly
//!   for an input held over the control period (zero-order hold), as the
//!   rig's software estimates the rate;
//! * `tip`: the strain gauge's reading. The gauge is calibrated to the
//!   root deflection angle alpha(L) / L (rad per volt); its voltage, with
//!   additive Gaussian noise from a seeded generator, is clipped to the
//!   ADC's range and rounded to its resolution, and read back as a tip
//!   deflection;
//! * `tip_dot`: the gauge's reading through the same filtered derivative;
//! * the signals no sensor of the rig reads (the tip slope, the root
//!   curvature and shear, the torque of the last step: the drive's current
//!   is not measured) are NaN, so that a law that reads them cannot run on
//!   exact values it would not have; a linear or expression law that names
//!   one is refused before the run (`ControllerKind::check_run`).
//!
//! It records what the controller read: `theta_measured`,
//! `theta_dot_estimated`, `tip_measured`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::{only_sensed, SensorSet, SensorsKind};
use crate::control::Measurement;
use crate::error::{FmError, FmResult, Num};
use crate::params;
use crate::schema::{join, Rule};
use crate::signals::Output;

/// The signals of `MEASURED` these sensors give; every other one is NaN.
const SENSED: &[&str] = &["theta", "theta_dot", "tip", "tip_dot"];

params! {
    /// Sensors of a digital loop: hub encoder, root strain gauge and the
    /// filtered derivative that estimates the hub rate. Needs `ts`. The
    /// defaults are the Quanser rig's (its encoder, the flexible link
    /// module's strain gauge on the Q8-USB board's ADC, the rate filter of
    /// Quanser's set-up scripts): 4096
    /// counts per revolution, a gauge of 0.0606 rad/V on a +-10 V 16-bit
    /// ADC, no noise, and wc = 2 pi 50 rad/s, zeta = 0.9.
    pub struct EncoderGauge {
        /// Encoder counts per revolution of the hub, >= 1.
        pub encoder_counts: u64 = 4096, Rule::Int { lo: 1, hi: 1 << 40 };
        /// Gauge calibration: root deflection angle alpha(L)/L per volt [rad/V], > 0.
        pub gauge_rad_per_volt: f64 = 0.0606, Rule::Positive;
        /// ADC input range +-gauge_range [V], > 0.
        pub gauge_range: f64 = 10.0, Rule::Positive;
        /// ADC resolution [bits] over the range, 1..=52.
        pub gauge_bits: u64 = 16, Rule::Int { lo: 1, hi: 52 };
        /// Standard deviation of the gauge's additive noise [V], >= 0.
        pub gauge_noise: f64 = 0.0, Rule::NonNegative;
        /// Seed of the noise generator; required when gauge_noise > 0.
        pub seed: Option<u64> = None, Rule::Any;
        /// Cut-off wc of the rate filter [rad/s], > 0 and below the Nyquist
        /// frequency pi / ts.
        pub rate_cutoff: f64 = 2.0 * std::f64::consts::PI * 50.0, Rule::Positive;
        /// Damping ratio zeta of the rate filter, > 0.
        pub rate_damping: f64 = 0.9, Rule::Positive;
    }
    check(c, path) {
        if c.gauge_noise > 0.0 && c.seed.is_none() {
            return Err(FmError::invalid(
                join(path, "seed"),
                "none",
                format!(
                    "must be set when {} > 0: noise is drawn from a seeded generator so that a run is reproducible",
                    join(path, "gauge_noise")
                ),
            ));
        }
        Ok(())
    }
}

impl SensorsKind for EncoderGauge {
    fn build(&self, ts: f64, length: f64) -> Box<dyn SensorSet> {
        Box::new(EncoderGaugeSensors::new(self, ts, length))
    }

    fn senses(&self) -> &'static [&'static str] {
        SENSED
    }

    /// The rate filter's cut-off must lie below the Nyquist frequency of
    /// the control period.
    fn check_loop(&self, path: &str, ts: f64) -> FmResult<()> {
        let nyquist = std::f64::consts::PI / ts;
        if self.rate_cutoff >= nyquist {
            return Err(FmError::invalid(
                join(path, "rate_cutoff"),
                Num(self.rate_cutoff),
                format!(
                    "must be < pi / ts = {} rad/s, the Nyquist frequency of the control period",
                    Num(nyquist)
                ),
            ));
        }
        Ok(())
    }
}

/// The second-order filtered derivative, exact under zero-order hold: the
/// state x = (x1, x2) of x1' = x2, x2' = -wc^2 x1 - 2 zeta wc x2 + u, the
/// output wc^2 x2, advanced by x <- Ad x + Bd u once per period.
#[derive(Debug, Clone)]
struct RateFilter {
    ad: [[f64; 2]; 2],
    bd: [f64; 2],
    wc2: f64,
    x: [f64; 2],
}

impl RateFilter {
    fn new(wc: f64, zeta: f64, ts: f64) -> Self {
        // exp of the block [[A, B], [0, 0]] ts gives Ad and Bd together.
        let m = nalgebra::Matrix3::new(
            0.0,
            1.0,
            0.0,
            -wc * wc,
            -2.0 * zeta * wc,
            1.0,
            0.0,
            0.0,
            0.0,
        ) * ts;
        let e = m.exp();
        RateFilter {
            ad: [[e[(0, 0)], e[(0, 1)]], [e[(1, 0)], e[(1, 1)]]],
            bd: [e[(0, 2)], e[(1, 2)]],
            wc2: wc * wc,
            x: [0.0; 2],
        }
    }

    /// At rest with a constant input u: the output is 0.
    fn settle(&mut self, u: f64) {
        self.x = [u / self.wc2, 0.0];
    }

    /// The output at this instant, then the state advanced over a period
    /// with `u` held.
    fn read(&mut self, u: f64) -> f64 {
        let y = self.wc2 * self.x[1];
        let [x1, x2] = self.x;
        self.x = [
            self.ad[0][0] * x1 + self.ad[0][1] * x2 + self.bd[0] * u,
            self.ad[1][0] * x1 + self.ad[1][1] * x2 + self.bd[1] * u,
        ];
        y
    }
}

/// The encoder and gauge of a run, with their memory (the filters' states,
/// the noise generator).
#[derive(Debug, Clone)]
pub struct EncoderGaugeSensors {
    cfg: EncoderGauge,
    count: f64,
    /// ADC step [V].
    lsb: f64,
    /// Link length L [m]: the gauge reads alpha(L) / L.
    length: f64,
    rate: RateFilter,
    tip_rate: RateFilter,
    rng: ChaCha8Rng,
    started: bool,
}

impl EncoderGaugeSensors {
    /// The sensors of a loop with period `ts` on a link of `length`
    /// (the config is validated by the scenario).
    pub fn new(cfg: &EncoderGauge, ts: f64, length: f64) -> Self {
        let mut s = EncoderGaugeSensors {
            cfg: cfg.clone(),
            count: 2.0 * std::f64::consts::PI / cfg.encoder_counts as f64,
            lsb: 2.0 * cfg.gauge_range / (1u64 << cfg.gauge_bits) as f64,
            length,
            rate: RateFilter::new(cfg.rate_cutoff, cfg.rate_damping, ts),
            tip_rate: RateFilter::new(cfg.rate_cutoff, cfg.rate_damping, ts),
            rng: ChaCha8Rng::seed_from_u64(0),
            started: false,
        };
        s.reset();
        s
    }

    /// One encoder count \[rad\].
    pub fn count(&self) -> f64 {
        self.count
    }

    /// The hub encoder's reading of `theta`.
    fn encoder(&self, theta: f64) -> f64 {
        (theta / self.count).round() * self.count
    }

    /// The strain gauge's reading of the tip deflection `tip`.
    fn gauge(&mut self, tip: f64) -> f64 {
        let c = &self.cfg;
        let noise = if c.gauge_noise > 0.0 {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            c.gauge_noise * z
        } else {
            0.0
        };
        let volts =
            (tip / self.length / c.gauge_rad_per_volt + noise).clamp(-c.gauge_range, c.gauge_range);
        (volts / self.lsb).round() * self.lsb * c.gauge_rad_per_volt * self.length
    }
}

impl SensorSet for EncoderGaugeSensors {
    /// Called once per control instant, in order.
    fn read(&mut self, m: &Measurement, out: &mut [f64]) -> Measurement {
        let theta = self.encoder(m.theta);
        let tip = self.gauge(m.tip);
        if !self.started {
            self.rate.settle(theta);
            self.tip_rate.settle(tip);
            self.started = true;
        }
        let read = Measurement {
            theta,
            theta_dot: self.rate.read(theta),
            tip,
            tip_dot: self.tip_rate.read(tip),
            ..*m
        };
        out.copy_from_slice(&[read.theta, read.theta_dot, read.tip]);
        only_sensed(&read, SENSED)
    }

    /// The filters at rest, the noise stream from its seed.
    fn reset(&mut self) {
        self.rng = ChaCha8Rng::seed_from_u64(self.cfg.seed.unwrap_or(0));
        self.started = false;
    }

    fn outputs(&self) -> Vec<Output> {
        vec![
            Output::new(
                "theta_measured",
                "rad",
                "Hub angle the controller read at the last control instant: the encoder's",
            ),
            Output::new(
                "theta_dot_estimated",
                "rad/s",
                "Hub rate the controller read at the last control instant: the rate filter's",
            ),
            Output::new(
                "tip_measured",
                "m",
                "Tip deflection the controller read at the last control instant: the strain gauge's",
            ),
        ]
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::super::SensorsConfig;
    use super::*;

    fn meas(theta: f64, tip: f64) -> Measurement {
        Measurement {
            theta,
            tip,
            ..Measurement::ZERO
        }
    }

    #[test]
    fn the_encoder_reads_whole_counts() {
        let mut s = EncoderGaugeSensors::new(&EncoderGauge::default(), 1e-3, 0.419);
        let q = 2.0 * std::f64::consts::PI / 4096.0;
        for theta in [0.0, 1e-4, 0.26, -0.7, 3.3] {
            let r = s.read(&meas(theta, 0.0), &mut [0.0; 3]).theta;
            let n = r / q;
            assert!((n - n.round()).abs() < 1e-9, "{theta}");
            assert!((r - theta).abs() <= 0.5 * q + 1e-15);
        }
    }

    #[test]
    fn the_rate_filter_is_the_exact_hold_equivalent_of_the_continuous_one() {
        // Sampled ramp theta_k = w k ts through the ZOH equivalent of
        // H(s) = s F(s), F = wc^2 / (s^2 + 2 zeta wc s + wc^2): its z-transform
        // is (1 - 1/z) Z{F}, so the estimate settles at w ts sum_k f(k ts),
        // f the impulse response of F (w (1 - (wc ts)^2/12 + ...), just below
        // w). f is known in closed form: an independent check of Ad, Bd.
        let ts = 1e-3;
        let (wc, zeta): (f64, f64) = (2.0 * std::f64::consts::PI * 50.0, 0.9);
        let cfg = EncoderGauge {
            encoder_counts: 1 << 40,
            ..Default::default()
        };
        let mut s = EncoderGaugeSensors::new(&cfg, ts, 0.419);
        let w = 2.5;
        let mut last = 0.0;
        for k in 0..400 {
            last = s
                .read(&meas(w * k as f64 * ts, 0.0), &mut [0.0; 3])
                .theta_dot;
        }
        let wd = wc * (1.0 - zeta * zeta).sqrt();
        let f = |t: f64| wc * wc / wd * (-zeta * wc * t).exp() * (wd * t).sin();
        let want = w * ts * (0..4000).map(|k| f(k as f64 * ts)).sum::<f64>();
        // The encoder's 2^40 counts per turn leave 6e-12 rad of rounding.
        assert!((last - want).abs() < 1e-7 * w, "{last} vs {want}");
        assert!((last / w - 1.0).abs() < 0.01);
    }

    #[test]
    fn the_gauge_rounds_to_the_adc_and_clips_to_its_range() {
        let cfg = EncoderGauge::default();
        let mut s = EncoderGaugeSensors::new(&cfg, 1e-3, 0.419);
        let lsb_tip = 20.0 / 65536.0 * 0.0606 * 0.419;
        let tip = 0.0123;
        let r = s.read(&meas(0.0, tip), &mut [0.0; 3]).tip;
        assert!((r - tip).abs() <= 0.5 * lsb_tip * (1.0 + 1e-9));
        let n = r / lsb_tip;
        assert!((n - n.round()).abs() < 1e-6);
        // 10 V is 0.606 rad of root angle: beyond it the reading is clipped.
        let big = s.read(&meas(0.0, 1.0), &mut [0.0; 3]).tip;
        assert!((big - 10.0 * 0.0606 * 0.419).abs() < 1e-12);
    }

    #[test]
    fn noise_is_reproducible_from_its_seed_and_needs_one() {
        let cfg = EncoderGauge {
            gauge_noise: 0.05,
            seed: Some(7),
            ..Default::default()
        };
        let read = |cfg: &EncoderGauge| {
            let mut s = EncoderGaugeSensors::new(cfg, 1e-3, 0.419);
            (0..50)
                .map(|_| s.read(&meas(0.0, 0.01), &mut [0.0; 3]).tip)
                .collect::<Vec<_>>()
        };
        let a = read(&cfg);
        assert_eq!(a, read(&cfg));
        assert_ne!(
            a,
            read(&EncoderGauge {
                seed: Some(8),
                ..cfg.clone()
            })
        );
        let mut s = EncoderGaugeSensors::new(&cfg, 1e-3, 0.419);
        let first: Vec<_> = (0..50)
            .map(|_| s.read(&meas(0.0, 0.01), &mut [0.0; 3]).tip)
            .collect();
        s.reset();
        let again: Vec<_> = (0..50)
            .map(|_| s.read(&meas(0.0, 0.01), &mut [0.0; 3]).tip)
            .collect();
        assert_eq!(first, again);
        let unseeded = EncoderGauge { seed: None, ..cfg };
        assert!(matches!(
            crate::schema::Params::validate(&unseeded, "sensors"),
            Err(FmError::InvalidParameter { name, .. }) if name == "sensors.seed"
        ));
    }

    #[test]
    fn sensors_need_a_sampled_loop_and_a_cutoff_below_nyquist() {
        let c = SensorsConfig::EncoderGauge(EncoderGauge::default());
        let name = |r: FmResult<()>| match r {
            Err(FmError::InvalidParameter { name, .. }) => name,
            _ => String::new(),
        };
        assert_eq!(name(c.check_loop("sensors", None)), "sensors");
        assert!(c.check_loop("sensors", Some(1e-3)).is_ok());
        assert_eq!(
            name(c.check_loop("sensors", Some(0.02))),
            "sensors.rate_cutoff"
        );
    }
}
