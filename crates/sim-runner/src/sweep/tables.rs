//! `runs.csv`, `summary.csv`, `paired.csv` and the table printed at the end of a sweep.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;

use super::SweepError;
use super::aggregate::{Metric, PairedComparison, SettingSummary};
use super::plan::SweepPlan;
use super::record::{RunRecord, write_atomic};
use super::stats::{Estimate, Statistic, quantile_sorted};
use crate::numfmt::shortest;

fn num(v: Option<f64>) -> String {
    v.map(shortest).unwrap_or_default()
}

fn estimate_cells(e: Option<&Estimate>) -> [String; 3] {
    [
        num(e.map(|e| e.value)),
        num(e.map(|e| e.ci.lo)),
        num(e.map(|e| e.ci.hi)),
    ]
}

fn write_csv(path: &Path, rows: Vec<Vec<String>>) -> Result<(), SweepError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for row in rows {
        w.write_record(&row).map_err(|e| SweepError::Output {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
    }
    let bytes = w.into_inner().map_err(|e| SweepError::Output {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    write_atomic(path, &bytes)
}

/// `runs.csv`: one row per record in plan order; the summary columns are the union over runs,
/// in order of first appearance.
///
/// # Errors
/// When the file cannot be written.
pub fn write_runs_csv(
    path: &Path,
    plan: &SweepPlan,
    records: &[RunRecord],
) -> Result<(), SweepError> {
    // The summary repeats the seed, which already has its column.
    let mut metric_columns: Vec<&str> = Vec::new();
    for r in records {
        for k in r.metrics.keys() {
            if k != "seed" && !metric_columns.contains(&k.as_str()) {
                metric_columns.push(k);
            }
        }
    }
    let mut header = vec!["id".to_owned(), "setting".to_owned()];
    header.extend(plan.paths.iter().cloned());
    header.extend(["seed", "status", "reason"].map(str::to_owned));
    header.extend(metric_columns.iter().map(|c| (*c).to_owned()));
    let mut rows = vec![header];
    for r in records {
        let mut row = vec![r.id.clone(), r.setting.to_string()];
        row.extend(r.values.iter().cloned());
        row.extend([
            r.seed.to_string(),
            r.status.as_str().to_owned(),
            r.reason.clone(),
        ]);
        row.extend(metric_columns.iter().map(|c| match r.metrics.get(*c) {
            None | Some(Value::Null) => String::new(),
            Some(Value::Number(n)) => n.as_f64().map(shortest).unwrap_or_else(|| n.to_string()),
            Some(Value::String(s)) => s.clone(),
            Some(other) => other.to_string(),
        }));
        rows.push(row);
    }
    write_csv(path, rows)
}

/// `summary.csv`: one row per setting.
///
/// # Errors
/// When the file cannot be written.
pub fn write_summary_csv(
    path: &Path,
    plan: &SweepPlan,
    settings: &[SettingSummary],
) -> Result<(), SweepError> {
    let mut header = vec!["setting".to_owned()];
    header.extend(plan.paths.iter().cloned());
    header.extend(
        [
            "runs",
            "ok",
            "errors",
            "timeouts",
            "successes",
            "success_rate",
            "success_lo",
            "success_hi",
        ]
        .map(str::to_owned),
    );
    for m in Metric::ALL {
        header.push(format!("{}_n", m.name()));
        for s in Statistic::ALL {
            for part in ["", "_lo", "_hi"] {
                header.push(format!("{}_{}{part}", m.name(), s.name()));
            }
        }
    }
    let mut rows = vec![header];
    for s in settings {
        let mut row = vec![s.setting.index.to_string()];
        row.extend(s.setting.values.iter().cloned());
        row.extend([s.runs, s.ok, s.errors, s.timeouts, s.successes].map(|c| c.to_string()));
        row.extend([
            num(s.success_rate),
            num(s.success_ci.map(|c| c.lo)),
            num(s.success_ci.map(|c| c.hi)),
        ]);
        for m in &s.metrics {
            row.push(m.n.to_string());
            for e in &m.estimates {
                row.extend(estimate_cells(e.as_ref()));
            }
        }
        rows.push(row);
    }
    write_csv(path, rows)
}

/// `paired.csv`: one row per (setting, metric) compared with the baseline.
///
/// # Errors
/// When the file cannot be written.
pub fn write_paired_csv(path: &Path, paired: &[PairedComparison]) -> Result<(), SweepError> {
    let mut rows = vec![
        [
            "baseline",
            "setting",
            "metric",
            "n_pairs",
            "mean_difference",
            "lo",
            "hi",
        ]
        .map(str::to_owned)
        .to_vec(),
    ];
    for p in paired {
        let mut row = vec![
            p.baseline.to_string(),
            p.setting.to_string(),
            p.metric.clone(),
            p.n_pairs.to_string(),
        ];
        row.extend(estimate_cells(p.mean_difference.as_ref()));
        rows.push(row);
    }
    write_csv(path, rows)
}

/// Four significant digits, or `-`.
fn sig(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 {
        "0".to_owned()
    } else if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

fn cell(e: Option<&Estimate>) -> String {
    e.map_or_else(
        || "-".to_owned(),
        |e| format!("{} [{}, {}]", sig(e.value), sig(e.ci.lo), sig(e.ci.hi)),
    )
}

/// The per-setting table printed at the end of a sweep or merge.
#[must_use]
pub fn table(settings: &[SettingSummary], paired: &[PairedComparison]) -> String {
    let mut out = String::new();
    for s in settings {
        let _ = writeln!(
            out,
            "setting {}: {}  ({} runs: {} ok, {} error, {} timeout)",
            s.setting.index, s.label, s.runs, s.ok, s.errors, s.timeouts
        );
        let rate = match (s.success_rate, s.success_ci) {
            (Some(r), Some(ci)) => format!(
                "{}/{} = {:.3}  Wilson 95% [{:.3}, {:.3}]",
                s.successes, s.runs, r, ci.lo, ci.hi
            ),
            _ => "-".to_owned(),
        };
        let _ = writeln!(out, "  {:<22} {rate}", "success");
        let _ = writeln!(
            out,
            "  {:<22} {:>4}  {:<32} {:<32} {:<32}",
            "metric (95% bootstrap)", "n", "mean", "median", "p95"
        );
        for m in &s.metrics {
            let _ = writeln!(
                out,
                "  {:<22} {:>4}  {:<32} {:<32} {:<32}",
                m.metric.name(),
                m.n,
                cell(m.estimates[0].as_ref()),
                cell(m.estimates[1].as_ref()),
                cell(m.estimates[2].as_ref()),
            );
        }
    }
    if !paired.is_empty() {
        let _ = writeln!(out, "paired differences (setting - baseline, same seeds):");
        for p in paired {
            let _ = writeln!(
                out,
                "  setting {} vs {}  {:<22} n {:>4}  {}",
                p.setting,
                p.baseline,
                p.metric,
                p.n_pairs,
                cell(p.mean_difference.as_ref())
            );
        }
    }
    out
}

/// Per setting, how fast its `ok` runs went on this machine, from their records: each
/// figure's median over the runs (the real-time factor, whole and the loop alone, tick p50 and
/// p99, tick p99 up to the last arrival, control-side p99), and the slowest run's tick p99. Printed only: it depends
/// on the machine, its load and how many runs shared it (`--jobs`), and `summary.csv` must not
/// (`runs.csv` has every run's).
#[must_use]
pub fn speed_table(settings: &[SettingSummary], records: &[RunRecord]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "speed on this machine (medians over the runs; they shared it --jobs at a time):"
    );
    for s in settings {
        let runs: Vec<&RunRecord> = records
            .iter()
            .filter(|r| r.setting == s.setting.index && r.outcome.is_some())
            .collect();
        // The sorted values of a summary field over the runs that have it.
        let field = |f: &dyn Fn(&RunRecord) -> Option<f64>| {
            let mut v: Vec<f64> = runs.iter().filter_map(|r| f(r)).collect();
            v.sort_by(f64::total_cmp);
            v
        };
        let get = |r: &RunRecord, key: &str| r.metrics.get(key).and_then(Value::as_f64);
        let median = |v: &[f64]| quantile_sorted(v, 0.5);
        let whole = field(&|r| Some(get(r, "sim_time_s")? / get(r, "wall_time_s")?));
        let looped =
            field(&|r| Some(get(r, "sim_time_s")? / (get(r, "wall_time_s")? - get(r, "setup_s")?)));
        let tick_p50 = field(&|r| get(r, "tick_us_p50"));
        let tick_p99 = field(&|r| get(r, "tick_us_p99"));
        let en_route = field(&|r| get(r, "tick_us_p99_en_route"));
        let control = field(&|r| get(r, "control_us_p99"));
        let (Some(w), Some(p50), Some(p99)) =
            (median(&whole), median(&tick_p50), median(&tick_p99))
        else {
            let _ = writeln!(out, "  setting {}: no timed runs", s.setting.index);
            continue;
        };
        let us = |v: Option<f64>| v.map_or_else(|| "-".to_owned(), |v| format!("{v:.0} us"));
        let _ = writeln!(
            out,
            "  setting {}: {w:.1}x real time (the loop alone {}), tick p50 {p50:.0} us, p99 {p99:.0} \
             us (slowest run {}), up to the last arrival {}; control side p99 {}",
            s.setting.index,
            median(&looped).map_or_else(|| "-".to_owned(), |v| format!("{v:.1}x")),
            us(tick_p99.last().copied()),
            us(median(&en_route)),
            us(median(&control)),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::plan::Setting;
    use crate::sweep::record::{Outcome, RunStatus};

    fn record(setting: usize, seed: u64, wall_s: f64, tick_p99_us: f64) -> RunRecord {
        let metrics = serde_json::json!({
            "sim_time_s": 20.0, "wall_time_s": wall_s, "setup_s": 0.1, "tick_us_p50": 60.0,
            "tick_us_p99": tick_p99_us, "tick_us_p99_en_route": tick_p99_us + 10.0,
            "control_us_p99": 90.0,
        });
        RunRecord {
            id: format!("s{setting}-seed{seed}"),
            setting,
            seed,
            values: Vec::new(),
            fingerprint: String::new(),
            status: RunStatus::Ok,
            reason: String::new(),
            outcome: Some(Outcome {
                success: true,
                time_to_goal_s: Some(14.0),
                rms_tracking_error_m: 4e-5,
                max_tracking_error_m: Some(2.5e-4),
                energy_j: 19.0,
                saturated_fraction: 0.0,
            }),
            metrics: serde_json::from_value(metrics).unwrap_or_default(),
        }
    }

    fn setting(index: usize) -> SettingSummary {
        SettingSummary {
            setting: Setting {
                index,
                values: Vec::new(),
            },
            label: "base".into(),
            runs: 2,
            ok: 2,
            errors: 0,
            timeouts: 0,
            successes: 2,
            success_rate: Some(1.0),
            success_ci: None,
            metrics: Vec::new(),
        }
    }

    /// The medians of the setting's own runs, and its slowest run's p99: setting 0's runs took
    /// 0.2 and 0.4 s (100x and 50x, the loops 200x and 67x), setting 1's are not mixed in.
    #[test]
    fn the_speed_table_gives_each_settings_median_and_slowest_run() {
        let records = [
            record(0, 0, 0.2, 300.0),
            record(0, 1, 0.4, 500.0),
            record(1, 0, 2.0, 9000.0),
        ];
        let table = speed_table(&[setting(0), setting(1), setting(2)], &records);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(
            lines[1],
            "  setting 0: 75.0x real time (the loop alone 133.3x), tick p50 60 us, p99 400 us \
             (slowest run 500 us), up to the last arrival 410 us; control side p99 90 us"
        );
        assert!(
            lines[2].starts_with("  setting 1: 10.0x real time"),
            "{}",
            lines[2]
        );
        assert_eq!(lines[3], "  setting 2: no timed runs");
    }
}
