//! `MinPower` against clarabel, KKT conditions and the box on random problems.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

mod common;

use common::{Case, Demand, random_case, swarm_case};
use current_opt::{
    InfeasiblePolicy, MinPower, OracleAccuracy, OracleStatus, StackedProblem, min_power_clarabel,
};
use magnav_core::{AllocError, AllocationOutcome, CurrentAllocator};
use proptest::prelude::*;

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// KKT of `min sum R I^2 s.t. A I = d, lo <= I <= hi` with the reported multipliers.
fn assert_kkt(problem: &StackedProblem, x: &[f64], mu: &[f64]) {
    let n = problem.n_coils;
    let scale = (0..n)
        .map(|l| {
            2.0 * problem.resistance_ohm[l] * problem.upper_a[l].abs().max(problem.lower_a[l].abs())
        })
        .fold(0.0f64, f64::max)
        .max(1e-300);
    for l in 0..n {
        let at_mu: f64 = (0..problem.n_rows())
            .map(|r| problem.row(r)[l] * mu[r])
            .sum();
        let grad = 2.0 * problem.resistance_ohm[l] * x[l] - at_mu;
        let (lo, hi) = (problem.lower_a[l], problem.upper_a[l]);
        let tol = 1e-7 * scale;
        if lo == hi {
            continue;
        } else if x[l] <= lo {
            assert!(grad >= -tol, "coil {l} at lower bound with gradient {grad}");
        } else if x[l] >= hi {
            assert!(grad <= tol, "coil {l} at upper bound with gradient {grad}");
        } else {
            assert!(grad.abs() <= tol, "free coil {l} with gradient {grad}");
        }
    }
}

fn check_against_clarabel(
    seed: u64,
    n: usize,
    rows: usize,
    robots: usize,
    ill: bool,
    slew: bool,
    demand: Demand,
) {
    check_case_against_clarabel(&random_case(seed, n, rows, robots, ill, slew, demand), ill);
}

fn check_case_against_clarabel(case: &Case, ill: bool) {
    let robots = case.robots.len();
    let request = case.request();
    let problem = StackedProblem::from_request(&request).unwrap();
    let mut alloc = MinPower::new();
    let report = alloc.allocate_report(&request).unwrap();
    let x = &report.allocation.currents_a;
    assert!(problem.within_bounds(x), "currents leave the box");
    assert_eq!(report.allocation.achieved.len(), robots);
    // Tight tolerances sometimes stall clarabel on nearly dependent rows; then its defaults judge.
    // On a few such rows both stall: an exact answer is then judged by its own KKT certificate.
    let oracle = min_power_clarabel(&problem, OracleAccuracy::Tight)
        .or_else(|_| min_power_clarabel(&problem, OracleAccuracy::Default));
    match report.allocation.outcome {
        AllocationOutcome::Exact => {
            let d_scale = norm(&problem.d)
                + (0..problem.n_rows())
                    .map(|r| {
                        problem
                            .row(r)
                            .iter()
                            .zip(x)
                            .map(|(a, i)| (a * i).abs())
                            .sum::<f64>()
                    })
                    .sum::<f64>();
            assert!(
                problem.residual_norm(x) <= 1e-9 * d_scale.max(1e-300),
                "Exact with residual {}",
                problem.residual_norm(x)
            );
            assert_kkt(&problem, x, &alloc.multipliers());
            let Ok(oracle) = oracle else {
                return;
            };
            assert_ne!(
                oracle.status,
                OracleStatus::Infeasible,
                "clarabel calls an exact case infeasible"
            );
            let mu = alloc.multipliers();
            let diff: Vec<f64> = x
                .iter()
                .zip(&oracle.currents_a)
                .map(|(a, b)| a - b)
                .collect();
            // The optimum moves by cond(A)^2 times a residual: with nearly dependent rows clarabel
            // buys power with a 1e-17 N residual, so there the currents agree only to cond * 1e-6
            // and the power is compared after charging clarabel's residual at the multipliers.
            let rel = if ill {
                1e-6 * report.condition_number
            } else {
                1e-6
            };
            let x_max = problem.upper_a.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            assert!(
                norm(&diff) <= rel * norm(x).max(1e-3 * x_max),
                "fast solver {x:?} vs clarabel {:?}",
                oracle.currents_a
            );
            let residual_c = problem.apply(&oracle.currents_a);
            let charge: f64 = (0..problem.n_rows())
                .map(|r| (mu[r] * (residual_c[r] - problem.d[r])).abs())
                .sum();
            let (p_fast, p_ref) = (problem.power_w(x), problem.power_w(&oracle.currents_a));
            assert!(
                p_fast <= p_ref + charge + 1e-9 * p_ref + 1e-15,
                "power {p_fast} above clarabel's {p_ref} + {charge}"
            );
        }
        AllocationOutcome::LeastSquares { residual } => {
            assert!(residual > 0.0);
            assert_eq!(
                oracle
                    .expect("clarabel judges a case the fast solver gives up on")
                    .status,
                OracleStatus::Infeasible,
                "fast solver gave up on a feasible case"
            );
        }
        other => panic!("unexpected outcome {other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    // 12 to 20 robots (36 to 60 rows) on a 16 x 16 array: the Newton matrix is built from the
    // significant entries only, the answer must still be the full problem's optimum.
    #[test]
    fn a_swarm_on_a_large_array_matches_clarabel(seed in any::<u64>(), robots in 12usize..=20) {
        let case = swarm_case(seed, 16, robots);
        prop_assert!(case.robots.len() * 3 >= 32, "the case exercises the truncated Newton matrix");
        check_case_against_clarabel(&case, false);
    }

    // The same on a 32 x 32 array with each robot's faint coils zeroed as the runner does: the
    // rows are sparse enough to be normalised straight into the kernel's columns by coil.
    #[test]
    fn a_pruned_swarm_matches_clarabel(seed in any::<u64>(), robots in 12usize..=30) {
        let mut case = swarm_case(seed, 32, robots);
        let density = case.prune_faint_forces(1e-4);
        prop_assert!(density < 0.35, "the case is multiplied by coil ({})", density);
        check_case_against_clarabel(&case, false);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn matches_clarabel_on_reachable_demands(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 8, 16, 64]), rows in 1usize..=3, slew in any::<bool>()) {
        check_against_clarabel(seed, n, rows, 1, false, slew, Demand::Reachable);
    }

    #[test]
    fn matches_clarabel_on_ill_conditioned_rows(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 8, 64]), slew in any::<bool>()) {
        check_against_clarabel(seed, n, 3, 1, true, slew, Demand::Reachable);
    }

    #[test]
    fn unreachable_and_huge_demands_fall_back_within_bounds(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 16, 64]), huge in any::<bool>()) {
        let demand = if huge { Demand::Huge } else { Demand::Unreachable };
        check_against_clarabel(seed, n, 3, 1, false, true, demand);
    }

    #[test]
    fn zero_demand_is_exact(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 64]), slew in any::<bool>()) {
        check_against_clarabel(seed, n, 3, 1, false, slew, Demand::Zero);
    }

    #[test]
    fn joint_multi_robot_matches_clarabel(seed in any::<u64>(), robots in 2usize..=4) {
        check_against_clarabel(seed, 64, 3, robots, false, false, Demand::Reachable);
    }
}

#[test]
fn no_bound_active_takes_one_newton_step() {
    let case = random_case(7, 16, 3, 1, false, false, Demand::Zero);
    let mut case = case;
    // A small demand keeps every coil far from its bound: the closed form.
    for robot in &mut case.robots {
        let x0 = vec![1e-3; 16];
        let f = robot.actuation.apply(&x0);
        robot.targets = robot.actuation.kinds().iter().copied().zip(f).collect();
    }
    let report = MinPower::new().allocate_report(&case.request()).unwrap();
    assert_eq!(report.allocation.outcome, AllocationOutcome::Exact);
    assert_eq!(report.iterations, 1);
}

#[test]
fn hold_policy_reports_infeasible_and_keeps_previous_currents_in_the_box() {
    let case = random_case(11, 8, 3, 1, false, true, Demand::Unreachable);
    let problem = StackedProblem::from_request(&case.request()).unwrap();
    let out = MinPower::with_fallback(InfeasiblePolicy::Hold)
        .allocate(&case.request())
        .unwrap();
    assert_eq!(out.outcome, AllocationOutcome::Infeasible);
    assert_eq!(out.currents_a, problem.hold_currents());
    assert!(
        out.currents_a.iter().any(|i| *i != 0.0),
        "never silent zeros"
    );
}

#[test]
fn non_finite_inputs_are_errors() {
    let mut case = random_case(3, 4, 3, 1, false, false, Demand::Reachable);
    case.robots[0].targets[1].1 = f64::NAN;
    assert!(matches!(
        MinPower::new().allocate(&case.request()),
        Err(AllocError::NonFinite { .. })
    ));
    let mut case = random_case(3, 4, 3, 1, false, false, Demand::Reachable);
    case.robots[0].actuation.row_mut(2)[1] = f64::INFINITY;
    assert!(matches!(
        MinPower::new().allocate(&case.request()),
        Err(AllocError::NonFinite { .. })
    ));
    let mut case = random_case(3, 4, 3, 1, false, false, Demand::Reachable);
    case.previous_a[0] = f64::NEG_INFINITY;
    assert!(matches!(
        MinPower::new().allocate(&case.request()),
        Err(AllocError::NonFinite { .. })
    ));
    let mut case = random_case(3, 4, 3, 1, false, false, Demand::Reachable);
    case.dt_s = f64::NAN;
    assert!(matches!(
        MinPower::new().allocate(&case.request()),
        Err(AllocError::NonFinite { .. })
    ));
}

#[test]
fn shape_mismatches_are_errors() {
    let mut case = random_case(5, 4, 3, 1, false, false, Demand::Reachable);
    case.previous_a.pop();
    assert!(matches!(
        MinPower::new().allocate(&case.request()),
        Err(AllocError::Shape { .. })
    ));
    let mut case = random_case(5, 4, 2, 1, false, false, Demand::Reachable);
    case.robots[0]
        .targets
        .push((magnav_core::RowKind::FieldZ, 0.0));
    assert!(matches!(
        MinPower::new().allocate(&case.request()),
        Err(AllocError::Shape { .. })
    ));
    let mut case = random_case(5, 4, 3, 1, false, false, Demand::Reachable);
    case.limits[2].resistance_ohm = 0.0;
    assert!(matches!(
        MinPower::new().allocate(&case.request()),
        Err(AllocError::Shape { .. })
    ));
}

/// Regression: with only two free coils for three rows the first Newton step produced multipliers
/// of 4e13, whose rounding floor "excused" a residual of 0.08 on unit rows, and an unreachable
/// zero demand (slew keeps two coils away from 0) came back `Exact`. Weak duality is now checked
/// before the floor, and the floor is capped at the stagnation tolerance.
#[test]
fn regression_huge_multipliers_do_not_excuse_a_residual() {
    check_against_clarabel(8690094872134309893, 4, 3, 1, false, true, Demand::Zero);
}

/// `base` with its demand grown 15 % per tick for `tick` ticks: bounds become active on the
/// way, then it is unreachable.
fn grown(base: &Case, tick: i32) -> Case {
    let mut case = base.clone();
    let scale = 1.15f64.powi(tick);
    for robot in &mut case.robots {
        for t in &mut robot.targets {
            t.1 *= scale;
        }
    }
    case
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Warm starts (an option) change the path, not the answer: along a drifting demand, a
    /// persistent warm allocator agrees with a cold one on every tick.
    #[test]
    fn warm_start_matches_cold_start_along_a_drifting_demand(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 16, 64]), slew in any::<bool>()) {
        let base = random_case(seed, n, 3, 1, false, slew, Demand::Reachable);
        let mut warm = MinPower::new();
        warm.set_warm_start(true);
        let mut cold = MinPower::new();
        cold.set_warm_start(false);
        for tick in 0..12 {
            let case = grown(&base, tick);
            let a = warm.allocate(&case.request()).unwrap();
            let b = cold.allocate(&case.request()).unwrap();
            let problem = StackedProblem::from_request(&case.request()).unwrap();
            prop_assert!(problem.within_bounds(&a.currents_a));
            prop_assert_eq!(std::mem::discriminant(&a.outcome), std::mem::discriminant(&b.outcome), "tick {}", tick);
            if a.outcome == AllocationOutcome::Exact {
                let diff = norm(&a.currents_a.iter().zip(&b.currents_a).map(|(x, y)| x - y).collect::<Vec<_>>());
                prop_assert!(diff <= 1e-7 * norm(&b.currents_a).max(1e-6), "tick {}: warm and cold differ by {}", tick, diff);
            }
        }
    }

    /// By default every solve starts from zero, so an answer does not depend on the calls
    /// before it: along a drifting demand, one persistent allocator gives bit for bit what a
    /// fresh allocator gives for each tick alone.
    #[test]
    fn answers_do_not_depend_on_the_call_history(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 16, 64]), slew in any::<bool>()) {
        let base = random_case(seed, n, 3, 1, false, slew, Demand::Reachable);
        let mut persistent = MinPower::new();
        for tick in 0..12 {
            let case = grown(&base, tick);
            let a = persistent.allocate(&case.request()).unwrap();
            let b = MinPower::new().allocate(&case.request()).unwrap();
            prop_assert_eq!(a, b, "tick {}", tick);
        }
    }

    /// The exact attempt alone (`allocate_without_fallback`) answers where `allocate` is exact,
    /// bit for bit, and declines elsewhere without moving the state a warm start reads: along a
    /// demand that grows out of reach, an allocator asked that way first (then `allocate` where
    /// it declines) gives every tick what one asked by `allocate` alone gives.
    #[test]
    fn declining_the_fallback_changes_no_answer(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 16, 64]), slew in any::<bool>(), warm in any::<bool>()) {
        let base = random_case(seed, n, 3, 1, false, slew, Demand::Reachable);
        let (mut declining, mut plain) = (MinPower::new(), MinPower::new());
        declining.set_warm_start(warm);
        plain.set_warm_start(warm);
        let mut declined = 0;
        for tick in 0..48 {
            let case = grown(&base, tick);
            let b = plain.allocate(&case.request()).unwrap();
            let a = match declining.allocate_without_fallback(&case.request()).unwrap() {
                Some(a) => a,
                None => {
                    declined += 1;
                    prop_assert_ne!(b.outcome, AllocationOutcome::Exact, "tick {}", tick);
                    declining.allocate(&case.request()).unwrap()
                }
            };
            prop_assert_eq!(a, b, "tick {}", tick);
        }
        // Up to 1.15^47 = 715 times a demand the box serves: the last ticks are out of reach.
        prop_assert!(declined > 0);
    }
}

/// A 1000-case run of `matches_clarabel_on_ill_conditioned_rows` drew nearly dependent rows on
/// which clarabel stops at its iteration limit with both settings, while the fast solver's answer
/// is exact: the test unwrapped clarabel's error. An exact answer is now judged by its residual
/// and its KKT conditions, which certify the optimum of a convex QP by themselves.
#[test]
fn regression_an_exact_answer_is_judged_by_its_kkt_when_clarabel_gives_up() {
    check_against_clarabel(
        8_661_746_248_615_693_486,
        4,
        3,
        1,
        true,
        true,
        Demand::Reachable,
    );
}
