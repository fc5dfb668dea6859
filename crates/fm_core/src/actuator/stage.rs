//! One stage of the actuator chain, and the order the stages come in.
//!
//! Every stage is a non-decreasing map of its input for a fixed state (the
//! quantizer's staircase, the saturation's clamp, the dead zone), so the
//! chain composes them generically: the commands around `u_d` that give one
//! torque are found backwards, each stage taking the preimage of the
//! interval the stages after it hold constant.

use crate::error::{FmError, FmResult};

use super::quantizer::{Flat, Quantizer};
use super::{DeadZone, SaturationConfig};

/// The stages a chain may list, in the default order (the paper's: the
/// command is limited, quantized, then meets the dead zone), then the drive,
/// which is always last.
pub const CHAIN_NAMES: [&str; 4] = ["saturation", "quantizer", "dead_zone", "drive"];

/// One stage's slot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageKind {
    Saturation,
    Quantizer,
    DeadZone,
}

impl StageKind {
    /// The stage's slot name (its key in a scenario).
    pub fn name(self) -> &'static str {
        CHAIN_NAMES[self as usize]
    }

    fn parse(name: &str) -> Option<StageKind> {
        [
            StageKind::Saturation,
            StageKind::Quantizer,
            StageKind::DeadZone,
        ]
        .into_iter()
        .find(|k| k.name() == name)
    }
}

/// The order of the chain's stages, each at most once, before the drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StageOrder {
    kinds: [StageKind; 3],
    len: usize,
}

impl Default for StageOrder {
    /// The paper's order: saturation, quantizer, dead zone.
    fn default() -> Self {
        StageOrder {
            kinds: [
                StageKind::Saturation,
                StageKind::Quantizer,
                StageKind::DeadZone,
            ],
            len: 3,
        }
    }
}

impl StageOrder {
    /// The order named by `names` (a scenario's `chain` field at `path`):
    /// stages of [`CHAIN_NAMES`], each at most once, `"drive"` only last
    /// (it may be left out: the drive is last all the same).
    pub fn parse(names: &[String], path: &str) -> FmResult<StageOrder> {
        let mut kinds = [StageKind::Saturation; 3];
        let mut len = 0;
        for (i, name) in names.iter().enumerate() {
            let at = format!("{path}.{}", i + 1);
            if name == "drive" {
                if i + 1 != names.len() {
                    return Err(FmError::invalid(
                        at,
                        format!("{name:?}"),
                        "the drive must be the last stage of the chain",
                    ));
                }
                continue;
            }
            let Some(k) = StageKind::parse(name) else {
                return Err(FmError::invalid(
                    at,
                    format!("{name:?}"),
                    format!("must be one of {}", CHAIN_NAMES.join(", ")),
                ));
            };
            if kinds[..len].contains(&k) {
                return Err(FmError::invalid(
                    at,
                    format!("{name:?}"),
                    "each stage may be listed once",
                ));
            }
            kinds[len] = k;
            len += 1;
        }
        Ok(StageOrder { kinds, len })
    }

    /// The stages in order.
    pub fn kinds(&self) -> &[StageKind] {
        &self.kinds[..self.len]
    }

    /// The names in order, the drive last (a scenario's `chain` field).
    pub fn names(&self) -> Vec<String> {
        self.kinds()
            .iter()
            .map(|k| k.name())
            .chain(["drive"])
            .map(String::from)
            .collect()
    }
}

/// A stage of the chain with its state. The quantizer's variant is large
/// (its flat memo); a chain holds at most three stages, and boxing it would
/// put an indirection in every lookup of the loop's solve.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub(crate) enum Stage {
    Saturation(SaturationConfig),
    Quantizer(Quantizer),
    DeadZone(DeadZone),
}

impl Stage {
    /// One control update.
    pub fn apply(&mut self, x: f64) -> f64 {
        match self {
            Stage::Saturation(s) => s.apply(x),
            Stage::Quantizer(q) => q.apply(x),
            Stage::DeadZone(d) => d.apply(x),
        }
    }

    /// The output for `x` from the current state (what [`Stage::apply`]
    /// would return, without changing the state).
    #[inline]
    pub fn output(&self, x: f64) -> f64 {
        match self {
            Stage::Saturation(s) => s.apply(x),
            Stage::Quantizer(q) => q.flat(x).out,
            Stage::DeadZone(d) => d.apply(x),
        }
    }

    /// The output for `x` from the current state, with the interval of
    /// inputs around `x` that give the same output (`lo = hi = x` where the
    /// output varies continuously). The saturation's flats reach to
    /// infinity past its limits.
    pub fn flat(&self, x: f64) -> Flat {
        match self {
            Stage::Saturation(s) => {
                let out = s.apply(x);
                let (lo, hi) = s.widen((out, out));
                Flat { out, lo, hi }
            }
            Stage::Quantizer(q) => q.flat(x),
            Stage::DeadZone(d) => {
                let out = d.apply(x);
                if out == 0.0 {
                    Flat {
                        out,
                        lo: d.l2(),
                        hi: d.l1(),
                    }
                } else {
                    Flat { out, lo: x, hi: x }
                }
            }
        }
    }

    /// Inputs around `x` (whose flat is `own`) with outputs in `[lo, hi]`,
    /// an interval of outputs holding `own.out`. The quantizer answers its
    /// own flat, which is part of that set (its neighbours' outputs are
    /// looked up by the solve's walk and the dead-band memo); the
    /// continuous stages answer the whole set.
    pub fn preimage(&self, x: f64, own: Flat, (lo, hi): (f64, f64)) -> (f64, f64) {
        if lo == hi {
            return (own.lo, own.hi);
        }
        match self {
            Stage::Saturation(s) => s.widen((lo, hi)),
            Stage::Quantizer(_) => (own.lo, own.hi),
            Stage::DeadZone(d) => {
                let (a, b) = (d.inverse(lo, false), d.inverse(hi, true));
                (a.min(x), b.max(x))
            }
        }
    }

    /// Back to the initial state.
    pub fn reset(&mut self) {
        if let Stage::Quantizer(q) = self {
            q.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn orders_parse_and_bad_ones_are_named() -> FmResult<()> {
        let o = StageOrder::parse(
            &names(&["quantizer", "saturation", "dead_zone", "drive"]),
            "chain",
        )?;
        assert_eq!(
            o.kinds(),
            [
                StageKind::Quantizer,
                StageKind::Saturation,
                StageKind::DeadZone
            ]
        );
        assert_eq!(
            o.names(),
            names(&["quantizer", "saturation", "dead_zone", "drive"])
        );
        assert_eq!(StageOrder::parse(&names(&["dead_zone"]), "chain")?.len, 1);
        assert_eq!(
            StageOrder::parse(&names(&CHAIN_NAMES), "chain")?,
            StageOrder::default()
        );
        for (bad, at, words) in [
            (vec!["quantizer", "quantizer"], "chain.2", "once"),
            (
                vec!["quantiser"],
                "chain.1",
                "saturation, quantizer, dead_zone, drive",
            ),
            (vec!["drive", "dead_zone"], "chain.1", "last"),
        ] {
            match StageOrder::parse(&names(&bad), "chain") {
                Err(e @ FmError::InvalidParameter { .. }) => {
                    let msg = e.to_string();
                    assert!(msg.contains(at) && msg.contains(words), "{msg}");
                }
                other => panic!("{bad:?}: expected InvalidParameter, got {other:?}"),
            }
        }
        Ok(())
    }
}
