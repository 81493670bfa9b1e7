//! `ConstrainedAllocator`: power, supply, field-direction and hold constraints.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use current_opt::{
    ConfigError, ConstrainedAllocator, ConstraintOptions, FieldDirection, HoldConstraint, MinPower,
    StackedProblem,
};
use magnav_core::{
    Actuation, AllocationOutcome, AllocationRequest, CoilLimits, CurrentAllocator, RobotDemand,
    RowKind, Vec3,
};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const ALL: [RowKind; 6] = [
    RowKind::ForceX,
    RowKind::ForceY,
    RowKind::ForceZ,
    RowKind::FieldX,
    RowKind::FieldY,
    RowKind::FieldZ,
];

struct Case {
    robots: Vec<RobotDemand>,
    limits: Vec<CoilLimits>,
    previous_a: Vec<f64>,
}

impl Case {
    fn request(&self) -> AllocationRequest<'_> {
        AllocationRequest {
            robots: &self.robots,
            limits: &self.limits,
            previous_a: &self.previous_a,
            dt_s: 0.01,
        }
    }
}

/// Robot 0 moves (in-plane force targets, reachable at `scale` = 1), robot 1 (if any) is held
/// and has no targets. Force rows ~1 uN/A, field rows ~1 mT/A.
fn case(seed: u64, n: usize, held: bool, scale: f64) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let limits: Vec<CoilLimits> = (0..n)
        .map(|_| CoilLimits {
            max_current_a: rng.random_range(0.5..2.0),
            resistance_ohm: rng.random_range(0.5..5.0),
            max_slew_a_per_s: Some(rng.random_range(50.0..200.0)),
        })
        .collect();
    let previous_a: Vec<f64> = limits
        .iter()
        .map(|l| rng.random_range(-0.3..0.3) * l.max_current_a)
        .collect();
    let mut robots = Vec::new();
    for k in 0..(1 + usize::from(held)) {
        let mut act = Actuation::zeros(ALL.to_vec(), n);
        for (r, kind) in ALL.iter().enumerate() {
            let unit = if r < 3 { 1e-6 } else { 1e-3 };
            for l in 0..n {
                act.set(*kind, l, rng.random_range(-1.0..1.0) * unit);
            }
        }
        let x0: Vec<f64> = (0..n).map(|_| rng.random_range(-0.2..0.2)).collect();
        let f = act.apply(&x0);
        let targets = if k == 0 {
            vec![
                (RowKind::ForceX, scale * f[0]),
                (RowKind::ForceY, scale * f[1]),
            ]
        } else {
            Vec::new()
        };
        robots.push(RobotDemand {
            actuation: act,
            targets,
        });
    }
    Case {
        robots,
        limits,
        previous_a,
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Whatever the constraints and the demand, no returned current breaks a bound, and unless the
    /// constraints alone are infeasible, none breaks an extra constraint either.
    #[test]
    fn never_violates_a_constraint(
        seed in any::<u64>(),
        n in prop::sample::select(vec![4usize, 8, 16]),
        scale in prop::sample::select(vec![0.0, 0.5, 1.0, 3.0, 30.0]),
        power_frac in prop::option::of(0.05f64..2.0),
        supply_frac in prop::option::of(0.05f64..2.0),
        field in prop::option::of((0.0f64..std::f64::consts::TAU, 0.0f64..0.5, any::<bool>())),
        hold in prop::option::of((0.1f64..0.8, 0.0f64..1.0)),
    ) {
        let case = case(seed, n, hold.is_some(), scale);
        let request = case.request();
        let problem = StackedProblem::from_request(&request).unwrap();
        // Limits relative to what a mid-size current vector needs.
        let typical = problem.power_w(&vec![0.3; n]);
        let options = ConstraintOptions {
            max_power_w: power_frac.map(|f| f * typical),
            max_supply_a: supply_frac.map(|f| f * 0.3 * n as f64),
            field_directions: field.map(|(angle, frac, aligned)| FieldDirection {
                robot: 0,
                heading_world: Vec3::new(angle.cos(), angle.sin(), 0.0),
                min_along_t: frac * 1e-3,
                aligned,
            }).into_iter().collect(),
            holds: hold.map(|(mu, w)| HoldConstraint { robot: 1, friction_coefficient: mu, weight_n: w * 1e-6 }).into_iter().collect(),
        };
        let mut alloc = ConstrainedAllocator::new(options.clone()).unwrap();
        let out = alloc.allocate_report(&request).unwrap();
        let x = &out.report.allocation.currents_a;
        prop_assert!(problem.within_bounds(x), "box violated");
        let c = &out.check;
        match out.report.allocation.outcome {
            AllocationOutcome::Infeasible => {
                // Only the field minimum or an alignment can make the constraints alone infeasible
                // here (zero currents meet power, supply and hold, but slew may exclude zero).
                prop_assert!(options.max_power_w.is_some() || options.max_supply_a.is_some() || field.is_some() || hold.is_some());
                return Ok(());
            }
            AllocationOutcome::Exact => {
                let f = problem.apply(x);
                let err: f64 = f.iter().zip(&problem.d).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
                prop_assert!(err <= 1e-6 * (norm(&problem.d) + 1e-9), "Exact with residual {}", err);
            }
            AllocationOutcome::LeastSquares { residual } => prop_assert!(residual >= 0.0),
            AllocationOutcome::Scaled { .. } => prop_assert!(false, "never Scaled"),
        }
        if let Some(p) = options.max_power_w { prop_assert!(c.power_w <= p, "power {} > {}", c.power_w, p); }
        if let Some(s) = options.max_supply_a { prop_assert!(c.supply_a <= s, "supply {} > {}", c.supply_a, s); }
        for (j, f) in options.field_directions.iter().enumerate() {
            prop_assert!(c.field_along_t[j] >= f.min_along_t, "field {} < {}", c.field_along_t[j], f.min_along_t);
            if f.aligned {
                prop_assert!(c.field_perpendicular_t[j] <= 1e-6 * c.field_along_t[j].abs() + 1e-12, "perpendicular field {}", c.field_perpendicular_t[j]);
            }
        }
        for j in 0..options.holds.len() {
            prop_assert!(c.hold_tangential_n[j] <= c.hold_capacity_n[j], "hold {} > {}", c.hold_tangential_n[j], c.hold_capacity_n[j]);
        }
    }

    /// With constraints that do not bind, the conic program (forced, no shortcut) finds
    /// MinPower's optimum, and the default allocator returns it unchanged.
    #[test]
    fn matches_min_power_when_constraints_are_inactive(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 8, 16])) {
        let case = case(seed, n, false, 1.0);
        let request = case.request();
        let reference = MinPower::new().allocate(&request).unwrap();
        prop_assert_eq!(reference.outcome, AllocationOutcome::Exact);
        let problem = StackedProblem::from_request(&request).unwrap();
        let supply: f64 = reference.currents_a.iter().map(|i| i.abs()).sum();
        let options = ConstraintOptions {
            max_power_w: Some(2.0 * problem.power_w(&reference.currents_a) + 1e-9),
            max_supply_a: Some(2.0 * supply + 1e-9),
            ..ConstraintOptions::default()
        };
        let shortcut = ConstrainedAllocator::new(options.clone()).unwrap().allocate(&request).unwrap();
        prop_assert_eq!(&shortcut, &reference);
        let mut conic = ConstrainedAllocator::new(options).unwrap();
        conic.set_shortcut(false);
        let out = conic.allocate(&request).unwrap();
        prop_assert_eq!(out.outcome, AllocationOutcome::Exact);
        let diff: Vec<f64> = out.currents_a.iter().zip(&reference.currents_a).map(|(a, b)| a - b).collect();
        prop_assert!(norm(&diff) <= 1e-6 * norm(&reference.currents_a).max(1e-3), "conic {:?} vs MinPower {:?}", out.currents_a, reference.currents_a);
    }

    /// A power budget below the demand's minimum power makes the demand unreachable: the
    /// allocator says so and stays within the budget.
    #[test]
    fn power_budget_below_min_power_is_least_squares_within_budget(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 16]), frac in 0.1f64..0.9) {
        let case = case(seed, n, false, 1.0);
        let request = case.request();
        let reference = MinPower::new().allocate(&request).unwrap();
        let problem = StackedProblem::from_request(&request).unwrap();
        let p_star = problem.power_w(&reference.currents_a);
        prop_assume!(p_star > 1e-12);
        let budget = frac * p_star;
        let options = ConstraintOptions { max_power_w: Some(budget), ..ConstraintOptions::default() };
        let out = ConstrainedAllocator::new(options).unwrap().allocate(&request).unwrap();
        check_budget_fallback(&problem, &out, budget);
    }
}

#[test]
fn soft_robot_field_stays_along_its_heading_above_the_minimum() {
    let case = case(42, 16, false, 1.0);
    let heading = Vec3::new(0.6, 0.8, 0.0);
    let options = ConstraintOptions {
        field_directions: vec![FieldDirection {
            robot: 0,
            heading_world: heading * 3.0,
            min_along_t: 2e-4,
            aligned: true,
        }],
        ..ConstraintOptions::default()
    };
    let out = ConstrainedAllocator::new(options)
        .unwrap()
        .allocate_report(&case.request())
        .unwrap();
    assert_eq!(out.report.allocation.outcome, AllocationOutcome::Exact);
    let b = {
        let act = &case.robots[0].actuation;
        let x = &out.report.allocation.currents_a;
        let row = |k| {
            act.row_of(k)
                .unwrap()
                .iter()
                .zip(x)
                .map(|(a, i)| a * i)
                .sum::<f64>()
        };
        Vec3::new(
            row(RowKind::FieldX),
            row(RowKind::FieldY),
            row(RowKind::FieldZ),
        )
    };
    assert!(b.dot(heading) >= 2e-4);
    assert!(b.cross(heading).length() <= 1e-6 * b.length());
    assert!((out.check.field_along_t[0] - b.dot(heading)).abs() <= 1e-12);
}

#[test]
fn held_robot_stays_inside_its_friction_cone_while_the_other_moves() {
    let case = case(7, 16, true, 1.0);
    let (mu, w) = (0.3, 0.05e-6);
    // Unconstrained, the moving robot's currents push the held one out of its cone.
    let free = MinPower::new().allocate(&case.request()).unwrap();
    let f_held = case.robots[1].actuation.force(&free.currents_a);
    assert!(
        f_held.truncate().length() > mu * (w - f_held.z),
        "test needs a binding hold"
    );
    let options = ConstraintOptions {
        holds: vec![HoldConstraint {
            robot: 1,
            friction_coefficient: mu,
            weight_n: w,
        }],
        ..ConstraintOptions::default()
    };
    let out = ConstrainedAllocator::new(options)
        .unwrap()
        .allocate_report(&case.request())
        .unwrap();
    assert_eq!(out.report.allocation.outcome, AllocationOutcome::Exact);
    let f = case.robots[1]
        .actuation
        .force(&out.report.allocation.currents_a);
    assert!(f.truncate().length() <= mu * (w - f.z));
    assert!(
        out.report.power_w
            >= StackedProblem::from_request(&case.request())
                .unwrap()
                .power_w(&free.currents_a)
    );
}

#[test]
fn invalid_options_and_unknown_robots_are_errors() {
    assert!(matches!(
        ConstrainedAllocator::new(ConstraintOptions {
            max_power_w: Some(f64::NAN),
            ..ConstraintOptions::default()
        }),
        Err(ConfigError::Invalid { .. })
    ));
    assert!(matches!(
        ConstrainedAllocator::new(ConstraintOptions {
            field_directions: vec![FieldDirection {
                robot: 0,
                heading_world: Vec3::ZERO,
                min_along_t: 0.0,
                aligned: false
            }],
            ..ConstraintOptions::default()
        }),
        Err(ConfigError::Invalid { .. })
    ));
    let case = case(1, 4, false, 1.0);
    let mut alloc = ConstrainedAllocator::new(ConstraintOptions {
        holds: vec![HoldConstraint {
            robot: 3,
            friction_coefficient: 0.5,
            weight_n: 1e-6,
        }],
        ..ConstraintOptions::default()
    })
    .unwrap();
    assert!(matches!(
        alloc.allocate(&case.request()),
        Err(magnav_core::AllocError::Shape { .. })
    ));
}

/// Regression: a weightless held robot (W = 0, the cone's apex) came back 1e-22 N outside its
/// cone, because the relative margin on the cone is no margin at zero. The field and hold rows
/// now also carry an absolute margin.
#[test]
fn regression_weightless_hold_at_the_cone_apex() {
    let (n, seed) = (16, 14108779359050902453u64);
    let case = case(seed, n, true, 3.0);
    let options = ConstraintOptions {
        max_supply_a: Some(0.4728957496222451 * 0.3 * n as f64),
        holds: vec![HoldConstraint {
            robot: 1,
            friction_coefficient: 0.1,
            weight_n: 0.0,
        }],
        ..ConstraintOptions::default()
    };
    let out = ConstrainedAllocator::new(options)
        .unwrap()
        .allocate_report(&case.request())
        .unwrap();
    assert_ne!(out.report.allocation.outcome, AllocationOutcome::Infeasible);
    assert!(out.check.hold_tangential_n[0] <= out.check.hold_capacity_n[0]);
}

/// Within the budget as a least-squares answer, or, when no currents of the (slew-bounded) box
/// meet it, `Infeasible` at the box's point nearest zero, the least power there is.
fn check_budget_fallback(problem: &StackedProblem, out: &magnav_core::Allocation, budget: f64) {
    let nearest_zero: Vec<f64> = problem
        .lower_a
        .iter()
        .zip(&problem.upper_a)
        .map(|(lo, hi)| 0.0f64.clamp(*lo, *hi))
        .collect();
    match out.outcome {
        AllocationOutcome::LeastSquares { .. } => {
            assert!(problem.power_w(&out.currents_a) <= budget);
        }
        AllocationOutcome::Infeasible => {
            assert!(
                problem.power_w(&nearest_zero) > budget,
                "a box point meets the budget"
            );
            assert_eq!(out.currents_a, nearest_zero);
        }
        other => panic!("unexpected outcome {other:?}"),
    }
}

/// The first seed proptest found: the slew bounds keep every current away from zero, no point of
/// the box meets the budget, and the allocator used to hold 2.6 W of previous currents against a
/// 0.2 mW budget.
#[test]
fn regression_an_unreachable_power_budget_gives_the_least_power_currents() {
    let case = case(3259328788178209076, 16, false, 1.0);
    let request = case.request();
    let problem = StackedProblem::from_request(&request).unwrap();
    let reference = MinPower::new().allocate(&request).unwrap();
    let budget = 0.1 * problem.power_w(&reference.currents_a);
    let options = ConstraintOptions {
        max_power_w: Some(budget),
        ..ConstraintOptions::default()
    };
    let out = ConstrainedAllocator::new(options)
        .unwrap()
        .allocate(&request)
        .unwrap();
    assert_eq!(out.outcome, AllocationOutcome::Infeasible);
    check_budget_fallback(&problem, &out, budget);
}
