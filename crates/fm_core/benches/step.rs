//! One plant step of each scheme and discretisation over grid sizes, against a
//! state-copy baseline, and the modal engine's step (`fm_core::batch`); one
//! second of each paper preset (`fm_core::presets`) as users run it, closed
//! loop and recorded, with its law built in and restated as expressions; one
//! second of each rig preset; and a batch of the proposed preset on each engine.
//! Run: `cargo bench -p fm_core --bench step`.
#![allow(clippy::expect_used)] // fixed, known-valid inputs

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use fm_core::beam::{Beam, Discretization};
use fm_core::control::ControllerConfig;
use fm_core::disturbance::{Disturbance, DisturbanceConfig};
use fm_core::integrate::{Scheme, State, Stepper};
use fm_core::presets::{self, Method};
use fm_core::{Plant, Simulation};
use std::hint::black_box;

const GRIDS: [usize; 5] = [16, 32, 64, 128, 256];

fn initial(beam: &Beam) -> State {
    let z = beam.nodes();
    let a: Vec<f64> = z.iter().map(|z| 0.5 * z * z).collect();
    let mut s = State::zeros(beam.ndof);
    s.alpha = beam.unknowns(&a, Some(&z));
    s
}

fn bench_steps(c: &mut Criterion) {
    let plant = Plant::paper();
    let mut group = c.benchmark_group("step");
    for (&n, kind) in GRIDS
        .iter()
        .flat_map(|n| [Discretization::FiniteDifference, Discretization::Hermite].map(|k| (n, k)))
    {
        let tag = match kind {
            Discretization::FiniteDifference => "fd",
            Discretization::Hermite => "hermite",
        };
        let beam = Beam::new(&plant, n, kind).expect("valid grid");
        let dist = Disturbance::new(&DisturbanceConfig::paper(), n, beam.h, f64::INFINITY)
            .expect("valid disturbance");
        let s0 = initial(&beam);

        group.bench_with_input(
            BenchmarkId::new(format!("copy_state_{tag}"), n),
            &n,
            |b, _| {
                let mut s = s0.clone();
                b.iter(|| {
                    s.alpha.copy_from_slice(black_box(&s0.alpha));
                    s.alpha_dot.copy_from_slice(black_box(&s0.alpha_dot));
                    black_box(&s);
                })
            },
        );

        for (name, scheme, dt) in [
            ("implicit", Scheme::Implicit, 5e-4),
            // Explicit needs dt below 2/omega_max, which shrinks like h^2.
            (
                "explicit",
                Scheme::Explicit,
                0.5 * fm_core::integrate::explicit::CentralDifference::dt_max(&beam)
                    .expect("eigen"),
            ),
        ]
        .into_iter()
        // The exact step is dense (O(N^2)) and capped at 128 beam unknowns.
        .chain((beam.ndof <= 128).then_some(("exponential", Scheme::Exponential, 1e-3)))
        {
            let mut st = Stepper::new(scheme, &beam, dt).expect("stepper");
            let mut s = s0.clone();
            st.start(&beam, &dist, 0.0, &s);
            let mut t = 0.0;
            group.bench_with_input(BenchmarkId::new(format!("{name}_{tag}"), n), &n, |b, _| {
                b.iter(|| {
                    st.step(&beam, &dist, t, black_box(0.1), &mut s);
                    t += dt;
                    if t > 10.0 {
                        s = s0.clone();
                        t = 0.0;
                    }
                })
            });
        }
        // The modal step of one sample in a batch: the free step with the
        // shared forcing row, the torque's response and the measurement the
        // loop reads; and the forcing of a step (shared by a batch's samples).
        if let Some(m) = fm_core::batch::modal::Modal::new(&beam, 1e-3, 0.0) {
            let modes = m.modes();
            let mut w = m.project(&s0);
            let (mut re, mut im) = (vec![0.0; modes], vec![0.0; modes]);
            let (f0, mut f1, mut mean) = (vec![0.0; n + 1], vec![0.0; n + 1], vec![0.0; n + 1]);
            dist.eval(1e-3, &mut f1);
            Disturbance::step_mean(&f0, &f1, &mut mean);
            m.load_forcing(&mean, &mut re, &mut im);
            group.bench_with_input(BenchmarkId::new(format!("modal_{tag}"), n), &n, |b, _| {
                b.iter(|| {
                    m.free_step(&mut w, Some((&re, &im)));
                    m.add_torque(&mut w, black_box(0.1));
                    black_box(m.measure(&w, 0.0, 0.0, Default::default()));
                })
            });
            let mut t = 0.0;
            group.bench_with_input(
                BenchmarkId::new(format!("modal_forcing_{tag}"), n),
                &n,
                |b, _| {
                    b.iter(|| {
                        t += 1e-3;
                        dist.eval(t, &mut f1);
                        Disturbance::step_mean(&f0, &f1, &mut mean);
                        m.load_forcing(&mean, &mut re, &mut im);
                        black_box(&re);
                    })
                },
            );
        }
    }
    group.finish();
}

/// A batch of 8 samples of the proposed preset (1 s each, gains within
/// +-20%) on one thread, on each engine.
/// `cfgs` as one batch on one thread, on each engine, in the group `name`.
fn bench_engines(c: &mut Criterion, name: &str, cfgs: &[fm_core::SimConfig]) {
    use fm_core::batch::{run_batch, Engine};
    let mut group = c.benchmark_group(name);
    for (name, engine) in [("dense", Engine::Dense), ("modal", Engine::Modal)] {
        group.bench_function(name, |b| {
            b.iter(|| {
                black_box(run_batch(
                    cfgs,
                    &fm_core::MetricSettings::DEFAULT,
                    false,
                    Some(1),
                    engine,
                    &|| false,
                ))
            })
        });
    }
    group.finish();
}

/// 8 samples of the paper's proposed preset (k scaled), 1 s each.
fn bench_batch(c: &mut Criterion) {
    let cfgs: Vec<_> = (0..8)
        .map(|i| {
            let mut c = presets::paper(Method::Proposed);
            c.t_end = 1.0;
            if let ControllerConfig::Proposed(p) = &mut c.controller {
                p.k *= 0.8 + 0.05 * i as f64;
            }
            c
        })
        .collect();
    bench_engines(c, "batch_8x1s", &cfgs);
}

/// 4 samples of each rig preset's law (PID, proposed; gains scaled), 1 s
/// each: the sampled loop through the sensors and the motor, each 1 ms hold
/// a step of the modal engine.
fn bench_rig_batch(c: &mut Criterion) {
    let cfgs: Vec<_> = [Method::Pid, Method::Proposed]
        .into_iter()
        .flat_map(|m| (0..4).map(move |i| (m, i)))
        .map(|(method, i)| {
            let mut c = presets::rig(method);
            c.t_end = 1.0;
            let f = 0.9 + 0.05 * i as f64;
            match &mut c.controller {
                ControllerConfig::Pid(p) => p.kp *= f,
                ControllerConfig::Proposed(p) => p.k_theta *= f,
                _ => {}
            }
            c
        })
        .collect();
    bench_engines(c, "rig_batch_8x1s", &cfgs);
}

/// One second (500 steps) of each paper preset; the set-up (the matrix
/// exponential, cached per plant, grid and dt) is outside the timing.
fn bench_presets(c: &mut Criterion) {
    let mut group = c.benchmark_group("paper_preset_1s");
    for method in Method::ALL {
        let mut cfg = presets::paper(method);
        cfg.t_end = 1.0;
        let mut sim = Simulation::new(&cfg).expect("valid preset");
        group.bench_function(method.name(), |b| {
            b.iter(|| black_box(sim.run(&|| false).expect("run completes")))
        });
    }
    group.finish();
}

/// One second of each rig preset (10,000 plant steps of 0.1 ms, 1,000
/// control updates through the sensors, each plant step solving the motor's
/// back-EMF with the held voltage).
fn bench_rig(c: &mut Criterion) {
    let mut group = c.benchmark_group("rig_preset_1s");
    for method in Method::ALL {
        let mut cfg = presets::rig(method);
        cfg.t_end = 1.0;
        let mut sim = Simulation::new(&cfg).expect("valid preset");
        group.bench_function(method.name(), |b| {
            b.iter(|| black_box(sim.run(&|| false).expect("run completes")))
        });
    }
    group.finish();
}

/// One second of each paper preset with its law built in and restated as
/// expressions (`ControllerConfig::restated`), side by side.
fn bench_expression_laws(c: &mut Criterion) {
    let mut group = c.benchmark_group("law_1s");
    for method in [Method::Pid, Method::Adaptive, Method::Proposed] {
        let mut cfg = presets::paper(method);
        cfg.t_end = 1.0;
        let restated = cfg.controller.restated().expect("a preset with a law");
        let mut expr = cfg.clone();
        expr.controller = ControllerConfig::Expression(restated);
        for (what, cfg) in [("built_in", cfg), ("expression", expr)] {
            let mut sim = Simulation::new(&cfg).expect("valid preset");
            group.bench_function(format!("{}/{what}", method.name()), |b| {
                b.iter(|| black_box(sim.run(&|| false).expect("run completes")))
            });
        }
    }
    group.finish();
}

/// Ten seconds of the two-link preset (`presets::two_link`: 10,000 midpoint
/// steps of 1 ms on 2 x 8 Hermite elements, both joints' laws at 1 kHz)
/// beside ten seconds of the single link's paper and rig presets, each
/// law: the time a researcher waits for one run.
fn bench_two_link(c: &mut Criterion) {
    let mut group = c.benchmark_group("preset_10s");
    group.sample_size(10);
    for method in [Method::Pid, Method::Proposed] {
        let arm = presets::two_link(method).expect("valid preset");
        // The full grid, then each link reduced to 4 and 2 modes.
        for (label, modes) in [("", None), ("/modes_4", Some(4)), ("/modes_2", Some(2))] {
            let arm = fm_core::twolink::TwoLinkConfig {
                modes,
                ..arm.clone()
            };
            group.bench_function(format!("two_link/{}{label}", method.name()), |b| {
                b.iter(|| {
                    let (out, err) = fm_core::twolink::run(&arm, &|| false);
                    assert!(err.is_none());
                    black_box(out)
                })
            });
        }
        for (family, cfg) in [
            ("paper", presets::paper(method)),
            ("rig", presets::rig(method)),
        ] {
            let mut sim = Simulation::new(&cfg).expect("valid preset");
            group.bench_function(format!("{family}/{}", method.name()), |b| {
                b.iter(|| black_box(sim.run(&|| false).expect("run completes")))
            });
        }
    }
    group.finish();
}

criterion_group!(
    benches,
    bench_two_link,
    bench_steps,
    bench_presets,
    bench_rig,
    bench_expression_laws,
    bench_batch,
    bench_rig_batch
);
criterion_main!(benches);
