//! From run records to per-setting statistics and paired comparisons.
//!
//! Only the set of records matters, never the order they were run in or which machine ran
//! them: records are taken in plan order and every interval has its own seeded stream.

use serde::Serialize;

use super::plan::{Setting, SweepPlan};
use super::record::{Outcome, RunRecord, RunStatus};
use super::stats::{
    BOOTSTRAP_RESAMPLES, Estimate, Interval, Statistic, bootstrap, paired_difference, stream,
    wilson_interval,
};

/// A per-run number summarised over the runs of a setting. The discriminants name each
/// metric's bootstrap stream, so a metric added later leaves the others' intervals as they were.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Metric {
    /// Time for every robot to reach its last goal, s (runs where all did).
    TimeToGoal,
    /// RMS tracking error over robots, m.
    RmsTrackingError,
    /// Coil energy, J.
    Energy,
    /// Fraction of ticks with an inexact allocation.
    SaturatedFraction,
    /// The largest tracking error of any robot, m: a stick-slip throw shows here, not in the
    /// RMS.
    MaxTrackingError,
}

impl Metric {
    /// The five, in table order.
    pub const ALL: [Metric; 5] = [
        Metric::TimeToGoal,
        Metric::RmsTrackingError,
        Metric::MaxTrackingError,
        Metric::Energy,
        Metric::SaturatedFraction,
    ];

    /// Column-name stem, with its unit.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Metric::TimeToGoal => "time_to_goal_s",
            Metric::RmsTrackingError => "rms_tracking_error_m",
            Metric::MaxTrackingError => "max_tracking_error_m",
            Metric::Energy => "energy_j",
            Metric::SaturatedFraction => "saturated_fraction",
        }
    }

    /// A figure's axis for it: what it reads, and the factor from the metric's SI value to the
    /// unit the axis is in (lengths in micrometres, where people read them).
    #[must_use]
    pub fn axis(self) -> (&'static str, f64) {
        match self {
            Metric::TimeToGoal => ("time to goal (s)", 1.0),
            Metric::RmsTrackingError => ("RMS tracking error (um)", 1e6),
            Metric::MaxTrackingError => ("largest tracking error (um)", 1e6),
            Metric::Energy => ("coil energy (J)", 1.0),
            Metric::SaturatedFraction => ("fraction of ticks saturated", 1.0),
        }
    }

    /// The run's value; `None` where it is undefined or not finite.
    #[must_use]
    pub fn of(self, o: &Outcome) -> Option<f64> {
        let v = match self {
            Metric::TimeToGoal => o.time_to_goal_s?,
            Metric::RmsTrackingError => o.rms_tracking_error_m,
            Metric::MaxTrackingError => o.max_tracking_error_m?,
            Metric::Energy => o.energy_j,
            Metric::SaturatedFraction => o.saturated_fraction,
        };
        v.is_finite().then_some(v)
    }

    fn stream_id(self) -> u64 {
        self as u64 + 1
    }
}

/// One metric of one setting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MetricSummary {
    /// Which metric.
    pub metric: Metric,
    /// Runs it is defined in.
    pub n: usize,
    /// Mean, median and 95th percentile with bootstrap intervals (`None` when `n == 0`), in
    /// [`Statistic::ALL`] order.
    pub estimates: [Option<Estimate>; 3],
    /// The values, in seed order (for plots).
    pub values: Vec<f64>,
}

/// Everything about one setting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SettingSummary {
    /// The setting.
    pub setting: Setting,
    /// `path=value ...`.
    pub label: String,
    /// Records present.
    pub runs: usize,
    /// Runs per status.
    pub ok: usize,
    /// Runs that failed.
    pub errors: usize,
    /// Runs over the wall-clock limit.
    pub timeouts: usize,
    /// Successful runs (failed runs count as unsuccessful).
    pub successes: usize,
    /// `successes / runs`.
    pub success_rate: Option<f64>,
    /// Wilson 95 % interval of the success rate.
    pub success_ci: Option<Interval>,
    /// Per metric, in [`Metric::ALL`] order.
    pub metrics: Vec<MetricSummary>,
}

/// A metric's mean paired difference between a setting and the baseline (setting 0) over the
/// seeds both ran.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedComparison {
    /// The baseline setting's index.
    pub baseline: usize,
    /// The compared setting's index.
    pub setting: usize,
    /// `success` or a [`Metric::name`].
    pub metric: String,
    /// Seeds where both have the value.
    pub n_pairs: usize,
    /// Mean of `setting - baseline` with its bootstrap interval.
    pub mean_difference: Option<Estimate>,
}

/// Summarises each setting of `plan` from `records` (in any order; other sweeps' records are
/// ignored).
#[must_use]
pub fn summarise_settings(plan: &SweepPlan, records: &[RunRecord]) -> Vec<SettingSummary> {
    plan.settings
        .iter()
        .map(|setting| {
            let mine = of_setting(records, setting.index);
            let count = |s: RunStatus| mine.iter().filter(|r| r.status == s).count();
            let successes = mine.iter().filter(|r| r.succeeded()).count();
            let runs = mine.len();
            let metrics = Metric::ALL
                .iter()
                .map(|&metric| {
                    let values: Vec<f64> = mine
                        .iter()
                        .filter_map(|r| r.outcome.as_ref().and_then(|o| metric.of(o)))
                        .collect();
                    let estimates = Statistic::ALL.map(|stat| {
                        let mut rng = stream(setting.index as u64, metric.stream_id(), stat as u64);
                        bootstrap(&values, stat, BOOTSTRAP_RESAMPLES, &mut rng)
                    });
                    MetricSummary {
                        metric,
                        n: values.len(),
                        estimates,
                        values,
                    }
                })
                .collect();
            SettingSummary {
                setting: setting.clone(),
                label: setting.label(&plan.paths),
                runs,
                ok: count(RunStatus::Ok),
                errors: count(RunStatus::Error),
                timeouts: count(RunStatus::Timeout),
                successes,
                success_rate: (runs > 0).then(|| successes as f64 / runs as f64),
                success_ci: wilson_interval(successes as u64, runs as u64),
                metrics,
            }
        })
        .collect()
}

/// Paired comparisons of every other setting with setting 0, for success (as 0/1) and each
/// metric, over the seeds both settings have.
#[must_use]
pub fn compare_with_baseline(plan: &SweepPlan, records: &[RunRecord]) -> Vec<PairedComparison> {
    let Some(base) = plan.settings.first() else {
        return Vec::new();
    };
    let baseline = of_setting(records, base.index);
    let mut out = Vec::new();
    for setting in plan.settings.iter().skip(1) {
        let other = of_setting(records, setting.index);
        let pairs: Vec<(&RunRecord, &RunRecord)> = baseline
            .iter()
            .filter_map(|b| other.iter().find(|o| o.seed == b.seed).map(|o| (*b, *o)))
            .collect();
        let success = |r: &RunRecord| f64::from(u8::from(r.succeeded()));
        let mut push = |name: &str, id: u64, before: Vec<f64>, after: Vec<f64>| {
            let mut rng = stream(setting.index as u64, 100 + id, 0);
            out.push(PairedComparison {
                baseline: base.index,
                setting: setting.index,
                metric: name.to_owned(),
                n_pairs: before.len(),
                mean_difference: paired_difference(&before, &after, BOOTSTRAP_RESAMPLES, &mut rng),
            });
        };
        push(
            "success",
            0,
            pairs.iter().map(|(b, _)| success(b)).collect(),
            pairs.iter().map(|(_, o)| success(o)).collect(),
        );
        for metric in Metric::ALL {
            let value = |r: &RunRecord| r.outcome.as_ref().and_then(|o| metric.of(o));
            let (before, after): (Vec<f64>, Vec<f64>) = pairs
                .iter()
                .filter_map(|(b, o)| Some((value(b)?, value(o)?)))
                .unzip();
            push(metric.name(), metric.stream_id(), before, after);
        }
    }
    out
}

/// The records of one setting in seed order.
fn of_setting(records: &[RunRecord], setting: usize) -> Vec<&RunRecord> {
    let mut mine: Vec<&RunRecord> = records.iter().filter(|r| r.setting == setting).collect();
    mine.sort_by_key(|r| r.seed);
    mine
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sweep's intervals replay across versions only if each metric keeps its bootstrap
    /// stream: the metric added in session 26 took a new one, and the four before it kept
    /// theirs, wherever the table shows it.
    #[test]
    fn each_metric_keeps_its_bootstrap_stream() {
        let streams: Vec<(&str, u64)> = Metric::ALL
            .iter()
            .map(|m| (m.name(), m.stream_id()))
            .collect();
        assert_eq!(
            streams,
            [
                ("time_to_goal_s", 1),
                ("rms_tracking_error_m", 2),
                ("max_tracking_error_m", 5),
                ("energy_j", 3),
                ("saturated_fraction", 4),
            ]
        );
    }
}
