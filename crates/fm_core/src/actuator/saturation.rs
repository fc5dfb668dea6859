//! Saturation of the command: the range a DAC (or any limiter) can put out.

use crate::error::{FmError, Num};
use crate::params;
use crate::schema::{join, Rule};

params! {
    /// Saturation of the command, the chain's first stage: the command is
    /// clamped to [lo, hi] (lo < hi; asymmetric limits are allowed). The
    /// defaults are a +-10 V DAC, as on the Quanser rig.
    pub struct SaturationConfig: Copy {
        /// Lower limit lo, finite, < hi.
        pub lo: f64 = -10.0, Rule::Finite;
        /// Upper limit hi, finite, > lo.
        pub hi: f64 = 10.0, Rule::Finite;
    }
    check(c, path) {
        if c.hi <= c.lo {
            return Err(FmError::invalid(
                join(path, "hi"),
                Num(c.hi),
                format!("must be > {}.lo = {}", path, Num(c.lo)),
            ));
        }
        Ok(())
    }
}

impl SaturationConfig {
    /// The command after the stage.
    pub fn apply(&self, u: f64) -> f64 {
        u.clamp(self.lo, self.hi)
    }

    /// Widens the interval [lo, hi] of commands around the clamped command
    /// that give one output, to the commands around `u` that give it: an
    /// end at a limit reaches on to infinity.
    pub fn widen(&self, (lo, hi): (f64, f64)) -> (f64, f64) {
        (
            if lo <= self.lo { f64::NEG_INFINITY } else { lo },
            if hi >= self.hi { f64::INFINITY } else { hi },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamps_and_names_its_limits() {
        let s = SaturationConfig { lo: -0.5, hi: 2.0 };
        assert_eq!(s.apply(3.0), 2.0);
        assert_eq!(s.apply(-3.0), -0.5);
        assert_eq!(s.apply(1.0), 1.0);
        assert_eq!(s.widen((2.0, 2.0)), (2.0, f64::INFINITY));
        assert_eq!(s.widen((-0.5, 0.1)), (f64::NEG_INFINITY, 0.1));
        for (lo, hi, name) in [
            (1.0, 1.0, "sat.hi"),
            (f64::NAN, 1.0, "sat.lo"),
            (0.0, f64::INFINITY, "sat.hi"),
        ] {
            let r = crate::schema::Params::validate(&SaturationConfig { lo, hi }, "sat");
            assert!(
                matches!(&r, Err(FmError::InvalidParameter { name: n, .. }) if n == name),
                "{r:?}"
            );
        }
    }
}
