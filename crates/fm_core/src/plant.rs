//! Physical parameters of the link (paper Section IV, from the Quanser manual).

use crate::error::FmResult;
use crate::params;
use crate::schema::{Params, Rule};

/// Allowed link length L [m]: from a millimetre to a kilometre. Beyond these
/// the grid operators (EI N^3/L^3, rho L/N, the paper's initial shape
/// 0.5 z^2) leave the floating-point range long before anything is run.
pub const LENGTH_RANGE: (f64, f64) = (1e-3, 1e3);

/// Allowed magnitude of EI [N m^2], I [kg m^2] and rho [kg/m] (and of T [N]
/// and c [N s/m^2] when not 0), in SI units: far wider than any physical link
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
        /// Viscous damping c on kappa_t [N s/m^2].
        pub c: f64 = 0.02, coeff(true);
        /// Linear density rho [kg/m].
        pub rho: f64 = 0.1, coeff(false);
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

    /// Inertia of the rigid arm about the hub, I + rho L^3 / 3.
    pub fn rigid_inertia(&self) -> f64 {
        self.hub_inertia + self.rho * self.length.powi(3) / 3.0
    }
}
