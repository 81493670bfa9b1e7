//! `object.csv` (the object's pose per tick) and `push_plan.csv` (its outline, route and the
//! slots of each pushed segment), written with a run and read back to redraw its figure.

use std::path::Path;

use anyhow::{Context, Result};
use magnav_core::Vec2;

use super::trace::{ObjectRow, PushTrace};
use crate::numfmt::shortest;

/// Writes `object.csv` and `push_plan.csv` into `dir`; returns their paths.
///
/// # Errors
/// When a file cannot be written.
pub fn write_push_files(push: &PushTrace, dir: &Path) -> Result<Vec<String>> {
    let path = dir.join("object.csv");
    let mut w = csv::Writer::from_path(&path).with_context(|| path.display().to_string())?;
    for row in &push.rows {
        w.serialize(row)?;
    }
    w.flush()?;
    let mut written = vec![path.display().to_string()];

    let path = dir.join("push_plan.csv");
    let mut w = csv::Writer::from_path(&path).with_context(|| path.display().to_string())?;
    w.write_record(["kind", "segment", "robot", "x_m", "y_m"])?;
    let mut put = |kind: &str, segment: i64, robot: i64, p: Vec2| {
        w.write_record([
            kind.to_owned(),
            segment.to_string(),
            robot.to_string(),
            shortest(p.x),
            shortest(p.y),
        ])
    };
    for p in &push.outline {
        put("outline", -1, -1, *p)?;
    }
    for (k, p) in push.route.iter().enumerate() {
        put("route", k as i64, -1, *p)?;
    }
    for (segment, slots) in &push.slots {
        for (r, p) in slots.iter().enumerate() {
            put("slot", *segment as i64, r as i64, *p)?;
        }
    }
    w.flush()?;
    written.push(path.display().to_string());
    Ok(written)
}

/// Reads `object.csv` and `push_plan.csv` from `dir` when the run was a push (`None` when
/// `object.csv` is absent).
///
/// # Errors
/// A malformed file, named with its path.
pub fn read_push_files(dir: &Path) -> Result<Option<PushTrace>> {
    let path = dir.join("object.csv");
    if !path.exists() {
        return Ok(None);
    }
    let mut r = csv::Reader::from_path(&path).with_context(|| path.display().to_string())?;
    let rows = r
        .deserialize::<ObjectRow>()
        .collect::<Result<Vec<_>, _>>()
        .with_context(|| path.display().to_string())?;
    let mut push = PushTrace {
        rows,
        ..PushTrace::default()
    };
    let path = dir.join("push_plan.csv");
    let mut r = csv::Reader::from_path(&path).with_context(|| path.display().to_string())?;
    for rec in r.deserialize::<(String, i64, i64, f64, f64)>() {
        let (kind, segment, _, x, y) = rec.with_context(|| path.display().to_string())?;
        let p = Vec2::new(x, y);
        match kind.as_str() {
            "outline" => push.outline.push(p),
            "route" => push.route.push(p),
            "slot" => {
                let segment = usize::try_from(segment).unwrap_or(0);
                match push.slots.last_mut() {
                    Some((s, slots)) if *s == segment => slots.push(p),
                    _ => push.slots.push((segment, vec![p])),
                }
            }
            other => anyhow::bail!("{}: unknown row kind `{other}`", path.display()),
        }
    }
    Ok(Some(push))
}
