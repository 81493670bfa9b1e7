//! One NdFeB robot crosses the 8 x 8 microcoil array (the microcoil half of the seed's Fig. 8):
//! it reaches its goal for several seeds with no collision and no current beyond 1 A.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use sim_runner::scenario::Scenario;

#[test]
fn one_ndfeb_robot_crosses_the_array_for_several_seeds() {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/single_robot_64coil.ron");
    let base = Scenario::load(&path).unwrap().0;
    for seed in [1, 2, 3] {
        let mut s = base.clone();
        s.seed = seed;
        let run = sim_runner::sim::run(&s, |_| {}).unwrap();
        let m = &run.summary;
        assert!(m.success, "seed {seed}: {m:#?}");
        assert_eq!(m.collisions, 0, "seed {seed}");
        assert_eq!(m.current_limit_violations, 0, "seed {seed}");
        assert!(m.max_current_a <= 1.0, "seed {seed}");
        // Stick-slip at 100 Hz: the bound is the throw (~100 um) plus noise, not 3 sigma.
        assert!(
            m.robots[0].rms_tracking_error_m < 250e-6,
            "seed {seed}: {:?}",
            m.robots[0]
        );
    }
}
