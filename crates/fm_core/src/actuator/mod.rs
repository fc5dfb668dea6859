//! Actuator chain: u_d -> saturation -> quantizer -> v -> dead zone -> drive
//! -> tau.
//!
//! Every controller acts through the same chain (model.md section 2); each
//! stage may be absent so that the ideal actuator, either nonlinearity alone,
//! or both can be simulated. The order is a rig's: the command (volts on a
//! motor drive) is limited by the DAC, quantized, passes the dead zone, and
//! the drive turns it into hub torque.

mod dead_zone;
mod drive;
mod memo;
mod quantizer;
mod saturation;

use serde::{Deserialize, Serialize};

use crate::error::FmResult;
use memo::{Keyed, Memo};

pub use dead_zone::{DeadZone, DeadZoneConfig};
pub use drive::{DirectDrive, DriveConfig, DriveStage, GainDrive, MotorDrive};
pub use quantizer::{
    Flat, HysteresisQuantizer, LogLevels, LogarithmicQuantizer, Quantizer, QuantizerConfig,
    UniformParams, UniformQuantizer, DEFAULT_EPS, DEFAULT_U_MIN, MAX_EPS,
};
pub use saturation::SaturationConfig;

/// Which stages the chain has. Dict form:
/// `{"quantizer": {"kind": "hysteresis", ...}, "dead_zone": {"g": 1, "l1": 0.2, "l2": -0.2}}`;
/// a missing key means that stage is absent (the default is the ideal actuator).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorConfig {
    #[serde(default)]
    pub saturation: Option<SaturationConfig>,
    #[serde(default)]
    pub quantizer: Option<QuantizerConfig>,
    #[serde(default)]
    pub dead_zone: Option<DeadZoneConfig>,
    #[serde(default)]
    pub drive: DriveConfig,
}

/// Signals of one pass through the chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorOutput {
    /// Command from the controller.
    pub u_d: f64,
    /// Quantizer output `Q(sat(u_d))`, or `sat(u_d)` without a quantizer
    /// (`sat` the saturation, the identity without one).
    pub v: f64,
    /// Torque on the hub: the drive's torque for `D(v)` (`v` without a
    /// dead zone).
    pub tau: f64,
}

/// A look at the chain's response to one command (see [`ActuatorChain::peek`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peek {
    pub out: ActuatorOutput,
    pub lo: f64,
    pub hi: f64,
}

impl Peek {
    /// Whether the torque is constant on an interval of commands around u_d.
    pub fn is_flat(&self) -> bool {
        self.lo < self.hi
    }
}

/// The actuator chain `tau = drive(D(Q(sat(u_d))))`, eqs. (5)-(6), each
/// stage but the drive optional.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorChain {
    saturation: Option<SaturationConfig>,
    quantizer: Option<Quantizer>,
    dead_zone: Option<DeadZone>,
    drive: DriveConfig,
    /// The hub rate as a function of the torque, w0 + w1 tau, that a
    /// rate-dependent drive sees (see [`ActuatorChain::set_rate`]).
    rate: (f64, f64),
    /// The dead bands found, by the quantizer's staircase (see
    /// [`ActuatorChain::dead_band`]).
    bands: Memo<Keyed<(i64, u64), (f64, f64), BAND_ENTRIES>>,
    /// See [`ActuatorChain::coarse`].
    coarse: bool,
}

/// Most quantizer flats [`ActuatorChain::dead_band`] walks to a side. A band
/// of more (levels much finer than the dead zone: the quantizer's state,
/// and so the band, changes nearly every step) costs more to walk per state
/// than the solve's own walk, which takes its place.
const MAX_BAND_FLATS: usize = 16;

/// Dead bands [`ActuatorChain::bands`] keeps (one per staircase).
const BAND_ENTRIES: usize = 16;

/// A command just past the edge `e` on the side `dir` (+1 above, -1 below).
pub(crate) fn beside(e: f64, dir: f64) -> f64 {
    e + dir * (1e-12 * e.abs()).max(f64::MIN_POSITIVE)
}

impl ActuatorChain {
    /// Validates and builds the chain. Errors name parameters as
    /// `saturation.*`, `quantizer.*`, `dead_zone.*` and `drive.*`.
    pub fn new(cfg: &ActuatorConfig) -> FmResult<Self> {
        if let Some(s) = &cfg.saturation {
            crate::schema::Params::validate(s, "saturation")?;
        }
        let quantizer = cfg
            .quantizer
            .as_ref()
            .map(|q| q.build("quantizer"))
            .transpose()?;
        let dead_zone = cfg
            .dead_zone
            .as_ref()
            .map(|d| DeadZone::new(d, "dead_zone"))
            .transpose()?;
        cfg.drive.validate("drive")?;
        let coarse = match (&quantizer, &dead_zone) {
            (Some(q), Some(d)) => q.flats_within(d.l1().max(-d.l2())) <= MAX_BAND_FLATS as f64,
            _ => false,
        };
        Ok(ActuatorChain {
            saturation: cfg.saturation,
            quantizer,
            dead_zone,
            drive: cfg.drive,
            rate: (0.0, 0.0),
            bands: Memo::default(),
            coarse,
        })
    }

    /// The command after the saturation stage.
    fn saturated(&self, u_d: f64) -> f64 {
        match &self.saturation {
            Some(s) => s.apply(u_d),
            None => u_d,
        }
    }

    /// One control update.
    pub fn apply(&mut self, u_d: f64) -> ActuatorOutput {
        let u = self.saturated(u_d);
        let v = match self.quantizer.as_mut() {
            Some(q) => q.apply(u),
            None => u,
        };
        let tau = self.torque(v);
        ActuatorOutput { u_d, v, tau }
    }

    /// What [`ActuatorChain::apply`] would return for `u_d`, without changing
    /// the quantizer's memory, with the interval `[lo, hi]` around `u_d` of
    /// commands that give the same torque from the current state. Where the
    /// torque varies continuously with the command, `lo = hi = u_d`.
    pub fn peek(&self, u_d: f64) -> Peek {
        let u = self.saturated(u_d);
        let (v, lo, hi) = match &self.quantizer {
            Some(q) => {
                let f = q.flat(u);
                (f.out, f.lo, f.hi)
            }
            None => match &self.dead_zone {
                Some(d) if u >= d.l2() && u <= d.l1() => (u, d.l2(), d.l1()),
                _ => (u, u, u),
            },
        };
        let (lo, hi) = match &self.saturation {
            Some(s) => s.widen((lo, hi)),
            None => (lo, hi),
        };
        let tau = self.torque(v);
        Peek {
            out: ActuatorOutput { u_d, v, tau },
            lo,
            hi,
        }
    }

    /// Whether the quantizer's staircase is coarse against the dead zone:
    /// at most [`MAX_BAND_FLATS`] flats to a side of its band. Walking a
    /// coarse staircase flat by flat is cheap; a fine one (levels far
    /// finer than the dead zone) is better bracketed.
    pub fn coarse(&self) -> bool {
        self.coarse
    }

    /// Where the quantizer's output for `u_d` lies in the dead zone's band
    /// (so that the torque is the drive's at D = 0): the commands around
    /// `u_d` whose outputs lie in it too, from the lower edge of the lowest
    /// such flat to the upper edge of the highest (an end reached by the
    /// saturation is infinite, as in [`ActuatorChain::peek`]). Every command
    /// inside gives the same torque; a command just past an edge
    /// ([`beside`]) gives another flat. None without a quantizer or a dead
    /// zone, outside the band, or past [`MAX_BAND_FLATS`] flats to a side
    /// (then at once when the quantizer's levels say so,
    /// [`Quantizer::flats_within`]). Found by walking the flats out from the
    /// flat of command 0 once per staircase of the quantizer, then looked
    /// up, so the answer depends on the staircase alone.
    pub fn dead_band(&self, u_d: f64) -> Option<(f64, f64)> {
        if !self.coarse {
            return None;
        }
        let (q, d) = (self.quantizer.as_ref()?, self.dead_zone.as_ref()?);
        let inside = |v: f64| v >= d.l2() && v <= d.l1();
        if !inside(q.flat(self.saturated(u_d)).out) {
            return None;
        }
        let key = q.staircase_key();
        let band = match self.bands.read(|b| b.get(key).copied()) {
            Some(band) => band,
            None => {
                // From the flat of command 0 (the band is one interval
                // around it, the staircase being monotone), so that the
                // answer depends on the staircase alone.
                let zero = q.flat(self.saturated(0.0));
                let edge = |dir: f64| -> f64 {
                    if !inside(zero.out) {
                        return f64::NAN;
                    }
                    let mut g = zero;
                    for _ in 0..MAX_BAND_FLATS {
                        let e = if dir > 0.0 { g.hi } else { g.lo };
                        if !e.is_finite() {
                            return e;
                        }
                        let next = q.flat(beside(e, dir));
                        if !inside(next.out) {
                            return e;
                        }
                        g = next;
                    }
                    f64::NAN
                };
                let band = (edge(-1.0), edge(1.0));
                self.bands.write(|b| *b.entry(key) = band);
                band
            }
        };
        if band.0.is_nan() || band.1.is_nan() {
            return None;
        }
        Some(match &self.saturation {
            Some(s) => s.widen(band),
            None => band,
        })
    }

    /// The dead-zone stage, D(v) or v without a dead zone, then the drive
    /// at the hub rate of [`ActuatorChain::set_rate`].
    pub fn torque(&self, v: f64) -> f64 {
        let x = match self.dead_zone.as_ref() {
            Some(d) => d.apply(v),
            None => v,
        };
        let (w0, w1) = self.rate;
        self.drive.as_dyn().closed(x, w0, w1)
    }

    /// The hub rate the drive sees, as a function of the torque it gives:
    /// w0 + w1 tau (w1 >= 0). A plant step's mean hub rate is affine in the
    /// torque held over it; at an instant, w1 = 0.
    pub fn set_rate(&mut self, w0: f64, w1: f64) {
        self.rate = (w0, w1);
    }

    /// Whether the drive's torque depends on the hub rate (then every plant
    /// step solves its torque with the rate it produces).
    pub fn rate_dependent(&self) -> bool {
        self.drive.as_dyn().rate_dependent()
    }

    /// Unit of the chain's commands (u_d, v): the drive's input unit.
    pub fn command_unit(&self) -> &'static str {
        self.drive.as_dyn().input_unit()
    }

    /// Back to the initial state (the quantizer's memory is cleared).
    pub fn reset(&mut self) {
        if let Some(q) = self.quantizer.as_mut() {
            q.reset();
        }
    }

    /// The quantizer stage, if any.
    pub fn quantizer(&self) -> Option<&Quantizer> {
        self.quantizer.as_ref()
    }

    /// The dead-zone stage, if any.
    pub fn dead_zone(&self) -> Option<&DeadZone> {
        self.dead_zone.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::FmError;

    const Q: QuantizerConfig = QuantizerConfig::Hysteresis(LogLevels {
        u_min: 0.02,
        eps: 0.5,
    });

    #[test]
    fn ideal_chain_passes_through() -> FmResult<()> {
        let mut c = ActuatorChain::new(&ActuatorConfig::default())?;
        for u in [-3.0, 0.0, 0.01, 7.5] {
            assert_eq!(
                c.apply(u),
                ActuatorOutput {
                    u_d: u,
                    v: u,
                    tau: u
                }
            );
        }
        Ok(())
    }

    #[test]
    fn quantizer_only() -> FmResult<()> {
        let mut c = ActuatorChain::new(&ActuatorConfig {
            quantizer: Some(Q),
            dead_zone: None,
            ..Default::default()
        })?;
        let out = c.apply(0.025);
        assert_eq!(out.v, 0.02);
        assert_eq!(out.tau, out.v);
        assert_eq!(c.apply(0.01).v, 0.0);
        Ok(())
    }

    #[test]
    fn dead_zone_only() -> FmResult<()> {
        let mut c = ActuatorChain::new(&ActuatorConfig {
            quantizer: None,
            dead_zone: Some(DeadZoneConfig::SIMULATION),
            ..Default::default()
        })?;
        let out = c.apply(0.5);
        assert_eq!(out.v, 0.5);
        assert!((out.tau - 0.3).abs() < 1e-12);
        assert_eq!(c.apply(0.1).tau, 0.0);
        Ok(())
    }

    #[test]
    fn both_stages_and_reset() -> FmResult<()> {
        let mut c = ActuatorChain::new(&ActuatorConfig {
            quantizer: Some(Q),
            dead_zone: Some(DeadZoneConfig::SIMULATION),
            ..Default::default()
        })?;
        // 0.5 in (u_5/(1-delta), u_6] = (0.48, 0.64]: v = u_5 (1+delta) = 0.32 * 4/3
        let out = c.apply(0.5);
        assert!((out.v - 0.32 * 4.0 / 3.0).abs() < 1e-12);
        assert!((out.tau - (out.v - 0.2)).abs() < 1e-12);
        // quantized below the dead zone: no torque
        assert_eq!(c.apply(0.1).tau, 0.0);
        c.reset();
        assert_eq!(c.apply(0.02).v, 0.02);
        assert!(c.quantizer().is_some() && c.dead_zone().is_some());
        Ok(())
    }

    #[test]
    fn errors_carry_stage_prefix() {
        let name = |cfg: ActuatorConfig| match ActuatorChain::new(&cfg) {
            Err(FmError::InvalidParameter { name, .. }) => name,
            _ => String::new(),
        };
        assert_eq!(
            name(ActuatorConfig {
                quantizer: Some(QuantizerConfig::Hysteresis(LogLevels {
                    u_min: 0.02,
                    eps: 1.5
                })),
                dead_zone: None,
                ..Default::default()
            }),
            "quantizer.eps"
        );
        assert_eq!(
            name(ActuatorConfig {
                quantizer: None,
                dead_zone: Some(DeadZoneConfig {
                    g: 1.0,
                    l1: -0.1,
                    l2: -0.2,
                    one_sided: false
                }),
                ..Default::default()
            }),
            "dead_zone.l1"
        );
    }

    /// `dead_band` is the set of commands with the dead band's torque: every
    /// command inside gives the torque of the command asked about, the
    /// commands just past each edge give another, a copy (empty memo) gives
    /// the same band, and a command whose output is outside the band gets
    /// None. For the three quantizer kinds, an asymmetric dead zone, with and
    /// without a saturation, from states reached by a random walk; a
    /// quantizer with more flats in the band than the walk takes always
    /// gets None.
    #[test]
    fn dead_band_is_the_set_of_commands_with_its_torque() -> FmResult<()> {
        let dz = DeadZoneConfig {
            g: 1.0,
            l1: 0.3,
            l2: -0.17,
            one_sided: false,
        };
        let kinds = [
            Q,
            QuantizerConfig::Logarithmic(LogLevels {
                u_min: 0.01,
                eps: 0.7,
            }),
            QuantizerConfig::Uniform(UniformParams { step: 0.031 }),
            // About 2 ln(300) / ln(1/0.9) = 108 flats to a side: not walked.
            QuantizerConfig::Hysteresis(LogLevels {
                u_min: 1e-3,
                eps: 0.9,
            }),
        ];
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        let mut unit = move || {
            x ^= x >> 12;
            x ^= x << 25;
            x ^= x >> 27;
            (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut found, mut skipped) = (0, 0);
        for q in kinds {
            for saturation in [None, Some(SaturationConfig { lo: -0.25, hi: 2.0 })] {
                let mut c = ActuatorChain::new(&ActuatorConfig {
                    saturation,
                    quantizer: Some(q),
                    dead_zone: Some(dz),
                    ..Default::default()
                })?;
                for _ in 0..400 {
                    let u = 1.2 * (unit() - 0.5);
                    let p = c.peek(u);
                    let band = c.dead_band(u);
                    assert_eq!(band, c.clone().dead_band(u), "{q:?}: memo at u = {u}");
                    let in_band = p.out.v >= dz.l2 && p.out.v <= dz.l1;
                    let walked = in_band && c.coarse;
                    assert_eq!(band.is_some(), walked, "{q:?}: u = {u}, v = {}", p.out.v);
                    skipped += usize::from(in_band && !c.coarse);
                    if let Some((lo, hi)) = band {
                        found += 1;
                        assert!(
                            lo < u && u < hi || lo <= u && u <= hi,
                            "{u} in [{lo}, {hi}]"
                        );
                        for k in 1..20 {
                            let y =
                                lo.max(-10.0) + (hi.min(10.0) - lo.max(-10.0)) * k as f64 / 20.0;
                            assert_eq!(c.peek(y).out.tau, p.out.tau, "{q:?}: inside at {y}");
                        }
                        for (e, dir) in [(lo, -1.0), (hi, 1.0)] {
                            if e.is_finite() {
                                let out = c.peek(beside(e, dir)).out.tau;
                                assert_ne!(out, p.out.tau, "{q:?}: past the edge {e}");
                            }
                        }
                    }
                    c.apply(1.2 * (unit() - 0.5));
                }
            }
        }
        assert!(found > 500, "only {found} commands in a band");
        assert!(
            skipped > 50,
            "only {skipped} commands in the fine quantizer's band"
        );
        Ok(())
    }
}
