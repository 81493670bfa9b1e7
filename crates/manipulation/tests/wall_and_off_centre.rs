//! A body pushed against a wall does not move or penetrate; a body pushed off-centre rotates with
//! the sign of the torque.

use magnav_core::{Pose2, Vec2};
use manipulation::{
    BodyState, ContactWorld, ConvexShape, PassiveBody, QuasiStaticSolver, SolverBody, SolverConfig,
    StaticObstacle,
};

fn at(x: f64, y: f64) -> BodyState {
    BodyState {
        pose: Pose2::new(Vec2::new(x, y), 0.0),
        ..Default::default()
    }
}

fn plate() -> Result<PassiveBody, manipulation::ManipulationError> {
    PassiveBody::uniform_prism(
        ConvexShape::rectangle(1.0e-3, 0.8e-3)?,
        100e-6,
        1190.0,
        1e-3,
        3.0,
        0.3,
        0.15,
    )
}

fn robot(x: f64, y: f64, force: f64) -> Result<SolverBody, manipulation::ManipulationError> {
    let mut r = SolverBody::robot(
        ConvexShape::rectangle(300e-6, 300e-6)?,
        at(x, y),
        1.27e-5,
        2.5e-13,
        1.435e-6,
        0.3,
        0.15,
    );
    r.applied_force_n = Vec2::new(force, 0.0);
    Ok(r)
}

#[test]
fn body_pushed_against_a_wall_stays_put_without_penetrating()
-> Result<(), Box<dyn std::error::Error>> {
    // Plate touching a wall at x = 0.5 mm; the robot 20 um behind it, driven hard (10x breakaway).
    let wall = StaticObstacle::aabb(Vec2::new(0.5e-3, -2e-3), Vec2::new(0.6e-3, 2e-3))?;
    let p = plate()?;
    let mut world = ContactWorld {
        bodies: vec![
            robot(-0.67e-3, 0.0, 5e-6)?,
            SolverBody::passive(&p, at(0.0, 0.0)),
        ],
        obstacles: vec![wall],
    };
    let solver = QuasiStaticSolver::new(SolverConfig::default())?;
    let tol = solver.config.penetration_tolerance_m;
    for k in 0..100 {
        world.bodies[0].applied_torque_n_m = -1e-11 * world.bodies[0].state.pose.heading_rad;
        let report = solver.step(&mut world, 0.01)?;
        assert!(
            report.max_penetration_m <= tol,
            "step {k}: {}",
            report.max_penetration_m
        );
        if k > 5 {
            // Once the gap is closed everything rests: the wall takes the whole push.
            assert!(
                world.bodies[1].state.v_world.length() < 1e-9,
                "{:?}",
                world.bodies[1].state
            );
            assert!(world.bodies[0].state.v_world.length() < 1e-9);
            let wall_force: Vec2 = report
                .pair_forces
                .iter()
                .filter(|f| matches!(f.other, manipulation::Other::Obstacle(0)))
                .map(|f| f.force_on_body_n)
                .sum();
            // The push minus what static friction may hold, at most: between F - mu_s N_total and F.
            assert!(wall_force.x < 0.0 && -wall_force.x <= 5e-6 * (1.0 + 1e-6));
        }
    }
    let x = world.bodies[1].state.pose.p_world.x;
    assert!(
        (x - 0.0).abs() <= tol,
        "the plate stayed against the wall: {x}"
    );
    Ok(())
}

#[test]
fn off_centre_push_rotates_with_the_sign_of_the_torque() -> Result<(), Box<dyn std::error::Error>> {
    let solver = QuasiStaticSolver::new(SolverConfig::default())?;
    for (offset, sign) in [(0.3e-3, -1.0), (-0.3e-3, 1.0)] {
        // Robot below/above the plate's centre line pushing +x: torque r x F = -offset F.
        let p = plate()?;
        let mut world = ContactWorld {
            bodies: vec![
                robot(-0.65e-3, offset, 1.5e-6)?,
                SolverBody::passive(&p, at(0.0, 0.0)),
            ],
            obstacles: vec![],
        };
        // The equivalent-sphere rotational drag is small (the plate turns at tens of rad/s), so a
        // few milliseconds show the sign while the robot is still on the face.
        for _ in 0..3 {
            world.bodies[0].applied_torque_n_m = -1e-11 * world.bodies[0].state.pose.heading_rad;
            let report = solver.step(&mut world, 1e-3)?;
            assert!(!report.tolerance_exceeded);
            let torque = report.contact_torque_n_m[1];
            let omega = world.bodies[1].state.omega_rad_s;
            assert!(torque * sign > 0.0, "torque {torque} for offset {offset}");
            assert!(omega * sign > 0.0, "omega {omega} for offset {offset}");
        }
        assert!(world.bodies[1].state.pose.heading_rad * sign > 1e-3);
        assert!(world.bodies[1].state.pose.p_world.x > 0.0);
    }
    Ok(())
}
