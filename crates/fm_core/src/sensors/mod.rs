//! Sensors of a digital loop: what a rig's controller reads instead of the
//! exact state (the paper's future work: state and output quantization).
//! A slot like the others: each kind is a params struct of its own file
//! that builds a [`SensorSet`] and says which signals it gives; the set
//! reads the exact [`Measurement`] at each control instant and records its
//! readings as declared outputs.
//!
//! Sensors exist only on a sampled loop (`ts` set): the continuous-time
//! loop, closed implicitly within each step, has no instants at which a
//! sensor is read.

mod encoder_gauge;

pub use encoder_gauge::{EncoderGauge, EncoderGaugeSensors};

use crate::control::{Measurement, MEASURED};
use crate::error::{FmError, FmResult};
use crate::kinds;
use crate::signals::Output;

/// The sensors of a run, with their memory.
pub trait SensorSet: Send + std::fmt::Debug {
    /// What the controller reads at a control instant, from the exact
    /// measurement `m`: the signals the kind gives
    /// ([`SensorsKind::senses`]), every other one NaN, so that a law cannot
    /// run on exact values it would not have. Writes the declared outputs
    /// ([`SensorSet::outputs`]) to `out`. Called once per control instant,
    /// in order.
    fn read(&mut self, m: &Measurement, out: &mut [f64]) -> Measurement;

    /// Back to the start of a run.
    fn reset(&mut self);

    /// The readings it records (`theta_measured`, ...).
    fn outputs(&self) -> Vec<Output>;
}

/// What every sensors kind's params struct knows of itself.
pub trait SensorsKind {
    /// The sensors of a loop with period `ts` on a link of `length` (the
    /// params are validated).
    fn build(&self, ts: f64, length: f64) -> Box<dyn SensorSet>;

    /// The signals of [`MEASURED`] it gives; a law that reads another is
    /// refused before the run.
    fn senses(&self) -> &'static [&'static str];

    /// The checks against the loop's control period `ts`; errors name
    /// `{path}.{field}`.
    fn check_loop(&self, _path: &str, _ts: f64) -> FmResult<()> {
        Ok(())
    }
}

kinds! {
    /// The sensors a digital loop reads, at `sensors` in a scenario, e.g.
    /// `{kind = "encoder_gauge", gauge_noise = 0.01, seed = 1}`; absent:
    /// the controller reads the exact state. Needs `ts`.
    pub enum SensorsConfig => dyn SensorsKind {
        EncoderGauge(EncoderGauge) = "encoder_gauge",
    }
}

impl SensorsConfig {
    /// The checks that need the loop: sensors need a control period `ts`,
    /// and then the kind's own ([`SensorsKind::check_loop`]).
    pub fn check_loop(&self, path: &str, ts: Option<f64>) -> FmResult<()> {
        let Some(ts) = ts else {
            return Err(FmError::invalid(
                path,
                "a sensors table",
                "needs a sampled loop: set ts (sensors are read at the instants of a digital \
                 controller; the continuous-time loop has none)",
            ));
        };
        self.as_dyn().check_loop(path, ts)
    }

    /// The signals of [`MEASURED`] the sensors give.
    pub fn senses(&self) -> &'static [&'static str] {
        self.as_dyn().senses()
    }

    /// The sensors of a loop with period `ts` on a link of `length`.
    pub fn build(&self, ts: f64, length: f64) -> Box<dyn SensorSet> {
        self.as_dyn().build(ts, length)
    }
}

/// `read` with every signal of [`MEASURED`] outside `sensed` set to NaN.
pub(crate) fn only_sensed(read: &Measurement, sensed: &[&str]) -> Measurement {
    let mut v = read.values();
    for (i, s) in MEASURED.iter().enumerate() {
        if !sensed.contains(&s.name) {
            v[i + 2] = f64::NAN;
        }
    }
    Measurement::from_values(&v)
}

impl Default for SensorsConfig {
    /// The rig's encoder and gauge.
    fn default() -> Self {
        SensorsConfig::EncoderGauge(EncoderGauge::default())
    }
}
