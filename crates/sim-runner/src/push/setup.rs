//! From a scenario's object and obstacles to the formation plan and the contact world.

use controller::{Fluid, RobotDynamics, SU8_DENSITY_KG_M3};
use magnav_core::{Pose2, Vec2, units::G0};
use manipulation::{ConvexShape, FormationConfig, FormationPlan, PassiveBody, StaticObstacle};

use crate::build::{CoilRig, robot_body_size};
use crate::scenario::{ObjectShape, ObjectSpec, ObstacleSpec, Scenario, um2};

/// The object's footprint, centred on its area centroid.
///
/// # Errors
/// A message for a degenerate shape.
pub fn object_shape(spec: &ObjectSpec) -> Result<ConvexShape, String> {
    let shape = match &spec.shape {
        ObjectShape::Rect { size_um } => {
            let s = um2(*size_um);
            ConvexShape::rectangle(s.x, s.y)
        }
        ObjectShape::Polygon { points_um } => {
            let pts: Vec<Vec2> = points_um.iter().map(|p| um2(*p)).collect();
            ConvexShape::new(&pts).map(|(s, _)| s)
        }
    };
    shape.map_err(|e| format!("object shape: {e}"))
}

/// Integral of |r|^2 over a convex polygon given counter-clockwise about its centroid, m^4.
fn polar_moment_m4(vertices: &[Vec2]) -> f64 {
    let n = vertices.len();
    (0..n)
        .map(|i| {
            let (a, b) = (vertices[i], vertices[(i + 1) % n]);
            a.perp_dot(b) * (a.dot(a) + a.dot(b) + b.dot(b)) / 12.0
        })
        .sum()
}

/// The passive body: mass from the density (or the stated mass), and the drag of a plate
/// sliding on a film of `film_gap_um` (Couette shear mu A / gap, mu J / gap), the model the
/// robots' drag uses, plus the volume-equivalent sphere's Stokes drag.
///
/// # Errors
/// A message for a bad shape or parameter.
pub fn passive_body(spec: &ObjectSpec, fluid: &Fluid) -> Result<PassiveBody, String> {
    let shape = object_shape(spec)?;
    let height = spec.thickness_um * 1e-6;
    let volume = shape.area_m2() * height;
    let mass = match (spec.mass_mg, spec.density_kg_m3) {
        (Some(mg), _) => mg * 1e-6,
        (None, d) => d.unwrap_or(SU8_DENSITY_KG_M3) * volume,
    };
    let mu = fluid.viscosity_pa_s;
    let gap = spec.film_gap_um * 1e-6;
    let a = (3.0 * volume / (4.0 * std::f64::consts::PI)).cbrt();
    let body = PassiveBody {
        drag_n_s_per_m: 6.0 * std::f64::consts::PI * mu * a + mu * shape.area_m2() / gap,
        rotational_drag_n_m_s: 8.0 * std::f64::consts::PI * mu * a.powi(3)
            + mu * polar_moment_m4(shape.vertices_m()) / gap,
        shape,
        height_m: height,
        mass_kg: mass,
        mu_static: spec.mu_static,
        mu_kinetic: spec.mu_kinetic,
        fluid_density_kg_m3: fluid.density_kg_m3,
        gravity_m_s2: G0,
    };
    body.validate().map_err(|e| format!("object: {e}"))?;
    Ok(body)
}

/// The scenario's static obstacles as contact-solver obstacles.
///
/// # Errors
/// A message for a degenerate obstacle.
pub fn static_obstacles(scenario: &Scenario) -> Result<Vec<StaticObstacle>, String> {
    scenario
        .obstacles
        .iter()
        .map(|o| match o {
            ObstacleSpec::Rect { min_um, max_um } => {
                StaticObstacle::aabb(um2(*min_um), um2(*max_um)).map_err(|e| e.to_string())
            }
            ObstacleSpec::Polygon { points_um } => {
                let pts: Vec<Vec2> = points_um.iter().map(|p| um2(*p)).collect();
                let (shape, centroid) = ConvexShape::new(&pts).map_err(|e| e.to_string())?;
                Ok(StaticObstacle {
                    shape,
                    pose: Pose2::new(centroid, 0.0),
                })
            }
        })
        .collect()
}

/// Walls just outside the workspace, for planning only: the formation (object, robots behind
/// it, robots in transit) stays over the coils, which cannot push a robot beyond the array.
fn virtual_walls(rig: &CoilRig) -> Result<Vec<StaticObstacle>, String> {
    let (lo, hi) = (rig.workspace.min, rig.workspace.max);
    let t = 1e-3;
    [
        (Vec2::new(lo.x - t, lo.y - t), Vec2::new(hi.x + t, lo.y)),
        (Vec2::new(lo.x - t, hi.y), Vec2::new(hi.x + t, hi.y + t)),
        (Vec2::new(lo.x - t, lo.y), Vec2::new(lo.x, hi.y)),
        (Vec2::new(hi.x, lo.y), Vec2::new(hi.x + t, hi.y)),
    ]
    .into_iter()
    .map(|(a, b)| StaticObstacle::aabb(a, b).map_err(|e| e.to_string()))
    .collect()
}

/// The formation's configuration from the scenario (robot count and footprint from its robots).
#[must_use]
pub fn formation_config(scenario: &Scenario, spec: &ObjectSpec) -> FormationConfig {
    let f = &spec.formation;
    let half = scenario
        .robots
        .iter()
        .map(|r| {
            let s = robot_body_size(r.kind);
            0.5 * s.x.max(s.y)
        })
        .fold(0.0, f64::max);
    FormationConfig {
        robots: scenario.robots.len(),
        robot_half_extent_m: half,
        standoff_m: f.standoff_um * 1e-6,
        push_depth_m: f.push_depth_um * 1e-6,
        clearance_m: f.clearance_um * 1e-6,
        arrive_tolerance_m: f.arrive_tolerance_um * 1e-6,
        goal_tolerance_m: spec.tolerance.position_um * 1e-6,
        turn_penalty_cells: f.turn_penalty_cells,
        robot_separation_m: f.separation_um * 1e-6,
        ..FormationConfig::default()
    }
}

/// The formation plan of a push scenario: the object's route on the planner grid with the
/// obstacles and the workspace boundary inflated by the formation's footprint.
///
/// # Errors
/// A message when the scenario has no object, or the route or the formation cannot be made.
pub fn formation_plan(scenario: &Scenario, rig: &CoilRig) -> Result<FormationPlan, String> {
    let spec = scenario
        .object
        .as_ref()
        .ok_or_else(|| "the scenario has no object".to_owned())?;
    let grid = crate::sim::static_grid(scenario, rig, &[], 0.0).map_err(|e| e.to_string())?;
    let mut obstacles = static_obstacles(scenario)?;
    obstacles.extend(virtual_walls(rig)?);
    let shape = object_shape(spec)?;
    let start = Pose2::new(um2(spec.start_um), spec.start_heading_deg.to_radians());
    FormationPlan::new(
        &grid,
        &obstacles,
        &shape,
        start,
        um2(spec.goal_um),
        formation_config(scenario, spec),
    )
    .map_err(|e| e.to_string())
}

/// The drag and friction a robot body enters the contact solver with: Stokes-linear drag (the
/// solver is overdamped and linear in velocity), the controller crate's friction.
#[must_use]
pub fn robot_contact_params(dynamics: &RobotDynamics) -> (f64, f64, f64, f64) {
    let d = dynamics.drag();
    let f = dynamics.config().friction;
    (
        d.stokes_n_s_per_m(),
        d.rotational_n_m_s(),
        f.mu_static,
        f.mu_kinetic,
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use proptest::prelude::*;

    fn spec(size_um: (f64, f64)) -> ObjectSpec {
        let text = include_str!("../../../../scenarios/fig9_formation_push.ron");
        let mut s = Scenario::parse(text, "fig9").unwrap().object.unwrap();
        s.shape = ObjectShape::Rect { size_um };
        s
    }

    #[test]
    fn plate_drag_is_the_film_shear_plus_the_equivalent_sphere() {
        let s = spec((2300.0, 2300.0));
        let b = passive_body(&s, &Fluid::WATER).unwrap();
        let area = 2.3e-3 * 2.3e-3;
        let volume = area * 100e-6;
        let a = (3.0 * volume / (4.0 * std::f64::consts::PI)).cbrt();
        let expect = 6.0 * std::f64::consts::PI * 1e-3 * a + 1e-3 * area / 1e-6;
        assert!((b.drag_n_s_per_m - expect).abs() < 1e-12 * expect);
        // SU-8 in water: (1190 - 998) V g.
        let load = (1190.0 - 998.0) * volume * G0;
        assert!((b.normal_load_n() - load).abs() < 1e-9 * load);
    }

    proptest! {
        /// The polar moment of a rectangle about its centre is A (a^2 + b^2) / 12, at any
        /// heading of its vertices (the formula is a frame-free integral).
        #[test]
        fn polar_moment_of_a_rectangle(a in 1e-4f64..5e-3, b in 1e-4f64..5e-3, th in -3.2f64..3.2) {
            let rect = ConvexShape::rectangle(a, b).unwrap();
            let turned: Vec<Vec2> = rect.vertices_m().iter().map(|v| Vec2::from_angle(th).rotate(*v)).collect();
            let expect = a * b * (a * a + b * b) / 12.0;
            prop_assert!((polar_moment_m4(rect.vertices_m()) - expect).abs() < 1e-12 * expect);
            prop_assert!((polar_moment_m4(&turned) - expect).abs() < 1e-9 * expect);
        }
    }
}
