//! Dead zone of the actuator, eq. (6).

use crate::error::{check, FmError, FmResult, Num};
use crate::params;
use crate::schema::{join, Params, Rule};

params! {
    /// Actuator dead zone of eq. (6): D(v) = g (v - l1) above l1, 0 on
    /// [l2, l1], g (v - l2) below l2. Requires g > 0 and l1 > 0 > l2; with
    /// `one_sided = true` a side may be switched off by a zero width. The
    /// defaults are the paper's simulation (g = 1, l1 = 0.2, l2 = -0.2).
    pub struct DeadZoneConfig: Copy {
        /// Slope g outside the band.
        pub g: f64 = 1.0, Rule::Positive;
        /// Upper edge l1 of the band: finite, > 0 (>= 0 when one-sided).
        pub l1: f64 = 0.2, Rule::Any;
        /// Lower edge l2 of the band: finite, < 0 (<= 0 when one-sided).
        pub l2: f64 = -0.2, Rule::Any;
        /// Admit a zero width on either side.
        pub one_sided: bool = false, Rule::Any;
    }
    // l1 and l2 are checked here, in order, as their sides depend on one_sided.
    check(d, path) {
        let l1_name = join(path, "l1");
        let l2_name = join(path, "l2");
        if d.one_sided {
            check::non_negative(&l1_name, d.l1)?;
            check::finite(&l2_name, d.l2)?;
            if d.l2 > 0.0 {
                return Err(FmError::invalid(l2_name, Num(d.l2), "must be <= 0"));
            }
        } else {
            check::positive(&l1_name, d.l1)?;
            check::finite(&l2_name, d.l2)?;
            if d.l2 >= 0.0 {
                return Err(FmError::invalid(
                    l2_name,
                    Num(d.l2),
                    "must be < 0 (set one_sided = true to switch this side off with l2 = 0)",
                ));
            }
        }
        Ok(())
    }
}

impl DeadZoneConfig {
    /// Values used in the paper's simulation: `g = 1`, `l1 = 0.2`, `l2 = -0.2`.
    pub const SIMULATION: DeadZoneConfig = DeadZoneConfig {
        g: 1.0,
        l1: 0.2,
        l2: -0.2,
        one_sided: false,
    };

    /// Asymmetric band measured in the Quanser experiment (-0.2 V to 0.1 V), unit slope.
    pub const EXPERIMENT: DeadZoneConfig = DeadZoneConfig {
        g: 1.0,
        l1: 0.1,
        l2: -0.2,
        one_sided: false,
    };

    /// Checks the parameter ranges; errors name `"{prefix}.g"` etc.
    pub fn validate(&self, prefix: &str) -> FmResult<()> {
        Params::validate(self, prefix)
    }
}

/// Dead zone `D(v)` of eq. (6).
#[derive(Debug, Clone, PartialEq)]
pub struct DeadZone {
    g: f64,
    l1: f64,
    l2: f64,
}

impl DeadZone {
    /// Validates `cfg` (parameter names prefixed with `prefix`) and builds the dead zone.
    pub fn new(cfg: &DeadZoneConfig, prefix: &str) -> FmResult<Self> {
        cfg.validate(prefix)?;
        Ok(DeadZone {
            g: cfg.g,
            l1: cfg.l1,
            l2: cfg.l2,
        })
    }

    /// Upper edge l1 of the band.
    pub fn l1(&self) -> f64 {
        self.l1
    }

    /// Lower edge l2 of the band.
    pub fn l2(&self) -> f64 {
        self.l2
    }

    /// `D(v)`, eq. (6): `g(v - l1)` above the band, 0 inside, `g(v - l2)` below.
    /// NaN gives NaN.
    pub fn apply(&self, v: f64) -> f64 {
        if v > self.l1 {
            self.g * (v - self.l1)
        } else if v < self.l2 {
            self.g * (v - self.l2)
        } else if v.is_nan() {
            // Both comparisons are false for NaN; do not let it read as "inside the band".
            f64::NAN
        } else {
            0.0
        }
    }

    /// An end of the preimage of the output `y`: the smallest input with
    /// output `y`, or with `upper` the largest (they differ on the band,
    /// y = 0). Infinite outputs give infinite inputs.
    pub fn inverse(&self, y: f64, upper: bool) -> f64 {
        if y > 0.0 {
            self.l1 + y / self.g
        } else if y < 0.0 {
            self.l2 + y / self.g
        } else if upper {
            self.l1
        } else {
            self.l2
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dz(g: f64, l1: f64, l2: f64, one_sided: bool) -> FmResult<DeadZone> {
        DeadZone::new(
            &DeadZoneConfig {
                g,
                l1,
                l2,
                one_sided,
            },
            "dead_zone",
        )
    }

    #[test]
    fn zero_inside_band_slope_outside() -> FmResult<()> {
        let d = DeadZone::new(&DeadZoneConfig::SIMULATION, "dead_zone")?;
        for v in [-0.2, -0.1, 0.0, 0.1, 0.2] {
            assert_eq!(d.apply(v), 0.0);
        }
        let d = dz(2.5, 0.2, -0.2, false)?;
        assert!((d.apply(1.2) - 2.5).abs() < 1e-12);
        assert!((d.apply(-1.2) + 2.5).abs() < 1e-12);
        // slope g on each side
        let (a, b) = (d.apply(3.0), d.apply(4.0));
        assert!((b - a - 2.5).abs() < 1e-12);
        let (a, b) = (d.apply(-3.0), d.apply(-4.0));
        assert!((a - b - 2.5).abs() < 1e-12);
        assert!(d.apply(f64::NAN).is_nan());
        Ok(())
    }

    #[test]
    fn continuous_at_edges() -> FmResult<()> {
        let d = dz(3.0, 0.1, -0.2, false)?;
        for edge in [0.1, -0.2] {
            for h in [1e-6, 1e-9, 1e-12] {
                assert!(d.apply(edge + h).abs() <= 3.0 * h * 1.01);
                assert!(d.apply(edge - h).abs() <= 3.0 * h * 1.01);
            }
            assert_eq!(d.apply(edge), 0.0);
        }
        Ok(())
    }

    #[test]
    fn asymmetric_band() -> FmResult<()> {
        let d = DeadZone::new(&DeadZoneConfig::EXPERIMENT, "dead_zone")?;
        assert_eq!(d.apply(0.15), 0.15 - 0.1);
        assert_eq!(d.apply(-0.15), 0.0);
        assert_eq!(d.apply(-0.3), -0.3 + 0.2);
        Ok(())
    }

    #[test]
    fn one_sided() -> FmResult<()> {
        let d = dz(2.0, 0.0, -0.2, true)?;
        assert_eq!(d.apply(0.5), 1.0); // positive side off: pure gain
        assert_eq!(d.apply(0.0), 0.0);
        assert_eq!(d.apply(-0.1), 0.0);
        assert!((d.apply(-0.7) + 1.0).abs() < 1e-12);
        let d = dz(1.0, 0.3, 0.0, true)?;
        assert_eq!(d.apply(-0.5), -0.5);
        assert_eq!(d.apply(0.2), 0.0);
        Ok(())
    }

    fn err_name(r: FmResult<DeadZone>) -> String {
        match r {
            Err(e @ FmError::InvalidParameter { .. }) => e.to_string(),
            _ => String::new(),
        }
    }

    #[test]
    fn validation_names_parameter() {
        assert!(err_name(dz(0.0, 0.2, -0.2, false)).contains("dead_zone.g"));
        assert!(err_name(dz(f64::INFINITY, 0.2, -0.2, false)).contains("dead_zone.g"));
        assert!(err_name(dz(1.0, 0.0, -0.2, false)).contains("dead_zone.l1"));
        assert!(err_name(dz(1.0, -0.1, -0.2, true)).contains("dead_zone.l1"));
        assert!(err_name(dz(1.0, f64::NAN, -0.2, true)).contains("dead_zone.l1"));
        assert!(err_name(dz(1.0, 0.2, 0.0, false)).contains("dead_zone.l2"));
        assert!(err_name(dz(1.0, 0.2, 0.1, true)).contains("dead_zone.l2"));
        assert!(err_name(dz(1.0, 0.2, f64::NEG_INFINITY, false)).contains("dead_zone.l2"));
        assert!(err_name(dz(1.0, 0.2, f64::NAN, true)).contains("dead_zone.l2"));
        assert!(dz(1.0, 0.0, 0.0, true).is_ok());
    }
}
