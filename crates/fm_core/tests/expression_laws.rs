//! The built-in laws restated as expressions run as the built-ins on the
//! paper presets (`ControllerConfig::restated`).

use fm_core::control::ControllerConfig;
use fm_core::{presets, simulate, FmResult, SimOutput};

fn never() -> bool {
    false
}

/// The preset's run and the run of its law restated as expressions.
fn both(method: &str) -> FmResult<(SimOutput, SimOutput)> {
    let cfg = presets::preset("paper", method)?;
    let Some(restated) = cfg.controller.restated() else {
        panic!("no restatement of {:?}", cfg.controller);
    };
    let mut e = cfg.clone();
    e.controller = ControllerConfig::Expression(restated);
    Ok((simulate(&cfg, &never)?, simulate(&e, &never)?))
}

fn max_gap(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn pid_adaptive_and_proposed_restated_as_expressions_run_as_the_built_ins() -> FmResult<()> {
    // 1e-9 rad in theta over the 10 s: the expressions differ from the
    // built-ins' arithmetic only in rounding (eq. (17) is written literally
    // here, the built-in avoids forming e1^2 n^2 u_a), and the implicit
    // loop's jumps are solved to a relative 1e-9 that does not accumulate.
    for method in ["pid", "adaptive", "proposed"] {
        let (b, e) = both(method)?;
        let gap = max_gap(&b.theta, &e.theta);
        assert!(gap <= 1e-9, "{method}: theta apart by {gap:e}");
        assert!(max_gap(&b.tip, &e.tip) <= 1e-9, "{method}: tip");
        assert_eq!(b.n_switches, e.n_switches, "{method}");
        // The same outputs, by name (the restatement lists its states in
        // its own order), each within 1e-9 but u_a (below).
        let mut names: Vec<&str> = b.outputs.iter().map(|o| o.name.as_str()).collect();
        let mut restated: Vec<&str> = e.outputs.iter().map(|o| o.name.as_str()).collect();
        names.sort_unstable();
        restated.sort_unstable();
        assert_eq!(names, restated, "{method}");
        for name in names.iter().filter(|n| **n != "u_a") {
            let (x, y) = (b.output(name).unwrap(), e.output(name).unwrap());
            assert!(max_gap(x, y) <= 1e-9, "{method}: {name}");
        }
        if method != "pid" {
            // u_a = theta_dot + beta theta_n reads the hub rate, which a
            // step's torque moves at once by up to dt / I per N m (the hub
            // alone against the step's fast response): the two solves'
            // jump tolerances (relative 1e-9 on the torque, each) allow
            // 2e-9 max|tau| dt / I between them, 2.1e-8 on the proposed
            // preset (measured 4.4e-9; 1e-9 before the Newton step from the
            // solve's first point was taken without an evaluation).
            let cfg = presets::preset("paper", method)?;
            let tau_max = b.tau.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
            let bound = 2e-9 * tau_max * cfg.dt / cfg.plant.hub_inertia;
            let gap = max_gap(b.output("u_a").unwrap(), e.output("u_a").unwrap());
            assert!(
                gap <= bound,
                "{method}: u_a apart by {gap:e}, bound {bound:e}"
            );
        }
    }
    Ok(())
}
