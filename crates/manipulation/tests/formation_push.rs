//! Closed loop with ideal force-controlled robots: the formation approaches from arbitrary
//! starts, pushes the object along a route with two turns, re-arranges at each turn and brings
//! it to the goal without any robot touching an obstacle.

use magnav_core::{Pose2, Vec2};
use manipulation::formation::Phase;
use manipulation::metrics::{PushMetrics, in_contact};
use manipulation::{
    BodyState, ContactWorld, ConvexShape, FormationConfig, FormationController, FormationPlan,
    Other, PassiveBody, QuasiStaticSolver, SolverBody, SolverConfig, StaticObstacle,
};
use planner_dstar::{Connectivity, OccupancyGrid};

fn at(p: Vec2) -> BodyState {
    BodyState {
        pose: Pose2::new(p, 0.0),
        ..Default::default()
    }
}

#[test]
fn formation_pushes_the_object_through_two_turns_to_the_goal()
-> Result<(), Box<dyn std::error::Error>> {
    let mm = 1e-3;
    // A 10 x 9 mm arena with two blocks: the route must go right, up, right.
    let v = |x: f64, y: f64| Vec2::new(x * mm, y * mm);
    let obstacles = vec![
        StaticObstacle::aabb(v(-0.2, -0.2), v(10.2, 0.0))?,
        StaticObstacle::aabb(v(-0.2, 9.0), v(10.2, 9.2))?,
        StaticObstacle::aabb(v(-0.2, -0.2), v(0.0, 9.2))?,
        StaticObstacle::aabb(v(10.0, -0.2), v(10.2, 9.2))?,
        StaticObstacle::aabb(v(0.0, 3.6), v(3.0, 9.0))?,
        StaticObstacle::aabb(v(6.2, 0.0), v(10.0, 5.0))?,
    ];
    let grid = OccupancyGrid::new(200, 180, 0.05 * mm, Vec2::ZERO, Connectivity::Eight)?;
    let object_shape = ConvexShape::rectangle(1.0 * mm, 0.9 * mm)?;
    let object = PassiveBody {
        shape: object_shape.clone(),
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
    let start = v(1.525, 1.625);
    let goal = v(8.025, 7.025);
    let plan = FormationPlan::new(
        &grid,
        &obstacles,
        &object_shape,
        Pose2::new(start, 0.0),
        goal,
        config,
    )?;
    assert_eq!(plan.segments().len(), 3, "two turns: {:?}", plan.route());
    let route = plan.route().to_vec();
    let mut controller = FormationController::new(plan);

    let robot_shape = ConvexShape::rectangle(160e-6, 160e-6)?;
    let starts = [v(0.5, 0.5), v(2.8, 0.4), v(0.5, 3.0)];
    let mut bodies = vec![SolverBody::passive(&object, at(start))];
    for s in starts {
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
    let mut world = ContactWorld { bodies, obstacles };
    let solver = QuasiStaticSolver::new(SolverConfig::default())?;
    // Ideal robots: a P force controller on position (saturated), a weak heading spring.
    let (kp, f_max, dt) = (5e-3, 3e-7, 5e-3);
    let mut metrics = PushMetrics::default();
    let mut phases_seen = Vec::new();
    let mut robot_obstacle_contacts = 0;
    let mut robot_robot_contacts = 0;
    let mut max_penetration: f64 = 0.0;
    let mut ticks = 0;
    while controller.phase() != Phase::Done && ticks < 4000 {
        ticks += 1;
        let object_pose = world.bodies[0].state.pose;
        let robots: Vec<Vec2> = world.bodies[1..]
            .iter()
            .map(|b| b.state.pose.p_world)
            .collect();
        let update = controller.update(&object_pose, &robots)?;
        if phases_seen.last() != Some(&update.phase) {
            phases_seen.push(update.phase);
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
        max_penetration = max_penetration.max(report.max_penetration_m);
        robot_obstacle_contacts += report
            .pair_forces
            .iter()
            .filter(|f| f.body >= 1 && matches!(f.other, Other::Obstacle(_)))
            .count();
        robot_robot_contacts += report
            .pair_forces
            .iter()
            .filter(|f| f.body >= 1 && matches!(f.other, Other::Body(j) if j >= 1))
            .count();
        let robots: Vec<Vec2> = world.bodies[1..]
            .iter()
            .map(|b| b.state.pose.p_world)
            .collect();
        let contact: Vec<bool> = (1..world.bodies.len())
            .map(|i| in_contact(&report, i, 0))
            .collect();
        metrics.record(
            &update,
            world.bodies[0].state.pose.p_world,
            &robots,
            &contact,
        );
    }
    let end = world.bodies[0].state.pose;
    let rmse = metrics.path_rmse_m(&route);
    println!(
        "ticks {ticks} ({} s), phases {phases_seen:?}, final error {:.1} um, heading {:.4} rad, \
         path RMSE {:.1} um, formation error {:.1} um, contact losses {}, phase ticks {:?}, \
         max penetration {:.2e} m",
        ticks as f64 * dt,
        (end.p_world - goal).length() * 1e6,
        end.heading_rad,
        rmse * 1e6,
        metrics.max_formation_error_m * 1e6,
        metrics.contact_loss_events,
        metrics.phase_ticks,
        max_penetration,
    );
    assert_eq!(
        controller.phase(),
        Phase::Done,
        "did not finish in {ticks} ticks"
    );
    assert!(
        (end.p_world - goal).length() <= config.goal_tolerance_m,
        "object at {:?}",
        end.p_world
    );
    assert_eq!(robot_obstacle_contacts, 0, "a robot touched an obstacle");
    assert_eq!(robot_robot_contacts, 0, "two robots touched");
    assert_eq!(metrics.contact_loss_events, 0);
    // Engaged pushers stay within the push depth (plus the heading correction's) of their slot.
    assert!(metrics.max_formation_error_m <= 2.0 * config.push_depth_m);
    assert!(max_penetration <= solver.config.penetration_tolerance_m);
    assert_eq!(
        phases_seen,
        vec![
            Phase::Approach,
            Phase::Push,
            Phase::Reorient,
            Phase::Push,
            Phase::Reorient,
            Phase::Push,
            Phase::Done
        ]
    );
    assert!(rmse < 100e-6, "path RMSE {rmse}");
    Ok(())
}
