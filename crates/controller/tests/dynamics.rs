//! Physics of the dynamics model against analytic solutions, a fine RK4 reference and
//! tabulated hydrodynamics.
#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;

use controller::{
    AppliedLoads, Drag, DragModel, DynamicsConfig, DynamicsError, Friction, Integrator,
    RobotDynamics, ShapeFactor, StepReport, WallCorrection, magnetic_torque_z,
    rotational_wall_factor, translational_wall_factor,
};
use magnav_core::{Pose2, RobotState, Vec2, Vec3, units::G0};
use proptest::prelude::*;

const T: f64 = 0.01;

fn config(ndfeb: bool) -> DynamicsConfig {
    if ndfeb {
        DynamicsConfig::microcoil_robot()
    } else {
        DynamicsConfig::four_coil_robot()
    }
}

fn robot(ndfeb: bool, friction: Friction, integrator: Integrator) -> RobotDynamics {
    let mut c = config(ndfeb);
    c.friction = friction;
    c.integrator = integrator;
    RobotDynamics::new(c).unwrap()
}

fn push(f: Vec2, fz: f64) -> AppliedLoads {
    AppliedLoads {
        force_world: Vec3::new(f.x, f.y, fz),
        torque_z: 0.0,
    }
}

fn moving(v: Vec2) -> RobotState {
    RobotState {
        v_world: v,
        ..RobotState::default()
    }
}

fn rel_close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + 1e-300
}

#[test]
fn mass_inertia_and_buoyant_weight_of_the_seed_robots() {
    // 4-coil robot: SU-8 450 x 150 x 50 um under a 0.5 um Ni film, in water.
    let d = robot(false, Friction::SEED_TABLE1, Integrator::Exact);
    let area = 450e-6 * 150e-6;
    let m = area * (50e-6 * 1190.0 + 0.5e-6 * 8908.0);
    let v = area * 50.5e-6;
    assert!(rel_close(d.mass_kg(), m, 1e-12));
    assert!(rel_close(d.mass_kg(), 4.316_895e-9, 1e-6));
    assert!(rel_close(d.buoyant_weight_n(), (m - 998.0 * v) * G0, 1e-12));
    assert!(rel_close(
        d.inertia_z_kg_m2(),
        m * (450e-6_f64.powi(2) + 150e-6_f64.powi(2)) / 12.0,
        1e-12
    ));
    assert!(rel_close(d.inertial_mass_kg(), m + 0.5 * 998.0 * v, 1e-12));
    // 64-coil robot: NdFeB 300 x 300 x 250 um.
    let d = robot(true, Friction::SEED_TABLE1, Integrator::Exact);
    let v = 300e-6 * 300e-6 * 250e-6;
    assert!(rel_close(d.mass_kg(), 7500.0 * v, 1e-12));
    assert!(rel_close(
        d.buoyant_weight_n(),
        (7500.0 - 998.0) * v * G0,
        1e-12
    ));
    // Normal load: the weight minus an upward pull, never negative.
    assert!(rel_close(
        d.normal_load_n(-1e-6),
        d.buoyant_weight_n() + 1e-6,
        1e-12
    ));
    assert_eq!(d.normal_load_n(2.0 * d.buoyant_weight_n()), 0.0);
}

#[test]
fn four_coil_inertial_time_is_below_the_control_period() {
    // The architecture's ~2.5 ms is the unbounded volume-equivalent sphere without added mass.
    let mut c = DynamicsConfig::four_coil_robot();
    c.drag = DragModel {
        drag: Drag::Stokes,
        shape: ShapeFactor::Fixed(1.0),
        wall: WallCorrection::None,
    };
    c.added_mass_coefficient = 0.0;
    let d = RobotDynamics::new(c.clone()).unwrap();
    let a = (3.0 * c.body.volume_m3() / (4.0 * PI)).cbrt();
    let tau = d.mass_kg() / (6.0 * PI * 1e-3 * a);
    assert!(rel_close(d.inertial_time_s(), tau, 1e-12));
    assert!((2.3e-3..2.6e-3).contains(&tau), "tau = {tau}");
    // The default model (shape factor, wall, added mass) is faster still, far below 10 ms.
    let d = RobotDynamics::new(DynamicsConfig::four_coil_robot()).unwrap();
    assert!(d.inertial_time_s() < 2e-3);
}

/// O'Neill's (1964) exact bipolar-coordinate drag factors for a sphere translating parallel
/// to a plane wall, as tabulated by Goldman, Cox & Brenner (1967): (h/a, F*).
const ONEILL: [(f64, f64); 7] = [
    (10.0677, 1.0591),
    (3.7622, 1.1671),
    (2.3524, 1.3010),
    (1.5431, 1.5675),
    (1.1276, 2.1255),
    (1.0453, 2.6475),
    (1.0050, 3.7863),
];

#[test]
fn translational_wall_factor_matches_oneill_within_two_percent() {
    for (h, f) in ONEILL {
        let got = translational_wall_factor(h);
        assert!(rel_close(got, f, 0.02), "h/a {h}: {got} vs {f}");
    }
}

#[test]
fn rotational_wall_factor_limits() {
    // Contact: zeta(3); far: 1 + (a/h)^3 / 8 with an O((a/h)^5) remainder.
    assert!(rel_close(rotational_wall_factor(1.0), 1.202_056_903, 1e-9));
    assert!(rel_close(
        rotational_wall_factor(1.0 + 1e-9),
        1.202_056_903,
        1e-4
    ));
    for h in [5.0, 10.0, 30.0] {
        let x = 1.0 / h;
        assert!((rotational_wall_factor(h) - (1.0 + x.powi(3) / 8.0)).abs() < x.powi(5));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn wall_factors_decrease_towards_one_with_distance(h in 1.0001f64..50.0, dh in 1e-3f64..5.0) {
        prop_assert!(translational_wall_factor(h) > translational_wall_factor(h + dh));
        prop_assert!(rotational_wall_factor(h) >= rotational_wall_factor(h + dh));
        prop_assert!(translational_wall_factor(h + dh) > 1.0);
        prop_assert!(rotational_wall_factor(h + dh) >= 1.0);
    }
}

#[test]
fn stokes_drag_is_six_pi_mu_a_times_shape_and_wall() {
    let mut c = DynamicsConfig::four_coil_robot();
    let gap = 1e-6;
    c.drag.wall = WallCorrection::EquivalentSphere { gap_m: gap };
    let d = RobotDynamics::new(c.clone()).unwrap();
    let a = c.body.volume_equivalent_radius_m();
    let expected = 6.0
        * PI
        * 1e-3
        * a
        * c.body.leith_shape_factor()
        * translational_wall_factor(1.0 + gap / a);
    assert!(rel_close(d.drag().stokes_n_s_per_m(), expected, 1e-12));
    let rot = 8.0 * PI * 1e-3 * a.powi(3) * rotational_wall_factor(1.0 + gap / a);
    assert!(rel_close(d.drag().rotational_n_m_s(), rot, 1e-12));
    // Leith's factor of a cube, by hand; the measured dynamic shape factor of cubes is 1.08
    // (Hinds, Aerosol Technology, Table 3.2): Leith's estimate is within 4 % of it.
    let mut cube = c.body.clone();
    cube.length_x_m = 100e-6;
    cube.width_y_m = 100e-6;
    cube.layers.truncate(1);
    cube.layers[0].thickness_m = 100e-6;
    let d_v = (6.0 / PI).cbrt();
    let k = ((4.0 / PI).sqrt() / d_v) / 3.0 + 2.0 * ((6.0 / PI).sqrt() / d_v) / 3.0;
    assert!(rel_close(cube.leith_shape_factor(), k, 1e-12));
    assert!(rel_close(k, 1.08, 0.04), "K = {k}");
}

#[test]
fn paper_mode_is_the_blasius_flat_plate_drag_and_warns_outside_its_range() {
    let mut c = DynamicsConfig::four_coil_robot();
    c.drag.drag = Drag::PaperFlatPlate {
        re_min: 1.0,
        re_max: 5e5,
    };
    let d = RobotDynamics::new(c.clone()).unwrap();
    let (rho, mu, l, area): (f64, f64, f64, f64) = (998.0, 1e-3, 450e-6, 450e-6 * 150e-6);
    // Inside Blasius' range: F = 0.664 A sqrt(rho mu / L) v^1.5.
    let v = 5.0; // Re_L = 2245
    let eval = d.drag().translational(v);
    let f = 0.664 * area * (rho * mu / l).sqrt() * v.powf(1.5);
    assert!(rel_close(eval.gamma_n_s_per_m * v, f, 1e-12));
    assert!(!eval.clamped && !eval.outside_validity);
    // At the robots' speeds (Re_L ~ 2 at 5 mm/s) it is outside its validity; below re_min
    // (here 1, i.e. 2.2 mm/s) it also clamps.
    let slow = d.drag().translational(5e-3);
    assert!(slow.outside_validity && !slow.clamped);
    let slower = d.drag().translational(1e-4);
    assert!(slower.clamped && slower.reynolds == 1.0);
    // The warning reaches the step report.
    let (_, report) = d
        .step_with_report(&moving(Vec2::new(1e-3, 0.0)), &push(Vec2::ZERO, 0.0), T, 4)
        .unwrap();
    assert!(report.drag_outside_validity_substeps > 0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// No force: kinetic energy never increases, and with friction the robot stops at the
    /// analytic time and distance of m v' = -mu_k N - gamma v.
    #[test]
    fn coasting_robot_stops_and_its_energy_only_decreases(
        ndfeb in any::<bool>(),
        with_friction in any::<bool>(),
        speed in 1e-5f64..1e-2,
        angle in -PI..PI,
        substeps in 1u32..9,
    ) {
        let friction = if with_friction { Friction::SEED_TABLE1 } else { Friction::NONE };
        let d = robot(ndfeb, friction, Integrator::Exact);
        let dir = Vec2::from_angle(angle);
        let mut s = moving(dir * speed);
        let mut ke = s.v_world.length_squared();
        let steps = 60;
        for _ in 0..steps {
            s = d.step(&s, &push(Vec2::ZERO, 0.0), T, substeps).unwrap();
            let ke1 = s.v_world.length_squared();
            prop_assert!(ke1 <= ke * (1.0 + 1e-12));
            ke = ke1;
        }
        let m = d.inertial_mass_kg();
        let gamma = d.drag().stokes_n_s_per_m();
        let tau = m / gamma;
        let t_end = f64::from(steps) * T;
        let travelled = s.pose.p_world.dot(dir);
        if with_friction {
            let f_k = 0.15 * d.buoyant_weight_n();
            let t_stop = tau * (1.0 + speed * gamma / f_k).ln();
            prop_assert!(t_stop < t_end);
            prop_assert_eq!(s.v_world, Vec2::ZERO);
            let x_stop = tau * (speed - f_k / gamma * (1.0 + speed * gamma / f_k).ln());
            prop_assert!(rel_close(travelled, x_stop, 1e-9), "{} vs {}", travelled, x_stop);
        } else {
            let decay = (-t_end / tau).exp();
            // Karnopp's dead band ends the exponential tail at v_stick: at most v_stick tau lost.
            let band = Friction::NONE.stick_speed_m_s * tau;
            prop_assert!((s.v_world.length() - speed * decay).abs() <= 1e-9 * speed);
            let x = speed * tau * (1.0 - decay);
            prop_assert!((travelled - x).abs() <= 1e-9 * x + band, "{} vs {}", travelled, x);
        }
        prop_assert!((s.pose.p_world - dir * travelled).length() <= 1e-12 * travelled.abs() + 1e-18);
    }

    /// Below mu_s N a resting robot never moves, whatever the direction or the vertical force.
    #[test]
    fn resting_robot_below_static_friction_never_moves(
        ndfeb in any::<bool>(),
        ratio in 0.0f64..0.999,
        angle in -PI..PI,
        lift in -1.0f64..0.9,
        substeps in 1u32..9,
        overdamped in any::<bool>(),
    ) {
        let integrator = if overdamped { Integrator::Overdamped } else { Integrator::Exact };
        let d = robot(ndfeb, Friction::SEED_TABLE1, integrator);
        let fz = lift * d.buoyant_weight_n();
        let f_s = 0.3 * d.normal_load_n(fz);
        let loads = push(Vec2::from_angle(angle) * (ratio * f_s), fz);
        let start = RobotState {
            pose: Pose2::new(Vec2::new(1e-3, -2e-3), 0.3),
            ..RobotState::default()
        };
        let mut s = start;
        for _ in 0..20 {
            let (next, report) = d.step_with_report(&s, &loads, T, substeps).unwrap();
            prop_assert_eq!(report.stuck_substeps, substeps);
            s = next;
        }
        prop_assert_eq!(s, start);
    }

    /// Above mu_s N the robot breaks loose and follows x(t) = v_inf (t - tau (1 - e^(-t/tau)))
    /// to the terminal speed v_inf = (F - mu_k N) / gamma; the overdamped integrator moves at
    /// v_inf from the start, so the two differ by the inertial lag v_inf tau.
    #[test]
    fn robot_above_static_friction_reaches_the_terminal_speed(
        ndfeb in any::<bool>(),
        ratio in 1.01f64..100.0,
        angle in -PI..PI,
        substeps in 1u32..9,
    ) {
        let exact = robot(ndfeb, Friction::SEED_TABLE1, Integrator::Exact);
        let od = robot(ndfeb, Friction::SEED_TABLE1, Integrator::Overdamped);
        let n = exact.normal_load_n(0.0);
        let f = ratio * 0.3 * n;
        let dir = Vec2::from_angle(angle);
        let loads = push(dir * f, 0.0);
        let (mut s, mut s_od) = (RobotState::default(), RobotState::default());
        let steps = 100;
        for _ in 0..steps {
            s = exact.step(&s, &loads, T, substeps).unwrap();
            s_od = od.step(&s_od, &loads, T, substeps).unwrap();
        }
        let gamma = exact.drag().stokes_n_s_per_m();
        let tau = exact.inertial_time_s();
        let v_inf = (f - 0.15 * n) / gamma;
        let t = f64::from(steps) * T;
        prop_assert!((s.v_world - dir * v_inf).length() <= 1e-9 * v_inf);
        let x = v_inf * (t - tau * (1.0 - (-t / tau).exp()));
        prop_assert!((s.pose.p_world - dir * x).length() <= 1e-9 * x);
        prop_assert!((s_od.pose.p_world - dir * (v_inf * t)).length() <= 1e-12 * v_inf * t);
        let lag = (s_od.pose.p_world - s.pose.p_world).length();
        prop_assert!(rel_close(lag, v_inf * tau, 1e-6), "{} vs {}", lag, v_inf * tau);
    }
}

#[test]
fn a_lifted_robot_has_no_friction() {
    let d = robot(true, Friction::SEED_TABLE1, Integrator::Exact);
    let lift = 1.5 * d.buoyant_weight_n();
    let f = 1e-12; // far below mu_s W
    let mut s = RobotState::default();
    for _ in 0..100 {
        s = d.step(&s, &push(Vec2::new(f, 0.0), lift), T, 4).unwrap();
    }
    let v_inf = f / d.drag().stokes_n_s_per_m();
    assert!(rel_close(s.v_world.x, v_inf, 1e-9));
}

/// A fixed-step RK4 of m v' = F - gamma v, I w' = tau - gamma_r w: an independent oracle.
fn rk4(d: &RobotDynamics, s: RobotState, loads: &AppliedLoads, t: f64, n: u32) -> RobotState {
    let (m, g) = (d.inertial_mass_kg(), d.drag().stokes_n_s_per_m());
    let (i, gr) = (d.inertia_z_kg_m2(), d.drag().rotational_n_m_s());
    let f = loads.force_xy();
    let h = t / f64::from(n);
    let deriv = |v: Vec2, w: f64| ((f - g * v) / m, (loads.torque_z - gr * w) / i);
    let (mut p, mut v, mut th, mut w) =
        (s.pose.p_world, s.v_world, s.pose.heading_rad, s.omega_rad_s);
    for _ in 0..n {
        let (a1, b1) = deriv(v, w);
        let (a2, b2) = deriv(v + a1 * (h / 2.0), w + b1 * h / 2.0);
        let (a3, b3) = deriv(v + a2 * (h / 2.0), w + b2 * h / 2.0);
        let (a4, b4) = deriv(v + a3 * h, w + b3 * h);
        p += (v * 6.0 + (a1 + a2 + a3) * h) * (h / 6.0);
        th += (6.0 * w + (b1 + b2 + b3) * h) * (h / 6.0);
        v += (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
        w += (b1 + 2.0 * b2 + 2.0 * b3 + b4) * (h / 6.0);
    }
    RobotState {
        pose: Pose2::new(p, th),
        v_world: v,
        omega_rad_s: w,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Without friction the substep integrator is exact: any substep count matches a fine RK4
    /// reference to 1e-8 of the step's motion.
    #[test]
    fn exact_integration_matches_a_fine_reference_for_any_substep(
        ndfeb in any::<bool>(),
        substeps in 1u32..65,
        f in prop::array::uniform2(-1e-7f64..1e-7),
        v0 in prop::array::uniform2(-1e-2f64..1e-2),
        torque in -1e-12f64..1e-12,
        omega in -10.0f64..10.0,
    ) {
        let d = robot(ndfeb, Friction::NONE, Integrator::Exact);
        let s0 = RobotState { pose: Pose2::new(Vec2::new(1e-3, 2e-3), 0.5), v_world: Vec2::from_array(v0), omega_rad_s: omega };
        let loads = AppliedLoads { force_world: Vec3::new(f[0], f[1], 0.0), torque_z: torque };
        let got = d.step(&s0, &loads, T, substeps).unwrap();
        let want = rk4(&d, s0, &loads, T, 20_000);
        let scale_p = s0.v_world.length() * T + loads.force_xy().length() / d.drag().stokes_n_s_per_m() * T + 1e-15;
        let scale_v = s0.v_world.length() + loads.force_xy().length() / d.drag().stokes_n_s_per_m() + 1e-15;
        prop_assert!((got.pose.p_world - want.pose.p_world).length() <= 1e-8 * scale_p);
        prop_assert!((got.v_world - want.v_world).length() <= 1e-8 * scale_v);
        let scale_th = omega.abs() * T + (torque / d.drag().rotational_n_m_s()).abs() * T + 1e-15;
        prop_assert!((got.pose.heading_rad - want.pose.heading_rad).abs() <= 1e-8 * scale_th + 1e-15);
    }
}

/// One 10 ms step in `n` substeps; position change, m.
fn displacement(d: &RobotDynamics, s0: &RobotState, loads: &AppliedLoads, n: u32) -> Vec2 {
    d.step(s0, loads, T, n).unwrap().pose.p_world - s0.pose.p_world
}

/// Substep tolerance: 1e-4 of the step's displacement plus 50 nm, 1/400 of the 20 um
/// tracker noise.
fn substep_tolerance(reference: Vec2) -> f64 {
    1e-4 * reference.length() + 5e-8
}

#[test]
fn a_sliding_plate_adds_the_film_couette_drag_to_the_unbounded_sphere() {
    for mut c in [
        DynamicsConfig::four_coil_robot(),
        DynamicsConfig::microcoil_robot(),
    ] {
        let gap = 0.5e-6;
        c.drag.wall = WallCorrection::SlidingPlate { gap_m: gap };
        let d = RobotDynamics::new(c.clone()).unwrap();
        let a = c.body.volume_equivalent_radius_m();
        let (l, w) = (c.body.length_x_m, c.body.width_y_m);
        let mu = 1e-3;
        let sphere = 6.0 * PI * mu * a * c.body.leith_shape_factor();
        let film = mu * l * w / gap;
        assert!(rel_close(d.drag().stokes_n_s_per_m(), sphere + film, 1e-12));
        let rot = 8.0 * PI * mu * a.powi(3) + mu * l * w * (l * l + w * w) / 12.0 / gap;
        assert!(rel_close(d.drag().rotational_n_m_s(), rot, 1e-12));
        // The film dominates a flat body: halving it nearly doubles the drag.
        c.drag.wall = WallCorrection::SlidingPlate { gap_m: 2.0 * gap };
        let thicker = RobotDynamics::new(c).unwrap();
        let ratio = d.drag().stokes_n_s_per_m() / thicker.drag().stokes_n_s_per_m();
        assert!(ratio > 1.7 && ratio < 2.0, "{ratio}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// With friction turning a 2-D velocity (or a speed-dependent drag law) the friction
    /// direction and gamma are held over chunks that the integrator halves until the velocity
    /// turns by less than 0.01 rad (changes speed by less than 2 %): for any substep count the
    /// step is within the tolerance of a 4096-substep reference, and halving the substep
    /// changes it by less than the tolerance.
    #[test]
    fn friction_and_nonlinear_drag_converge_as_substeps_grow(
        ndfeb in any::<bool>(),
        paper in any::<bool>(),
        v0 in 0.0f64..5e-3,
        ratio in 0.2f64..5.0,
        angle in -PI..PI,
        n in 1u32..128,
    ) {
        let mut c = config(ndfeb);
        if paper {
            c.drag.drag = Drag::PaperFlatPlate { re_min: 1e-2, re_max: 5e5 };
        }
        let d = RobotDynamics::new(c).unwrap();
        let f_s = 0.3 * d.normal_load_n(0.0);
        let loads = push(Vec2::from_angle(angle) * (ratio * f_s), 0.0);
        let s0 = moving(Vec2::new(v0, 0.0));
        let reference = displacement(&d, &s0, &loads, 4096);
        let tol = substep_tolerance(reference);
        let coarse = displacement(&d, &s0, &loads, n);
        let fine = displacement(&d, &s0, &loads, 2 * n);
        prop_assert!((coarse - reference).length() < tol, "n {}: {:e} vs tol {:e}", n, (coarse - reference).length(), tol);
        prop_assert!((coarse - fine).length() < tol);
    }

    /// The magnetic torque m x B turns the heading onto the field (recomputed every substep).
    #[test]
    fn magnetic_torque_aligns_the_heading_with_the_field(
        ndfeb in any::<bool>(),
        heading in -PI..PI,
        field_angle in -PI..PI,
    ) {
        let diff = (field_angle - heading + PI).rem_euclid(2.0 * PI) - PI;
        prop_assume!(diff.abs() < PI - 0.1); // the anti-aligned state is an unstable equilibrium
        let d = robot(ndfeb, Friction::SEED_TABLE1, Integrator::Exact);
        let b = Vec3::new(field_angle.cos(), field_angle.sin(), 0.0) * 5e-3;
        let moment = 1e-8; // A m^2 (the nickel film saturated: 4.85e5 A/m x 3.4e-14 m^3)
        let mut s = RobotState { pose: Pose2::new(Vec2::ZERO, heading), ..RobotState::default() };
        let mut report = StepReport::default();
        for _ in 0..20_000 {
            let loads = AppliedLoads { force_world: Vec3::ZERO, torque_z: magnetic_torque_z(moment, s.pose.heading_rad, b) };
            s = d.substep(&s, &loads, 1e-4, &mut report);
        }
        let err = (s.pose.heading_rad - field_angle + PI).rem_euclid(2.0 * PI) - PI;
        prop_assert!(err.abs() < 1e-6, "heading error {}", err);
        prop_assert_eq!(s.pose.p_world, Vec2::ZERO);
    }
}

#[test]
fn constant_torque_spins_up_to_torque_over_rotational_drag() {
    let d = robot(false, Friction::SEED_TABLE1, Integrator::Exact);
    let torque = 1e-13;
    let loads = AppliedLoads {
        force_world: Vec3::ZERO,
        torque_z: torque,
    };
    let mut s = RobotState::default();
    for _ in 0..100 {
        s = d.step(&s, &loads, T, 3).unwrap();
    }
    let w_inf = torque / d.drag().rotational_n_m_s();
    let tau = d.rotational_time_s();
    assert!(rel_close(s.omega_rad_s, w_inf, 1e-9));
    assert!(rel_close(
        s.pose.heading_rad,
        w_inf * (1.0 - tau * (1.0 - (-1.0 / tau).exp())),
        1e-9
    ));
}

#[test]
fn bad_parameters_are_typed_errors_at_construction() {
    let invalid = |c: DynamicsConfig| {
        matches!(
            RobotDynamics::new(c),
            Err(DynamicsError::InvalidParameter { .. })
        )
    };
    let base = DynamicsConfig::four_coil_robot;
    let mut c = base();
    c.body.layers[0].density_kg_m3 = -1190.0; // negative mass
    assert!(invalid(c));
    let mut c = base();
    c.body.length_x_m = 0.0;
    assert!(invalid(c));
    let mut c = base();
    c.body.layers.clear();
    assert!(invalid(c));
    let mut c = base();
    c.fluid.viscosity_pa_s = f64::NAN;
    assert!(invalid(c));
    let mut c = base();
    c.friction.mu_kinetic = 0.4; // above mu_s
    assert!(invalid(c));
    let mut c = base();
    c.drag.wall = WallCorrection::EquivalentSphere { gap_m: 0.0 };
    assert!(invalid(c));
    let mut c = base();
    c.drag.shape = ShapeFactor::Fixed(f64::NAN);
    assert!(invalid(c));
    let mut c = base();
    c.drag.drag = Drag::PaperFlatPlate {
        re_min: 10.0,
        re_max: 1.0,
    };
    assert!(invalid(c));
    let mut c = base();
    c.added_mass_coefficient = -0.5;
    assert!(invalid(c));

    let d = RobotDynamics::new(base()).unwrap();
    let s = RobotState::default();
    let loads = push(Vec2::ZERO, 0.0);
    assert!(matches!(
        d.step(&s, &loads, 0.0, 1),
        Err(DynamicsError::InvalidParameter { name: "dt_s", .. })
    ));
    assert!(matches!(
        d.step(&s, &loads, T, 0),
        Err(DynamicsError::InvalidParameter {
            name: "substeps",
            ..
        })
    ));
    assert!(matches!(
        d.step(&s, &push(Vec2::new(f64::NAN, 0.0), 0.0), T, 1),
        Err(DynamicsError::NonFinite { .. })
    ));
    assert!(matches!(
        d.step(&moving(Vec2::new(f64::INFINITY, 0.0)), &loads, T, 1),
        Err(DynamicsError::NonFinite { .. })
    ));
}
