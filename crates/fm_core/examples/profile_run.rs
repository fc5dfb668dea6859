//! One full run of a paper scenario, for profilers (perf, callgrind).
//!
//! ```sh
//! cargo build --profile profiling -p fm_core --example profile_run
//! valgrind --tool=callgrind target/profiling/examples/profile_run default
//! perf record -g target/profiling/examples/profile_run default 20
//! ```
//!
//! Scenarios: `default` (flexquant.simulate's defaults: uncontrolled, 16
//! Hermite elements, dt = 1e-4, stride 10, profile stored), or a preset of
//! `fm_core::presets` as `FAMILY-METHOD` (`paper-proposed`, `quanser-pid`,
//! ...; a bare METHOD is the paper family: `pid`, `proposed`).
//! The optional second argument repeats the run (for sampling profilers).
#![allow(clippy::expect_used)] // a developer tool with fixed, valid inputs

use fm_core::actuator::ActuatorConfig;
use fm_core::control::ControllerConfig;
use fm_core::{presets, SimConfig, Simulation};
use std::time::Instant;

fn config(name: &str) -> SimConfig {
    if name == "default" {
        let mut c = SimConfig::paper(
            ControllerConfig::None(Default::default()),
            ActuatorConfig::default(),
        );
        c.theta_d = 0.0;
        return c;
    }
    let (family, method) = name.split_once('-').unwrap_or(("paper", name));
    presets::preset(family, method)
        .unwrap_or_else(|e| panic!("unknown scenario {name:?} ({e}): default or FAMILY-METHOD"))
}

fn serde_json_free_scheme(name: &str) -> fm_core::Scheme {
    match name {
        "implicit" => fm_core::Scheme::Implicit,
        "explicit" => fm_core::Scheme::Explicit,
        "exponential" => fm_core::Scheme::Exponential,
        other => panic!("unknown scheme {other:?}"),
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "default".to_string());
    let repeats: usize = args.next().map_or(1, |r| r.parse().expect("repeat count"));
    let mut cfg = config(&name);
    // Optional overrides: FQ_SCHEME (implicit, explicit, exponential), FQ_DT, FQ_STRIDE, FQ_T_END.
    if let Ok(v) = std::env::var("FQ_SCHEME") {
        cfg.scheme = serde_json_free_scheme(&v);
    }
    if let Ok(v) = std::env::var("FQ_DT") {
        cfg.dt = v.parse().expect("FQ_DT");
    }
    if let Ok(v) = std::env::var("FQ_STRIDE") {
        cfg.stride = v.parse().expect("FQ_STRIDE");
    }
    if let Ok(v) = std::env::var("FQ_T_END") {
        cfg.t_end = v.parse().expect("FQ_T_END");
    }
    for _ in 0..repeats {
        let t0 = Instant::now();
        let mut sim = Simulation::new(&cfg).expect("valid config");
        let out = sim.run(&|| false).expect("run completes");
        let wall = t0.elapsed().as_secs_f64();
        println!(
            "{name}: {} steps, {} records, {:.4} s, {:.3} us/step, final tip {:.6e}",
            out.n_steps,
            out.t.len(),
            wall,
            1e6 * wall / out.n_steps as f64,
            out.tip.last().copied().unwrap_or(f64::NAN)
        );
    }
}
