//! `runs.csv`, `summary.csv`, `paired.csv` and the table printed at the end of a sweep.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;

use super::SweepError;
use super::aggregate::{Metric, PairedComparison, SettingSummary};
use super::plan::SweepPlan;
use super::record::{RunRecord, write_atomic};
use super::stats::{Estimate, Statistic};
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
