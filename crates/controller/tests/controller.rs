//! The controllers against the seed's Eq. 7, their saturation and error contracts, the
//! alpha-beta filter against its analytic noise gain, and the gain helper's pole placement.
#![allow(clippy::unwrap_used)]

use controller::{
    AlphaBeta, AlphaBetaFilter, AntiWindup, DynamicsConfig, FeedForward, MeasurementFilter,
    PidConfig, PidController, PidGains, PlantModel, RobotDynamics, suggest_config, suggest_gains,
};
use magnav_core::{ControlError, ControlInput, Controller, Vec2};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::Normal;

fn input(measured: Vec2, reference: Vec2) -> ControlInput {
    ControlInput {
        t_s: 0.0,
        measured_p_world: measured,
        reference_p_world: reference,
        reference_v_world: Vec2::ZERO,
        achieved_force_world: None,
    }
}

fn vec2() -> impl Strategy<Value = Vec2> {
    (-1e-3f64..1e-3, -1e-3f64..1e-3).prop_map(|(x, y)| Vec2::new(x, y))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// `seed_pi` is Eq. 7 exactly: F_k = k_p e_k + k_i sum_{j<=k} e_j T.
    #[test]
    fn seed_pi_is_equation_seven(
        kp in 0.0f64..1e-3,
        ki in 0.0f64..1e-2,
        period in 1e-3f64..0.1,
        seq in prop::collection::vec((vec2(), vec2()), 1..40),
    ) {
        let mut c = PidController::new(PidConfig::seed_pi(kp, ki, period)).unwrap();
        let mut sum = Vec2::ZERO;
        for (measured, reference) in seq {
            let e = reference - measured;
            sum += e * period;
            let want = kp * e + ki * sum;
            let got = c.command(&input(measured, reference)).unwrap().force_world;
            prop_assert!((got - want).length() <= 1e-12 * (want.length() + kp * 1e-3));
        }
    }

    /// The output never exceeds the force bound, with any anti-windup and feed-forward.
    #[test]
    fn output_respects_the_force_bound(
        max in 1e-9f64..1e-6,
        mode in 0usize..3,
        seq in prop::collection::vec((vec2(), vec2(), vec2()), 1..40),
    ) {
        let anti_windup = [AntiWindup::None, AntiWindup::Clamping, AntiWindup::BackCalculation { tracking_time_s: 0.05 }][mode];
        let config = PidConfig {
            gains: PidGains { kp_n_per_m: 1e-3, ki_n_per_m_s: 1e-2, kd_n_s_per_m: 1e-5 },
            control_period_s: 0.01,
            max_force_n: max,
            anti_windup,
            integral_deadband_m: 0.0,
            feed_forward: FeedForward { drag_n_s_per_m: 1e-5, friction_n: 1e-8, friction_min_error_m: 1e-5, breakaway_n: 2e-8 },
            filter: MeasurementFilter::AlphaBeta(AlphaBeta::new(0.5, 0.2).unwrap()),
        };
        let mut c = PidController::new(config).unwrap();
        for (m, r, v) in seq {
            let out = c.command(&ControlInput { reference_v_world: v, ..input(m, r) }).unwrap();
            prop_assert!(out.force_world.length() <= max * (1.0 + 1e-12));
            if anti_windup != AntiWindup::None {
                prop_assert!(c.integral_n().length() <= max * (1.0 + 1e-12));
            }
        }
    }

    /// Clamping: while the allocator reports a shortfall the integral never grows in the
    /// direction of the demand.
    #[test]
    fn clamped_integral_does_not_grow_while_the_allocator_saturates(
        target in vec2(),
        fraction in 0.0f64..0.9,
    ) {
        prop_assume!(target.length() > 1e-5);
        let mut c = PidController::new(PidConfig {
            anti_windup: AntiWindup::Clamping,
            ..PidConfig::seed_pi(1e-4, 1e-3, 0.01)
        }).unwrap();
        let first = c.command(&input(Vec2::ZERO, target)).unwrap().force_world;
        let i0 = c.integral_n();
        let mut achieved = first * fraction;
        for _ in 0..50 {
            let out = c.command(&ControlInput { achieved_force_world: Some(achieved), ..input(Vec2::ZERO, target) }).unwrap();
            achieved = out.force_world * fraction;
        }
        prop_assert!((c.integral_n() - i0).length() <= 1e-18);
    }
}

#[test]
fn bad_parameters_are_typed_errors_at_construction() {
    let bad = |c: PidConfig| {
        matches!(
            PidController::new(c),
            Err(ControlError::InvalidParameter { .. })
        )
    };
    assert!(bad(PidConfig::seed_pi(f64::NAN, 1.0, 0.01)));
    assert!(bad(PidConfig::seed_pi(1.0, f64::NAN, 0.01)));
    assert!(bad(PidConfig::seed_pi(-1.0, 1.0, 0.01)));
    assert!(bad(PidConfig::seed_pi(1.0, 1.0, 0.0)));
    assert!(bad(PidConfig::seed_pi(1.0, 1.0, f64::INFINITY)));
    assert!(bad(PidConfig {
        max_force_n: 0.0,
        ..PidConfig::seed_pi(1.0, 1.0, 0.01)
    }));
    assert!(bad(PidConfig {
        max_force_n: f64::NAN,
        ..PidConfig::seed_pi(1.0, 1.0, 0.01)
    }));
    assert!(bad(PidConfig {
        anti_windup: AntiWindup::BackCalculation {
            tracking_time_s: 0.0
        },
        ..PidConfig::seed_pi(1.0, 1.0, 0.01)
    }));
    assert!(AlphaBeta::new(0.0, 0.1).is_err());
    assert!(AlphaBeta::new(0.5, 3.5).is_err());
    assert!(AlphaBeta::new(f64::NAN, 0.1).is_err());
    let plant = PlantModel {
        inertial_mass_kg: -1.0,
        drag_n_s_per_m: 1e-6,
        kinetic_friction_n: 0.0,
        static_friction_n: 0.0,
    };
    assert!(suggest_gains(&plant, 0.01, 0.15).is_err());
    let plant = PlantModel {
        inertial_mass_kg: 1e-9,
        ..plant
    };
    assert!(suggest_gains(&plant, 0.0, 0.15).is_err());
    assert!(suggest_gains(&plant, 0.01, f64::NAN).is_err());
}

#[test]
fn a_non_finite_input_is_rejected_and_leaves_the_state_unchanged() {
    let config = PidConfig::seed_pi(1e-4, 1e-3, 0.01);
    let (mut a, mut b) = (
        PidController::new(config).unwrap(),
        PidController::new(config).unwrap(),
    );
    let good = input(Vec2::new(1e-4, 0.0), Vec2::new(5e-4, 2e-4));
    a.command(&good).unwrap();
    b.command(&good).unwrap();
    let nan = input(Vec2::new(f64::NAN, 0.0), Vec2::ZERO);
    assert!(matches!(
        a.command(&nan),
        Err(ControlError::NonFinite {
            what: "measured_p_world"
        })
    ));
    let inf = ControlInput {
        achieved_force_world: Some(Vec2::new(0.0, f64::INFINITY)),
        ..good
    };
    assert!(matches!(
        a.command(&inf),
        Err(ControlError::NonFinite { .. })
    ));
    assert_eq!(a.command(&good).unwrap(), b.command(&good).unwrap());
}

#[test]
fn reset_forgets_the_integral_and_the_filter() {
    let config = PidConfig {
        filter: MeasurementFilter::AlphaBeta(AlphaBeta::new(0.5, 0.2).unwrap()),
        gains: PidGains {
            kp_n_per_m: 1e-4,
            ki_n_per_m_s: 1e-3,
            kd_n_s_per_m: 1e-6,
        },
        ..PidConfig::seed_pi(1e-4, 1e-3, 0.01)
    };
    let mut c = PidController::new(config).unwrap();
    let fresh = c.clone();
    for k in 0..10 {
        c.command(&input(
            Vec2::new(f64::from(k) * 1e-5, 0.0),
            Vec2::new(1e-3, 0.0),
        ))
        .unwrap();
    }
    assert!(c.integral_n().length() > 0.0);
    c.reset();
    assert_eq!(c, fresh);
}

/// For a resting target the alpha-beta filter's position variance over the measurement
/// variance is (2 alpha^2 + 2 beta - 3 alpha beta) / (alpha (4 - 2 alpha - beta)).
#[test]
fn alpha_beta_filter_reduces_noise_by_its_analytic_gain() {
    let gains = AlphaBeta::from_noise(20e-6, 16.0 * 15.0f64.powi(2) * 20e-6, 0.01).unwrap();
    let (a, b) = (gains.alpha, gains.beta);
    let ratio = (2.0 * a * a + 2.0 * b - 3.0 * a * b) / (a * (4.0 - 2.0 * a - b));
    let mut f = AlphaBetaFilter::new(gains);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Normal::new(0.0, 20e-6).unwrap();
    let (mut sum_sq, mut n) = (0.0, 0.0);
    for k in 0..200_000 {
        let (p, _) = f.update(Vec2::new(rng.sample(noise), rng.sample(noise)), 0.01);
        if k > 1000 {
            sum_sq += p.length_squared() / 2.0;
            n += 1.0;
        }
    }
    let measured = sum_sq / n / (20e-6f64).powi(2);
    // 2e5 correlated samples: the estimate of the ratio is good to about 2 %.
    assert!(
        (measured - ratio).abs() < 0.03 * ratio,
        "{measured} vs {ratio}"
    );
    assert!(ratio < 0.6);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// The gain helper places the closed-loop poles at -omega: a double root of
    /// gamma s^2 + kp s + ki (PI) or a triple root of m s^3 + (gamma + kd) s^2 + kp s + ki (PID).
    #[test]
    fn suggested_gains_place_the_poles_at_minus_omega(
        log_m in -10.0f64..-5.0,
        log_gamma in -7.0f64..-4.0,
        period in 1e-3f64..0.05,
        fraction in 0.05f64..0.5,
    ) {
        let plant = PlantModel {
            inertial_mass_kg: 10f64.powf(log_m),
            drag_n_s_per_m: 10f64.powf(log_gamma),
            kinetic_friction_n: 0.0,
            static_friction_n: 0.0,
        };
        let g = suggest_gains(&plant, period, fraction).unwrap();
        let w = fraction / period;
        let (m, gamma) = (plant.inertial_mass_kg, plant.drag_n_s_per_m);
        if g.kd_n_s_per_m == 0.0 {
            // gamma (s + w)^2
            prop_assert!((g.kp_n_per_m - 2.0 * gamma * w).abs() <= 1e-12 * g.kp_n_per_m);
            prop_assert!((g.ki_n_per_m_s - gamma * w * w).abs() <= 1e-12 * g.ki_n_per_m_s);
            prop_assert!(gamma >= 3.0 * w * m);
        } else {
            // m (s + w)^3
            prop_assert!((gamma + g.kd_n_s_per_m - 3.0 * m * w).abs() <= 1e-12 * 3.0 * m * w);
            prop_assert!((g.kp_n_per_m - 3.0 * m * w * w).abs() <= 1e-12 * g.kp_n_per_m);
            prop_assert!((g.ki_n_per_m_s - m * w.powi(3)).abs() <= 1e-12 * g.ki_n_per_m_s);
            prop_assert!(g.kd_n_s_per_m > 0.0);
        }
    }
}

#[test]
fn suggested_config_for_the_seed_robots_is_valid() {
    for c in [
        DynamicsConfig::four_coil_robot(),
        DynamicsConfig::microcoil_robot(),
    ] {
        let d = RobotDynamics::new(c).unwrap();
        let plant = PlantModel::from_dynamics(&d);
        let config = suggest_config(&plant, 0.01, 20e-6, 1e-6).unwrap();
        assert!(PidController::new(config).is_ok());
        assert!(config.feed_forward.breakaway_n > plant.static_friction_n);
    }
}
