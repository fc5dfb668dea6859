//! Batch runs: statuses, bitwise agreement with serial runs, thread-count
//! independence, cancellation.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use fm_core::actuator::ActuatorConfig;
use fm_core::control::ControllerConfig;
use fm_core::metrics::{step_metrics, MetricSettings};
use fm_core::sweep::{run_batch, SampleResult, SampleStatus, CANCELLED};
use fm_core::{simulate, FmError, FmResult, SimConfig};

fn never() -> bool {
    false
}

fn pid(t_end: f64, theta_deg: f64) -> SimConfig {
    let mut c = SimConfig::paper(ControllerConfig::paper_pid(), ActuatorConfig::default());
    c.t_end = t_end;
    c.stride = 20;
    c.theta_d = theta_deg.to_radians();
    c
}

fn diverging() -> SimConfig {
    let mut c = SimConfig::paper(
        ControllerConfig::paper_proposed(),
        ActuatorConfig::default(),
    );
    // Sampled every step (a digital loop at 2 kHz): the law's boundary layer
    // then makes the loop unstable. Closed implicitly (no ts) it is stable.
    c.dt = 5e-4;
    c.ts = Some(5e-4);
    c.t_end = 0.3;
    c
}

fn invalid() -> SimConfig {
    let mut c = pid(0.3, 15.0);
    c.n_nodes = 2;
    c
}

/// Valid, diverging and invalid samples interleaved, plus one failed deserialisation.
fn mixed() -> Vec<FmResult<SimConfig>> {
    vec![
        Ok(pid(0.3, 15.0)),
        Ok(invalid()),
        Ok(diverging()),
        Ok(pid(0.25, 10.0)),
        Err(FmError::invalid("dt", "(given)", "invalid type: string")),
        Ok(pid(0.3, -20.0)),
        Ok(diverging()),
        Ok(invalid()),
        Ok(pid(0.2, 30.0)),
    ]
}

fn serial_metrics(c: &SimConfig, s: &MetricSettings) -> FmResult<fm_core::StepMetrics> {
    let mut c = c.clone();
    c.store_profile = false;
    let out = simulate(&c, &never)?;
    step_metrics(&out.t, &out.theta, &out.tip, c.theta_d, s)
}

fn bits(r: &SampleResult) -> Vec<u64> {
    let mut v: Vec<u64> = r
        .metrics
        .map(|m| m.values().iter().map(|x| x.to_bits()).collect())
        .unwrap_or_default();
    if let Some(tr) = &r.trajectory {
        for x in tr.t.iter().chain(&tr.theta).chain(&tr.tip) {
            v.push(x.to_bits());
        }
    }
    v
}

#[test]
fn statuses_serial_agreement_and_thread_independence() -> FmResult<()> {
    let configs = mixed();
    let s = MetricSettings::default();
    let one = run_batch(&configs, &s, true, Some(1), &never);
    let two = run_batch(&configs, &s, true, Some(2), &never);
    let global = run_batch(&configs, &s, false, None, &never);
    assert_eq!(one.len(), configs.len());
    for (i, (c, r)) in configs.iter().zip(&one).enumerate() {
        assert_eq!(r.index, i);
        match c {
            Err(e) => assert_eq!(
                r.status,
                SampleStatus::Invalid {
                    reason: e.to_string()
                }
            ),
            Ok(c) if c.n_nodes == 2 => match &r.status {
                SampleStatus::Invalid { reason } => assert!(reason.contains("n_nodes"), "{reason}"),
                other => panic!("sample {i}: expected Invalid, got {other:?}"),
            },
            Ok(c) if c.dt == 5e-4 => match r.status {
                SampleStatus::Diverged { t } => {
                    assert!(t > 0.0 && t < 0.1, "diverged at {t}");
                    assert!(r.metrics.is_none());
                    let tr = r.trajectory.as_ref().map_or(0, |tr| tr.t.len());
                    assert!(tr > 0, "the partial trajectory is kept");
                }
                ref other => panic!("sample {i}: expected Diverged, got {other:?}"),
            },
            Ok(c) => {
                assert_eq!(r.status, SampleStatus::Ok, "sample {i}");
                let want = serial_metrics(c, &s)?;
                let got = r
                    .metrics
                    .ok_or_else(|| FmError::invalid("metrics", "None", ""))?;
                let wb: Vec<u64> = want.values().iter().map(|x| x.to_bits()).collect();
                let gb: Vec<u64> = got.values().iter().map(|x| x.to_bits()).collect();
                assert_eq!(wb, gb, "sample {i}: batch vs serial");
                let out = simulate(c, &never)?;
                let tr = r
                    .trajectory
                    .as_ref()
                    .ok_or_else(|| FmError::invalid("trajectory", "None", ""))?;
                assert_eq!((&tr.t, &tr.theta, &tr.tip), (&out.t, &out.theta, &out.tip));
            }
        }
    }
    for ((a, b), g) in one.iter().zip(&two).zip(&global) {
        assert_eq!(a.status, b.status);
        assert_eq!(bits(a), bits(b), "sample {}: 1 vs 2 threads", a.index);
        assert_eq!(a.status, g.status);
        assert_eq!(
            a.metrics.map(|m| m.values().map(f64::to_bits)),
            g.metrics.map(|m| m.values().map(f64::to_bits))
        );
        assert!(g.trajectory.is_none());
    }
    Ok(())
}

#[test]
fn cancellation_keeps_finished_samples_and_returns_promptly() -> FmResult<()> {
    let s = MetricSettings::default();
    // Cancelled from the start: nothing runs.
    let configs: Vec<SimConfig> = (0..4).map(|_| pid(0.3, 15.0)).collect();
    let r = run_batch(&configs, &s, false, Some(2), &|| true);
    assert!(r.iter().all(|x| x.status.is_cancelled()));

    // Cancel after a number of polls: long runs (10 s horizon) are cut short.
    let long: Vec<SimConfig> = std::iter::once(pid(0.05, 15.0))
        .chain((0..6).map(|_| pid(10.0, 15.0)))
        .collect();
    let polls = AtomicUsize::new(0);
    let cancel = || polls.fetch_add(1, Ordering::Relaxed) > 40;
    let start = Instant::now();
    let r = run_batch(&long, &s, false, Some(1), &cancel);
    let elapsed = start.elapsed();
    assert!(elapsed < Duration::from_secs(20), "took {elapsed:?}");
    assert_eq!(r.len(), long.len());
    // The short first sample finished before the cancel and keeps its result.
    assert_eq!(r[0].status, SampleStatus::Ok);
    assert_eq!(
        r[0].metrics.map(|m| m.values().map(f64::to_bits)),
        Some(serial_metrics(&long[0], &s)?.values().map(f64::to_bits))
    );
    assert!(r[1..].iter().all(|x| x.status
        == SampleStatus::Failed {
            reason: CANCELLED.to_string()
        }
        && x.metrics.is_none()));
    Ok(())
}

#[test]
fn invalid_settings_fail_every_run() {
    let s = MetricSettings {
        settle_band: 2.0,
        steady_window_s: 1.0,
    };
    let r = run_batch(&[pid(0.05, 15.0)], &s, false, None, &never);
    match &r[0].status {
        SampleStatus::Failed { reason } => assert!(reason.contains("settle_band"), "{reason}"),
        other => panic!("expected Failed, got {other:?}"),
    }
}
