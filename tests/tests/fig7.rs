//! The seed's Fig. 7 end to end: one nickel robot under the 4-coil system reaches its goal
//! around two walls under 20 um tracking noise, for several seeds, and replays bit for bit.
#![allow(clippy::unwrap_used)]

mod common;

use sim_runner::scenario::Scenario;

fn fig7() -> Scenario {
    common::shipped("fig7_single_robot_4coil.ron")
}

#[test]
fn fig7_reaches_the_goal_for_several_seeds() {
    let base = fig7();
    for seed in [1, 2, 3] {
        let run = common::clean_run(&base, seed, 5.0);
        let r = &run.summary.robots[0];
        // 3.5 sigma of the tracking noise, RMS over the run.
        assert!(r.rms_tracking_error_m < 70e-6, "seed {seed}: {r:?}");
        // Across D* Lite's replans too (it jumped up to 123 um to a cell's centre).
        common::assert_reference_keeps_to_cruise(&base, &run, seed);
    }
}

#[test]
fn same_seed_same_trace_other_seed_other_noise() {
    let mut s = fig7();
    s.duration_s = 2.0;
    let a = sim_runner::sim::run(&s, |_| {}).unwrap();
    let b = sim_runner::sim::run(&s, |_| {}).unwrap();
    assert_eq!(a.trace.len(), b.trace.len());
    for (x, y) in a.trace.iter().zip(&b.trace) {
        assert_eq!(x.x_m.to_bits(), y.x_m.to_bits());
        assert_eq!(x.meas_y_m.to_bits(), y.meas_y_m.to_bits());
    }
    s.seed += 1;
    let c = sim_runner::sim::run(&s, |_| {}).unwrap();
    assert_ne!(a.trace[0].meas_x_m.to_bits(), c.trace[0].meas_x_m.to_bits());
}
