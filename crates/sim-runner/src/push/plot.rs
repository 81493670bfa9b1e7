//! The formation-push figure (like the seed's Fig. 9): the object's outline at intervals along
//! its planned route, the robots' paths, the slots of each pushed segment, obstacles and coils.

use std::path::Path;

use anyhow::{Result, anyhow};
use magnav_core::{Pose2, Vec2};
use plotters::prelude::*;

use super::trace::PushTrace;
use crate::plot::{color, finish, workspace_chart, workspace_root};
use crate::sim::RunOutput;

/// Seconds between two drawn outlines of the object.
const OUTLINE_EVERY_S: f64 = 2.0;

fn outline_at(outline: &[Vec2], pose: Pose2) -> Vec<(f64, f64)> {
    let mut pts: Vec<(f64, f64)> = outline
        .iter()
        .map(|v| {
            let w = pose.world_from_body(*v);
            (w.x * 1e6, w.y * 1e6)
        })
        .collect();
    if let Some(first) = pts.first().copied() {
        pts.push(first);
    }
    pts
}

/// Draws the push figure of `run` into `path`.
///
/// # Errors
/// When drawing or writing fails.
pub fn draw_push(run: &RunOutput, push: &PushTrace, path: &Path) -> Result<()> {
    let root = workspace_root(run, path);
    let mut chart = workspace_chart(
        run,
        &root,
        &format!(
            "{}: object every {OUTLINE_EVERY_S} s, robot paths, slots",
            run.summary.scenario
        ),
    )?;
    let object = RGBColor(120, 70, 20);
    let mut next = 0.0;
    let last = push.rows.len().saturating_sub(1);
    for (k, row) in push.rows.iter().enumerate() {
        if row.t_s + 1e-9 < next && k != last {
            continue;
        }
        next = row.t_s + OUTLINE_EVERY_S;
        let pose = Pose2::new(Vec2::new(row.x_m, row.y_m), row.heading_rad);
        let width = if k == 0 || k == last { 2 } else { 1 };
        chart
            .draw_series(LineSeries::new(
                outline_at(&push.outline, pose),
                object
                    .mix(if width == 2 { 1.0 } else { 0.5 })
                    .stroke_width(width),
            ))
            .map_err(|e| anyhow!("{e}"))?;
    }
    let route: Vec<(f64, f64)> = push.route.iter().map(|p| (p.x * 1e6, p.y * 1e6)).collect();
    chart
        .draw_series(LineSeries::new(route, BLACK.stroke_width(1)))
        .map_err(|e| anyhow!("{e}"))?
        .label("object route (planned)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(1)));
    let followed = crate::plot::followed_paths(run);
    for ((k, r), followed) in run.summary.robots.iter().enumerate().zip(followed) {
        let c = color(k);
        chart
            .draw_series(LineSeries::new(followed, c.stroke_width(1)))
            .map_err(|e| anyhow!("{e}"))?
            .label(format!("{} path", r.name))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
        let slots: Vec<(f64, f64)> = push
            .slots
            .iter()
            .filter_map(|(_, s)| s.get(k))
            .map(|p| (p.x * 1e6, p.y * 1e6))
            .collect();
        chart
            .draw_series(
                slots
                    .into_iter()
                    .map(|p| Cross::new(p, 5, c.stroke_width(2))),
            )
            .map_err(|e| anyhow!("{e}"))?;
    }
    // The lower left stays empty: the formation starts at the left and ends upper right.
    finish(chart, &root, SeriesLabelPosition::LowerLeft)
}
