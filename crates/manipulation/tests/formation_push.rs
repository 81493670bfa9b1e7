//! Closed loop with ideal force-controlled robots: the formation approaches from arbitrary
//! starts, pushes the object along a route with two turns, re-arranges at each turn and brings
//! it to the goal without any robot touching an obstacle.

mod common;

use manipulation::formation::Phase;

#[test]
fn formation_pushes_the_object_through_two_turns_to_the_goal()
-> Result<(), Box<dyn std::error::Error>> {
    let arena = common::arena()?;
    let starts = [
        common::v(0.5, 0.5),
        common::v(2.8, 0.4),
        common::v(0.5, 3.0),
    ];
    let run = common::run(&arena, &starts, 4000, |p| p == Phase::Done)?;
    let rmse = run.metrics.path_rmse_m(&run.route);
    let error = (run.object.p_world - arena.goal).length();
    println!(
        "ticks {} ({} s), route {:?}, phases {:?}, final error {:.1} um, heading {:.4} rad, \
         path RMSE {:.1} um, formation error {:.1} um, contact losses {}, phase ticks {:?}, \
         max penetration {:.2e} m",
        run.ticks,
        f64::from(run.ticks) * 5e-3,
        run.route,
        run.phases,
        error * 1e6,
        run.object.heading_rad,
        rmse * 1e6,
        run.metrics.max_formation_error_m * 1e6,
        run.metrics.contact_loss_events,
        run.metrics.phase_ticks,
        run.max_penetration_m,
    );
    assert_eq!(run.route.len(), 4, "two turns: {:?}", run.route);
    assert_eq!(
        run.phases,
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
    assert!(
        error <= arena.config.goal_tolerance_m,
        "object at {:?}",
        run.object.p_world
    );
    assert_eq!(
        run.robot_obstacle_contacts, 0,
        "a robot touched an obstacle"
    );
    assert_eq!(run.robot_robot_contacts, 0, "two robots touched");
    assert_eq!(run.metrics.contact_loss_events, 0);
    assert!(run.max_penetration_m <= 0.5e-6);
    assert!(rmse < 100e-6, "path RMSE {rmse}");
    // Engaged pushers stay within the push depth (and the heading correction's) of their slot.
    assert!(run.metrics.max_formation_error_m <= 2.0 * arena.config.push_depth_m);
    Ok(())
}
