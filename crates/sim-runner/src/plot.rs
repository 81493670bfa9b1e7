//! SVG figures of a run, like the seed's Figs. 7 and 8: workspace, coils, obstacles, start and
//! goal marks, planned waypoints, the paths actually followed, and the coil currents over time.

use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;

use crate::numfmt::tick_label;
use crate::sim::RunOutput;
use crate::thinning::{envelope, thin_path};

/// Width of the workspace figures, pixels.
const FIGURE_WIDTH_PX: u32 = 820;
/// Width of the currents figure, pixels.
const CURRENTS_WIDTH_PX: u32 = 900;
/// Most coils the currents figure draws.
const MAX_DRAWN_COILS: usize = 64;

const ROBOT_COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// The colour of robot `k` in every figure.
pub(crate) fn color(k: usize) -> RGBColor {
    ROBOT_COLORS[k % ROBOT_COLORS.len()]
}

/// Writes `paths.svg` and `currents.svg` into `dir`; returns their paths.
///
/// # Errors
/// When drawing or writing fails.
pub fn write_figures(run: &RunOutput, dir: &Path) -> Result<Vec<String>> {
    let paths = dir.join("paths.svg");
    match &run.push {
        Some(push) => crate::push::draw_push(run, push, &paths)?,
        None => draw_paths(run, &paths)?,
    }
    let currents = dir.join("currents.svg");
    draw_currents(run, &currents)?;
    Ok(vec![
        paths.display().to_string(),
        currents.display().to_string(),
    ])
}

/// The workspace chart of a run: axes in um, the coils as grey rings and the obstacles filled.
pub(crate) type WorkspaceChart<'a> = ChartContext<
    'a,
    SVGBackend<'a>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Draws the workspace frame, coils and obstacles of `run` under `caption` on `root`.
///
/// # Errors
/// When drawing fails.
pub(crate) fn workspace_chart<'a>(
    run: &RunOutput,
    root: &DrawingArea<SVGBackend<'a>, plotters::coord::Shift>,
    caption: &str,
) -> Result<WorkspaceChart<'a>> {
    let ws = run.rig.workspace;
    let (x0, x1, y0, y1) = (
        ws.min.x * 1e6,
        ws.max.x * 1e6,
        ws.min.y * 1e6,
        ws.max.y * 1e6,
    );
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc("x (um)")
        .y_desc("y (um)")
        .x_label_formatter(&|v| tick_label(*v, &(x0..x1)))
        .y_label_formatter(&|v| tick_label(*v, &(y0..y1)))
        .disable_mesh()
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    let grey = RGBColor(190, 190, 190);
    for (c, r) in run.rig.centers_world.iter().zip(&run.rig.radii_m) {
        let (cx, cy, rr) = (c.x * 1e6, c.y * 1e6, r * 1e6);
        if cx >= x0 && cx <= x1 && cy >= y0 && cy <= y1 {
            let ring: Vec<(f64, f64)> = (0..=48)
                .map(|k| {
                    let a = f64::from(k) / 48.0 * std::f64::consts::TAU;
                    (cx + rr * a.cos(), cy + rr * a.sin())
                })
                .collect();
            chart
                .draw_series(LineSeries::new(ring, grey.stroke_width(1)))
                .map_err(|e| anyhow!("{e}"))?;
        }
    }
    for o in &run.obstacles {
        let pts: Vec<(f64, f64)> = o.points.iter().map(|p| (p.x * 1e6, p.y * 1e6)).collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                pts,
                RGBColor(90, 90, 90).filled(),
            )))
            .map_err(|e| anyhow!("{e}"))?;
    }
    Ok(chart)
}

/// An SVG canvas with the workspace's aspect ratio.
pub(crate) fn workspace_root<'a>(
    run: &RunOutput,
    path: &'a Path,
) -> DrawingArea<SVGBackend<'a>, plotters::coord::Shift> {
    let size = run.rig.workspace.size();
    let aspect = size.y / size.x;
    SVGBackend::new(path, (FIGURE_WIDTH_PX, (80.0 + 740.0 * aspect) as u32)).into_drawing_area()
}

fn draw_paths(run: &RunOutput, path: &Path) -> Result<()> {
    let root = workspace_root(run, path);
    let mut chart = workspace_chart(
        run,
        &root,
        &format!(
            "{}: planned waypoints and paths followed",
            run.summary.scenario
        ),
    )?;
    for (k, followed) in followed_paths(run).into_iter().enumerate() {
        let c = color(k);
        let plan: Vec<(f64, f64)> = run.first_plans[k]
            .iter()
            .map(|p| (p.x * 1e6, p.y * 1e6))
            .collect();
        chart
            .draw_series(
                plan.iter()
                    .map(|p| Cross::new(*p, 4, c.mix(0.5).stroke_width(1))),
            )
            .map_err(|e| anyhow!("{e}"))?
            .label(format!("{} planned", run.summary.robots[k].name))
            .legend(move |(x, y)| Cross::new((x, y), 4, c.stroke_width(1)));
        chart
            .draw_series(LineSeries::new(followed, c.stroke_width(2)))
            .map_err(|e| anyhow!("{e}"))?
            .label(format!("{} followed", run.summary.robots[k].name))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
        if let (Some(s), Some(g)) = (plan.first(), plan.last()) {
            chart
                .draw_series([
                    Text::new(
                        format!("S{}", k + 1),
                        *s,
                        ("sans-serif", 14).into_font().color(&BLACK),
                    ),
                    Text::new(
                        format!("G{}", k + 1),
                        *g,
                        ("sans-serif", 14).into_font().color(&BLACK),
                    ),
                ])
                .map_err(|e| anyhow!("{e}"))?;
        }
    }
    finish(chart, &root, SeriesLabelPosition::MiddleRight)
}

/// Every robot's path as followed, um, thinned to half a pixel of the workspace figure
/// ([`thin_path`]; the trace keeps every tick).
pub(crate) fn followed_paths(run: &RunOutput) -> Vec<Vec<(f64, f64)>> {
    let mut paths = vec![Vec::new(); run.summary.robots.len()];
    for r in &run.trace {
        if let Some(p) = paths.get_mut(r.id) {
            p.push((r.x_m * 1e6, r.y_m * 1e6));
        }
    }
    // The figure is 820 pixels wide; its plot area less, so this is under half a pixel.
    let half_pixel_um = 0.5 * run.rig.workspace.size().x * 1e6 / f64::from(FIGURE_WIDTH_PX);
    paths
        .into_iter()
        .map(|p| thin_path(p, half_pixel_um))
        .collect()
}

/// The coils the currents figure draws, in index order, and how many carry current: those
/// whose peak reaches `floor` (A; most of an array is idle), at most [`MAX_DRAWN_COILS`] of
/// them, the highest peaks first (a thousand lines in one plot show nothing; `currents.csv`
/// has them all).
fn drawn_coils(run: &RunOutput, floor: f64) -> (Vec<usize>, usize) {
    let n = run.rig.limits.len();
    let mut peaks = vec![0.0_f64; n];
    for (_, currents) in &run.currents {
        for (p, i) in peaks.iter_mut().zip(currents) {
            *p = p.max(i.abs());
        }
    }
    let mut carrying: Vec<usize> = (0..n).filter(|&l| peaks[l] >= floor).collect();
    let count = carrying.len();
    carrying.sort_by(|a, b| peaks[*b].total_cmp(&peaks[*a]).then(a.cmp(b)));
    carrying.truncate(MAX_DRAWN_COILS);
    carrying.sort_unstable();
    (carrying, count)
}

/// Draws the legend of `chart` at `position` and writes `root` out.
///
/// # Errors
/// When drawing or writing fails.
pub(crate) fn finish(
    mut chart: WorkspaceChart<'_>,
    root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    position: SeriesLabelPosition,
) -> Result<()> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

fn draw_currents(run: &RunOutput, path: &Path) -> Result<()> {
    let root = SVGBackend::new(path, (CURRENTS_WIDTH_PX, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let t_end = run.currents.last().map_or(1.0, |(t, _)| t.max(1e-3));
    let imax = run
        .rig
        .limits
        .iter()
        .map(|l| l.max_current_a)
        .fold(0.0, f64::max)
        .max(1e-6);
    let (drawn, carrying) = drawn_coils(run, 1e-3 * imax);
    let caption = if drawn.len() < carrying {
        format!(
            "coil currents: the {} of {carrying} coils carrying current with the highest peaks",
            drawn.len()
        )
    } else {
        "coil currents".to_owned()
    };
    let (t_axis, i_axis) = (0.0..t_end, -imax * 1.05..imax * 1.05);
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t_axis.clone(), i_axis.clone())
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("I (A)")
        .x_label_formatter(&|v| tick_label(*v, &t_axis))
        .y_label_formatter(&|v| tick_label(*v, &i_axis))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    for l in drawn {
        let c = Palette99::pick(l).to_rgba();
        // Per pixel column its extremes: the figure is the same, and 30000 ticks no longer
        // make a file no viewer opens.
        let line = envelope(
            run.currents.iter().map(|(t, i)| (*t, i[l])),
            (0.0, t_end),
            CURRENTS_WIDTH_PX as usize,
        );
        chart
            .draw_series(LineSeries::new(line, c.stroke_width(1)))
            .map_err(|e| anyhow!("{e}"))?;
    }
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}
