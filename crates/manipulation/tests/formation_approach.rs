//! Robots reach their first slots autonomously from arbitrary starts, one at a time, without
//! touching each other, the object or an obstacle.

mod common;

use manipulation::formation::Phase;
use proptest::prelude::*;

/// Regression, found by the property test below on one of its random inputs: the robot starting
/// at (0.625, 2.13) mm held still beside the top slot while the robot assigned to that slot moved
/// first (farthest first); the slot lies 0.24 mm from the holder, a few um more than touching
/// plus the clearance, and the mover's overshoot touched it. A robot whose target is crowded by
/// a holder now waits until that holder has gone to its own slot.
#[test]
fn regression_approach_from_a_start_beside_another_robots_slot() {
    let arena = common::arena().unwrap_or_else(|e| panic!("{e}"));
    let starts = [
        common::v(0.625, 2.13),
        common::v(0.3, 3.15),
        common::v(0.3, 0.3),
    ];
    let run =
        common::run(&arena, &starts, 1500, |p| p == Phase::Push).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(run.robot_obstacle_contacts, 0);
    assert_eq!(run.robot_robot_contacts, 0);
}

/// Regression (test harness), found by the random cases below: a run to `Push` simulated the
/// tick that entered it, in which a robot that had just arrived at its pre-contact slot (124 um
/// from the face) covered 106 um towards its pushing reference and nudged the object by 0.13 um,
/// so "nobody pushed the object on the way" failed on the last arrival, not on a transit.
#[test]
fn regression_a_run_to_push_ends_before_the_first_push_tick() {
    let arena = common::arena().unwrap_or_else(|e| panic!("{e}"));
    let starts = [
        common::v(0.3, 0.3),
        common::v(0.796, 1.926),
        common::v(2.511, 2.012),
    ];
    let run =
        common::run(&arena, &starts, 1500, |p| p == Phase::Push).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(run.phases.last().copied(), Some(Phase::Push));
    assert_eq!(run.robot_obstacle_contacts, 0);
    assert_eq!(run.robot_robot_contacts, 0);
    assert!(
        (run.object.p_world - arena.start).length() < 1e-9,
        "{:?}",
        run.object.p_world
    );
}

proptest! {
    // Fresh random cases on every run (a failure is kept as its own regression test, as above).
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn approach_from_random_starts_is_collision_free(
        // Free area left of and below the object: x in 0.3..3.0 mm, y in 0.3..3.3 mm, away from it.
        xs in prop::array::uniform3(0.3..2.8f64), ys in prop::array::uniform3(0.3..3.3f64),
    ) {
        let arena = common::arena().unwrap_or_else(|e| panic!("{e}"));
        let starts: Vec<_> = xs.iter().zip(&ys).map(|(&x, &y)| common::v(x, y)).collect();
        // Keep starts off the object (1.0..2.05 x 1.15..2.1 mm with margin) and off each other.
        let object_lo = common::v(0.8, 0.95);
        let object_hi = common::v(2.25, 2.3);
        for (i, s) in starts.iter().enumerate() {
            prop_assume!(!(s.x > object_lo.x && s.x < object_hi.x && s.y > object_lo.y && s.y < object_hi.y));
            for t in &starts[..i] {
                prop_assume!((*s - *t).length() > 0.4e-3);
            }
        }
        let run = common::run(&arena, &starts, 1500, |p| p == Phase::Push).unwrap_or_else(|e| panic!("{e}"));
        prop_assert_eq!(run.phases.last().copied(), Some(Phase::Push), "ticks {}", run.ticks);
        prop_assert_eq!(run.robot_obstacle_contacts, 0);
        prop_assert_eq!(run.robot_robot_contacts, 0);
        prop_assert!(run.max_penetration_m <= 0.5e-6);
        // Nobody pushed the object while getting there.
        prop_assert!((run.object.p_world - arena.start).length() < 1e-9, "{:?}", run.object.p_world);
    }
}
