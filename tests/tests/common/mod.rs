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
