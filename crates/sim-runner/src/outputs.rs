//! Writing a run's files (`trace.csv`, `currents.csv`, `events.csv`, `plans.csv`,
//! `summary.json`, `scenario.ron`, figures) and reading them back to redraw the figures.

use std::path::Path;

use anyhow::{Context, Result, bail};
use magnav_core::Vec2;

use crate::numfmt::shortest;
use crate::scenario::{Scenario, obstacle_polygons};
use crate::sim::{RunOutput, Summary, TraceRow};

/// Writes every output of `run` of `scenario` into `dir` (created if needed) and returns the
/// files written.
///
/// # Errors
/// When a file cannot be written.
pub fn write_all(run: &RunOutput, scenario: &Scenario, dir: &Path) -> Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // The two long files and the rest are independent: a 300 s swarm writes over a gigabyte of
    // CSV, so they are written side by side.
    let ((trace, currents), rest) = rayon::join(
        || rayon::join(|| write_trace(run, dir), || write_currents(run, dir)),
        || write_rest(run, scenario, dir),
    );
    let mut written = rest?;
    written.push(trace?);
    written.push(currents?);
    Ok(written)
}

/// `trace.csv`; returns its path.
fn write_trace(run: &RunOutput, dir: &Path) -> Result<String> {
    let path = dir.join("trace.csv");
    let mut w = csv::Writer::from_path(&path).with_context(|| path.display().to_string())?;
    for row in &run.trace {
        w.serialize(row)?;
    }
    w.flush()?;
    Ok(path.display().to_string())
}

/// `currents.csv`; returns its path.
fn write_currents(run: &RunOutput, dir: &Path) -> Result<String> {
    let path = dir.join("currents.csv");
    let mut w = csv::Writer::from_path(&path).with_context(|| path.display().to_string())?;
    let n = run.rig.limits.len();
    let mut header = vec!["t_s".to_owned()];
    header.extend((0..n).map(|l| format!("coil{l}_a")));
    w.write_record(&header)?;
    for (t, currents) in &run.currents {
        let mut rec = vec![shortest(*t)];
        rec.extend(currents.iter().map(|i| shortest(*i)));
        w.write_record(&rec)?;
    }
    w.flush()?;
    Ok(path.display().to_string())
}

/// Every file but the trace and the currents (`scenario.ron`, `plans.csv`, events, summary,
/// the push files, the figures); returns their paths.
fn write_rest(run: &RunOutput, scenario: &Scenario, dir: &Path) -> Result<Vec<String>> {
    let mut written = Vec::new();
    // The scenario as run (seed included), so that `sim-runner plot DIR` can redraw from files.
    let path = dir.join("scenario.ron");
    let text = ron::ser::to_string_pretty(scenario, ron::ser::PrettyConfig::default())?;
    std::fs::write(&path, text + "\n").with_context(|| path.display().to_string())?;
    written.push(path.display().to_string());

    let path = dir.join("plans.csv");
    let mut w = csv::Writer::from_path(&path).with_context(|| path.display().to_string())?;
    w.write_record(["robot", "x_m", "y_m"])?;
    for (k, plan) in run.first_plans.iter().enumerate() {
        for p in plan {
            w.write_record([k.to_string(), shortest(p.x), shortest(p.y)])?;
        }
    }
    w.flush()?;
    written.push(path.display().to_string());

    let path = dir.join("events.csv");
    let mut w = csv::Writer::from_path(&path).with_context(|| path.display().to_string())?;
    w.write_record(["t_s", "kind", "robot", "detail"])?;
    for e in &run.events {
        w.write_record([
            shortest(e.t_s),
            e.kind.clone(),
            e.robot.to_string(),
            e.detail.clone(),
        ])?;
    }
    w.flush()?;
    written.push(path.display().to_string());

    let path = dir.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&run.summary)? + "\n")
        .with_context(|| path.display().to_string())?;
    written.push(path.display().to_string());

    if let Some(push) = &run.push {
        written.extend(crate::push::write_push_files(push, dir)?);
    }
    written.extend(crate::plot::write_figures(run, dir)?);
    Ok(written)
}

/// Reads a run's files back from `dir` (as [`write_all`] wrote them) and redraws its figures
/// there; returns the figure files.
///
/// # Errors
/// A missing or malformed file, named with its path.
pub fn redraw(dir: &Path) -> Result<Vec<String>> {
    let scenario_path = dir.join("scenario.ron");
    let (scenario, _) = Scenario::load(&scenario_path)?;
    let rig = crate::build::coil_rig(&scenario.coil_system).map_err(anyhow::Error::msg)?;

    let path = dir.join("summary.json");
    let summary: Summary = serde_json::from_str(
        &std::fs::read_to_string(&path).with_context(|| path.display().to_string())?,
    )
    .with_context(|| path.display().to_string())?;

    let path = dir.join("trace.csv");
    let mut r = csv::Reader::from_path(&path).with_context(|| path.display().to_string())?;
    let trace = r
        .deserialize::<TraceRow>()
        .collect::<Result<Vec<_>, _>>()
        .with_context(|| path.display().to_string())?;

    let path = dir.join("currents.csv");
    let mut r = csv::Reader::from_path(&path).with_context(|| path.display().to_string())?;
    let mut currents = Vec::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.with_context(|| path.display().to_string())?;
        let values: Vec<f64> = rec
            .iter()
            .map(str::parse)
            .collect::<Result<_, _>>()
            .with_context(|| format!("{}: row {}", path.display(), line + 1))?;
        if values.len() != rig.limits.len() + 1 {
            bail!(
                "{}: row {} has {} columns, expected {}",
                path.display(),
                line + 1,
                values.len(),
                rig.limits.len() + 1
            );
        }
        currents.push((values[0], values[1..].to_vec()));
    }

    let path = dir.join("plans.csv");
    let mut r = csv::Reader::from_path(&path).with_context(|| path.display().to_string())?;
    let mut first_plans = vec![Vec::new(); summary.robots.len()];
    for rec in r.deserialize::<(usize, f64, f64)>() {
        let (k, x, y) = rec.with_context(|| path.display().to_string())?;
        if let Some(plan) = first_plans.get_mut(k) {
            plan.push(Vec2::new(x, y));
        }
    }

    let run = RunOutput {
        obstacles: obstacle_polygons(&scenario),
        summary,
        trace,
        currents,
        events: Vec::new(),
        first_plans,
        rig,
        push: crate::push::read_push_files(dir)?,
    };
    crate::plot::write_figures(&run, dir)
}
