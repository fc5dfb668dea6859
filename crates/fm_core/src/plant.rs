//! Physical parameters of the link (paper Section IV, from the Quanser manual).

use serde::{Deserialize, Serialize};

use crate::error::FmResult;
use crate::params;
use crate::schema::{Params, Rule};

/// What the damping c acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Damping {
    /// The paper's eq. (1): c (alpha_t + z theta_t), on the absolute
    /// velocity of the link. It brakes a rigid rotation (a torque
    /// c L^3 / 3 times the rate) and bends a link turning at constant speed
    /// against its own drag.
    #[default]
    Absolute,
    /// Structural: c alpha_t, on the deflection rate alone (mass-
    /// proportional on the elastic motion). A rigid rotation loses no energy
    /// to it and a link in steady rotation stays straight; with the hub held
    /// mode i has the damping ratio c / (2 rho omega_i), as with `absolute`.
    Structural,
}

/// Names of [`Damping`]'s kinds.
pub const DAMPINGS: &[&str] = &["absolute", "structural"];

impl crate::schema::Checked for Damping {
    fn check(&self, _: &str, _: &Rule) -> FmResult<()> {
        Ok(())
    }
}

/// Allowed link length L \[m\]: from a millimetre to a kilometre. Beyond these
/// the grid operators (EI N^3/L^3, rho L/N, the paper's initial shape
/// 0.5 z^2) leave the floating-point range long before anything is run.
pub const LENGTH_RANGE: (f64, f64) = (1e-3, 1e3);

/// Allowed magnitude of EI \[N m^2\], I \[kg m^2\] and rho \[kg/m\] (and of T \[N\]
/// and c \[N s/m^2\] when not 0), in SI units: far wider than any physical link
/// (Quanser: EI = 0.157, rho = 0.1; a steel boom: EI ~ 1e8), narrow enough
/// that the stiffness, mass and step matrices stay finite on any accepted grid.
pub const COEFF_RANGE: (f64, f64) = (1e-12, 1e12);

const L_RULE: Rule = Rule::Range {
    lo: LENGTH_RANGE.0,
    hi: LENGTH_RANGE.1,
    zero_ok: false,
    unit: "m (a link from 1 mm to 1 km)",
};

const fn coeff(zero_ok: bool) -> Rule {
    Rule::Range {
        lo: COEFF_RANGE.0,
        hi: COEFF_RANGE.1,
        zero_ok,
        unit: "(SI units)",
    }
}

params! {
    /// Physical parameters of the link, eqs. (1)-(4), named by the paper's
    /// symbols. The defaults are the paper's Section IV (Quanser manual).
    pub struct Plant: Copy {
        /// Length L [m].
        #[key = "L"]
        pub length: f64 = 0.419, L_RULE;
        /// Bending stiffness EI [N m^2].
        #[key = "EI"]
        pub ei: f64 = 0.157, coeff(false);
        /// Axial tension T [N].
        #[key = "T"]
        pub tension: f64 = 0.01, coeff(true);
        /// Hub inertia I [kg m^2].
        #[key = "I"]
        pub hub_inertia: f64 = 0.0038, coeff(false);
        /// Viscous damping c [N s/m^2], on what `damping` says.
        pub c: f64 = 0.02, coeff(true);
        /// Linear density rho [kg/m].
        pub rho: f64 = 0.1, coeff(false);
        /// What c acts on: "absolute" (the paper's eq. (1), the velocity
        /// alpha_t + z theta_t) or "structural" (the deflection rate alpha_t
        /// alone).
        pub damping: Damping = Damping::Absolute, Rule::OneOf { names: DAMPINGS };
    }
}

impl Plant {
    /// The values of the paper's Section IV.
    pub fn paper() -> Self {
        Plant::default()
    }

    /// Checks every parameter against its physical range (see [`LENGTH_RANGE`]
    /// and [`COEFF_RANGE`]); errors name `{prefix}.L` etc.
    pub fn validate(&self, prefix: &str) -> FmResult<()> {
        Params::validate(self, prefix)
    }

    /// The factor of the hub's rate in the damped velocity: 1 on the
    /// absolute velocity alpha_t + z theta_t, 0 with structural damping.
    pub fn damped_hub(&self) -> f64 {
        match self.damping {
            Damping::Absolute => 1.0,
            Damping::Structural => 0.0,
        }
    }

    /// Inertia of the rigid arm about the hub, I + rho L^3 / 3.
    pub fn rigid_inertia(&self) -> f64 {
        self.hub_inertia + self.rho * self.length.powi(3) / 3.0
    }
}
