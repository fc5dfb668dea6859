//! The modal sweep engine (`fm_core::batch`): its runs against the dense
//! single run (the stated bound), its independence of the batch a sample
//! lands in and of the thread count (bitwise), and its statuses.
#![allow(clippy::unwrap_used, clippy::expect_used)] // fixed, known-valid inputs

use fm_core::batch::{self, Engine};
use fm_core::control::{ControllerConfig, PidParams};
use fm_core::metrics::MetricSettings;
use fm_core::presets::{self, Method};
use fm_core::sweep::{SampleResult, SampleStatus};
use fm_core::SimConfig;

fn never() -> bool {
    false
}

fn run(cfgs: &[SimConfig], engine: Engine, threads: usize) -> Vec<SampleResult> {
    batch::run_batch(
        cfgs,
        &MetricSettings::DEFAULT,
        true,
        Some(threads),
        engine,
        &never,
    )
}

/// The preset with its gains k and k_theta scaled.
fn proposed(k: f64, kt: f64, t_end: f64) -> SimConfig {
    let mut c = presets::paper(Method::Proposed);
    c.t_end = t_end;
    if let ControllerConfig::Proposed(p) = &mut c.controller {
        p.k *= k;
        p.k_theta *= kt;
    } else {
        panic!("the preset's controller is not the proposed one");
    }
    c
}

/// max |tip_a - tip_b| / max |tip_b| and the same for theta over the
/// instants of two runs.
fn rel_diff(a: &SampleResult, b: &SampleResult) -> (f64, f64) {
    let (ta, tb) = (
        a.trajectory.as_ref().unwrap(),
        b.trajectory.as_ref().unwrap(),
    );
    assert_eq!(ta.t, tb.t);
    let rel = |x: &[f64], y: &[f64]| {
        let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        x.iter()
            .zip(y)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
            / scale
    };
    (rel(&ta.tip, &tb.tip), rel(&ta.theta, &tb.theta))
}

#[test]
fn modal_runs_follow_the_dense_runs_to_1e_5_of_the_tip() {
    let mut cfgs = vec![
        proposed(1.0, 1.0, 10.0),
        proposed(0.8, 1.2, 10.0),
        proposed(1.2, 0.8, 10.0),
    ];
    for (ei, rho) in [(0.9, 1.1), (1.1, 0.9)] {
        let mut c = proposed(1.0, 1.0, 10.0);
        c.plant.ei *= ei;
        c.plant.rho *= rho;
        cfgs.push(c);
    }
    for method in [Method::Pid, Method::Adaptive] {
        cfgs.push(presets::paper(method));
    }
    let dense = run(&cfgs, Engine::Dense, 2);
    let modal = run(&cfgs, Engine::Modal, 2);
    for (i, (d, m)) in dense.iter().zip(&modal).enumerate() {
        assert_eq!(d.status, SampleStatus::Ok, "sample {i}");
        assert_eq!(m.status, SampleStatus::Ok, "sample {i}");
        let (tip, theta) = rel_diff(m, d);
        eprintln!("sample {i}: tip {tip:.3e}, theta {theta:.3e} of their max");
        // Measured on the proposed law (gains and plant scatter): 1.7e-6 to
        // 5.5e-6 on the tip, 6e-9 to 1.2e-8 on theta: the two exact steps
        // differ by a drift of about 1e-8 in the first mode's frequency (see
        // `the_modal_step_is_exact_for_held_inputs`). The baselines come to
        // rest inside the dead band at a point that hangs on their last
        // quantizer switches: PID 8e-7 / 6e-7, adaptive 2.8e-6 / 1.5e-5.
        let bound = if i < 5 { (1e-5, 1e-6) } else { (1e-4, 1e-4) };
        assert!(
            tip < bound.0 && theta < bound.1,
            "sample {i}: {tip:e}, {theta:e}"
        );
        // And the engines differ: the modal one is not the dense path.
        assert!(m.trajectory != d.trajectory, "sample {i}: the same numbers");
    }
}

/// The tip of the free response (no torque, no disturbance, the paper's
/// initial shape) every 2 ms over `t_end`, stepped at `dt` by the dense
/// exponential scheme.
fn dense_free(dt: f64, t_end: f64) -> Vec<f64> {
    let mut c = presets::paper(Method::None);
    c.disturbance = fm_core::disturbance::DisturbanceConfig::None(Default::default());
    c.dt = dt;
    c.t_end = t_end;
    c.stride = (2e-3 / dt).round() as usize;
    c.store_profile = false;
    fm_core::simulate(&c, &never).unwrap().tip
}

/// The same by the modal step.
fn modal_free(dt: f64, t_end: f64) -> Vec<f64> {
    let c = presets::paper(Method::None);
    let beam = fm_core::beam::Beam::new(&c.plant, c.n_nodes, c.discretization).unwrap();
    let m = batch::modal::Modal::new(&beam, dt).expect("the paper's plant has a modal step");
    let init = c.initial.on_grid(c.n_nodes, c.plant.length).unwrap();
    let s = fm_core::integrate::State {
        alpha: beam.unknowns(&init.alpha, init.alpha_z.as_deref()),
        theta: init.theta,
        alpha_dot: beam.unknowns(&init.alpha_dot, init.alpha_dot_z.as_deref()),
        theta_dot: init.theta_dot,
    };
    let mut w = m.project(&s);
    let every = (2e-3 / dt).round() as usize;
    let steps = (t_end / dt).round() as usize;
    let mut out = vec![m.measure(&w, 0.0, 0.0, Default::default()).tip];
    for k in 1..=steps {
        m.free_step(&mut w, None);
        if k % every == 0 {
            out.push(m.measure(&w, 0.0, 0.0, Default::default()).tip);
        }
    }
    out
}

#[test]
fn the_modal_step_is_exact_for_held_inputs() {
    let rel = |a: &[f64], b: &[f64]| {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
            / scale
    };
    // The free response at 2 ms steps and at 0.25 ms steps: the same
    // instants, to rounding (measured 1.2e-12), as for the dense step
    // (4.8e-11).
    let m2 = modal_free(2e-3, 10.0);
    let m025 = modal_free(2.5e-4, 10.0);
    assert_eq!(m2.len(), 5001);
    assert!(rel(&m2, &m025) < 1e-10, "{:e}", rel(&m2, &m025));
    let d2 = dense_free(2e-3, 10.0);
    let d025 = dense_free(2.5e-4, 10.0);
    assert!(rel(&d2, &d025) < 1e-9, "{:e}", rel(&d2, &d025));
    // The two exact steps differ by a drift of the first mode's phase
    // (about 1e-8 of its frequency): 3.2e-6 of max |tip| after 10 s,
    // whatever dt.
    let diff = rel(&m2, &d2);
    assert!(diff < 1e-5, "{diff:e}");
}

/// Metrics, status and trajectory of a row, bit for bit.
fn bits(r: &SampleResult) -> (String, Vec<u64>) {
    let mut v: Vec<u64> = r
        .metrics
        .map(|m| m.values().map(f64::to_bits).to_vec())
        .unwrap_or_default();
    if let Some(tr) = &r.trajectory {
        v.extend(tr.tip.iter().chain(&tr.theta).map(|x| x.to_bits()));
    }
    (format!("{:?}", r.status), v)
}

#[test]
fn a_row_depends_on_neither_its_batch_nor_the_thread_count() {
    // Gain and plant scatter, and a sample of another horizon, so that the
    // batch mixes shared and own forcings.
    let mut cfgs: Vec<SimConfig> = (0..6)
        .map(|i| proposed(0.8 + 0.08 * i as f64, 1.2 - 0.08 * i as f64, 1.0))
        .collect();
    cfgs[2].plant.ei *= 1.07;
    cfgs[4].plant.rho *= 0.93;
    cfgs[5].t_end = 0.7;
    let all: Vec<_> = run(&cfgs, Engine::Modal, 2).iter().map(bits).collect();
    let one: Vec<_> = run(&cfgs, Engine::Modal, 1).iter().map(bits).collect();
    assert_eq!(all, one);
    // Each sample alone, and in reverse order with others.
    for (i, c) in cfgs.iter().enumerate() {
        let alone = run(std::slice::from_ref(c), Engine::Modal, 1);
        assert_eq!(bits(&alone[0]), all[i], "sample {i} alone");
    }
    let mut rev = cfgs.clone();
    rev.reverse();
    let back: Vec<_> = run(&rev, Engine::Modal, 2).iter().map(bits).collect();
    for (i, b) in back.iter().rev().enumerate() {
        assert_eq!(*b, all[i], "sample {i} reversed");
    }
}

#[test]
fn samples_the_engine_does_not_cover_run_the_dense_path_bit_for_bit() {
    let mut implicit_scheme = presets::paper(Method::Pid);
    implicit_scheme.scheme = fm_core::Scheme::Implicit;
    implicit_scheme.dt = 1e-3;
    implicit_scheme.t_end = 0.5;
    // No damping: the hub's rigid mode is a Jordan block, no eigenbasis.
    let mut undamped = proposed(1.0, 1.0, 0.5);
    undamped.plant.c = 0.0;
    // Nor with structural damping (the rig's), which leaves the hub free.
    let mut rig = presets::rig(Method::Pid);
    rig.t_end = 0.3;
    let mut invalid = proposed(1.0, 1.0, 0.5);
    invalid.n_nodes = 1;
    // A step beyond the dense scheme's set-up: refused there, so here too.
    let mut long = proposed(1.0, 1.0, 1e7);
    long.dt = 1e6;
    let cfgs = vec![implicit_scheme, undamped, rig, invalid, long];
    let dense = run(&cfgs, Engine::Dense, 2);
    let modal = run(&cfgs, Engine::Modal, 2);
    for (i, (d, m)) in dense.iter().zip(&modal).enumerate() {
        assert_eq!(bits(d), bits(m), "sample {i}");
    }
    assert!(modal[0].status.is_ok() && modal[1].status.is_ok() && modal[2].status.is_ok());
    assert!(
        matches!(modal[3].status, SampleStatus::Invalid { .. }),
        "{:?}",
        modal[3].status
    );
}

/// The held loop modes run on the modal engine too, on the one run loop:
/// a digital PID at 1 kHz (the Quanser-like preset, sampled, the torque
/// held), the same with the rig's sensors (encoder, gauge with noise, rate
/// filter), and no control (sampled every step). Each follows the dense
/// run to rounding, amplified where a quantizer switch hangs on it
/// (measured: 4.2e-7 / 2.5e-5 of the tip and theta, 6.7e-7 / 2.5e-8,
/// 1.4e-6 / 4.6e-6).
#[test]
fn the_held_loop_modes_run_on_the_modal_engine() {
    let mut digital = presets::quanser(Method::Pid);
    digital.t_end = 3.0;
    // With sensors the rate comes from the filtered encoder, and the
    // paper's kd = 5 diverges on the 1 kHz loop (as on the rig); kd at the
    // rig preset's rate gain keeps it stable. The encoder and the gauge's
    // ADC are made fine (2^40 counts, 52 bits): at the rig's 4096 counts a
    // difference of rounding flips a count now and then, and the runs part
    // by a few percent (measured 6.8% of the tip), as any change of
    // rounding would make them. The chain is ideal here, so that no
    // quantizer switch amplifies the rounding either (with the chain:
    // 5.5e-4 of the tip).
    let mut sensed = digital.clone();
    sensed.quantizer = None;
    sensed.dead_zone = None;
    sensed.sensors = Some(fm_core::sensors::SensorsConfig {
        encoder_counts: 1 << 40,
        gauge_bits: 52,
        ..Default::default()
    });
    sensed.controller = ControllerConfig::Pid(PidParams {
        kd: presets::RIG_RATE_GAIN,
        ..Default::default()
    });
    let mut open = presets::paper(Method::None);
    open.t_end = 2.0;
    let cfgs = vec![digital, sensed, open];
    let dense = run(&cfgs, Engine::Dense, 2);
    let modal = run(&cfgs, Engine::Modal, 2);
    for (i, (d, m)) in dense.iter().zip(&modal).enumerate() {
        assert_eq!(d.status, SampleStatus::Ok, "sample {i}");
        assert_eq!(m.status, SampleStatus::Ok, "sample {i}");
        let (tip, theta) = rel_diff(m, d);
        eprintln!("sample {i}: tip {tip:.3e}, theta {theta:.3e} of their max");
        assert!(tip < 1e-4 && theta < 1e-4, "sample {i}: {tip:e}, {theta:e}");
        assert!(m.trajectory != d.trajectory, "sample {i}: the same numbers");
    }
}

#[test]
fn the_modal_engine_reports_divergence_and_cancellation_per_sample() {
    // A tip far beyond the divergence guard (1e4 L) from the start: both
    // engines stop after the first step.
    let mut wild = proposed(1.0, 1.0, 10.0);
    wild.initial = fm_core::initial::InitialConfig::Polynomial(fm_core::initial::PolynomialState {
        alpha: vec![0.0, 0.0, 1e7],
        ..Default::default()
    });
    let cfgs = vec![proposed(1.0, 1.0, 0.2), wild];
    let dense = run(&cfgs, Engine::Dense, 1);
    let modal = run(&cfgs, Engine::Modal, 1);
    assert!(modal[0].status.is_ok());
    let dt = cfgs[1].dt;
    assert_eq!(dense[1].status, SampleStatus::Diverged { t: dt });
    assert_eq!(modal[1].status, SampleStatus::Diverged { t: dt });
    assert!(modal[1].trajectory.as_ref().is_some_and(|t| t.t == [0.0]));
    let cancelled = batch::run_batch(
        &cfgs,
        &MetricSettings::DEFAULT,
        false,
        Some(1),
        Engine::Modal,
        &|| true,
    );
    assert!(cancelled.iter().all(|r| r.status.is_cancelled()));
}

#[test]
fn an_unknown_engine_is_refused_naming_it() {
    let e = Engine::from_name("fast").unwrap_err().to_string();
    assert!(
        e.contains("`engine`") && e.contains("dense") && e.contains("modal"),
        "{e}"
    );
    assert_eq!(Engine::from_name("modal").unwrap(), Engine::Modal);
}

#[test]
fn a_record_the_memory_cannot_hold_is_an_invalid_row_not_an_abort() {
    // 5e11 steps recorded every one: terabytes per column.
    let mut c = proposed(1.0, 1.0, 1e9);
    c.stride = 1;
    c.max_output_bytes = u64::MAX;
    c.store_profile = false;
    let modal = run(std::slice::from_ref(&c), Engine::Modal, 1);
    let dense = run(std::slice::from_ref(&c), Engine::Dense, 1);
    for r in [&modal[0], &dense[0]] {
        match &r.status {
            SampleStatus::Invalid { reason } => {
                assert!(reason.contains("the recorded output"), "{reason}")
            }
            other => panic!("expected Invalid, got {other:?}"),
        }
    }
}
