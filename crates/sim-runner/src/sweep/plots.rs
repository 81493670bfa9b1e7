//! SVG figures of a sweep: per metric, every run's value as a point per setting (a strip plot)
//! with the median and the 95th percentile marked; and the success rates with their Wilson
//! intervals.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::SweepError;
use super::aggregate::{Metric, SettingSummary};
use super::record::write_atomic;
use crate::numfmt::tick_label;

const POINT: RGBColor = RGBColor(31, 119, 180);
const MEDIAN: RGBColor = RGBColor(214, 39, 40);
const P95: RGBColor = RGBColor(255, 127, 14);

/// Writes `plots/<metric>.svg` for each metric with data and `plots/success_rate.svg`; returns
/// the files written. Each setting's column is labelled with its values of the override
/// `paths` (the x axis names the paths), or `base`.
///
/// # Errors
/// When drawing or writing fails.
pub fn write_plots(
    dir: &Path,
    paths: &[String],
    settings: &[SettingSummary],
) -> Result<Vec<PathBuf>, SweepError> {
    let axis = SettingAxis { paths, settings };
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots).map_err(SweepError::io(&plots))?;
    let mut written = Vec::new();
    let path = plots.join("success_rate.svg");
    let svg = success_plot(&axis).map_err(|reason| SweepError::Output {
        path: path.clone(),
        reason,
    })?;
    write_atomic(&path, svg.as_bytes())?;
    written.push(path);
    for (k, metric) in Metric::ALL.iter().enumerate() {
        if settings.iter().all(|s| s.metrics[k].values.is_empty()) {
            continue;
        }
        let path = plots.join(format!("{}.svg", metric.name()));
        let svg = strip_plot(&axis, k, *metric).map_err(|reason| SweepError::Output {
            path: path.clone(),
            reason,
        })?;
        write_atomic(&path, svg.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

/// The x axis of a sweep's plots: one column per setting.
struct SettingAxis<'a> {
    paths: &'a [String],
    settings: &'a [SettingSummary],
}

impl SettingAxis<'_> {
    /// What the axis reads: the override paths, or `setting` when there are none.
    fn description(&self) -> String {
        if self.paths.is_empty() {
            "setting".to_owned()
        } else {
            self.paths.join(", ")
        }
    }

    /// The label of the tick at `x`: the values of the setting whose column it is, and nothing
    /// between columns (plotters may put a tick there).
    fn label(&self, x: f64) -> String {
        let k = x.round();
        if (x - k).abs() > 1e-6 || k < 0.0 {
            return String::new();
        }
        match self.settings.get(k as usize) {
            Some(s) if s.setting.values.is_empty() => "base".to_owned(),
            Some(s) => s.setting.values.join(", "),
            None => String::new(),
        }
    }
}

fn size(settings: &[SettingSummary]) -> (u32, u32) {
    ((160 + 90 * settings.len()).clamp(480, 1600) as u32, 420)
}

fn x_range(settings: &[SettingSummary]) -> std::ops::Range<f64> {
    -0.5..settings.len() as f64 - 0.5
}

/// A spread of points within a setting's column that depends only on the seed's rank.
fn jitter(i: usize) -> f64 {
    ((i as f64 * 0.618_033_988_749_895).fract() - 0.5) * 0.5
}

fn strip_plot(axis: &SettingAxis<'_>, k: usize, metric: Metric) -> Result<String, String> {
    let settings = axis.settings;
    let (y_axis, unit) = metric.axis();
    let values = settings
        .iter()
        .flat_map(|s| s.metrics[k].values.iter().map(|v| v * unit));
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1e-12) * 0.1
    };
    let y_axis_range = (lo - pad)..(hi + pad);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size(settings)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{}: runs, median (red), p95 (orange)", metric.name()),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range(settings), y_axis_range.clone())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(settings.len() + 1)
            .x_label_formatter(&|x| axis.label(*x))
            .y_label_formatter(&|v| tick_label(*v, &y_axis_range))
            .x_desc(axis.description())
            .y_desc(y_axis)
            .draw()
            .map_err(|e| e.to_string())?;
        for (x, s) in settings.iter().enumerate() {
            let m = &s.metrics[k];
            let x = x as f64;
            chart
                .draw_series(m.values.iter().enumerate().map(|(i, v)| {
                    Circle::new((x + jitter(i), v * unit), 3, POINT.mix(0.6).filled())
                }))
                .map_err(|e| e.to_string())?;
            for (stat, color) in [(1, MEDIAN), (2, P95)] {
                if let Some(e) = m.estimates[stat] {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(x - 0.35, e.value * unit), (x + 0.35, e.value * unit)],
                            color.stroke_width(2),
                        )))
                        .map_err(|e| e.to_string())?;
                }
            }
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

fn success_plot(axis: &SettingAxis<'_>) -> Result<String, String> {
    let settings = axis.settings;
    let rate_axis = -0.02..1.02;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size(settings)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "success rate per setting (Wilson 95 % interval)",
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x_range(settings), rate_axis.clone())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(settings.len() + 1)
            .x_label_formatter(&|x| axis.label(*x))
            .y_label_formatter(&|v| tick_label(*v, &rate_axis))
            .x_desc(axis.description())
            .y_desc("success rate")
            .draw()
            .map_err(|e| e.to_string())?;
        for (x, s) in settings.iter().enumerate() {
            let x = x as f64;
            if let (Some(rate), Some(ci)) = (s.success_rate, s.success_ci) {
                chart
                    .draw_series([
                        PathElement::new(vec![(x, ci.lo), (x, ci.hi)], POINT.stroke_width(2)),
                        PathElement::new(
                            vec![(x - 0.1, ci.lo), (x + 0.1, ci.lo)],
                            POINT.stroke_width(2),
                        ),
                        PathElement::new(
                            vec![(x - 0.1, ci.hi), (x + 0.1, ci.hi)],
                            POINT.stroke_width(2),
                        ),
                    ])
                    .map_err(|e| e.to_string())?;
                chart
                    .draw_series(std::iter::once(Circle::new((x, rate), 4, MEDIAN.filled())))
                    .map_err(|e| e.to_string())?;
            }
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}
