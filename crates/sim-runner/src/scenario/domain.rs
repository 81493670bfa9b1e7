//! Each field's allowed values: what a scenario must satisfy field by field before its geometry
//! means anything.
//!
//! Every bound here is one the run needs: a value outside it made the run fail after
//! `validate` had passed it, hang (an infinite obstacle, 10^12 ticks), panic (an infinite MAPF
//! budget) or write outside `out/` (a name with a path in it). The bounds the builders
//! enforce themselves ([`crate::build::coil_system_problem`], [`PidConfig::validate`],
//! [`planner_dstar::MAX_CELLS`]) are asked of them, so that the two cannot disagree.

use controller::PidConfig;
use magnav_core::ControlError;

use super::spec::{ControllerSpec, Coordination, Scenario};
use super::validate::Checker;
use crate::geometry::Rect;

/// Most control ticks a run may take (`duration_s x control_hz`): 27.8 h at 100 Hz, a
/// thousand times the longest shipped run; its trace would hold 10^7 rows per robot.
pub const MAX_TICKS: f64 = 1e7;

/// Largest solver budget of a `Mapf` plan, s.
pub const MAX_MAPF_TIME_LIMIT_S: f64 = 3600.0;

/// Checks every field against its domain. Returns the workspace when the coils can be built
/// (the geometric checks after it need it), else `None`.
pub(super) fn check_fields(c: &mut Checker<'_>, s: &Scenario) -> Option<Rect> {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let non_negative = |v: f64| v.is_finite() && v >= 0.0;
    if !is_plain_name(&s.name) {
        c.error(
            "name",
            0,
            format!(
                "name must be a plain file name, since runs go to out/<name>/ (not empty, `.` or \
                 `..`, without `/`, `\\` or `:`), got `{}`",
                s.name
            ),
        );
    }
    let workspace = match crate::build::coil_system_problem(&s.coil_system) {
        Some((key, message)) => {
            c.error(key, 0, message);
            None
        }
        None => Some(crate::build::workspace_rect(&s.coil_system)),
    };
    if !positive(s.duration_s) {
        c.error(
            "duration_s",
            0,
            format!(
                "duration_s must be a positive number of seconds, got {:?}",
                s.duration_s
            ),
        );
    }
    let r = &s.rates;
    if !positive(r.control_hz) {
        c.error(
            "control_hz",
            0,
            format!("control_hz must be positive, got {:?}", r.control_hz),
        );
    } else if positive(s.duration_s) && (s.duration_s * r.control_hz).round() < 1.0 {
        c.error(
            "duration_s",
            0,
            format!(
                "duration_s must be at least one control period (1 / control_hz = {:?} s), got {:?}",
                1.0 / r.control_hz,
                s.duration_s
            ),
        );
    } else if positive(s.duration_s) && s.duration_s * r.control_hz > MAX_TICKS {
        c.error(
            "duration_s",
            0,
            format!(
                "duration_s x control_hz is {:.3e} ticks, at most {MAX_TICKS:.0e} are allowed \
                 ({:.0} s at {} Hz)",
                s.duration_s * r.control_hz,
                MAX_TICKS / r.control_hz,
                r.control_hz
            ),
        );
    }
    if !positive(r.planner_hz) || r.planner_hz > r.control_hz {
        c.error(
            "planner_hz",
            0,
            format!(
                "planner_hz must be positive and at most control_hz ({:?}), got {:?}",
                r.control_hz, r.planner_hz
            ),
        );
    }
    if r.substeps == 0 || r.substeps > 10_000 {
        c.error(
            "substeps",
            0,
            format!("substeps must be in 1..=10000, got {}", r.substeps),
        );
    }
    if !non_negative(s.tracker.noise_um) {
        c.error(
            "noise_um",
            0,
            format!("noise_um must be >= 0, got {:?}", s.tracker.noise_um),
        );
    }
    check_planner(c, s, workspace);
    for (key, v) in [
        ("speed_um_s", s.reference.speed_um_s),
        ("lead_um", s.reference.lead_um),
    ] {
        if !positive(v) {
            c.error(
                key,
                0,
                format!(
                    "{key} must be a positive number (the reference would not move), got {v:?}"
                ),
            );
        }
    }
    check_gains(c, s);
    if s.robots.is_empty() {
        c.error("robots", 0, "at least one robot is needed".to_owned());
    }
    for (k, robot) in s.robots.iter().enumerate() {
        if !robot.heading_deg.is_finite() {
            c.error_near(
                "heading_deg",
                ("start_um", k),
                format!(
                    "robot `{}`: heading_deg must be a finite number of degrees, got {:?}",
                    robot.name, robot.heading_deg
                ),
            );
        }
    }
    for (k, m) in s.moving_obstacles.iter().enumerate() {
        let increasing = m.path.windows(2).all(|w| w[1].0 > w[0].0);
        let finite = m
            .path
            .iter()
            .all(|(t, x, y)| t.is_finite() && x.is_finite() && y.is_finite());
        if m.path.is_empty() || !increasing || !finite {
            c.error("path", k, "moving obstacle path needs at least one (t_s, x_um, y_um), all finite, with strictly increasing times".to_owned());
        }
        let fits = workspace.is_none_or(|ws| {
            let size = ws.max - ws.min;
            m.size_um.0 * 1e-6 <= size.x && m.size_um.1 * 1e-6 <= size.y
        });
        if !(positive(m.size_um.0) && positive(m.size_um.1) && fits) {
            c.error(
                "size_um",
                k,
                format!(
                    "moving obstacle size must be positive and fit in the workspace{}, got {:?}",
                    workspace.map_or(String::new(), |ws| format!(" {}", ws.describe_um())),
                    m.size_um
                ),
            );
        }
    }
    workspace
}

/// A name that `out/<name>/` keeps inside `out/`.
fn is_plain_name(name: &str) -> bool {
    !matches!(name, "" | "." | "..") && !name.contains(['/', '\\', ':', '\0'])
}

/// The planner's cells, inflation and separations, and the coordination's budget.
fn check_planner(c: &mut Checker<'_>, s: &Scenario, workspace: Option<Rect>) {
    let p = &s.planner;
    if !(p.cell_um.is_finite() && p.cell_um > 0.0) {
        c.error(
            "cell_um",
            0,
            format!("cell_um must be positive, got {:?}", p.cell_um),
        );
    } else if let Some(ws) = workspace {
        let (_, w, h) = crate::build::planner_grid_layout(s, ws);
        if w < 2.0 || h < 2.0 {
            c.error(
                "cell_um",
                0,
                format!(
                    "cell_um {:?} makes a {w} x {h} cell grid on the workspace {}: the planner \
                     needs at least 2 x 2 cells",
                    p.cell_um,
                    ws.describe_um()
                ),
            );
        } else if w * h > planner_dstar::MAX_CELLS as f64 {
            c.error(
                "cell_um",
                0,
                format!(
                    "cell_um {:?} makes a {w:e} x {h:e} cell grid on the workspace {}: at most {} \
                     cells are allowed",
                    p.cell_um,
                    ws.describe_um(),
                    planner_dstar::MAX_CELLS
                ),
            );
        }
    }
    for (key, v) in [
        ("inflation_um", p.inflation_um),
        ("separation_um", p.separation_um),
    ] {
        if let Some(v) = v
            && !(v.is_finite() && v >= 0.0)
        {
            c.error(key, 0, format!("{key} must be >= 0, got {v:?}"));
        }
    }
    if let Coordination::Mapf(spec) = s.coordination {
        if let Some(t) = spec.time_limit_s
            && !(t > 0.0 && t <= MAX_MAPF_TIME_LIMIT_S)
        {
            c.error(
                "time_limit_s",
                0,
                format!("time_limit_s must be in (0, {MAX_MAPF_TIME_LIMIT_S}] s, got {t:?}"),
            );
        }
        if spec.separation_cells == Some(0) {
            c.error(
                "separation_cells",
                0,
                "separation_cells must be at least 1 (robots in distinct cells), got 0".to_owned(),
            );
        }
    }
}

/// The gains of `Pi` and `Pid`, by the controller's own rule.
fn check_gains(c: &mut Checker<'_>, s: &Scenario) {
    let (kp, ki, kd) = match s.controller {
        ControllerSpec::Auto => return,
        ControllerSpec::Pi {
            kp_n_per_m,
            ki_n_per_m_s,
        } => (kp_n_per_m, ki_n_per_m_s, 0.0),
        ControllerSpec::Pid {
            kp_n_per_m,
            ki_n_per_m_s,
            kd_n_s_per_m,
        } => (kp_n_per_m, ki_n_per_m_s, kd_n_s_per_m),
    };
    // The period only has to pass: a bad control rate is reported above.
    let mut config = PidConfig::seed_pi(kp, ki, 0.01);
    config.gains.kd_n_s_per_m = kd;
    if let Err(ControlError::InvalidParameter { name, value, why }) = config.validate() {
        let key = name.trim_start_matches("gains.");
        c.error(key, 0, format!("{key} {why}, got {value:?}"));
    } else if kp == 0.0 && ki == 0.0 && kd == 0.0 {
        c.warning(
            "controller",
            0,
            "every gain is zero: the controller asks no force and the robots stay where they are"
                .to_owned(),
        );
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::super::validate::{Diagnostic, Severity, validate};
    use super::*;

    const FIG7: &str = include_str!("../../../../scenarios/fig7_single_robot_4coil.ron");
    const FIG8: &str = include_str!("../../../../scenarios/fig8_three_robots_64coil.ron");

    /// The findings for `base` with `from` replaced by `to`.
    fn findings(base: &str, from: &str, to: &str) -> (String, Vec<Diagnostic>) {
        assert!(base.contains(from), "{from}");
        let text = base.replacen(from, to, 1);
        let s = Scenario::parse(&text, "t.ron").unwrap();
        let out = validate(&s, &text, "t.ron");
        (text, out)
    }

    /// Line (from 1) of the first `key:` (or of `key` itself, when it holds a colon) in `text`.
    fn line_of(text: &str, key: &str) -> usize {
        let needle = if key.contains(':') {
            key.to_owned()
        } else {
            format!("{key}:")
        };
        let at = text.find(&needle).unwrap();
        text[..at].matches('\n').count() + 1
    }

    /// Each value below made `validate` pass a scenario that `run` then refused (a build error),
    /// hung on (an infinite obstacle, 2e12 ticks), panicked on (an infinite MAPF budget),
    /// aborted on (a 100 000 x 8 array: 2.9 TB asked for) or ran in a way nobody wants (zero
    /// ticks, a reference that never moves, output outside `out/`). Each is now an error on
    /// the line of the field, and the message names the field.
    #[test]
    fn each_field_out_of_its_domain_is_an_error_at_the_field() {
        let rect = "    obstacles: [";
        let cases: &[(&str, &str, &str, &str, &str)] = &[
            (
                FIG7,
                "name: \"fig7_single_robot_4coil\"",
                "name: \"/tmp/x\"",
                "name",
                "plain file name",
            ),
            (
                FIG7,
                "name: \"fig7_single_robot_4coil\"",
                "name: \"../up\"",
                "name",
                "plain file name",
            ),
            (
                FIG7,
                "name: \"fig7_single_robot_4coil\"",
                "name: \"\"",
                "name",
                "plain file name",
            ),
            (FIG8, "rows: 8", "rows: 0", "rows", "rows in 1..=128"),
            (FIG8, "rows: 8", "rows: 100000", "rows", "rows in 1..=128"),
            (
                FIG8,
                "pitch_um: Some(500.0)",
                "pitch_um: Some(0.0)",
                "pitch_um",
                "pitch_um must exceed",
            ),
            (
                FIG8,
                "max_current_a: Some(1.0)",
                "max_current_a: Some(inf)",
                "max_current_a",
                "max_current_a must be",
            ),
            (
                FIG7,
                "max_current_a: Some(5.0)",
                "max_current_a: Some(NaN)",
                "max_current_a",
                "max_current_a must be",
            ),
            (
                FIG7,
                "duration_s: 200.0",
                "duration_s: 1e-300",
                "duration_s",
                "one control period",
            ),
            (
                FIG7,
                "duration_s: 200.0",
                "duration_s: 1e9",
                "duration_s",
                "ticks",
            ),
            (
                FIG7,
                "control_hz: 100.0",
                "control_hz: 1e12",
                "duration_s",
                "ticks",
            ),
            (
                FIG7,
                "speed_um_s: 100.0",
                "speed_um_s: NaN",
                "speed_um_s",
                "speed_um_s must be",
            ),
            (
                FIG7,
                "speed_um_s: 100.0",
                "speed_um_s: -100.0",
                "speed_um_s",
                "speed_um_s must be",
            ),
            (
                FIG7,
                "lead_um: 100.0",
                "lead_um: 0.0",
                "lead_um",
                "lead_um must be",
            ),
            (
                FIG7,
                "controller: Auto",
                "controller: Pi(kp_n_per_m: NaN, ki_n_per_m_s: 0.0)",
                "kp_n_per_m",
                "kp_n_per_m must be",
            ),
            (
                FIG7,
                "controller: Auto",
                "controller: Pid(kp_n_per_m: 1e-3, ki_n_per_m_s: 0.0, kd_n_s_per_m: -1.0)",
                "kd_n_s_per_m",
                "kd_n_s_per_m must be",
            ),
            (
                FIG7,
                "heading_deg: 0.0",
                "heading_deg: inf",
                "heading_deg",
                "heading_deg must be",
            ),
            (
                FIG7,
                "inflation_um: Some(340.0)",
                "inflation_um: Some(340.0), separation_um: Some(NaN)",
                "separation_um",
                "separation_um must be",
            ),
            (
                FIG7,
                "cell_um: 250.0",
                "cell_um: 0.001",
                "cell_um",
                "at most 16777216 cells",
            ),
            (
                FIG7,
                "cell_um: 250.0",
                "cell_um: 1e9",
                "cell_um",
                "at least 2 x 2 cells",
            ),
            (
                FIG7,
                rect,
                "    coordination: Mapf(MapfSpec(time_limit_s: Some(inf))),\n    obstacles: [",
                "time_limit_s",
                "time_limit_s must be",
            ),
            (
                FIG7,
                rect,
                "    coordination: Mapf(MapfSpec(separation_cells: Some(0))),\n    obstacles: [",
                "separation_cells",
                "separation_cells must be",
            ),
            (
                FIG7,
                rect,
                "    moving_obstacles: [MovingObstacleSpec(size_um: (inf, 100.0), path: [(0.0, 0.0, 0.0)])],\n    obstacles: [",
                "size_um",
                "moving obstacle size",
            ),
            (
                FIG7,
                rect,
                "    moving_obstacles: [MovingObstacleSpec(size_um: (100.0, 100.0), path: [(0.0, NaN, 0.0)])],\n    obstacles: [",
                "path",
                "all finite",
            ),
        ];
        for (base, from, to, key, fragment) in cases {
            let (text, out) = findings(base, from, to);
            let errors: Vec<_> = out
                .iter()
                .filter(|d| d.severity == Severity::Error)
                .collect();
            let line = line_of(&text, key);
            assert!(
                errors
                    .iter()
                    .any(|d| d.line == line && d.message.contains(fragment)),
                "{to}: expected an error on line {line} with `{fragment}`, got {errors:?}"
            );
        }
    }

    /// Gains that are all zero are allowed (the seed's Eq. 7 with k = 0) but warned about.
    #[test]
    fn zero_gains_are_a_warning() {
        let (text, out) = findings(
            FIG7,
            "controller: Auto",
            "controller: Pi(kp_n_per_m: 0.0, ki_n_per_m_s: 0.0)",
        );
        assert!(
            out.iter().all(|d| d.severity == Severity::Warning),
            "{out:?}"
        );
        assert!(
            out.iter().any(|d| d.line == line_of(&text, "controller")
                && d.message.contains("every gain is zero")),
            "{out:?}"
        );
    }

    /// A heading only some robots give is found beside the robot it belongs to.
    #[test]
    fn a_bad_heading_is_placed_at_its_own_robot() {
        // r1 gives a good heading, r2 none, r3 a bad one.
        let (first, third) = (
            "start_um: (-1500.0, -1500.0)",
            "start_um: (-1500.0, 1500.0)",
        );
        assert!(
            FIG8.contains(first) && FIG8.contains(third),
            "fig8's robots moved"
        );
        let text = FIG8
            .replacen(first, &format!("{first}, heading_deg: 10.0"), 1)
            .replacen(third, &format!("{third}, heading_deg: NaN"), 1);
        let s = Scenario::parse(&text, "t.ron").unwrap();
        let out = validate(&s, &text, "t.ron");
        let d = out
            .iter()
            .find(|d| d.message.contains("heading_deg"))
            .unwrap();
        assert!(d.message.contains("`r3`"), "{d}");
        assert_eq!(d.line, line_of(&text, third), "{d}");
    }
}
