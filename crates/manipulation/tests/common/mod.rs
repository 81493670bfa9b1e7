//! The arena and the ideal robots the formation tests share.

#![allow(dead_code)]

use magnav_core::{Pose2, Vec2};
use manipulation::formation::Phase;
use manipulation::metrics::{PushMetrics, in_contact};
use manipulation::{
    BodyState, ContactWorld, ConvexShape, FormationConfig, FormationController, FormationPlan,
    ManipulationError, Other, PassiveBody, QuasiStaticSolver, SolverBody, SolverConfig,
    StaticObstacle,
};
use planner_dstar::{Connectivity, OccupancyGrid};

pub const MM: f64 = 1e-3;

pub fn v(x: f64, y: f64) -> Vec2 {
    Vec2::new(x * MM, y * MM)
}

fn at(p: Vec2) -> BodyState {
    BodyState {
        pose: Pose2::new(p, 0.0),
        ..Default::default()
    }
}

/// A 10 x 9 mm arena with two blocks: the route must go right, up, right.
pub struct Arena {
    pub grid: OccupancyGrid,
    pub obstacles: Vec<StaticObstacle>,
    pub object: PassiveBody,
    pub config: FormationConfig,
    pub start: Vec2,
    pub goal: Vec2,
}

pub fn arena() -> Result<Arena, Box<dyn std::error::Error>> {
    let obstacles = vec![
        StaticObstacle::aabb(v(-0.2, -0.2), v(10.2, 0.0))?,
        StaticObstacle::aabb(v(-0.2, 9.0), v(10.2, 9.2))?,
        StaticObstacle::aabb(v(-0.2, -0.2), v(0.0, 9.2))?,
        StaticObstacle::aabb(v(10.0, -0.2), v(10.2, 9.2))?,
        StaticObstacle::aabb(v(0.0, 3.6), v(3.0, 9.0))?,
        StaticObstacle::aabb(v(6.2, 0.0), v(10.0, 5.0))?,
    ];
    let grid = OccupancyGrid::new(200, 180, 0.05 * MM, Vec2::ZERO, Connectivity::Eight)?;
    let shape = ConvexShape::rectangle(1.0 * MM, 0.9 * MM)?;
    let object = PassiveBody {
        shape,
        height_m: 100e-6,
        mass_kg: 1190.0 * 0.9e-6 * 100e-6,
        // Lubrication-level drag of a plate gliding 1 um above the floor (docs/physics.md).
        drag_n_s_per_m: 5e-5,
        rotational_drag_n_m_s: 5e-12,
        mu_static: 0.3,
        mu_kinetic: 0.15,
        fluid_density_kg_m3: 998.0,
        gravity_m_s2: 9.80665,
    };
    let config = FormationConfig {
        robot_half_extent_m: 80e-6,
        ..FormationConfig::default()
    };
    Ok(Arena {
        grid,
        obstacles,
        object,
        config,
        start: v(1.525, 1.625),
        goal: v(8.025, 7.025),
    })
}

/// What a closed-loop run saw.
pub struct Run {
    pub ticks: u32,
    pub phases: Vec<Phase>,
    pub object: Pose2,
    pub metrics: PushMetrics,
    pub robot_obstacle_contacts: usize,
    pub robot_robot_contacts: usize,
    pub max_penetration_m: f64,
    pub route: Vec<Vec2>,
}

/// Runs ideal robots (a saturated P force controller on position, a weak heading spring) under
/// the formation controller until `stop` returns true for the phase or `max_ticks` pass (the
/// update that enters that phase is not simulated).
pub fn run(
    arena: &Arena,
    robot_starts: &[Vec2],
    max_ticks: u32,
    stop: impl Fn(Phase) -> bool,
) -> Result<Run, ManipulationError> {
    let plan = FormationPlan::new(
        &arena.grid,
        &arena.obstacles,
        &arena.object.shape,
        Pose2::new(arena.start, 0.0),
        arena.goal,
        arena.config,
    )?;
    let route = plan.route().to_vec();
    let mut controller = FormationController::new(plan);
    let robot_shape = ConvexShape::rectangle(160e-6, 160e-6)?;
    let mut bodies = vec![SolverBody::passive(&arena.object, at(arena.start))];
    for &s in robot_starts {
        bodies.push(SolverBody::robot(
            robot_shape.clone(),
            at(s),
            1.27e-5,
            2.5e-13,
            0.2e-6,
            0.3,
            0.15,
        ));
    }
    let mut world = ContactWorld {
        bodies,
        obstacles: arena.obstacles.clone(),
    };
    let solver = QuasiStaticSolver::new(SolverConfig::default())?;
    let (kp, f_max, dt) = (5e-3, 3e-7, 5e-3);
    let mut out = Run {
        ticks: 0,
        phases: Vec::new(),
        object: world.bodies[0].state.pose,
        metrics: PushMetrics::default(),
        robot_obstacle_contacts: 0,
        robot_robot_contacts: 0,
        max_penetration_m: 0.0,
        route,
    };
    while !stop(controller.phase()) && out.ticks < max_ticks {
        out.ticks += 1;
        let object_pose = world.bodies[0].state.pose;
        let robots: Vec<Vec2> = world.bodies[1..]
            .iter()
            .map(|b| b.state.pose.p_world)
            .collect();
        let update = controller.update(&object_pose, &robots)?;
        if out.phases.last() != Some(&update.phase) {
            out.phases.push(update.phase);
        }
        // The world stops at the update that enters the stop phase: a run to `Push` ends
        // before anyone presses on the object.
        if stop(update.phase) {
            break;
        }
        for (b, r) in world.bodies[1..].iter_mut().zip(&update.references) {
            let f = kp * (*r - b.state.pose.p_world);
            b.applied_force_n = if f.length() > f_max {
                f * (f_max / f.length())
            } else {
                f
            };
            b.applied_torque_n_m = -1e-11 * b.state.pose.heading_rad;
        }
        let report = solver.step(&mut world, dt)?;
        out.max_penetration_m = out.max_penetration_m.max(report.max_penetration_m);
        for f in &report.pair_forces {
            if f.body >= 1 {
                match f.other {
                    Other::Obstacle(_) => out.robot_obstacle_contacts += 1,
                    Other::Body(j) if j >= 1 => out.robot_robot_contacts += 1,
                    Other::Body(_) => {}
                }
            }
        }
        let robots: Vec<Vec2> = world.bodies[1..]
            .iter()
            .map(|b| b.state.pose.p_world)
            .collect();
        let contact: Vec<bool> = (1..world.bodies.len())
            .map(|i| in_contact(&report, i, 0))
            .collect();
        out.metrics.record(
            &update,
            world.bodies[0].state.pose.p_world,
            &robots,
            &contact,
        );
    }
    out.object = world.bodies[0].state.pose;
    Ok(out)
}
