//! The seed's Fig. 9 end to end: three NdFeB robots on a 20 x 16 microcoil array push a
//! non-magnetic SU-8 plate as a formation around two obstacles (two turns of the route) to its
//! goal under 20 um tracking noise, for several seeds, without any robot touching an obstacle.
#![allow(clippy::unwrap_used)]

mod common;

use magnav_tests::closest_robots;

#[test]
fn fig9_formation_pushes_the_object_to_its_goal_for_two_seeds() {
    let base = common::shipped("fig9_formation_push.ron");
    let spec = base.object.clone().unwrap();
    // Two seeds, one per core (each is a push of ~7000 ticks, half a minute on this machine).
    // Seeds 1-12 all succeed (docs/runner.md, "Session 7"). Seeds 1, 4, 5 and 7 failed at coil
    // column crossings once the world's substeps were fixed and before the allocation's
    // stiffness penalty; seed 6 threw a robot off the array's edge before both.
    let runs: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = [1u64, 2]
            .into_iter()
            .map(|seed| {
                let mut s = base.clone();
                s.seed = seed;
                scope.spawn(move || (seed, sim_runner::sim::run(&s, |_| {}).unwrap()))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (seed, run) in runs {
        let m = &run.summary;
        let o = m.object.as_ref().unwrap();
        println!(
            "seed {seed}: error {:.0} um, heading {:.2} deg, done {:?} s, formation {:.0} um, \
             RMSE {:.0} um, {:.0} J ({:.1} W), saturated {:.1} %",
            o.final_error_m * 1e6,
            o.final_heading_error_rad.to_degrees(),
            o.completion_time_s,
            o.max_formation_error_m * 1e6,
            o.path_rmse_m * 1e6,
            m.energy_j,
            m.energy_j / m.sim_time_s,
            m.saturated_fraction * 100.0
        );
        assert!(m.success, "seed {seed}: {m:#?}");
        assert!(o.success, "seed {seed}: {o:#?}");
        assert_eq!(o.robot_obstacle_collisions, 0, "seed {seed}");
        assert_eq!(m.current_limit_violations, 0, "seed {seed}");
        assert!(m.max_current_a <= 1.0, "seed {seed}");
        assert_eq!(
            o.route_turns, 2,
            "seed {seed}: the obstacles force two turns"
        );
        // The final pose is the truth, not the tracker's estimate: within the stated
        // tolerances (measured on seeds 1-12: 72-98 um, under 0.55 deg).
        assert!(
            o.final_error_m <= spec.tolerance.position_um * 1e-6,
            "seed {seed}: {o:#?}"
        );
        assert!(
            o.final_heading_error_rad.abs() <= spec.tolerance.heading_deg.to_radians(),
            "seed {seed}: {o:#?}"
        );
        // Engaged pushers stay near their touching slots (measured on seeds 1-12: 251-464 um at
        // the peaks). Most of the time they are within a few tens of um; the peaks are throws of
        // a pusher away from the face, when the currents allocated at the estimated pose push
        // harder and elsewhere at the true one; a pusher thrown past the face's corner goes back
        // round (0-1 times a run on seeds 1-12 with session 7's code, 1-5 on seeds 3-6 with
        // session 8's; 13-25 before session 7).
        assert!(o.max_formation_error_m < 1.2e-3, "seed {seed}: {o:#?}");
        // Three robots average less than 20 W (measured on seeds 1-12: 15.8-16.4 W; ~48 W before
        // the saturation margin and the power budget, docs/runner.md).
        let watts = m.energy_j / m.sim_time_s;
        assert!(watts < 20.0, "seed {seed}: {watts} W");
        // The object follows its planned route closely (measured RMSE on seeds 1-12: 3-15 um).
        assert!(o.path_rmse_m < 50e-6, "seed {seed}: {o:#?}");
        // Done in 68-75 s on seeds 1-12 (74-84 s on seeds 1-5 before session 7).
        let done = o.completion_time_s.unwrap();
        assert!(done < base.duration_s, "seed {seed}: {o:#?}");
        // The plate never touches an obstacle on the way.
        assert_eq!(o.object_obstacle_contacts, 0, "seed {seed}");
        // The object never moved through an obstacle and the solver kept every overlap
        // below its stated 0.5 um tolerance.
        assert!(o.max_penetration_m < 0.5e-6, "seed {seed}: {o:#?}");
        // Robots stay apart (measured on seeds 1-12: closest 692-856 um centre to centre; at 550 um two NdFeB
        // robots repel with ~4 uN, several times what the coils make).
        let (d, at) = closest_robots(&run.trace, m.robots.len());
        assert!(d > 550e-6, "seed {seed} t {at}: {d} m");
    }
}
