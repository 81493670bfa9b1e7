//! Writing a run's files: `trace.csv`, `currents.csv`, `events.csv`, `summary.json`, figures.

use std::path::Path;

use anyhow::{Context, Result};

use crate::numfmt::shortest;
use crate::sim::RunOutput;

/// Writes every output of `run` into `dir` (created if needed) and returns the files written.
///
/// # Errors
/// When a file cannot be written.
pub fn write_all(run: &RunOutput, dir: &Path) -> Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut written = Vec::new();

    let path = dir.join("trace.csv");
    let mut w = csv::Writer::from_path(&path).with_context(|| path.display().to_string())?;
    for row in &run.trace {
        w.serialize(row)?;
    }
    w.flush()?;
    written.push(path.display().to_string());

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

    written.extend(crate::plot::write_figures(run, dir)?);
    Ok(written)
}
