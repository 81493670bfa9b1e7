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

/// Byte offsets of `key` as a field name (`key:`), in order.
fn field_offsets<'t>(text: &'t str, key: &'t str) -> impl Iterator<Item = usize> + 't {
    text.match_indices(key).filter_map(move |(at, _)| {
        let before_ok = at == 0
            || !text.as_bytes()[at - 1].is_ascii_alphanumeric() && text.as_bytes()[at - 1] != b'_';
        let after = text[at + key.len()..].trim_start();
        (before_ok && after.starts_with(':')).then_some(at)
    })
}

/// Line and column (from 1) of a byte offset.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let line = text[..at].matches('\n').count() + 1;
    let col = at - text[..at].rfind('\n').map_or(0, |p| p + 1) + 1;
    (line, col)
}

/// Line and column (from 1) of the `nth` (from 0) occurrence of `key` as a field name, or of the
/// file start when it is not found (a field left at its default).
fn locate(text: &str, key: &str, nth: usize) -> (usize, usize) {
    field_offsets(text, key)
        .nth(nth)
        .map_or((1, 1), |at| line_col(text, at))
}

/// The findings so far, each placed at the field it is about.
pub(super) struct Checker<'a> {
    text: &'a str,
    file: &'a str,
    out: Vec<Diagnostic>,
}

impl Checker<'_> {
    fn push_at(&mut self, severity: Severity, (line, col): (usize, usize), message: String) {
        self.out.push(Diagnostic {
            severity,
            file: self.file.to_owned(),
            line,
            col,
            message,
        });
    }
    fn push(&mut self, severity: Severity, key: &str, nth: usize, message: String) {
        let at = locate(self.text, key, nth);
        self.push_at(severity, at, message);
    }
    /// An error at the `nth` (from 0) `key:` of the file.
    pub(super) fn error(&mut self, key: &str, nth: usize, message: String) {
        self.push(Severity::Error, key, nth, message);
    }
    /// A warning at the `nth` (from 0) `key:` of the file.
    pub(super) fn warning(&mut self, key: &str, nth: usize, message: String) {
        self.push(Severity::Warning, key, nth, message);
    }
    /// An error at the `key:` nearest the `anchor.1`-th `anchor.0:`: a field that may be left
    /// out of some list entries (`heading_deg`), found beside one its entry always has.
    pub(super) fn error_near(&mut self, key: &str, anchor: (&str, usize), message: String) {
        let at = field_offsets(self.text, anchor.0)
            .nth(anchor.1)
            .and_then(|a| field_offsets(self.text, key).min_by_key(|k| k.abs_diff(a)))
            .map_or_else(
                || locate(self.text, anchor.0, anchor.1),
                |k| line_col(self.text, k),
            );
        self.push_at(Severity::Error, at, message);
    }
    fn has_errors(&self) -> bool {
        self.out.iter().any(|d| d.severity == Severity::Error)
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
    let Some(workspace) = super::domain::check_fields(&mut c, scenario) else {
        // Without coils there is no workspace to place anything in.
        return c.out;
    };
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
    } else if !c.has_errors() {
        check_routes(&mut c, scenario, &workspace, &obstacles);
    }
    if !c.has_errors() {
        for w in crate::build::friction_warnings(scenario) {
            c.push(Severity::Warning, "start_um", w.robot, w.message);
        }
    }
    c.out
}

/// Every robot's goals in turn reachable on the planner grid with only the static obstacles,
/// grown as `run` grows them: a route the run can never find is an error here, where the run
/// would only hold the robot and log `no_path` until the end. A goal other robots or moving
/// obstacles block is not: they move. With `Mapf` coordination, the joint plan must exist.
fn check_routes(c: &mut Checker<'_>, scenario: &Scenario, workspace: &Rect, obstacles: &[Polygon]) {
    let rig = match crate::build::coil_rig(&scenario.coil_system) {
        Ok(rig) => rig,
        Err(e) => {
            c.error("coil_system", 0, e);
            return;
        }
    };
    debug_assert_eq!(rig.workspace, *workspace);
    let mut grids: Vec<(RobotKind, Option<planner_dstar::OccupancyGrid>)> = Vec::new();
    for (k, robot) in scenario.robots.iter().enumerate() {
        if !grids.iter().any(|(kind, _)| *kind == robot.kind) {
            let inflation = crate::build::inflation_m(scenario, robot.kind);
            let grid = crate::sim::static_grid(scenario, &rig, obstacles, inflation);
            if let Err(e) = &grid {
                c.error("planner", 0, format!("cannot build the planner grid: {e}"));
            }
            grids.push((robot.kind, grid.ok()));
        }
        let Some(Some(grid)) = grids
            .iter()
            .find(|(kind, _)| *kind == robot.kind)
            .map(|(_, g)| g.as_ref())
        else {
            continue;
        };
        let mut from = (um2(robot.start_um), "its start".to_owned());
        for (j, g) in robot.goals_um.iter().enumerate() {
            let goal = um2(*g);
            if let Some(why) = unreachable(grid, from.0, goal) {
                c.error(
                    "goals_um",
                    k,
                    format!(
                        "robot `{}`: goal {} {g:?} um cannot be reached from {} on the planner \
                         grid, with the obstacles grown by {:.0} um: {why}",
                        robot.name,
                        j + 1,
                        from.1,
                        crate::build::inflation_m(scenario, robot.kind) * 1e6
                    ),
                );
                break;
            }
            from = (goal, format!("goal {}", j + 1));
        }
    }
    // The joint plan as `run` makes it, on the first robot's grid: LaCAM proves an instance
    // unsolvable (robots kept too far apart for the lattice, a goal in another's keep-out).
    if let (super::spec::Coordination::Mapf(spec), Some((_, Some(grid)))) =
        (&scenario.coordination, grids.first())
        && !c.has_errors()
        && let Err(e) = crate::joint::JointPlan::for_scenario(scenario, spec, grid)
    {
        c.error("coordination", 0, format!("no joint plan: {e}"));
    }
}

/// Why the planner finds no route from `a` to `b` on `grid`, or `None` when it finds one.
fn unreachable(grid: &planner_dstar::OccupancyGrid, a: Vec2, b: Vec2) -> Option<String> {
    use magnav_core::Planner;
    let (Some(start), Some(goal)) = (grid.cell_at_world(a), grid.cell_at_world(b)) else {
        return Some("it lies off the grid".to_owned());
    };
    match planner_dstar::AStar::new(grid.clone(), start, goal).and_then(|mut p| p.plan()) {
        Ok(_) => None,
        Err(e) => Some(e.to_string()),
    }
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

#[cfg(test)]
mod route_tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const FIG7: &str = include_str!("../../../../scenarios/fig7_single_robot_4coil.ron");

    /// Grown by 2.5 mm, fig7's two walls close the workspace between start and goal: `run`
    /// logged `no_path` every replan for the whole run and exited 0; `validate` passed it.
    #[test]
    fn regression_a_goal_walled_off_by_the_inflation_is_an_error() {
        let text = FIG7.replacen("inflation_um: Some(340.0)", "inflation_um: Some(2500.0)", 1);
        let s = Scenario::parse(&text, "t.ron").unwrap();
        let out = validate(&s, &text, "t.ron");
        let at = text.find("goals_um:").unwrap();
        let line = text[..at].matches('\n').count() + 1;
        assert!(
            out.iter().any(|d| d.severity == Severity::Error
                && d.line == line
                && d.message.contains("cannot be reached")
                && d.message.contains("2500 um")),
            "{out:?}"
        );
        // As shipped the route exists.
        let s = Scenario::parse(FIG7, "t.ron").unwrap();
        assert!(
            validate(&s, FIG7, "t.ron")
                .iter()
                .all(|d| d.severity != Severity::Error)
        );
    }

    /// The goals are checked in turn: a second goal boxed in by four walls is reported as out
    /// of reach from the first.
    #[test]
    fn a_later_goal_is_checked_from_the_one_before() {
        // A box around (3500, 1500), fig7's goal, closed on every side.
        let text = FIG7
            .replacen(
                "goals_um: [(3500.0, 1500.0)]",
                "goals_um: [(-3500.0, 1500.0), (3500.0, 1500.0)]",
                1,
            )
            .replacen(
                "    obstacles: [",
                "    obstacles: [\n        Rect(min_um: (2500.0, 500.0), max_um: (4500.0, 700.0)),\n        Rect(min_um: (2500.0, 2300.0), max_um: (4500.0, 2500.0)),\n        Rect(min_um: (2500.0, 700.0), max_um: (2700.0, 2300.0)),\n        Rect(min_um: (4300.0, 700.0), max_um: (4500.0, 2300.0)),",
                1,
            );
        let s = Scenario::parse(&text, "t.ron").unwrap();
        let out = validate(&s, &text, "t.ron");
        assert!(
            out.iter().any(|d| d.severity == Severity::Error
                && d.message
                    .contains("goal 2 (3500.0, 1500.0) um cannot be reached from goal 1")),
            "{out:?}"
        );
    }
}
