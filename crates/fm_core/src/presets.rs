//! The paper's scenarios, defined once: [`paper`] (Section IV's simulation)
//! and [`quanser`] (a Quanser-like digital set-up after Section V), for each
//! control method of [`Method::ALL`].
//!
//! Everything the paper states is taken from it (plant, alpha(z, 0) =
//! 0.5 z^2 at rest, the disturbance F(z, t), theta_d = 15 deg, the dead zone
//! and each controller's gains); what it does not state takes the documented
//! defaults of the config types (see REPRODUCTION.md).

use crate::actuator::{ActuatorConfig, DeadZoneConfig, QuantizerConfig};
use crate::beam::Discretization;
use crate::control::ControllerConfig;
use crate::error::{FmError, FmResult};
use crate::integrate::Scheme;
use crate::sim::{InitialConfig, SimConfig};

/// Plant step of the paper presets [s]. The exponential scheme integrates
/// the linear plant exactly over a step and the continuous-time loop is
/// closed implicitly at every step, so the step is limited neither by the
/// beam's stiffness nor by the proposed law's boundary layer; at 2 ms the tip
/// trajectory is within 0.53% of max |alpha(L, t)| of the converged one for
/// every method (REPRODUCTION.md, benches/README.md).
pub const PAPER_DT: f64 = 2e-3;

/// Recording stride of the paper presets (every step).
pub const PAPER_STRIDE: usize = 1;

/// Horizon of the presets [s].
pub const T_END: f64 = 10.0;

/// Desired hub angle of the presets, 15 degrees [rad].
pub fn theta_d() -> f64 {
    15f64.to_radians()
}

/// Grid of the presets: 16 Hermite elements.
pub const N_NODES: usize = 16;

/// Control period and plant step of the Quanser-like presets (1 kHz) [s]:
/// the digital loop is simulated exactly under zero-order hold.
pub const QUANSER_TS: f64 = 1e-3;

/// The control methods compared in the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Proposed,
    Pid,
    Adaptive,
    None,
}

impl Method {
    pub const ALL: [Method; 4] = [
        Method::Proposed,
        Method::Pid,
        Method::Adaptive,
        Method::None,
    ];

    /// The method's name: "proposed", "pid", "adaptive", "none".
    pub fn name(self) -> &'static str {
        match self {
            Method::Proposed => "proposed",
            Method::Pid => "pid",
            Method::Adaptive => "adaptive",
            Method::None => "none",
        }
    }

    /// The method named `name`; an [`FmError::InvalidParameter`] naming
    /// `method` with the allowed names otherwise.
    pub fn parse(name: &str) -> FmResult<Method> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| FmError::invalid("method", format!("{name:?}"), one_of(&METHODS)))
    }

    /// The method's controller with the paper's gains.
    pub fn controller(self) -> ControllerConfig {
        match self {
            Method::Proposed => ControllerConfig::paper_proposed(),
            Method::Pid => ControllerConfig::paper_pid(),
            Method::Adaptive => ControllerConfig::paper_adaptive(),
            Method::None => ControllerConfig::None(Default::default()),
        }
    }
}

/// Names of [`Method::ALL`], in order.
pub const METHODS: [&str; 4] = ["proposed", "pid", "adaptive", "none"];

/// Names of the preset families of [`preset`].
pub const FAMILIES: [&str; 2] = ["paper", "quanser"];

fn one_of(names: &[&str]) -> String {
    format!("must be one of {}", names.join(", "))
}

/// The paper's Section IV simulation with `method`'s controller: the
/// paper's plant on 16 Hermite elements, its initial shape at rest, its
/// disturbance and theta_d; every controller acts through the same chain
/// (the hysteresis quantizer with the documented defaults, then the
/// simulation's dead zone g = 1, l1 = 0.2, l2 = -0.2); the exponential
/// scheme at [`PAPER_DT`], recorded every step over [`T_END`], in the
/// continuous-time loop (`ts = None`).
pub fn paper(method: Method) -> SimConfig {
    let mut c = SimConfig::paper(
        method.controller(),
        ActuatorConfig {
            quantizer: Some(QuantizerConfig::default()),
            dead_zone: Some(DeadZoneConfig::SIMULATION),
            ..Default::default()
        },
    );
    c.n_nodes = N_NODES;
    c.discretization = Discretization::Hermite;
    c.initial = InitialConfig::paper();
    c.scheme = Scheme::Exponential;
    c.dt = PAPER_DT;
    c.stride = PAPER_STRIDE;
    c.t_end = T_END;
    c.theta_d = theta_d();
    c.ts = None;
    c.name = format!("paper-{}", method.name());
    c
}

/// A Quanser-like set-up after the paper's Section V: [`paper`] with the
/// dead zone measured on the rig (l1 = 0.1, l2 = -0.2) and 1 kHz digital
/// control (dt = ts = [`QUANSER_TS`], zero-order hold). A simulation of the
/// model with the rig's dead zone and sampling, not of the rig.
pub fn quanser(method: Method) -> SimConfig {
    let mut c = paper(method);
    c.dead_zone = Some(DeadZoneConfig::EXPERIMENT);
    c.name = format!("quanser-{}", method.name());
    c.dt = QUANSER_TS;
    c.ts = Some(QUANSER_TS);
    c
}

/// The preset of `family` ([`FAMILIES`]) for the method named `method`
/// ([`METHODS`]); errors name `family` or `method` with the allowed names.
pub fn preset(family: &str, method: &str) -> FmResult<SimConfig> {
    let build = match family {
        "paper" => paper,
        "quanser" => quanser,
        _ => {
            return Err(FmError::invalid(
                "family",
                format!("{family:?}"),
                one_of(&FAMILIES),
            ))
        }
    };
    Ok(build(Method::parse(method)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_bad_names_are_named() {
        for (m, name) in Method::ALL.into_iter().zip(METHODS) {
            assert_eq!(m.name(), name);
            assert_eq!(Method::parse(name).ok(), Some(m));
        }
        match preset("paper", "lqr") {
            Err(e @ FmError::InvalidParameter { .. }) => {
                let msg = e.to_string();
                assert!(msg.contains("`method`"), "{msg}");
                assert!(msg.contains("proposed, pid, adaptive, none"), "{msg}");
            }
            other => panic!("expected InvalidParameter, got {other:?}"),
        }
        match preset("lab", "pid") {
            Err(FmError::InvalidParameter { name, .. }) => assert_eq!(name, "family"),
            other => panic!("expected InvalidParameter, got {other:?}"),
        }
    }

    #[test]
    fn presets_are_valid_and_differ_only_where_documented() -> FmResult<()> {
        for m in Method::ALL {
            let p = paper(m);
            p.validate()?;
            let q = quanser(m);
            q.validate()?;
            assert_eq!(q.dead_zone, Some(DeadZoneConfig::EXPERIMENT));
            assert_eq!((q.dt, q.ts), (QUANSER_TS, Some(QUANSER_TS)));
            let back = SimConfig {
                dead_zone: p.dead_zone,
                dt: p.dt,
                ts: p.ts,
                name: p.name.clone(),
                ..q
            };
            assert_eq!(back, p);
        }
        Ok(())
    }
}
