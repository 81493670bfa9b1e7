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
        // With the film drag the robot creeps instead of being thrown a cell per tick
        // (measured 41-74 um over seeds 1-8; 250 um before the film was modelled).
        assert!(
            m.robots[0].rms_tracking_error_m < 100e-6,
            "seed {seed}: {:?}",
            m.robots[0]
        );
    }
}
