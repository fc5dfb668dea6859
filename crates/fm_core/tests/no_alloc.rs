//! The run loop allocates nothing per step.
//!
//! A counting global allocator (`stats_alloc`, so this file needs no unsafe
//! code) counts the heap allocations made by `Simulation::run`. The run's setup
//! allocates a fixed number of buffers (the state vectors and the output
//! vectors, each reserved once for the whole run), so if the loop allocated
//! per step, per control update or per record, a run of 2n steps would make
//! more allocations than a run of n steps. The test asserts the counts are
//! equal and that no buffer is ever reallocated (grown), for both schemes,
//! both discretisations, every controller kind, the paper's actuator chain, with and without the
//! stored profile and the energy-balance work terms, and for the presets
//! ([`fm_core::presets`]) as users run them.
//!
//! Everything runs inside one `#[test]`: the harness runs tests on parallel
//! threads and the allocator counts globally, so a second test allocating
//! concurrently would corrupt the counts.

use std::alloc::System;

use fm_core::actuator::{ActuatorConfig, DeadZoneConfig, LogLevels, QuantizerConfig};
use fm_core::beam::Discretization;
use fm_core::control::ControllerConfig;
use fm_core::sim::InitialConfig;
use fm_core::{presets, Scheme, SimConfig, Simulation};
use stats_alloc::{Region, Stats, StatsAlloc, INSTRUMENTED_SYSTEM};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

fn never() -> bool {
    false
}

/// The paper's set-up shortened to `steps` plant steps of dt = 1e-5 (the
/// proposed law's preset step, and stable for the explicit scheme on 64 FD
/// nodes and on 16 Hermite elements).
fn config(
    kind: Discretization,
    scheme: Scheme,
    controller: ControllerConfig,
    store_profile: bool,
    energy_balance: bool,
    steps: usize,
) -> SimConfig {
    let actuator = ActuatorConfig {
        quantizer: Some(QuantizerConfig::Hysteresis(LogLevels {
            u_min: 0.02,
            eps: 0.5,
        })),
        dead_zone: Some(DeadZoneConfig::SIMULATION),
        ..Default::default()
    };
    let mut c = SimConfig::paper(controller, actuator);
    c.scheme = scheme;
    c.discretization = kind;
    c.n_nodes = match kind {
        Discretization::FiniteDifference => 64,
        Discretization::Hermite => 16,
    };
    c.initial = InitialConfig::paper();
    c.dt = 1e-5;
    c.t_end = steps as f64 * c.dt;
    c.stride = 10;
    c.store_profile = store_profile;
    c.energy_balance = energy_balance;
    c
}

/// Allocation statistics of `Simulation::run` alone (set-up excluded). The
/// counter is global, so an allocation on another thread of the test harness
/// during the run is counted too; such noise only adds, so the least count of
/// three runs is taken.
fn run_stats(cfg: &SimConfig) -> (Stats, usize) {
    let mut best: Option<(Stats, usize)> = None;
    for _ in 0..3 {
        let mut sim = Simulation::new(cfg).unwrap_or_else(|e| panic!("valid config: {e}"));
        let region = Region::new(GLOBAL);
        let out = sim
            .run(&never)
            .unwrap_or_else(|e| panic!("run completes: {e}"));
        let stats = region.change();
        let recorded = out.t.len();
        drop(out);
        if best
            .as_ref()
            .is_none_or(|(b, _)| stats.allocations < b.allocations)
        {
            best = Some((stats, recorded));
        }
    }
    best.unwrap_or_else(|| panic!("three runs were made"))
}

#[test]
fn run_loop_allocates_nothing_per_step() {
    let controllers = [
        ("none", ControllerConfig::None(Default::default())),
        ("pid", ControllerConfig::paper_pid()),
        ("adaptive", ControllerConfig::paper_adaptive()),
        ("proposed", ControllerConfig::paper_proposed()),
    ];
    let n = 500;
    let kinds = [Discretization::FiniteDifference, Discretization::Hermite];
    for (kind, scheme) in kinds
        .into_iter()
        .flat_map(|k| [Scheme::Implicit, Scheme::Explicit, Scheme::Exponential].map(|s| (k, s)))
    {
        for (name, ctl) in &controllers {
            for (store_profile, energy_balance) in [(false, false), (true, false), (true, true)] {
                let case = format!(
                    "{kind:?}/{scheme:?}/{name}/profile={store_profile}/energy={energy_balance}"
                );
                let (a, rec_a) = run_stats(&config(
                    kind,
                    scheme,
                    ctl.clone(),
                    store_profile,
                    energy_balance,
                    n,
                ));
                let (b, rec_b) = run_stats(&config(
                    kind,
                    scheme,
                    ctl.clone(),
                    store_profile,
                    energy_balance,
                    2 * n,
                ));
                // The longer run did record more, so the comparison is not vacuous.
                assert!(rec_b > rec_a, "{case}: {rec_a} vs {rec_b} records");
                assert_eq!(
                    a.allocations,
                    b.allocations,
                    "{case}: {n} steps made {} allocations, {} steps made {}",
                    a.allocations,
                    2 * n,
                    b.allocations
                );
                assert_eq!(
                    (a.reallocations, b.reallocations),
                    (0, 0),
                    "{case}: an output buffer grew past its reservation"
                );
                // Everything the run allocated is either handed back in the output
                // (dropped above, outside the region) or freed before it returns.
                println!(
                    "{case}: {} allocations per run at {n} and {} steps",
                    a.allocations,
                    2 * n
                );
            }
        }
    }
    // The presets as users run them, shortened (quanser-proposed diverges
    // within 10 ms, as documented in REPRODUCTION.md).
    for family in presets::FAMILIES {
        for method in presets::METHODS {
            if (family, method) == ("quanser", "proposed") {
                continue;
            }
            let case = format!("{family}-{method}");
            let cfg = presets::preset(family, method).unwrap_or_else(|e| panic!("{case}: {e}"));
            let shortened = |steps: usize| SimConfig {
                t_end: steps as f64 * cfg.dt,
                ..cfg.clone()
            };
            let (a, rec_a) = run_stats(&shortened(n));
            let (b, rec_b) = run_stats(&shortened(2 * n));
            assert!(rec_b > rec_a, "{case}: {rec_a} vs {rec_b} records");
            assert_eq!(a.allocations, b.allocations, "{case}");
            assert_eq!((a.reallocations, b.reallocations), (0, 0), "{case}");
        }
    }
}
