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
fn modal_runs_follow_the_dense_runs_to_3e_5_of_the_tip() {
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
        // Measured on the proposed law (gains and plant scatter): 1.9e-6 to
        // 1.2e-5 on the tip, 3.6e-9 to 2.2e-8 on theta: the two exact steps
        // differ by a drift of about 1e-8 in the first mode's frequency (see
        // `the_modal_step_is_exact_for_held_inputs`: 3.4e-6 of the tip in
        // 10 s), which the quantizer's switches then carry (the largest,
        // EI + 10% and rho - 10%, was 5.5e-6 with the basis decomposed
        // whole, by the luck of its switch instants). The baselines come to
        // rest inside the dead band at a point that hangs on their last
        // quantizer switches: PID 3.5e-7 / 4.2e-8, adaptive 1.9e-7 / 6.0e-7.
        let bound = if i < 5 { (3e-5, 1e-6) } else { (1e-4, 1e-4) };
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
    let m = batch::modal::Modal::new(&beam, dt, 0.0).expect("the paper's plant has a modal step");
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
    // Nor with structural damping and a drive without back-EMF, which
    // leaves the hub free.
    let mut rig = presets::rig(Method::Pid);
    rig.t_end = 0.3;
    rig.drive = fm_core::actuator::DriveConfig::Gain(fm_core::actuator::GainDrive { k: 0.1284 });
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
/// (measured: 1.9e-7 / 5.1e-8 of the tip and theta, 2.5e-7 / 1.0e-8,
/// 1.1e-6 / 2.9e-7).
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
    sensed.sensors = Some(fm_core::sensors::SensorsConfig::EncoderGauge(
        fm_core::sensors::EncoderGauge {
            encoder_counts: 1 << 40,
            gauge_bits: 52,
            ..Default::default()
        },
    ));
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

/// The rig with its plant step refined `k` times (the same instants
/// recorded).
fn refined(c: &SimConfig, k: usize) -> SimConfig {
    let mut x = c.clone();
    x.dt /= k as f64;
    x.stride *= k;
    x
}

/// The rig's plant and motor under a square wave of +-5 V (0.25 s each way,
/// held at the 1 kHz control rate; no sensors, quantizer, DAC limit or dead
/// zone, so that nothing but the plant and the drive differ): the current
/// stays below its limit, so the modal engine steps every 1 ms hold in one,
/// exactly, with the motor's damping in its basis. Refined, the dense path
/// (the back-EMF at each step's mean rate) converges to it.
#[test]
fn the_rig_plant_and_motor_step_exactly_over_whole_holds() {
    let mut c = presets::rig(Method::None);
    c.t_end = 5.0;
    c.sensors = None;
    c.quantizer = None;
    c.saturation = None;
    c.dead_zone = None;
    c.chain = vec!["drive".to_string()];
    c.command_gain = 1.0;
    c.controller = ControllerConfig::OpenLoop(fm_core::control::OpenLoopParams {
        torque: fm_core::control::Torque::Samples(
            (0..21)
                .map(|i| if i % 2 == 0 { 5.0 } else { -5.0 })
                .collect(),
        ),
        dt: Some(0.25),
    });
    let modal = run(&[c.clone(), refined(&c, 16)], Engine::Modal, 2);
    let dense = run(
        &[c.clone(), refined(&c, 64), refined(&c, 256)],
        Engine::Dense,
        2,
    );
    for r in modal.iter().chain(&dense) {
        assert_eq!(r.status, SampleStatus::Ok);
    }
    // Exact in dt: the same at 0.1 ms and at 6.25 us (measured 1e-13).
    let (tip, theta) = rel_diff(&modal[0], &modal[1]);
    assert!(tip < 1e-11 && theta < 1e-11, "{tip:e} {theta:e}");
    // The dense path converges (measured: 4.1e-7 / 1.2e-7 of the tip and
    // theta at 0.1 ms, 1.1e-8 / 4.4e-9 at 1.6 us, against 0.4 us) to the
    // modal run (measured 6.2e-8 / 1.0e-8 from it at 0.4 us: the two
    // bases' rounding, as on the paper's plant).
    let (d_tip, d_theta) = rel_diff(&dense[1], &dense[2]);
    let (m_tip, m_theta) = rel_diff(&modal[0], &dense[2]);
    let (c_tip, _) = rel_diff(&dense[0], &dense[2]);
    eprintln!("dense at 1.6 us: {d_tip:.2e} / {d_theta:.2e}; modal: {m_tip:.2e} / {m_theta:.2e}; dense at 0.1 ms: {c_tip:.2e}");
    assert!(d_tip < 5e-8 && d_theta < 5e-8, "{d_tip:e} {d_theta:e}");
    assert!(m_tip < 2e-7 && m_theta < 5e-8, "{m_tip:e} {m_theta:e}");
    assert!(m_tip < c_tip);
}

/// The rig presets on the modal engine: their sampled loop through the
/// sensors, the chain and the motor, each hold one exact step where the
/// drive stays affine (measured over 10 s: 9999, 10000 and 8295 of the
/// 10000 holds for PID, adaptive and proposed; the proposed law's command
/// switches between the DAC's limits in the rise, and near the current
/// limit a hold is stepped as the dense path steps it). Against the dense
/// path at a quarter of the rig's step, closer than the dense path at the
/// rig's step is.
#[test]
fn the_rig_runs_on_the_modal_engine() {
    let mut cfgs = Vec::new();
    for method in [Method::Pid, Method::Adaptive] {
        let mut c = presets::rig(method);
        c.t_end = 5.0;
        cfgs.push(c);
    }
    let modal = run(&cfgs, Engine::Modal, 2);
    let dense = run(&cfgs, Engine::Dense, 2);
    let fine: Vec<_> = cfgs.iter().map(|c| refined(c, 4)).collect();
    let fine = run(&fine, Engine::Dense, 2);
    for i in 0..cfgs.len() {
        for r in [&modal[i], &dense[i], &fine[i]] {
            assert_eq!(r.status, SampleStatus::Ok, "sample {i}");
        }
        // Measured: modal 7.1e-8 / 3.0e-8 and 6.8e-8 / 1.5e-8 of the tip
        // and theta from the refined run; the dense path 7.0e-7 / 4.1e-7
        // and 7.5e-7 / 2.4e-7. The rig's encoder (4096 counts) and the
        // quantizer make these loops switch on rounding: a count read the
        // other way parts two runs by about 1e-2 of the tip.
        let (m_tip, m_theta) = rel_diff(&modal[i], &fine[i]);
        let (d_tip, d_theta) = rel_diff(&dense[i], &fine[i]);
        eprintln!("rig {i}: modal {m_tip:.2e} / {m_theta:.2e}, dense {d_tip:.2e} / {d_theta:.2e}");
        assert!(
            m_tip < 3e-7 && m_theta < 1e-7,
            "sample {i}: {m_tip:e} {m_theta:e}"
        );
        assert!(m_tip < d_tip && m_theta < d_theta, "sample {i}");
    }
    let mut proposed = presets::rig(Method::Proposed);
    proposed.t_end = 5.0;
    let p = run(&[proposed.clone()], Engine::Modal, 1);
    let d = run(&[proposed], Engine::Dense, 1);
    assert_eq!(
        (&p[0].status, &d[0].status),
        (&SampleStatus::Ok, &SampleStatus::Ok)
    );
    // Measured 3.6e-6 / 3.9e-7: its switching between the DAC's limits
    // amplifies the difference of the two plant steps.
    let (tip, theta) = rel_diff(&p[0], &d[0]);
    assert!(tip < 2e-5 && theta < 2e-6, "{tip:e} {theta:e}");
}
