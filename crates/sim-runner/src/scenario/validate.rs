//! Semantic checks of a parsed scenario: what parses but cannot run, or will run badly.

use std::fmt;

use magnav_core::Vec2;
use serde::Serialize;

use super::spec::{ObstacleSpec, Scenario, um2};
use crate::geometry::{Polygon, Rect};

/// How bad a finding is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Severity {
    /// The scenario cannot run.
    Error,
    /// The scenario runs but probably not as intended.
    Warning,
}

/// One finding, with the place in the file it is about.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// The file.
    pub file: String,
    /// Line, from 1.
    pub line: usize,
    /// Column, from 1.
    pub col: usize,
    /// What is wrong and what would be right.
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        write!(
            f,
            "{}:{}:{}: {kind}: {}",
            self.file, self.line, self.col, self.message
        )
    }
}

/// Line and column (from 1) of the `nth` (from 0) occurrence of `key` as a field name, or of the
/// file start when it is not found (a field left at its default).
fn locate(text: &str, key: &str, nth: usize) -> (usize, usize) {
    let mut found = 0;
    let mut offset = 0;
    while let Some(pos) = text[offset..].find(key) {
        let at = offset + pos;
        let before_ok = at == 0
            || !text.as_bytes()[at - 1].is_ascii_alphanumeric() && text.as_bytes()[at - 1] != b'_';
        let after = text[at + key.len()..].trim_start();
        if before_ok && after.starts_with(':') {
            if found == nth {
                let line = text[..at].matches('\n').count() + 1;
                let col = at - text[..at].rfind('\n').map_or(0, |p| p + 1) + 1;
                return (line, col);
            }
            found += 1;
        }
        offset = at + key.len();
    }
    (1, 1)
}

struct Checker<'a> {
    text: &'a str,
    file: &'a str,
    out: Vec<Diagnostic>,
}

impl Checker<'_> {
    fn push(&mut self, severity: Severity, key: &str, nth: usize, message: String) {
        let (line, col) = locate(self.text, key, nth);
        self.out.push(Diagnostic {
            severity,
            file: self.file.to_owned(),
            line,
            col,
            message,
        });
    }
    fn error(&mut self, key: &str, nth: usize, message: String) {
        self.push(Severity::Error, key, nth, message);
    }
}

/// The static obstacles as geometry, in metres.
#[must_use]
pub fn obstacle_polygons(scenario: &Scenario) -> Vec<Polygon> {
    scenario
        .obstacles
        .iter()
        .map(|o| match o {
            ObstacleSpec::Rect { min_um, max_um } => {
                Rect::new(um2(*min_um), um2(*max_um)).to_polygon()
            }
            ObstacleSpec::Polygon { points_um } => {
                Polygon::new(points_um.iter().map(|p| um2(*p)).collect())
            }
        })
        .collect()
}

/// Every problem of `scenario` (parsed from `text`, named `file`).
#[must_use]
pub fn validate(scenario: &Scenario, text: &str, file: &str) -> Vec<Diagnostic> {
    let mut c = Checker {
        text,
        file,
        out: Vec::new(),
    };
    let finite_pos = |v: f64| v.is_finite() && v > 0.0;
    if !finite_pos(scenario.duration_s) {
        c.error(
            "duration_s",
            0,
            format!(
                "duration_s must be a positive number of seconds, got {}",
                scenario.duration_s
            ),
        );
    }
    let r = &scenario.rates;
    if !finite_pos(r.control_hz) {
        c.error(
            "control_hz",
            0,
            format!("control_hz must be positive, got {}", r.control_hz),
        );
    }
    if !finite_pos(r.planner_hz) || r.planner_hz > r.control_hz {
        c.error(
            "planner_hz",
            0,
            format!(
                "planner_hz must be positive and at most control_hz ({}), got {}",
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
    if !(scenario.tracker.noise_um.is_finite() && scenario.tracker.noise_um >= 0.0) {
        c.error(
            "noise_um",
            0,
            format!("noise_um must be >= 0, got {}", scenario.tracker.noise_um),
        );
    }
    if !finite_pos(scenario.planner.cell_um) {
        c.error(
            "cell_um",
            0,
            format!("cell_um must be positive, got {}", scenario.planner.cell_um),
        );
    }
    if let Some(infl) = scenario.planner.inflation_um
        && !(infl.is_finite() && infl >= 0.0)
    {
        c.error(
            "inflation_um",
            0,
            format!("inflation_um must be >= 0, got {infl}"),
        );
    }
    if scenario.robots.is_empty() {
        c.error("robots", 0, "at least one robot is needed".to_owned());
    }

    let workspace = crate::build::workspace_rect(&scenario.coil_system);
    let obstacles = obstacle_polygons(scenario);
    let mut rect_k = 0;
    let mut poly_k = 0;
    for o in &scenario.obstacles {
        match o {
            ObstacleSpec::Rect { min_um, max_um } => {
                if !(min_um.0 < max_um.0
                    && min_um.1 < max_um.1
                    && [min_um.0, min_um.1, max_um.0, max_um.1]
                        .iter()
                        .all(|v| v.is_finite()))
                {
                    c.error("min_um", rect_k, format!("rectangle needs min_um < max_um in both coordinates, got {min_um:?} and {max_um:?}"));
                }
                rect_k += 1;
            }
            ObstacleSpec::Polygon { points_um } => {
                let p = Polygon::new(points_um.iter().map(|q| um2(*q)).collect());
                if !p.is_convex_ccw() {
                    c.error("points_um", poly_k, format!("polygon must have at least 3 finite vertices, counter-clockwise and convex; got {} vertices", points_um.len()));
                }
                poly_k += 1;
            }
        }
    }
    for (k, m) in scenario.moving_obstacles.iter().enumerate() {
        let increasing = m.path.windows(2).all(|w| w[1].0 > w[0].0);
        if m.path.is_empty() || !increasing {
            c.error("path", k, "moving obstacle path needs at least one (t_s, x_um, y_um) and strictly increasing times".to_owned());
        }
        if !(m.size_um.0 > 0.0 && m.size_um.1 > 0.0) {
            c.error(
                "size_um",
                k,
                format!("moving obstacle size must be positive, got {:?}", m.size_um),
            );
        }
    }

    let half_footprints: Vec<f64> = scenario
        .robots
        .iter()
        .map(|r| {
            let size = crate::build::robot_body_size(r.kind);
            size.x.max(size.y) / 2.0
        })
        .collect();
    let inside_obstacle = |p: Vec2| obstacles.iter().position(|o| o.contains(p));
    for (k, robot) in scenario.robots.iter().enumerate() {
        let start = um2(robot.start_um);
        if !start.is_finite() || !workspace.contains(start) {
            c.error(
                "start_um",
                k,
                format!(
                    "robot `{}`: start {:?} um is outside the workspace {}",
                    robot.name,
                    robot.start_um,
                    workspace.describe_um()
                ),
            );
        } else if let Some(o) = inside_obstacle(start) {
            c.error(
                "start_um",
                k,
                format!(
                    "robot `{}`: start {:?} um is inside obstacle {}",
                    robot.name,
                    robot.start_um,
                    o + 1
                ),
            );
        }
        if robot.goals_um.is_empty() {
            c.error(
                "goals_um",
                k,
                format!("robot `{}` needs at least one goal", robot.name),
            );
        }
        for g in &robot.goals_um {
            let goal = um2(*g);
            if !goal.is_finite() || !workspace.contains(goal) {
                c.error(
                    "goals_um",
                    k,
                    format!(
                        "robot `{}`: goal {g:?} um is outside the workspace {}",
                        robot.name,
                        workspace.describe_um()
                    ),
                );
            } else if let Some(o) = inside_obstacle(goal) {
                c.error(
                    "goals_um",
                    k,
                    format!(
                        "robot `{}`: goal {g:?} um is inside obstacle {}",
                        robot.name,
                        o + 1
                    ),
                );
            }
        }
        for (j, other) in scenario.robots.iter().enumerate().take(k) {
            let d = (um2(other.start_um) - start).length();
            if d < half_footprints[j] + half_footprints[k] {
                c.error(
                    "start_um",
                    k,
                    format!(
                        "robot `{}` starts {:.0} um from robot `{}`: their bodies overlap",
                        robot.name,
                        d * 1e6,
                        other.name
                    ),
                );
            }
        }
        if robot.name.is_empty() || scenario.robots[..k].iter().any(|o| o.name == robot.name) {
            c.error(
                "name",
                k + 1,
                format!(
                    "robot names must be non-empty and unique, got `{}`",
                    robot.name
                ),
            );
        }
    }
    if c.out.iter().all(|d| d.severity != Severity::Error) {
        for w in crate::build::friction_warnings(scenario) {
            c.push(Severity::Warning, "start_um", w.robot, w.message);
        }
    }
    c.out
}
