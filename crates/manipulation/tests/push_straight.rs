//! A robot pushing a free body straight moves it straight at the speed the force balance predicts.

use magnav_core::{Pose2, Vec2};
use manipulation::{
    BodyState, ContactWorld, ConvexShape, PassiveBody, QuasiStaticSolver, SolverBody, SolverConfig,
};

fn at(x: f64, y: f64) -> BodyState {
    BodyState {
        pose: Pose2::new(Vec2::new(x, y), 0.0),
        ..Default::default()
    }
}

#[test]
fn robot_pushing_a_body_straight_moves_it_at_the_force_balance_speed()
-> Result<(), Box<dyn std::error::Error>> {
    // The 64-coil NdFeB robot (300 um cube, gamma 1.27e-5 N s/m, N = 1.435 uN) pushing a
    // 1 mm x 0.8 mm x 100 um SU-8 plate.
    let robot_shape = ConvexShape::rectangle(300e-6, 300e-6)?;
    let plate = PassiveBody::uniform_prism(
        ConvexShape::rectangle(1.0e-3, 0.8e-3)?,
        100e-6,
        1190.0,
        1.0e-3,
        3.0,
        0.3,
        0.15,
    )?;
    let (c_r, n_r) = (1.27e-5, 1.435e-6);
    let (c_b, n_b) = (plate.drag_n_s_per_m, plate.normal_load_n());
    let mu_k = 0.15;
    // Touching: the robot's front face on the plate's back face.
    let mut robot = SolverBody::robot(robot_shape, at(-650e-6, 0.0), c_r, 2.5e-13, n_r, 0.3, mu_k);
    let force = 6.0e-7;
    robot.applied_force_n = Vec2::new(force, 0.0);
    let mut world = ContactWorld {
        bodies: vec![robot, SolverBody::passive(&plate, at(0.0, 0.0))],
        obstacles: vec![],
    };
    let solver = QuasiStaticSolver::new(SolverConfig::default())?;
    let expected = (force - mu_k * (n_r + n_b)) / (c_r + c_b);
    let dt = 0.01;
    let steps = 20;
    for _ in 0..steps {
        // The field holds a real robot's heading (m x B); a weak heading spring stands in for it,
        // weak enough (k dt / c_rot = 0.4) to be stable with the load held over a step.
        world.bodies[0].applied_torque_n_m = -1e-11 * world.bodies[0].state.pose.heading_rad;
        let report = solver.step(&mut world, dt)?;
        let v_body = world.bodies[1].state.v_world;
        let v_robot = world.bodies[0].state.v_world;
        // The two move as one, straight along +x, at the predicted speed.
        assert!(
            (v_body.x - expected).abs() <= 1e-6 * expected,
            "{} vs {expected}",
            v_body.x
        );
        assert!((v_robot.x - expected).abs() <= 1e-6 * expected);
        // Lateral noise: parry's manifold normal is exact to ~1e-8.
        assert!(v_body.y.abs() <= 1e-6 * expected);
        assert!(world.bodies[1].state.omega_rad_s.abs() * 5e-4 <= 1e-6 * expected);
        assert!(!report.tolerance_exceeded);
        // The contact force balances the plate's drag and friction.
        let f_contact = report.contact_force_n[1].x;
        assert!((f_contact - (c_b * expected + mu_k * n_b)).abs() <= 1e-5 * f_contact);
    }
    let x = world.bodies[1].state.pose.p_world;
    let travelled = expected * dt * steps as f64;
    assert!(
        (x.x - travelled).abs() <= 1e-6 * travelled,
        "{x:?} vs {travelled}"
    );
    assert!(x.y.abs() < 1e-12);
    Ok(())
}
