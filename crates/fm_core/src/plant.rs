//! Physical parameters of the link (paper Section IV, from the Quanser manual).

use serde::{Deserialize, Serialize};

use crate::error::{check, FmResult};

/// Allowed link length L [m]: from a millimetre to a kilometre. Beyond these
/// the grid operators (EI N^3/L^3, rho L/N, the paper's initial shape
/// 0.5 z^2) leave the floating-point range long before anything is run.
pub const LENGTH_RANGE: (f64, f64) = (1e-3, 1e3);

/// Allowed magnitude of EI [N m^2], I [kg m^2] and rho [kg/m] (and of T [N]
/// and c [N s/m^2] when not 0), in SI units: far wider than any physical link
/// (Quanser: EI = 0.157, rho = 0.1; a steel boom: EI ~ 1e8), narrow enough
/// that the stiffness, mass and step matrices stay finite on any accepted grid.
pub const COEFF_RANGE: (f64, f64) = (1e-12, 1e12);

/// Plant of eqs. (1)-(4). Field names follow the paper's symbols.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plant {
    /// Link length L [m].
    #[serde(rename = "L")]
    pub length: f64,
    /// Bending stiffness EI [N m^2].
    #[serde(rename = "EI")]
    pub ei: f64,
    /// Axial tension T [N].
    #[serde(rename = "T")]
    pub tension: f64,
    /// Hub inertia I [kg m^2].
    #[serde(rename = "I")]
    pub hub_inertia: f64,
    /// Viscous damping c [N s/m^2] acting on kappa_t.
    pub c: f64,
    /// Linear density rho [kg/m].
    pub rho: f64,
}

impl Plant {
    /// The values of the paper's Section IV.
    pub fn paper() -> Self {
        Plant {
            length: 0.419,
            ei: 0.157,
            tension: 0.01,
            hub_inertia: 0.0038,
            c: 0.02,
            rho: 0.1,
        }
    }

    /// Checks every parameter against its physical range (see [`LENGTH_RANGE`]
    /// and [`COEFF_RANGE`]); errors name `{prefix}.L` etc.
    pub fn validate(&self, prefix: &str) -> FmResult<()> {
        let p = |s: &str| format!("{prefix}.{s}");
        let (l_lo, l_hi) = LENGTH_RANGE;
        check::in_range(
            &p("L"),
            self.length,
            l_lo,
            l_hi,
            "m (a link from 1 mm to 1 km)",
        )?;
        let (lo, hi) = COEFF_RANGE;
        let coeff = |name: &str, x: f64, zero_ok: bool| -> FmResult<()> {
            if zero_ok && x == 0.0 {
                return Ok(());
            }
            let what = if zero_ok {
                "(SI units), or 0"
            } else {
                "(SI units)"
            };
            check::in_range(&p(name), x, lo, hi, what).map(|_| ())
        };
        coeff("EI", self.ei, false)?;
        coeff("T", self.tension, true)?;
        coeff("I", self.hub_inertia, false)?;
        coeff("c", self.c, true)?;
        coeff("rho", self.rho, false)?;
        Ok(())
    }

    /// Inertia of the rigid arm about the hub, I + rho L^3 / 3.
    pub fn rigid_inertia(&self) -> f64 {
        self.hub_inertia + self.rho * self.length.powi(3) / 3.0
    }
}
