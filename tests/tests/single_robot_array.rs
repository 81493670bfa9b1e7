//! One NdFeB robot crosses the 8 x 8 microcoil array (the microcoil half of the seed's Fig. 8):
//! it reaches its goal for several seeds with no collision and no current beyond 1 A.
#![allow(clippy::unwrap_used)]

mod common;

#[test]
fn one_ndfeb_robot_crosses_the_array_for_several_seeds() {
    let base = common::shipped("single_robot_64coil.ron");
    for seed in [1, 2, 3] {
        let run = common::clean_run(&base, seed, 1.0);
        let m = &run.summary;
        // With the film drag the robot creeps instead of being thrown a cell per tick
        // (measured 41-74 um over seeds 1-8; 250 um before the film was modelled).
        assert!(
            m.robots[0].rms_tracking_error_m < 100e-6,
            "seed {seed}: {:?}",
            m.robots[0]
        );
    }
}
