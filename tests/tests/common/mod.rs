//! What the end-to-end tests share: loading a shipped scenario, and the checks every run of a
//! shipped scenario must pass.
#![allow(clippy::unwrap_used, dead_code)]

use std::path::PathBuf;

use sim_runner::scenario::Scenario;
use sim_runner::sim::Summary;

/// A scenario of `scenarios/`, by file name.
pub fn shipped(file: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(file);
    Scenario::load(&path).unwrap().0
}

/// Runs `base` with `seed` and checks it succeeded with no collision, no limit violation and no
/// current above `max_current_a`.
pub fn clean_run(base: &Scenario, seed: u64, max_current_a: f64) -> sim_runner::sim::RunOutput {
    let mut s = base.clone();
    s.seed = seed;
    let run = sim_runner::sim::run(&s, |_| {}).unwrap();
    let m: &Summary = &run.summary;
    assert!(m.success, "seed {seed}: {m:#?}");
    assert_eq!(m.collisions, 0, "seed {seed}");
    assert_eq!(m.current_limit_violations, 0, "seed {seed}");
    assert!(m.max_current_a <= max_current_a, "seed {seed}");
    run
}

/// Checks that no robot's reference ran ahead of its robot faster than `base`'s cruise speed
/// over `run`, from one path to the next too (`regression_a_completed_move_does_not_jump_the_reference`:
/// projected onto a new path, it jumped to the path's start).
pub fn assert_reference_keeps_to_cruise(
    base: &Scenario,
    run: &sim_runner::sim::RunOutput,
    seed: u64,
) {
    let cruise_step = base.reference.speed_um_s * 1e-6 / base.rates.control_hz;
    let (step, at) =
        magnav_tests::largest_reference_step_away(&run.trace, run.summary.robots.len());
    assert!(
        step <= cruise_step * (1.0 + 1e-9),
        "seed {seed} t {at}: {step} m"
    );
}
