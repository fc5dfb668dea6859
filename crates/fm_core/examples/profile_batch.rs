//! Runs a batch of the paper's proposed preset on one thread, for profiles
//! of the sweep engines: `profile_batch [dense|modal] [samples] [scatter|expression]`
//! (`scatter`: EI and rho spread by +-10% instead of the gains, so every
//! sample has its own plant; `expression`: the law restated as
//! expressions, `ControllerConfig::restated`).
//!
//! ```sh
//! cargo build --profile profiling -p fm_core --example profile_batch
//! valgrind --tool=callgrind target/profiling/examples/profile_batch modal 20
//! ```

use fm_core::batch::{run_batch, Engine};
use fm_core::control::ControllerConfig;
use fm_core::presets::{paper, Method};
use fm_core::MetricSettings;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let engine = Engine::from_name(args.get(1).map_or("modal", |s| s.as_str()))
        .unwrap_or_else(|e| panic!("{e}"));
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let scatter = args.get(3).is_some_and(|s| s == "scatter");
    let expression = args.get(3).is_some_and(|s| s == "expression");
    let cfgs: Vec<_> = (0..n)
        .map(|i| {
            let mut c = paper(Method::Proposed);
            let x = (i as f64 + 0.5) / n as f64;
            if scatter {
                c.plant.ei *= 0.9 + 0.2 * x;
                c.plant.rho *= 1.1 - 0.2 * x;
            } else if let ControllerConfig::Proposed(p) = &mut c.controller {
                // Gains spread within +-20% of the paper's.
                p.k *= 0.8 + 0.4 * x;
                p.k_theta *= 1.2 - 0.4 * x;
            }
            if let Some(e) = c.controller.restated().filter(|_| expression) {
                c.controller = ControllerConfig::Expression(e);
            }
            c
        })
        .collect();
    let t0 = std::time::Instant::now();
    let out = run_batch(
        &cfgs,
        &MetricSettings::DEFAULT,
        false,
        Some(1),
        engine,
        &|| false,
    );
    let took = t0.elapsed().as_secs_f64();
    let ok = out.iter().filter(|r| r.status.is_ok()).count();
    println!(
        "{engine:?}: {n} samples ({ok} ok) in {took:.3} s, {:.2} ms per sample",
        1e3 * took / n as f64
    );
}
