//! The two damping kinds: the paper's on the absolute velocity, and the
//! structural one on the deflection rate alone. Known answers: a straight
//! link turning at constant speed is an exact solution of the undamped and
//! of the structurally damped PDE (alpha = 0, theta_t constant, no torque),
//! so its energy is conserved and it stays straight; under the absolute
//! damping it is not (the drag c z theta_t bends it and brakes the hub).
//! With the hub held, both kinds damp mode i with the ratio
//! c / (2 rho omega_i).

use fm_core::beam::Discretization;
use fm_core::control::ControllerConfig;
use fm_core::disturbance::DisturbanceConfig;
use fm_core::plant::{Damping, Plant};
use fm_core::presets;
use fm_core::sim::{InitialConfig, PolynomialState, SimConfig};
use fm_core::{FmResult, Scheme, SimOutput};

fn spinning(plant: Plant, scheme: Scheme, dt: f64) -> FmResult<SimOutput> {
    let cfg = SimConfig {
        plant,
        n_nodes: 16,
        dt,
        t_end: 2.0,
        scheme,
        discretization: Discretization::Hermite,
        stride: 100,
        initial: InitialConfig::Polynomial(PolynomialState {
            alpha: vec![0.0],
            alpha_dot: vec![],
            theta: 0.0,
            theta_dot: 2.0,
        }),
        disturbance: DisturbanceConfig::None(Default::default()),
        controller: ControllerConfig::None(Default::default()),
        energy_balance: true,
        store_profile: false,
        ..Default::default()
    };
    fm_core::simulate(&cfg, &|| false)
}

fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// A straight link spinning at 2 rad/s with no torque: with structural
/// damping, every scheme keeps its energy to rounding (1e-10 relative: the
/// explicit scheme's 2e5 steps leave 2e-11), the link straight (1e-12 m) and the damping's work 0; with the
/// paper's damping the hub loses more than 10% of its energy in 2 s (the
/// rigid decay rate c L^3 / (3 J_rigid) = 0.078/s on the paper's plant)
/// and the tip lags by more than 0.1 mm.
#[test]
fn a_rigid_rotation_loses_nothing_to_structural_damping() -> FmResult<()> {
    let structural = Plant {
        damping: Damping::Structural,
        ..Plant::paper()
    };
    for (scheme, dt) in [
        (Scheme::Implicit, 1e-3),
        (Scheme::Exponential, 1e-3),
        (Scheme::Explicit, 1e-5),
    ] {
        let o = spinning(structural, scheme, dt)?;
        let e0 = o.energy[0];
        let drift = o
            .energy
            .iter()
            .fold(0.0_f64, |m, e| m.max((e - e0).abs() / e0));
        assert!(drift < 1e-10, "{scheme:?}: energy drift {drift:e}");
        let bend = max_abs(&o.tip);
        assert!(bend < 1e-12, "{scheme:?}: tip {bend:e} m");
        assert!(max_abs(&o.work_damping) < 1e-15 * e0, "{scheme:?}");
        let w = o.theta_dot[o.theta_dot.len() - 1];
        assert!((w - 2.0).abs() < 1e-10, "{scheme:?}: rate {w}");

        let o = spinning(Plant::paper(), scheme, dt)?;
        let lost = 1.0 - o.energy[o.energy.len() - 1] / o.energy[0];
        assert!(lost > 0.10, "{scheme:?}: absolute damping lost only {lost}");
        assert!(
            max_abs(&o.tip) > 1e-4,
            "{scheme:?}: tip {}",
            max_abs(&o.tip)
        );
    }
    Ok(())
}

/// The rig's link with its hub held (a hub inertia of 1e8 kg m^2): its
/// first mode oscillates at the measured 18.49 rad/s with the measured
/// damping ratio 0.034, the second and third with the ratios of
/// mass-proportional damping, zeta_1 omega_1 / omega_i (eigenvalues of the
/// first-order system; 1e-4 relative for the first mode, the preset's EI
/// being rounded to six digits; 1e-5 for the ratios of the others, where
/// the finite hub inertia and the eigenvalues' rounding leave 4e-6).
#[test]
fn the_rigs_held_hub_oscillation_has_the_measured_frequency_and_ratio() -> FmResult<()> {
    let mut cfg = presets::rig(presets::Method::None);
    cfg.plant.hub_inertia = 1e8;
    cfg.sensors = None;
    cfg.ts = None;
    cfg.saturation = None;
    cfg.quantizer = None;
    cfg.dead_zone = None;
    cfg.drive = Default::default();
    cfg.controller = ControllerConfig::None(Default::default());
    let sys = fm_core::lti::of_config(&cfg, None, &["theta".to_string()])?;
    let mut modes: Vec<(f64, f64)> = sys
        .a
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.im > 1e-3)
        .map(|l| (l.norm(), -l.re / l.norm()))
        .collect();
    modes.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (w1, z1) = modes[0];
    assert!((w1 / 18.49 - 1.0).abs() < 1e-4, "omega_1 = {w1}");
    assert!((z1 / 0.034 - 1.0).abs() < 1e-4, "zeta_1 = {z1}");
    for &(w, z) in &modes[1..3] {
        let expect = 0.034 * w1 / w;
        assert!(
            (z / expect - 1.0).abs() < 1e-5,
            "zeta at {w}: {z} vs {expect}"
        );
    }
    Ok(())
}

/// The three schemes agree on the rig's free response (structural damping,
/// the link released from the static shape of a uniform load,
/// z^2 (6 L^2 - 4 L z + z^2) up to a factor, which meets the tip's
/// conditions so that the grid's highest modes are hardly excited; the hub
/// free): the implicit
/// and explicit tips and hub angles are within 1e-4 of their largest value
/// of the exponential scheme's, which is exact for the semi-discrete system
/// (both are second order; the trapezoid's phase error on the third mode,
/// (omega_3 dt)^2 / 12 per radian, is 9e-7 at 1e-5 s). The same run with
/// the paper's damping differs by more than 1% (so a border term of C put
/// back, or left out of a scheme, fails this).

#[test]
fn the_schemes_agree_with_structural_damping() -> FmResult<()> {
    let l = presets::rig_plant().length;
    let run_with = |plant: Plant, scheme: Scheme, dt: f64| -> FmResult<SimOutput> {
        let cfg = SimConfig {
            plant,
            n_nodes: 16,
            dt,
            t_end: 0.5,
            scheme,
            stride: (1e-3 / dt).round() as usize,
            initial: InitialConfig::Polynomial(PolynomialState {
                alpha: vec![0.0, 0.0, 0.5 * 6.0 * l * l, -0.5 * 4.0 * l, 0.5],
                alpha_dot: vec![],
                theta: 0.0,
                theta_dot: 0.0,
            }),
            disturbance: DisturbanceConfig::None(Default::default()),
            store_profile: false,
            ..Default::default()
        };
        fm_core::simulate(&cfg, &|| false)
    };
    let run = |scheme: Scheme, dt: f64| run_with(presets::rig_plant(), scheme, dt);
    let exact = run(Scheme::Exponential, 1e-4)?;
    let scale = max_abs(&exact.tip);
    let paper_damping = Plant {
        damping: Damping::Absolute,
        ..presets::rig_plant()
    };
    let other = run_with(paper_damping, Scheme::Exponential, 1e-4)?;
    let apart = other
        .theta
        .iter()
        .zip(&exact.theta)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(apart > 1e-2 * max_abs(&exact.theta), "{apart:e}");
    for (scheme, dt) in [(Scheme::Implicit, 1e-5), (Scheme::Explicit, 1e-6)] {
        let o = run(scheme, dt)?;
        let err = o
            .tip
            .iter()
            .zip(&exact.tip)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 1e-4 * scale, "{scheme:?}: {err:e} of {scale:e}");
        let th = o
            .theta
            .iter()
            .zip(&exact.theta)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            th < 1e-4 * max_abs(&exact.theta),
            "{scheme:?}: theta {th:e}"
        );
    }
    Ok(())
}
