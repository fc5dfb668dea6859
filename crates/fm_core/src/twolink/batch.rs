//! Batches of the arm for sweeps: many configurations in parallel (the
//! single link's pool, [`crate::sweep`]'s runner), each reduced to the
//! Table I metrics of each joint, joint `j`'s on its angle and its link's
//! tip, named `{metric}_{j}` ([`metric_names`]).

use crate::error::FmError;
use crate::metrics::{step_metrics, MetricSettings, StepMetrics};
use crate::sweep::{poll, run_all, stopped, SampleStatus, CANCELLED};

use super::run::run_checked;
use super::TwoLinkConfig;

/// One sample of a batch of the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSample {
    /// Position of the sample in the input.
    pub index: usize,
    pub status: SampleStatus,
    /// Each joint's metrics; Some exactly when `status` is `Ok`.
    pub metrics: Option<[StepMetrics; 2]>,
    /// With `keep_trajectory`, the columns of [`TRAJECTORY`] as the run
    /// recorded them (up to its stop when it stopped early); empty for a
    /// sample that did not run.
    pub trajectory: Vec<Vec<f64>>,
}

/// The signals a batch keeps of each sample with `keep_trajectory`.
pub const TRAJECTORY: [&str; 5] = ["t", "theta_1", "tip_1", "theta_2", "tip_2"];

/// The metric columns of a sample: [`StepMetrics::KEYS`] of joint 1, then
/// of joint 2, each with its joint's number.
pub fn metric_names() -> Vec<String> {
    (1..=2)
        .flat_map(|j| StepMetrics::KEYS.iter().map(move |k| format!("{k}_{j}")))
        .collect()
}

/// Runs every configuration (or the error that kept one from being read,
/// an `Invalid` sample) and reduces it to each joint's metrics; in input
/// order, on `threads` (see [`crate::sweep::run_batch`]); `cancel` stops
/// the batch, the finished samples keeping their rows. Each sample is
/// bitwise its own [`super::run()`]'s, whatever the thread count.
pub fn run_batch(
    configs: &[Result<TwoLinkConfig, FmError>],
    settings: &MetricSettings,
    keep_trajectory: bool,
    threads: Option<usize>,
    cancel: &(dyn Fn() -> bool + Sync),
) -> Vec<ArmSample> {
    let row = |index, status, metrics| ArmSample {
        index,
        status,
        metrics,
        trajectory: Vec::new(),
    };
    run_all(
        configs,
        threads,
        &|index, input, stop| {
            let polled = || poll(stop, cancel);
            if polled() {
                let reason = CANCELLED.to_string();
                return row(index, SampleStatus::Failed { reason }, None);
            }
            let cfg = match input {
                Ok(c) => TwoLinkConfig {
                    store_profile: false,
                    ..c.clone()
                },
                Err(e) => {
                    return row(
                        index,
                        SampleStatus::Invalid {
                            reason: e.to_string(),
                        },
                        None,
                    )
                }
            };
            let parts = match cfg.checked() {
                Ok(p) => p,
                Err(e) => {
                    let reason = e.to_string();
                    return row(index, SampleStatus::Invalid { reason }, None);
                }
            };
            let (out, err) = run_checked(&cfg, parts, &polled);
            let column = |name: &str| {
                if name == "t" {
                    return out.t.as_slice();
                }
                let i = out.signals.iter().position(|s| s.name == name);
                i.map(|i| out.values[i].as_slice()).unwrap_or(&[])
            };
            let kept = |sample: ArmSample| ArmSample {
                trajectory: if keep_trajectory {
                    TRAJECTORY.iter().map(|n| column(n).to_vec()).collect()
                } else {
                    Vec::new()
                },
                ..sample
            };
            if let Some(e) = err {
                return kept(row(index, stopped(e), None));
            }
            let joint = |j: usize| {
                step_metrics(
                    &out.t,
                    column(&format!("theta_{j}")),
                    column(&format!("tip_{j}")),
                    cfg.joints[j - 1].theta_d,
                    settings,
                )
            };
            kept(match (joint(1), joint(2)) {
                (Ok(a), Ok(b)) => row(index, SampleStatus::Ok, Some([a, b])),
                (Err(e), _) | (_, Err(e)) => {
                    let reason = format!("metrics: {e}");
                    row(index, SampleStatus::Failed { reason }, None)
                }
            })
        },
        &|index, reason| row(index, SampleStatus::Failed { reason }, None),
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::presets::{two_link, Method};

    /// A batch's rows are each sample's own run, bitwise, on any pool; a
    /// bad sample is its own row.
    #[test]
    fn a_batch_is_its_samples_runs() {
        let mut base = two_link(Method::Pid).unwrap();
        base.t_end = 0.5;
        let mut bad = base.clone();
        bad.dt = -1.0;
        let cfgs = vec![
            Ok(base.clone()),
            Ok(bad),
            Err(FmError::invalid("x", 1, "read")),
            Ok(base.clone()),
        ];
        let s = MetricSettings::default();
        let one = run_batch(&cfgs, &s, true, Some(1), &|| false);
        let two = run_batch(&cfgs, &s, false, Some(2), &|| false);
        // Bit for bit (a metric may be NaN: a run that has not settled).
        let bits = |r: &[ArmSample]| -> Vec<(SampleStatus, Vec<u64>)> {
            r.iter()
                .map(|x| {
                    let m = x
                        .metrics
                        .iter()
                        .flat_map(|m| m.iter().flat_map(|j| j.values()));
                    (x.status.clone(), m.map(f64::to_bits).collect())
                })
                .collect()
        };
        assert_eq!(bits(&one), bits(&two));
        assert!(one[0].status.is_ok() && one[3].status.is_ok());
        assert_eq!(bits(&one[..1]), bits(&one[3..]));
        assert!(
            matches!(&one[1].status, SampleStatus::Invalid { reason } if reason.contains("dt"))
        );
        assert!(matches!(one[2].status, SampleStatus::Invalid { .. }));
        let (out, _) = super::super::run(&base, &|| false);
        let col =
            |n: &str| out.values[out.signals.iter().position(|x| x.name == n).unwrap()].clone();
        // The kept trajectory is the run's record, the samples that did not
        // run keep none, and without keep_trajectory none is kept.
        assert_eq!(one[0].trajectory[0], out.t);
        assert_eq!(one[0].trajectory[4], col("tip_2"));
        assert!(one[1].trajectory.iter().all(Vec::is_empty));
        assert!(two.iter().all(|r| r.trajectory.is_empty()));
        let want = step_metrics(
            &out.t,
            &col("theta_2"),
            &col("tip_2"),
            base.joints[1].theta_d,
            &s,
        )
        .unwrap();
        let got = one[0].metrics.unwrap()[1].values().map(f64::to_bits);
        assert_eq!(got, want.values().map(f64::to_bits));
        assert_eq!(metric_names().len(), 12);
    }
}
