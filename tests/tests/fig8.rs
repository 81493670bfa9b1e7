//! The seed's Fig. 8 end to end: three NdFeB robots on the 8 x 8 microcoil array reach their
//! goals around the central obstacle under 20 um tracking noise, coordinated by one joint plan,
//! for several seeds; the seed's own independent scheme, on the same scenario, does not.
#![allow(clippy::unwrap_used)]

mod common;

use sim_runner::scenario::{Coordination, Scenario};

fn fig8() -> Scenario {
    common::shipped("fig8_three_robots_64coil.ron")
}

#[test]
fn fig8_coordinated_robots_reach_every_goal_for_several_seeds() {
    let s = fig8();
    for seed in [1, 2, 3] {
        let run = common::clean_run(&s, seed, 1.0);
        let m = &run.summary;
        for r in &m.robots {
            assert!(r.reached_goal, "seed {seed}: {r:?}");
            // 4 sigma of the tracking noise, RMS over the run (measured: 36-50 um).
            assert!(r.rms_tracking_error_m < 80e-6, "seed {seed}: {r:?}");
            assert!(
                r.time_to_goal_s.unwrap() < s.duration_s,
                "seed {seed}: {r:?}"
            );
        }
        // Never two robots within one coil of each other: that is what the joint plan's
        // separation guarantees, and what keeps their magnetic repulsion below friction.
        let (d, at) = magnav_tests::closest_robots(&run.trace, m.robots.len());
        assert!(d > 500e-6, "seed {seed} t {at}: {d} m");
        // From move to move too (it jumped a quarter cell, 125 um here, ahead of the robot).
        common::assert_reference_keeps_to_cruise(&s, &run, seed);
    }
}

#[test]
fn fig8_independent_planning_deadlocks_where_the_joint_plan_does_not() {
    let mut s = fig8();
    s.coordination = Coordination::Independent;
    s.seed = 1;
    let run = sim_runner::sim::run(&s, |_| {}).unwrap();
    let m = &run.summary;
    assert!(!m.success, "{m:#?}");
    // The robots are not lost: they hold, each blocked by another's keep-out zone.
    assert!(m.robots.iter().any(|r| !r.reached_goal));
    assert!(run.events.iter().any(|e| e.kind == "no_path"));
}

/// A run on tables from the process's cache (a sweep's later runs) is the run on freshly built
/// tables, bit for bit.
#[test]
fn a_run_on_cached_tables_is_the_run_on_fresh_ones() {
    let mut s = fig8();
    s.duration_s = 1.0;
    sim_runner::sim::clear_table_cache();
    let fresh = sim_runner::sim::run(&s, |_| {}).unwrap();
    let cached = sim_runner::sim::run(&s, |_| {}).unwrap();
    assert!(
        cached.summary.setup_s < fresh.summary.setup_s,
        "{} vs {}",
        cached.summary.setup_s,
        fresh.summary.setup_s
    );
    assert_eq!(fresh.trace.len(), cached.trace.len());
    for (a, b) in fresh.trace.iter().zip(&cached.trace) {
        assert_eq!(a.x_m.to_bits(), b.x_m.to_bits());
        assert_eq!(a.y_m.to_bits(), b.y_m.to_bits());
    }
}

/// Regression: with one substep a tick the next tick's thermal limits ignored the driver's
/// report, one tick old, that the guard heats with; the guard tripped at 0.54 s on every seed
/// and the robots stood still for the rest of the run. Now one substep reaches every goal, and
/// the guard never has to step in.
#[test]
fn regression_fig8_on_one_substep_a_tick_reaches_every_goal() {
    let mut s = fig8();
    s.rates.substeps = 1;
    let run = common::clean_run(&s, 8, 1.0);
    assert!(run.summary.robots.iter().all(|r| r.reached_goal));
    let guard: Vec<_> = run.events.iter().filter(|e| e.kind == "guard").collect();
    assert!(guard.is_empty(), "{guard:?}");
}
