//! Actuator chain: u_d -> its stages, in the order the scenario lists them
//! (saturation, quantizer, dead zone; each optional) -> drive -> tau.
//!
//! Every controller acts through the same chain (docs/user_guide/model.md, section 2); each
//! stage may be absent so that the ideal actuator, either nonlinearity alone,
//! or both can be simulated. The paper's order limits the command, quantizes
//! it, and passes it through the dead zone; a rig whose quantizer is
//! software in the control computer quantizes first and its DAC then limits
//! the voltage ([`StageOrder`]). The drive turns the last stage's output
//! into hub torque.

mod dead_zone;
mod drive;
mod memo;
mod quantizer;
mod saturation;
mod stage;

use crate::error::FmResult;
use memo::{Keyed, Memo, Slot, Slots};
use stage::Stage;

pub use dead_zone::{DeadZone, DeadZoneConfig};
pub use drive::{DirectDrive, DriveConfig, DriveStage, GainDrive, MotorDrive, StepRate};
pub use quantizer::{
    Flat, HysteresisQuantizer, LogLevels, LogarithmicQuantizer, Quantizer, QuantizerConfig,
    UniformParams, UniformQuantizer, DEFAULT_EPS, DEFAULT_U_MIN, MAX_EPS,
};
pub use saturation::SaturationConfig;
pub use stage::{StageKind, StageOrder, CHAIN_NAMES};

/// Which stages the chain has, and their order. A missing stage is absent
/// (the default is the ideal actuator); `order` may list stages that are
/// absent, and must list every one that is present.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorConfig {
    pub saturation: Option<SaturationConfig>,
    pub quantizer: Option<QuantizerConfig>,
    pub dead_zone: Option<DeadZoneConfig>,
    pub drive: DriveConfig,
    pub order: StageOrder,
}

/// Signals of one pass through the chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorOutput {
    /// Command from the controller.
    pub u_d: f64,
    /// The command as the stages before the dead zone leave it (every
    /// stage's output without a dead zone): `Q(sat(u_d))` in the paper's
    /// order, the DAC's voltage `sat(Q(u_d))` in a rig's.
    pub v: f64,
    /// Torque on the hub: the drive's torque for what the dead zone (and
    /// any stage after it) makes of `v`.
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

/// The actuator chain `tau = drive(stage_n(... stage_1(u_d)))`, eqs.
/// (5)-(6), each stage but the drive optional, in any order.
#[derive(Debug, Clone, PartialEq)]
pub struct ActuatorChain {
    stages: Vec<Stage>,
    /// Index of the dead zone in `stages` (`stages.len()` without one):
    /// the stages before it make the recorded command `v`.
    split: usize,
    /// Where [`ActuatorChain::peek`] starts carrying a flat back: the last
    /// quantizer (its preimage of any interval is its own flat, so the
    /// stages after it need not be looked back through), else the last
    /// stage.
    anchor: usize,
    drive: DriveConfig,
    /// The hub rate as a function of the torque that a rate-dependent drive
    /// sees (see [`ActuatorChain::set_rate`]).
    rate: StepRate,
    /// With a quantizer before the dead zone: the quantizer's index, and
    /// the dead zone's band carried back to its outputs through the stages
    /// between them (see [`ActuatorChain::dead_band`]).
    band: Option<(usize, (f64, f64))>,
    /// The dead bands found, by the quantizer's staircase (see
    /// [`ActuatorChain::dead_band`]).
    bands: Memo<Keyed<(i64, u64), (f64, f64), BAND_ENTRIES>>,
    /// The edges found, by the staircase, the flat walked from and the
    /// direction (see [`ActuatorChain::next_edge`]).
    edges: Memo<Slots<EdgeKey, (f64, Peek, Peek), EDGE_ENTRIES>>,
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

/// Flats [`ActuatorChain::next_edge`] passes at most, looking for an edge
/// where the torque changes.
const MAX_EDGE_FLATS: usize = 64;

/// What an edge found by [`ActuatorChain::next_edge`] is kept by: the
/// staircase, the ends' bits of the flat walked from, the direction.
#[derive(Debug, Clone, Copy, PartialEq)]
struct EdgeKey {
    staircase: (i64, u64),
    lo: u64,
    hi: u64,
    up: bool,
}

impl Slot for EdgeKey {
    fn mix(&self) -> u64 {
        let (state, sign) = self.staircase;
        (state as u64) ^ sign.rotate_left(17) ^ self.lo.rotate_left(29) ^ self.hi ^ (self.up as u64)
    }
}

/// Places in [`ActuatorChain::edges`]: a loop sliding across a dead band
/// moves between a few thresholds of a few staircases (the paper's preset
/// between states 7-10 of both signs).
const EDGE_ENTRIES: usize = 256;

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
        let mut quantizer = cfg
            .quantizer
            .as_ref()
            .map(|q| q.build("quantizer"))
            .transpose()?;
        let mut dead_zone = cfg
            .dead_zone
            .as_ref()
            .map(|d| DeadZone::new(d, "dead_zone"))
            .transpose()?;
        cfg.drive.validate("drive")?;
        let mut saturation = cfg.saturation;
        let mut stages = Vec::with_capacity(3);
        for k in cfg.order.kinds() {
            let stage = match k {
                StageKind::Saturation => saturation.take().map(Stage::Saturation),
                StageKind::Quantizer => quantizer.take().map(Stage::Quantizer),
                StageKind::DeadZone => dead_zone.take().map(Stage::DeadZone),
            };
            stages.extend(stage);
        }
        let unlisted = [
            (saturation.is_some(), "saturation"),
            (quantizer.is_some(), "quantizer"),
            (dead_zone.is_some(), "dead_zone"),
        ];
        if let Some((_, name)) = unlisted.into_iter().find(|(left, _)| *left) {
            return Err(crate::FmError::invalid(
                "chain",
                format!("{:?}", cfg.order.names()),
                format!("must list every stage that is set, and {name} is"),
            ));
        }
        let split = stages
            .iter()
            .position(|s| matches!(s, Stage::DeadZone(_)))
            .unwrap_or(stages.len());
        let iq = stages[..split]
            .iter()
            .position(|s| matches!(s, Stage::Quantizer(_)));
        let anchor = stages
            .iter()
            .rposition(|s| matches!(s, Stage::Quantizer(_)))
            .unwrap_or(stages.len().saturating_sub(1));
        let (mut band, mut coarse) = (None, false);
        if let (Some(iq), Some(Stage::DeadZone(d))) = (iq, stages.get(split)) {
            let mut ab = (d.l2(), d.l1());
            for s in stages[iq + 1..split].iter().rev() {
                // The stages between are continuous: `x` and `own` unused.
                ab = s.preimage(f64::NAN, Flat::default(), ab);
            }
            if let Stage::Quantizer(q) = &stages[iq] {
                coarse = q.flats_within(d.l1().max(-d.l2())) <= MAX_BAND_FLATS as f64;
            }
            band = Some((iq, ab));
        }
        Ok(ActuatorChain {
            stages,
            split,
            anchor,
            drive: cfg.drive,
            rate: StepRate::at(0.0),
            band,
            bands: Memo::default(),
            edges: Memo::default(),
            coarse,
        })
    }

    /// One control update.
    pub fn apply(&mut self, u_d: f64) -> ActuatorOutput {
        let mut x = u_d;
        let mut v = u_d;
        for (i, s) in self.stages.iter_mut().enumerate() {
            if i == self.split {
                v = x;
            }
            x = s.apply(x);
        }
        if self.split == self.stages.len() {
            v = x;
        }
        let tau = self.drive_torque(x);
        ActuatorOutput { u_d, v, tau }
    }

    /// What [`ActuatorChain::apply`] would return for `u_d`, without changing
    /// the quantizer's memory, with an interval `[lo, hi]` around `u_d` of
    /// commands that give the same torque from the current state: each
    /// stage's flat, carried back through the stages before it (the set of
    /// commands with that torque when no quantizer precedes a flat of a later
    /// stage, a quantizer's flat in it otherwise: see
    /// [`ActuatorChain::dead_band`]). Where the torque varies continuously
    /// with the command, `lo = hi = u_d`.
    pub fn peek(&self, u_d: f64) -> Peek {
        // The inputs of the stages before the anchor (at most two: the
        // anchor is the last quantizer or the last of three stages).
        let mut inputs = [0.0; 2];
        let mut x = u_d;
        let mut v = u_d;
        let mut iv = (u_d, u_d);
        for (i, s) in self.stages.iter().enumerate() {
            if i == self.split {
                v = x;
            }
            if i == self.anchor {
                let f = s.flat(x);
                iv = (f.lo, f.hi);
                x = f.out;
            } else {
                if i < self.anchor {
                    inputs[i] = x;
                }
                x = s.output(x);
            }
        }
        if self.split == self.stages.len() {
            v = x;
        }
        // Back from the anchor; the stages before it are continuous (a
        // chain has one quantizer), so their flats are cheap to look up again.
        for i in (0..self.anchor).rev() {
            let (s, xi) = (&self.stages[i], inputs[i]);
            iv = s.preimage(xi, s.flat(xi), iv);
        }
        Peek {
            out: ActuatorOutput {
                u_d,
                v,
                tau: self.drive_torque(x),
            },
            lo: iv.0,
            hi: iv.1,
        }
    }

    /// Whether the quantizer's staircase is coarse against the dead zone:
    /// at most `MAX_BAND_FLATS` flats to a side of its band. Walking a
    /// coarse staircase flat by flat is cheap; a fine one (levels far
    /// finer than the dead zone) is better bracketed.
    pub fn coarse(&self) -> bool {
        self.coarse
    }

    /// With a quantizer before the dead zone, where the quantizer's output
    /// for `u_d` meets the dead zone inside its band (so that the torque is
    /// the drive's at D = 0): the commands around `u_d` whose outputs meet
    /// it there too, from the lower edge of the lowest such flat to the upper
    /// edge of the highest (an end reached by a saturation before the
    /// quantizer is infinite, as in [`ActuatorChain::peek`]). Every command
    /// inside gives the same torque; a command just past an edge
    /// (`beside`) gives another flat. None without such a pair, outside
    /// the band, or past `MAX_BAND_FLATS` flats to a side (then at once
    /// when the quantizer's levels say so, [`Quantizer::flats_within`]).
    /// Found by walking the flats out from the flat of command 0 once per
    /// staircase of the quantizer, then looked up, so the answer depends on
    /// the staircase alone.
    pub fn dead_band(&self, u_d: f64) -> Option<(f64, f64)> {
        if !self.coarse {
            return None;
        }
        let (iq, (a, b)) = self.band?;
        let Stage::Quantizer(q) = &self.stages[iq] else {
            return None;
        };
        let before = &self.stages[..iq];
        let to_q = |u: f64| before.iter().fold(u, |x, s| s.output(x));
        let inside = |v: f64| v >= a && v <= b;
        if !inside(q.flat(to_q(u_d)).out) {
            return None;
        }
        let key = q.staircase_key();
        let band = match self.bands.read(|b| b.get(key).copied()) {
            Some(band) => band,
            None => {
                // From the flat of command 0 (the band is one interval
                // around it, the staircase being monotone), so that the
                // answer depends on the staircase alone.
                let zero = q.flat(to_q(0.0));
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
        // The stages before the quantizer are continuous (the dead zone is
        // after it): their preimages need neither input nor flat.
        Some(
            before
                .iter()
                .rev()
                .fold(band, |iv, s| s.preimage(f64::NAN, Flat::default(), iv)),
        )
    }

    fn drive_torque(&self, x: f64) -> f64 {
        self.drive.as_dyn().closed(x, self.rate)
    }

    /// The torque for the recorded command `v` ([`ActuatorOutput::v`]): the
    /// dead zone and any stage after it (looked at from their state, as
    /// [`ActuatorChain::peek`] does), then the drive at the hub rate of
    /// [`ActuatorChain::set_rate`].
    pub fn torque(&self, v: f64) -> f64 {
        let x = self.stages[self.split..].iter().fold(v, |x, s| s.output(x));
        self.drive_torque(x)
    }

    /// The drive's effort for the recorded command `v` where it is affine
    /// in the hub rate over `[lo, hi]` (the torque is then the effort less
    /// [`ActuatorChain::affine_damping`] times the rate), or None.
    pub fn affine(&self, v: f64, lo: f64, hi: f64) -> Option<f64> {
        let x = self.stages[self.split..].iter().fold(v, |x, s| s.output(x));
        self.drive.as_dyn().affine(x, lo, hi)
    }

    /// The damping of the drive's affine part ([`DriveStage::affine_damping`]).
    pub fn affine_damping(&self) -> f64 {
        self.drive.as_dyn().affine_damping()
    }

    /// The hub rate the drive sees, as a function of the torque it gives:
    /// a plant step's rates are affine in the torque held over it
    /// ([`StepRate`]); at an instant, [`StepRate::at`].
    pub fn set_rate(&mut self, rate: StepRate) {
        self.rate = rate;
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
        self.stages.iter_mut().for_each(Stage::reset);
    }

    /// The quantizer stage, if any.
    pub fn quantizer(&self) -> Option<&Quantizer> {
        self.stages.iter().find_map(|s| match s {
            Stage::Quantizer(q) => Some(q),
            _ => None,
        })
    }

    /// From the flat `side` (a peek of this chain), the next edge in the
    /// direction `up` where the torque changes, with the flats below and
    /// above it. Edges between flats of one torque (quantizer levels inside
    /// the dead band) are no fixed points, and are passed by lookups alone
    /// (a dead band in one). None where no such edge is within reach.
    /// Where [`ActuatorChain::flat_key`] holds, an edge found is kept by the
    /// staircase and the flat it was walked from, and looked up after.
    pub(crate) fn next_edge(&self, side: Peek, up: bool) -> Option<(f64, Peek, Peek)> {
        let key = self.flat_key().map(|staircase| EdgeKey {
            staircase,
            lo: side.lo.to_bits(),
            hi: side.hi.to_bits(),
            up,
        });
        if let Some(found) = key.and_then(|k| self.edges.read(|m| m.get(k).copied())) {
            return Some(found);
        }
        let found = self.walk_edge(side, up)?;
        if let Some(k) = key {
            self.edges.write(|m| m.put(k, found));
        }
        Some(found)
    }

    /// [`ActuatorChain::next_edge`] without the memo.
    fn walk_edge(&self, mut side: Peek, up: bool) -> Option<(f64, Peek, Peek)> {
        let dir = if up { 1.0 } else { -1.0 };
        if let Some((lo, hi)) = self.dead_band(side.out.u_d) {
            let edge = if up { hi } else { lo };
            if !edge.is_finite() {
                return None;
            }
            if edge != (if up { side.hi } else { side.lo }) {
                side = self.peek(beside(edge, -dir));
            }
        }
        for _ in 0..MAX_EDGE_FLATS {
            let e = if up { side.hi } else { side.lo };
            if !e.is_finite() {
                return None;
            }
            let next = self.peek(beside(e, dir));
            if next.out.tau != side.out.tau {
                return Some(if up { (e, side, next) } else { (e, next, side) });
            }
            side = next;
        }
        None
    }

    /// The quantizer's staircase key ([`Quantizer::staircase_key`]) where
    /// every command inside one of the chain's flats peeks the same numbers
    /// (all but `out.u_d`): the drive ignores the hub rate and the recorded
    /// command `v` is taken after the quantizer. While the key holds, flats
    /// peeked once can stand for fresh peeks inside them. None otherwise.
    pub fn flat_key(&self) -> Option<(i64, u64)> {
        if self.rate_dependent() || self.split <= self.anchor {
            return None;
        }
        match &self.stages[self.anchor] {
            Stage::Quantizer(q) => Some(q.staircase_key()),
            _ => None,
        }
    }

    /// The dead-zone stage, if any.
    pub fn dead_zone(&self) -> Option<&DeadZone> {
        match self.stages.get(self.split) {
            Some(Stage::DeadZone(d)) => Some(d),
            _ => None,
        }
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

    /// Uniform numbers in [0, 1) from a xorshift generator seeded with `x`.
    fn uniform(mut x: u64) -> impl FnMut() -> f64 {
        move || {
            x ^= x >> 12;
            x ^= x << 25;
            x ^= x >> 27;
            (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn order(names: &[&str]) -> StageOrder {
        let names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        StageOrder::parse(&names, "chain").expect("a valid order")
    }

    /// In every order of the three stages: `peek` is `apply` without the
    /// quantizer's memory (same v and torque, the chain's state unchanged),
    /// its torque is constant on its interval, the interval holds the
    /// command, and `v` is what the stages before the dead zone make of it.
    #[test]
    fn every_order_peeks_what_it_applies() -> FmResult<()> {
        let perms = [
            ["saturation", "quantizer", "dead_zone"],
            ["saturation", "dead_zone", "quantizer"],
            ["quantizer", "saturation", "dead_zone"],
            ["quantizer", "dead_zone", "saturation"],
            ["dead_zone", "saturation", "quantizer"],
            ["dead_zone", "quantizer", "saturation"],
        ];
        let sat = SaturationConfig { lo: -0.45, hi: 0.7 };
        let dz = DeadZoneConfig {
            g: 1.5,
            l1: 0.12,
            l2: -0.2,
            one_sided: false,
        };
        let mut unit = uniform(0x9E37_79B9_7F4A_7C15);
        let mut flat_seen = 0;
        for p in perms {
            let mut c = ActuatorChain::new(&ActuatorConfig {
                saturation: Some(sat),
                quantizer: Some(Q),
                dead_zone: Some(dz),
                order: order(&p),
                ..Default::default()
            })?;
            for _ in 0..300 {
                let u = 2.0 * (unit() - 0.5);
                let peek = c.peek(u);
                let before = c.clone();
                assert_eq!(c.clone().apply(u), peek.out, "{p:?}: u = {u}");
                assert_eq!(c, before, "{p:?}: peek changed the chain");
                assert!(peek.lo <= u && u <= peek.hi, "{p:?}: {u} in {peek:?}");
                if peek.is_flat() {
                    flat_seen += 1;
                    for k in 1..10 {
                        let y = peek.lo.max(-5.0)
                            + (peek.hi.min(5.0) - peek.lo.max(-5.0)) * k as f64 / 10.0;
                        assert_eq!(c.peek(y).out.tau, peek.out.tau, "{p:?}: {y} in {peek:?}");
                    }
                }
                // v: the stages before the dead zone, applied by hand.
                let mut probe = c.clone();
                let mut v = u;
                for name in p.iter().take_while(|n| **n != "dead_zone") {
                    v = match *name {
                        "saturation" => sat.apply(v),
                        _ => probe
                            .stages
                            .iter_mut()
                            .find_map(|s| match s {
                                Stage::Quantizer(q) => Some(q.apply(v)),
                                _ => None,
                            })
                            .unwrap_or(v),
                    };
                }
                assert_eq!(peek.out.v, v, "{p:?}: v at u = {u}");
                assert_eq!(c.torque(peek.out.v), peek.out.tau, "{p:?}: torque(v)");
                c.apply(2.0 * (unit() - 0.5));
            }
        }
        assert!(flat_seen > 600, "only {flat_seen} flat looks");
        Ok(())
    }

    /// The rig's order: the quantizer's levels above the DAC's range are
    /// clipped to it, so the full voltage reaches the dead zone; in the
    /// paper's order the DAC's limit is quantized to the level below it.
    #[test]
    fn the_rigs_order_reaches_the_dacs_limit() -> FmResult<()> {
        let cfg = ActuatorConfig {
            saturation: Some(SaturationConfig::default()),
            quantizer: Some(QuantizerConfig::default()),
            dead_zone: Some(DeadZoneConfig::EXPERIMENT),
            ..Default::default()
        };
        let mut rig = ActuatorChain::new(&ActuatorConfig {
            order: order(&["quantizer", "saturation", "dead_zone", "drive"]),
            ..cfg
        })?;
        let mut paper = ActuatorChain::new(&cfg)?;
        let (r, p) = (rig.apply(40.0), paper.apply(40.0));
        assert_eq!(r.v, 10.0);
        assert!((r.tau - 9.9).abs() < 1e-12, "{r:?}");
        assert!(p.v < 10.0 - 1.0, "{p:?}");
        assert!(rig.peek(40.0).hi == f64::INFINITY || rig.peek(40.0).is_flat());
        Ok(())
    }

    #[test]
    fn a_stage_set_but_not_listed_is_named() {
        let r = ActuatorChain::new(&ActuatorConfig {
            quantizer: Some(Q),
            order: order(&["dead_zone"]),
            ..Default::default()
        });
        match r {
            Err(e @ FmError::InvalidParameter { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("`chain`") && msg.contains("quantizer"),
                    "{msg}"
                );
            }
            other => panic!("expected InvalidParameter, got {other:?}"),
        }
    }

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
        let mut unit = uniform(0x2545_F491_4F6C_DD1D);
        let (mut found, mut skipped) = (0, 0);
        for q in kinds {
            // The paper's order with and without a saturation before the
            // quantizer, and a rig's (quantizer, then the DAC's limit).
            let rig = order(&["quantizer", "saturation", "dead_zone"]);
            for (saturation, order) in [
                (None, StageOrder::default()),
                (
                    Some(SaturationConfig { lo: -0.25, hi: 2.0 }),
                    StageOrder::default(),
                ),
                (Some(SaturationConfig { lo: -0.25, hi: 2.0 }), rig),
            ] {
                let mut c = ActuatorChain::new(&ActuatorConfig {
                    saturation,
                    quantizer: Some(q),
                    dead_zone: Some(dz),
                    order,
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

    /// The kept edges change no result: along random command histories, in
    /// the paper's order and a rig's, with a coarse and a fine quantizer,
    /// every edge `next_edge` returns (asked twice, so that the second
    /// answer comes from the memo where it is kept) equals a fresh walk's,
    /// and is an edge: its flats meet there and differ in torque.
    #[test]
    fn kept_edges_are_the_walks_own() -> FmResult<()> {
        let dz = DeadZoneConfig {
            g: 1.0,
            l1: 0.3,
            l2: -0.17,
            one_sided: false,
        };
        let fine = QuantizerConfig::Hysteresis(LogLevels {
            u_min: 1e-3,
            eps: 0.9,
        });
        let rig = order(&["quantizer", "saturation", "dead_zone"]);
        let mut unit = uniform(0x9E37_79B9_7F4A_7C15);
        let mut kept = 0;
        for q in [Q, fine] {
            for order in [StageOrder::default(), rig] {
                let mut c = ActuatorChain::new(&ActuatorConfig {
                    saturation: Some(SaturationConfig { lo: -2.0, hi: 2.0 }),
                    quantizer: Some(q),
                    dead_zone: Some(dz),
                    order,
                    ..Default::default()
                })?;
                assert!(c.flat_key().is_some(), "{q:?}: every peek of a flat alike");
                for _ in 0..300 {
                    for _ in 0..4 {
                        let side = c.peek(3.0 * (unit() - 0.5));
                        if !side.is_flat() {
                            continue;
                        }
                        for up in [false, true] {
                            let fresh = c.walk_edge(side, up);
                            let first = c.next_edge(side, up);
                            let again = c.next_edge(side, up);
                            let strip = |x: Option<(f64, Peek, Peek)>| {
                                x.map(|(e, b, a)| (e, b.lo, b.hi, b.out.v, b.out.tau, a.lo, a.hi))
                            };
                            assert_eq!(strip(first), strip(fresh), "{q:?}: first");
                            assert_eq!(strip(again), strip(fresh), "{q:?}: kept");
                            if let Some((e, below, above)) = again {
                                kept += 1;
                                assert!(below.hi == e && above.lo == e, "{q:?}: flats meet at {e}");
                                assert_ne!(below.out.tau, above.out.tau, "{q:?}: an edge");
                            }
                        }
                    }
                    c.apply(3.0 * (unit() - 0.5));
                }
            }
        }
        assert!(kept > 2000, "only {kept} edges found");
        Ok(())
    }
}
