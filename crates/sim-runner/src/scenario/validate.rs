//! Semantic checks of a parsed scenario: what parses but cannot run, or will run badly.

use std::fmt;

use magnav_core::Vec2;
use serde::Serialize;

use super::object::ObjectSpec;
use super::spec::{CoilSystemSpec, ObstacleSpec, RobotKind, Scenario, um2};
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
        if robot.goals_um.is_empty() && scenario.object.is_none() {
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
    if let Some(object) = &scenario.object {
        check_object(&mut c, scenario, object, &workspace, &obstacles);
    }
    if c.out.iter().all(|d| d.severity != Severity::Error) {
        for w in crate::build::friction_warnings(scenario) {
            c.push(Severity::Warning, "start_um", w.robot, w.message);
        }
    }
    c.out
}

/// The object's footprint at a pose, m.
fn footprint(shape: &manipulation::ConvexShape, at: Vec2, heading_deg: f64) -> Polygon {
    let pose = magnav_core::Pose2::new(at, heading_deg.to_radians());
    Polygon::new(
        shape
            .vertices_m()
            .iter()
            .map(|v| pose.world_from_body(*v))
            .collect(),
    )
}

/// Checks of a formation push: the object's parameters, its start and goal inside the workspace
/// and clear of obstacles and robots, robots the array can drive, and a route the formation
/// can take (the plan is built, as `run` builds it).
#[allow(clippy::too_many_lines)]
fn check_object(
    c: &mut Checker<'_>,
    scenario: &Scenario,
    object: &ObjectSpec,
    workspace: &Rect,
    obstacles: &[Polygon],
) {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !matches!(scenario.coil_system, CoilSystemSpec::MicrocoilArray { .. }) {
        c.error(
            "object",
            0,
            "a formation push runs on a microcoil array (its robots are NdFeB)".to_owned(),
        );
    }
    for (k, r) in scenario.robots.iter().enumerate() {
        if r.kind != RobotKind::NdFeB {
            c.error(
                "kind",
                k,
                format!("robot `{}`: a formation push needs NdFeB robots", r.name),
            );
        }
        if !r.goals_um.is_empty() {
            c.push(
                Severity::Warning,
                "goals_um",
                k,
                format!(
                    "robot `{}`: goals are ignored in a formation push (the formation places the robots)",
                    r.name
                ),
            );
        }
    }
    if !positive(object.thickness_um) {
        c.error(
            "thickness_um",
            0,
            format!("thickness_um must be positive, got {}", object.thickness_um),
        );
    }
    match (object.density_kg_m3, object.mass_mg) {
        (Some(_), Some(_)) => c.error(
            "mass_mg",
            0,
            "give the object's density_kg_m3 or its mass_mg, not both".to_owned(),
        ),
        (Some(v), None) | (None, Some(v)) if !positive(v) => c.error(
            if object.mass_mg.is_some() {
                "mass_mg"
            } else {
                "density_kg_m3"
            },
            0,
            format!("the object's density or mass must be positive, got {v}"),
        ),
        _ => {}
    }
    if !(object.mu_kinetic >= 0.0
        && object.mu_static >= object.mu_kinetic
        && object.mu_static.is_finite())
    {
        c.error(
            "mu_static",
            0,
            format!(
                "need 0 <= mu_kinetic <= mu_static, got mu_static {} and mu_kinetic {}",
                object.mu_static, object.mu_kinetic
            ),
        );
    }
    if !positive(object.film_gap_um) {
        c.error(
            "film_gap_um",
            0,
            format!("film_gap_um must be positive, got {}", object.film_gap_um),
        );
    }
    let tol = object.tolerance;
    if !positive(tol.position_um) || !positive(tol.heading_deg) {
        c.error(
            "tolerance",
            0,
            format!(
                "object tolerances must be positive, got {} um and {} deg",
                tol.position_um, tol.heading_deg
            ),
        );
    }
    let f = object.formation;
    for (key, v) in [
        ("standoff_um", f.standoff_um),
        ("push_depth_um", f.push_depth_um),
        ("push_force_un", f.push_force_un),
        ("clearance_um", f.clearance_um),
        ("arrive_tolerance_um", f.arrive_tolerance_um),
        ("separation_um", f.separation_um),
    ] {
        let ok = if matches!(key, "standoff_um" | "clearance_um" | "separation_um") {
            v.is_finite() && v >= 0.0
        } else {
            positive(v)
        };
        if !ok {
            c.error(
                key,
                0,
                format!("formation {key} must be a positive number, got {v}"),
            );
        }
    }
    if let Some(goal_heading) = object.goal_heading_deg {
        let d = (goal_heading - object.start_heading_deg + 180.0).rem_euclid(360.0) - 180.0;
        if d.abs() > tol.heading_deg {
            c.error(
                "goal_heading_deg",
                0,
                format!(
                    "the formation holds the object's heading: the goal heading {goal_heading} deg must be within {} deg of the start heading {} deg",
                    tol.heading_deg, object.start_heading_deg
                ),
            );
        }
    }
    let shape = match crate::push::object_shape(object) {
        Ok(s) => s,
        Err(e) => {
            c.error("shape", 0, format!("{e}: a rectangle needs positive sides, a polygon three or more non-collinear points"));
            return;
        }
    };
    let start = um2(object.start_um);
    let goal = um2(object.goal_um);
    let goal_heading = object.goal_heading_deg.unwrap_or(object.start_heading_deg);
    let robots: Vec<Polygon> = scenario
        .robots
        .iter()
        .map(|r| {
            let size = crate::build::robot_body_size(r.kind);
            crate::geometry::Rect::centered(um2(r.start_um), size.truncate()).to_polygon()
        })
        .collect();
    for (key, at, heading, what) in [
        ("start_um", start, object.start_heading_deg, "start"),
        ("goal_um", goal, goal_heading, "goal"),
    ] {
        // The object's own `start_um` is the last one in the file (the robots' come first).
        let nth = if key == "start_um" {
            scenario.robots.len()
        } else {
            0
        };
        let body = footprint(&shape, at, heading);
        if !at.is_finite() || !body.points.iter().all(|p| workspace.contains(*p)) {
            c.error(
                key,
                nth,
                format!(
                    "the object at its {what} {:?} um does not fit in the workspace {}",
                    (at.x * 1e6, at.y * 1e6),
                    workspace.describe_um()
                ),
            );
            continue;
        }
        if let Some(o) = obstacles
            .iter()
            .position(|o| crate::sim::polygons_overlap(&body, o))
        {
            c.error(
                key,
                nth,
                format!("the object at its {what} overlaps obstacle {}", o + 1),
            );
        }
        if what == "start"
            && let Some(k) = robots
                .iter()
                .position(|r| crate::sim::polygons_overlap(&body, r))
        {
            c.error(
                key,
                nth,
                format!(
                    "the object at its start overlaps robot `{}`",
                    scenario.robots[k].name
                ),
            );
        }
    }
    if c.out.iter().any(|d| d.severity == Severity::Error) {
        return;
    }
    let plan = crate::build::coil_rig(&scenario.coil_system)
        .and_then(|rig| crate::push::formation_plan(scenario, &rig));
    if let Err(e) = plan {
        c.error(
            "goal_um",
            0,
            format!("the formation cannot take the object to its goal: {e}"),
        );
    }
}

#[cfg(test)]
mod object_tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const FIG9: &str = include_str!("../../../../scenarios/fig9_formation_push.ron");

    fn errors(text: &str) -> Vec<Diagnostic> {
        let s = Scenario::parse(text, "t.ron").unwrap();
        validate(&s, text, "t.ron")
            .into_iter()
            .filter(|d| d.severity == Severity::Error)
            .collect()
    }

    fn line_of(text: &str, needle: &str) -> usize {
        text.lines().position(|l| l.contains(needle)).unwrap() + 1
    }

    #[test]
    fn the_shipped_push_validates() {
        assert!(errors(FIG9).is_empty(), "{:?}", errors(FIG9));
    }

    #[test]
    fn a_goal_on_an_obstacle_is_an_error_at_the_goal() {
        let text = FIG9.replace("goal_um: (2250.0, 750.0)", "goal_um: (2250.0, -2500.0)");
        let e = errors(&text);
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(e[0].message.contains("overlaps obstacle 1"), "{}", e[0]);
        assert_eq!(e[0].line, line_of(&text, "goal_um: (2250.0, -2500.0)"));
    }

    #[test]
    fn an_unreachable_goal_and_a_start_off_the_array_are_errors() {
        let text = FIG9.replace("goal_um: (2250.0, 750.0)", "goal_um: (2400.0, 2500.0)");
        let e = errors(&text);
        assert!(
            e.iter()
                .any(|d| d.message.contains("cannot take the object")),
            "{e:?}"
        );
        let text = FIG9.replace("start_um: (-2250.0, -750.0)", "start_um: (-4000.0, -750.0)");
        let e = errors(&text);
        assert!(
            e.iter().any(|d| d.message.contains("does not fit")),
            "{e:?}"
        );
        assert_eq!(e[0].line, line_of(&text, "start_um: (-4000.0, -750.0)"));
    }

    #[test]
    fn a_start_on_a_robot_mass_and_density_and_a_turned_goal_are_errors() {
        let text = FIG9.replace("start_um: (-4500.0, -500.0)", "start_um: (-2500.0, -500.0)");
        assert!(
            errors(&text)
                .iter()
                .any(|d| d.message.contains("overlaps robot `r2`")),
            "{:?}",
            errors(&text)
        );
        let text = FIG9.replace(
            "thickness_um: 100.0,",
            "thickness_um: 100.0, mass_mg: Some(0.6), density_kg_m3: Some(1190.0),",
        );
        assert!(errors(&text).iter().any(|d| d.message.contains("not both")));
        let text = FIG9.replace(
            "goal_um: (2250.0, 750.0),",
            "goal_um: (2250.0, 750.0), goal_heading_deg: Some(30.0),",
        );
        assert!(
            errors(&text)
                .iter()
                .any(|d| d.message.contains("holds the object's heading"))
        );
    }

    #[test]
    fn an_unknown_object_field_is_named_with_its_position() {
        let text = FIG9.replace("thickness_um: 100.0,", "thickness_um: 100.0, colour: 3,");
        let Err(crate::scenario::ScenarioError::Syntax { line, message, .. }) =
            Scenario::parse(&text, "t.ron")
        else {
            panic!("unknown field must not parse");
        };
        assert_eq!(line, line_of(&text, "colour"));
        assert!(message.contains("colour"), "{message}");
    }
}
