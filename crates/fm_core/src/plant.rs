//! Physical parameters of the link (paper Section IV, from the Quanser manual).

use serde::{Deserialize, Serialize};

use crate::error::{check, FmResult};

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

    pub fn validate(&self, prefix: &str) -> FmResult<()> {
        let p = |s: &str| format!("{prefix}.{s}");
        check::positive(&p("L"), self.length)?;
        check::positive(&p("EI"), self.ei)?;
        check::non_negative(&p("T"), self.tension)?;
        check::positive(&p("I"), self.hub_inertia)?;
        check::non_negative(&p("c"), self.c)?;
        check::positive(&p("rho"), self.rho)?;
        Ok(())
    }

    /// Inertia of the rigid arm about the hub, I + rho L^3 / 3.
    pub fn rigid_inertia(&self) -> f64 {
        self.hub_inertia + self.rho * self.length.powi(3) / 3.0
    }
}
