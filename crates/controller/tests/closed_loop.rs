//! Closed-loop tests: the controller drives the dynamics model through an ideal allocator.
//!
//! The controller's force is applied directly (optionally clamped to a largest force, as a
//! saturating allocator would), the tracker adds N(0, sigma) noise per axis from a seeded
//! ChaCha8 generator, and the world integrates 10 substeps per 10 ms control period.
#![allow(clippy::unwrap_used)]

use controller::{
    AntiWindup, AppliedLoads, DynamicsConfig, PidConfig, PidController, PlantModel, RobotDynamics,
    suggest_config,
};
use magnav_core::{ControlInput, Controller, Pose2, RobotState, Vec2, Vec3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::Normal;

const PERIOD_S: f64 = 0.01;
const SUBSTEPS: u32 = 10;
const SIGMA_M: f64 = 20e-6;

/// A timed reference: a polyline of waypoints traversed at constant speed, then held.
struct Reference {
    waypoints: Vec<Vec2>,
    speed_m_s: f64,
}

impl Reference {
    /// Position and velocity at time `t_s`.
    fn at(&self, t_s: f64) -> (Vec2, Vec2) {
        let mut remaining = t_s * self.speed_m_s;
        for w in self.waypoints.windows(2) {
            let seg = w[1] - w[0];
            let len = seg.length();
            if remaining < len {
                let dir = seg / len;
                return (w[0] + dir * remaining, dir * self.speed_m_s);
            }
            remaining -= len;
        }
        (*self.waypoints.last().unwrap(), Vec2::ZERO)
    }

    fn duration_s(&self) -> f64 {
        let len: f64 = self
            .waypoints
            .windows(2)
            .map(|w| (w[1] - w[0]).length())
            .sum();
        len / self.speed_m_s
    }
}

/// A grid path as a planner returns it: 8-connected moves on a 100 um grid.
fn grid_path() -> Vec<Vec2> {
    let cell = 100e-6;
    let cells = [
        (0, 0),
        (1, 0),
        (2, 0),
        (3, 1),
        (4, 2),
        (4, 3),
        (4, 4),
        (3, 5),
        (2, 5),
        (1, 5),
        (0, 4),
    ];
    cells
        .iter()
        .map(|&(x, y)| Vec2::new(f64::from(x) * cell, f64::from(y) * cell))
        .collect()
}

/// What one closed-loop run measured.
#[derive(Debug)]
struct Run {
    rms_m: f64,
    max_m: f64,
    final_error_m: f64,
    max_integral_n: f64,
    t_max_s: f64,
    max_after_settle_m: f64,
    overshoot_m: f64,
}

#[allow(clippy::too_many_arguments)] // a test harness: every knob is one scenario axis
/// Runs the loop for `duration_s`; `max_alloc_n` clamps the applied force (a saturating
/// allocator) and is reported back to the controller as the achieved force.
fn run(
    period_s: f64,
    dynamics: &RobotDynamics,
    controller: &mut PidController,
    reference: &Reference,
    duration_s: f64,
    max_alloc_n: f64,
    seed: u64,
    settle_s: f64,
    start: Option<Vec2>,
) -> Run {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, SIGMA_M).unwrap();
    let p0 = start.unwrap_or(reference.at(0.0).0);
    let mut state = RobotState {
        pose: Pose2::new(p0, 0.0),
        ..RobotState::default()
    };
    let mut achieved: Option<Vec2> = None;
    let (mut sum_sq, mut max_m, mut n, mut max_integral_n) = (0.0, 0.0_f64, 0u32, 0.0_f64);
    let mut t_max_s = 0.0;
    let mut max_after_settle_m = 0.0_f64;
    // How far the robot passes the final waypoint along the direction it came from.
    let approach = (reference.at(f64::INFINITY).0 - p0).normalize_or_zero();
    let mut overshoot_m = 0.0_f64;
    let ticks = (duration_s / period_s).round() as u32;
    for k in 0..ticks {
        let t = f64::from(k) * period_s;
        let (r, v_ref) = reference.at(t);
        let err = (state.pose.p_world - r).length();
        sum_sq += err * err;
        if t >= settle_s {
            max_after_settle_m = max_after_settle_m.max(err);
        }
        if err > max_m {
            max_m = err;
            t_max_s = t;
        }
        n += 1;
        let measured = state.pose.p_world + Vec2::new(rng.sample(noise), rng.sample(noise));
        let out = controller
            .command(&ControlInput {
                t_s: t,
                measured_p_world: measured,
                reference_p_world: r,
                reference_v_world: v_ref,
                achieved_force_world: achieved,
            })
            .unwrap();
        let mut f = out.force_world;
        if f.length() > max_alloc_n {
            f *= max_alloc_n / f.length();
        }
        achieved = Some(f);
        let (r_end, _) = reference.at(f64::INFINITY);
        overshoot_m = overshoot_m.max((state.pose.p_world - r_end).dot(approach));
        max_integral_n = max_integral_n.max(controller.integral_n().length());
        let loads = AppliedLoads {
            force_world: Vec3::new(f.x, f.y, 0.0),
            torque_z: 0.0,
        };
        state = dynamics.step(&state, &loads, period_s, SUBSTEPS).unwrap();
    }
    let (r_end, _) = reference.at(duration_s);
    Run {
        rms_m: (sum_sq / f64::from(n)).sqrt(),
        max_m,
        final_error_m: (state.pose.p_world - r_end).length(),
        max_integral_n,
        t_max_s,
        max_after_settle_m,
        overshoot_m,
    }
}

/// Error statistics over seeds of the grid-path tracking run, after `settle_s`.
struct Tracking {
    rms_m: f64,
    max_m: f64,
    max_after_settle_m: f64,
    final_m: f64,
}

fn tracking(config: DynamicsConfig, period_s: f64, settle_s: f64, label: &str) -> Tracking {
    let dynamics = RobotDynamics::new(config).unwrap();
    let plant = PlantModel::from_dynamics(&dynamics);
    let pid = suggest_config(&plant, period_s, SIGMA_M, 1e-6).unwrap();
    let reference = Reference {
        waypoints: grid_path(),
        speed_m_s: 1e-3,
    };
    let duration = reference.duration_s() + 2.0;
    let mut out = Tracking {
        rms_m: 0.0,
        max_m: 0.0,
        max_after_settle_m: 0.0,
        final_m: 0.0,
    };
    for seed in 0..4 {
        let mut c = PidController::new(pid).unwrap();
        let r = run(
            period_s,
            &dynamics,
            &mut c,
            &reference,
            duration,
            f64::INFINITY,
            seed,
            settle_s,
            None,
        );
        println!(
            "{label} seed {seed}: RMS {:.2} um, max {:.2} um at {:.2} s, max after {settle_s} s {:.2} um, final {:.2} um",
            r.rms_m * 1e6,
            r.max_m * 1e6,
            r.t_max_s,
            r.max_after_settle_m * 1e6,
            r.final_error_m * 1e6
        );
        out.rms_m = out.rms_m.max(r.rms_m);
        out.max_m = out.max_m.max(r.max_m);
        out.max_after_settle_m = out.max_after_settle_m.max(r.max_after_settle_m);
        out.final_m = out.final_m.max(r.final_error_m);
    }
    println!(
        "{label} worst over seeds: RMS {:.2} um, max {:.2} um, max after settling {:.2} um, final {:.2} um",
        out.rms_m * 1e6,
        out.max_m * 1e6,
        out.max_after_settle_m * 1e6,
        out.final_m * 1e6
    );
    out
}

#[test]
fn pi_tracks_waypoints_of_the_four_coil_robot_within_three_sigma_with_friction() {
    let t = tracking(
        DynamicsConfig::four_coil_robot(),
        PERIOD_S,
        0.0,
        "4-coil SU-8/Ni @100 Hz",
    );
    assert!(t.rms_m < SIGMA_M, "RMS {} m", t.rms_m);
    assert!(t.max_m < 3.0 * SIGMA_M, "max {} m", t.max_m);
    assert!(t.final_m < 3.0 * SIGMA_M, "final {} m", t.final_m);
}

/// At 100 Hz the NdFeB robot cannot break loose gently: the smallest impulse that overcomes
/// stiction, (mu_s - mu_k) N T, throws it ahead by about (mu_s - mu_k) N T^2 / m over the
/// breakaway tick and the braking tick (124 um), so the 3-sigma target of the brief is NOT met
/// by this robot with the seed's Table 1 friction at 100 Hz: this run characterises it (the
/// numbers are printed) and asserts only that the pulse-and-coast steps bring it to within
/// half a throw plus 3 sigma of its last waypoint.
#[test]
fn microcoil_robot_at_100_hz_ends_within_half_a_stiction_throw() {
    let config = DynamicsConfig::microcoil_robot();
    let dynamics = RobotDynamics::new(config.clone()).unwrap();
    let plant = PlantModel::from_dynamics(&dynamics);
    let t = tracking(config, PERIOD_S, 0.1, "64-coil NdFeB @100 Hz");
    let throw_m = (1.02 * plant.static_friction_n - plant.kinetic_friction_n) * PERIOD_S.powi(2)
        / plant.inertial_mass_kg;
    println!(
        "64-coil NdFeB @100 Hz: breakaway throw estimate {:.2} um",
        throw_m * 1e6
    );
    assert!(
        t.final_m < 0.5 * throw_m + 3.0 * SIGMA_M,
        "final {} m",
        t.final_m
    );
}

/// At 200 Hz the throw is four times smaller and the NdFeB robot tracks within 3 sigma.
#[test]
fn pid_tracks_waypoints_of_the_microcoil_robot_within_three_sigma_at_200_hz() {
    let t = tracking(
        DynamicsConfig::microcoil_robot(),
        PERIOD_S / 2.0,
        0.0,
        "64-coil NdFeB @200 Hz",
    );
    assert!(t.max_m < 3.0 * SIGMA_M, "max {} m", t.max_m);
    assert!(t.final_m < 3.0 * SIGMA_M, "final {} m", t.final_m);
}

/// Where the force saturates.
#[derive(Clone, Copy, Debug)]
enum Saturation {
    /// The controller bounds its own output.
    Controller,
    /// The allocator clips the force and reports what it achieved.
    Allocator,
}

/// A 1 mm step with the force bounded to what gives a terminal speed of 1.3 mm/s: returns the run.
fn saturated_step(anti_windup: AntiWindup, where_: Saturation) -> Run {
    let dynamics = RobotDynamics::new(DynamicsConfig::four_coil_robot()).unwrap();
    let plant = PlantModel::from_dynamics(&dynamics);
    let f_max = 1.3e-3 * plant.drag_n_s_per_m;
    let mut pid: PidConfig = suggest_config(&plant, PERIOD_S, SIGMA_M, f64::INFINITY).unwrap();
    pid.anti_windup = anti_windup;
    let alloc_max = match where_ {
        Saturation::Controller => {
            pid.max_force_n = f_max;
            f64::INFINITY
        }
        Saturation::Allocator => f_max,
    };
    let mut c = PidController::new(pid).unwrap();
    let target = Vec2::new(1e-3, 0.0);
    let reference = Reference {
        waypoints: vec![target],
        speed_m_s: 1e-3,
    };
    run(
        PERIOD_S,
        &dynamics,
        &mut c,
        &reference,
        3.0,
        alloc_max,
        7,
        0.0,
        Some(Vec2::ZERO),
    )
}

#[test]
fn anti_windup_keeps_the_integral_bounded_and_the_overshoot_small() {
    let dynamics = RobotDynamics::new(DynamicsConfig::four_coil_robot()).unwrap();
    let plant = PlantModel::from_dynamics(&dynamics);
    let pid = suggest_config(&plant, PERIOD_S, SIGMA_M, f64::INFINITY).unwrap();
    // One tick of integration of the initial 1 mm error: all a protected integral may gain
    // before the first saturation is seen.
    let one_tick_n = pid.gains.ki_n_per_m_s * 1e-3 * PERIOD_S;
    for where_ in [Saturation::Controller, Saturation::Allocator] {
        let none = saturated_step(AntiWindup::None, where_);
        println!("{where_:?} / none: {none:?}");
        for aw in [
            AntiWindup::Clamping,
            AntiWindup::BackCalculation {
                tracking_time_s: 0.1,
            },
        ] {
            let r = saturated_step(aw, where_);
            println!("{where_:?} / {aw:?}: {r:?}");
            assert!(
                r.max_integral_n <= 2.0 * one_tick_n + 10e-9,
                "{where_:?} {aw:?}: integral {} N",
                r.max_integral_n
            );
            assert!(
                r.overshoot_m < 3.0 * SIGMA_M,
                "{where_:?} {aw:?}: overshoot {} m",
                r.overshoot_m
            );
            assert!(r.final_error_m < 3.0 * SIGMA_M);
            assert!(none.max_integral_n > 5.0 * r.max_integral_n);
            assert!(none.overshoot_m > r.overshoot_m);
        }
    }
}
