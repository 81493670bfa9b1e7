//! `RobotScales`: one scale per robot, each robot's force parallel to its demand, and the
//! optimum of the shortfall problem (clarabel as the oracle).
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

mod common;

use common::{Demand, random_case, swarm_case};
use current_opt::{
    DirectionPreserving, MinPower, OracleAccuracy, OracleStatus, RobotScales, StackedProblem,
    max_scale_clarabel, min_power_clarabel,
};
use magnav_core::{AllocationOutcome, CurrentAllocator};
use proptest::prelude::*;

/// `sum R I^2` over the coils plus `w sum t^2` over the shortfalls of `x` on the shortfall
/// problem (its shortfall columns' resistances are `w / c_k^2` on `t_k c_k`).
fn objective(shortfall: &StackedProblem, x: &[f64]) -> f64 {
    shortfall.power_w(x)
}

/// Checks one allocation of `case`: box, robot scales in [0, 1], every robot's rows at its scale
/// times its demand, and (when scaled) the shortfall problem's optimum per clarabel.
fn check(
    case: &common::Case,
    allocator: &mut RobotScales,
) -> Result<AllocationOutcome, TestCaseError> {
    let problem = StackedProblem::from_request(&case.request()).unwrap();
    let out = allocator.allocate(&case.request()).unwrap();
    let x = &out.currents_a;
    prop_assert!(problem.within_bounds(x));
    let scales = allocator.scales().to_vec();
    prop_assert_eq!(scales.len(), problem.n_robots);
    prop_assert!(
        scales.iter().all(|s| (0.0..=1.0).contains(s)),
        "{:?}",
        scales
    );
    let achieved = problem.apply(x);
    // Round-off is relative to the demand and to the terms A_rl I_l that make up each row.
    let scale = problem.residual_scale(x) + 1e-300;
    for r in 0..problem.n_rows() {
        let want = scales[problem.robot_of_row[r]] * problem.d[r];
        prop_assert!(
            (achieved[r] - want).abs() <= 1e-8 * scale,
            "row {}: {} for {} (robot scale {})",
            r,
            achieved[r],
            want,
            scales[problem.robot_of_row[r]]
        );
    }
    match out.outcome {
        AllocationOutcome::Exact => prop_assert!(scales.iter().all(|s| *s == 1.0)),
        AllocationOutcome::Scaled { alpha } if allocator.last_fell_back() => {
            // The shortfall solve stalled: one certified common scale for all.
            prop_assert!(scales.iter().all(|s| *s == alpha));
        }
        AllocationOutcome::Scaled { alpha } => {
            let smallest = scales.iter().copied().fold(1.0, f64::min);
            prop_assert_eq!(alpha, smallest);
            let shortfall = allocator.shortfall_problem(&problem);
            // The shortfall variables are in amperes: t_k times their upper bound.
            let mut ours = x.clone();
            let n = problem.n_coils;
            ours.extend(
                scales
                    .iter()
                    .enumerate()
                    .map(|(k, s)| (1.0 - s) * shortfall.upper_a[n + k]),
            );
            prop_assert!(shortfall.within_bounds(&ours));
            let oracle = min_power_clarabel(&shortfall, OracleAccuracy::Tight)
                .or_else(|_| min_power_clarabel(&shortfall, OracleAccuracy::Default))
                .unwrap();
            prop_assert!(matches!(
                oracle.status,
                OracleStatus::Solved | OracleStatus::AlmostSolved
            ));
            let (a, b) = (
                objective(&shortfall, &ours),
                objective(&shortfall, &oracle.currents_a),
            );
            prop_assert!(
                a <= b * (1.0 + 1e-5) + 1e-9,
                "objective {} above clarabel's {}",
                a,
                b
            );
        }
        other => prop_assert!(false, "{:?}", other),
    }
    Ok(out.outcome)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// 12 to 20 robots on a 16 x 16 array asked up to three times what the coils can make
    /// together: every robot's force is its own scale times its demand, and the scales are
    /// the optimum of the shortfall problem.
    #[test]
    fn every_robot_keeps_its_direction_at_the_optimal_scales(seed in any::<u64>(), robots in 12usize..=20, k in 0.5f64..3.0) {
        let mut case = swarm_case(seed, 16, robots);
        case.scale_demands(k);
        let outcome = check(&case, &mut RobotScales::new())?;
        if k <= 1.0 {
            // A k <= 1 multiple of a demand made by currents inside the box is reachable.
            prop_assert_eq!(outcome, AllocationOutcome::Exact);
        }
    }

    /// With zero current admissible the shortfall problem is feasible, so the answer is never
    /// the least-squares fallback (which bends every robot's force), however much is asked.
    #[test]
    fn a_swarm_asked_too_much_is_never_bent(seed in any::<u64>(), robots in 12usize..=24, k in 1.0f64..30.0) {
        let mut case = swarm_case(seed, 16, robots);
        case.scale_demands(k);
        let outcome = check(&case, &mut RobotScales::new())?;
        prop_assert!(matches!(outcome, AllocationOutcome::Scaled { .. } | AllocationOutcome::Exact), "{:?}", outcome);
    }

    /// With slew bounds (zero current may be outside the box) and a random demand: the box is
    /// kept, and a scaled answer has every robot's rows at its scale times its demand; only an
    /// answer that cannot reach zero force falls back to least squares.
    #[test]
    fn slew_bounds_keep_the_box_and_the_directions(seed in any::<u64>(), n in prop::sample::select(vec![16usize, 64]), robots in 1usize..=4, d in 0u8..4) {
        let demand = [Demand::Reachable, Demand::Unreachable, Demand::Zero, Demand::Huge][d as usize];
        let case = random_case(seed, n, 3, robots, false, true, demand);
        let problem = StackedProblem::from_request(&case.request()).unwrap();
        let mut ours = RobotScales::new();
        let out = ours.allocate(&case.request()).unwrap();
        prop_assert!(problem.within_bounds(&out.currents_a));
        match out.outcome {
            AllocationOutcome::LeastSquares { .. } => {
                prop_assert!(ours.scales().is_empty());
                let lp = max_scale_clarabel(&problem, OracleAccuracy::Default);
                prop_assert!(lp.map(|s| s.status == OracleStatus::Infeasible).unwrap_or(true), "zero force was reachable");
            }
            _ => {
                check(&case, &mut ours)?;
            }
        }
    }

    /// A reachable demand gets exactly the min-power currents.
    #[test]
    fn a_reachable_swarm_gets_the_min_power_currents(seed in any::<u64>(), robots in 4usize..=20) {
        let case = swarm_case(seed, 16, robots);
        let mut ours = RobotScales::new();
        let out = ours.allocate(&case.request()).unwrap();
        let reference = MinPower::new().allocate(&case.request()).unwrap();
        prop_assert_eq!(out.outcome, AllocationOutcome::Exact);
        prop_assert_eq!(reference.outcome, AllocationOutcome::Exact);
        for (a, b) in out.currents_a.iter().zip(&reference.currents_a) {
            prop_assert!((a - b).abs() <= 1e-9, "{} vs {}", a, b);
        }
    }
}

/// One robot asked ten times what its coils can make, the others what they can: a common scale
/// slows every robot to the greedy one's pace; one scale per robot leaves the others (almost)
/// nearly whole (each trades a few percent of its demand for power: `p / (2 w)`).
#[test]
fn one_robot_beyond_its_coils_does_not_slow_the_swarm() {
    let mut case = swarm_case(7, 16, 16);
    for target in &mut case.robots[0].targets {
        target.1 *= 10.0;
    }
    let common_scale = match DirectionPreserving::new()
        .allocate(&case.request())
        .unwrap()
        .outcome
    {
        AllocationOutcome::Scaled { alpha } => alpha,
        other => panic!("the greedy robot makes the swarm unreachable: {other:?}"),
    };
    let mut ours = RobotScales::new();
    let out = ours.allocate(&case.request()).unwrap();
    assert!(matches!(out.outcome, AllocationOutcome::Scaled { .. }));
    let scales = ours.scales();
    assert!(scales[0] < 0.5, "the greedy robot keeps {}", scales[0]);
    assert!(common_scale < 0.2, "the common scale is {common_scale}");
    assert!(
        scales[1..].iter().all(|s| *s >= 0.95),
        "{scales:?} (common scale {common_scale})"
    );
}

#[test]
fn a_shortfall_cost_must_be_finite_and_positive() {
    for w in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(RobotScales::new().with_shortfall_cost(w).is_err(), "{w}");
    }
    assert!(RobotScales::new().with_shortfall_cost(1.0).is_ok());
}

/// Two bugs of the first version, on demands a million times beyond the coils (with slew
/// bounds): the shortfall columns in units of the demand swamped the coils' entries of the
/// row-normalised rows (seed 38522: the objective 1.6e-4 above clarabel's), and a scale of
/// 2e-7 computed as `1 - t` lost its digits (seed 11477610850706916979: a row at 2.5 times its
/// scaled demand).
#[test]
fn regression_a_robot_asked_a_million_times_its_reach_keeps_its_direction() {
    for (seed, n) in [(38522, 64), (11477610850706916979, 16)] {
        let case = random_case(seed, n, 3, 4, false, true, Demand::Huge);
        let outcome = check(&case, &mut RobotScales::new()).unwrap();
        assert!(
            matches!(outcome, AllocationOutcome::Scaled { .. }),
            "{outcome:?}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// Raising one robot's shortfall cost never lowers its scale (from the optimality of both
    /// answers: `(w' - w)(t'^2 - t^2) <= 0`), and both answers are the optima of their
    /// shortfall problems.
    #[test]
    fn a_priority_never_lowers_the_robots_scale(seed in any::<u64>(), robots in 12usize..=20, k in 1.5f64..3.0, pick in any::<prop::sample::Index>(), factor in 2.0f64..1000.0) {
        let mut case = swarm_case(seed, 16, robots);
        case.scale_demands(k);
        let mut equal = RobotScales::new();
        check(&case, &mut equal)?;
        prop_assume!(!equal.last_fell_back() && !equal.scales().is_empty());
        let j = pick.index(case.robots.len());
        let mut priorities = vec![1.0; case.robots.len()];
        priorities[j] = factor;
        let mut favoured = RobotScales::new();
        favoured.set_priorities(&priorities).unwrap();
        check(&case, &mut favoured)?;
        prop_assume!(!favoured.last_fell_back() && !favoured.scales().is_empty());
        prop_assert!(favoured.scales()[j] >= equal.scales()[j] - 1e-6, "robot {}: {} with priority {} against {}", j, favoured.scales()[j], factor, equal.scales()[j]);
    }
}

#[test]
fn a_priority_must_be_finite_and_positive() {
    let mut ours = RobotScales::new();
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(ours.set_priorities(&[1.0, bad]).is_err(), "{bad}");
    }
    assert!(ours.set_priorities(&[1.0, 3.0]).is_ok());
}

/// A crowded swarm stays crowded: right after an allocation whose smallest scale is below
/// `CROWDED_STREAK_SCALE`, the attempt as asked is skipped (fewer Newton steps, the same
/// scales). A demand that has become reachable then gets scales just below 1 once, and the
/// min-power currents from the next allocation on.
#[test]
fn a_crowded_streak_skips_the_attempt_as_asked() {
    let mut crowded = swarm_case(3, 16, 16);
    crowded.scale_demands(3.0);
    let mut ours = RobotScales::new();
    let first = ours.allocate_report(&crowded.request()).unwrap();
    let AllocationOutcome::Scaled { alpha } = first.allocation.outcome else {
        panic!("not crowded: {:?}", first.allocation.outcome);
    };
    assert!(alpha < current_opt::CROWDED_STREAK_SCALE, "{alpha}");
    let first_scales = ours.scales().to_vec();
    let again = ours.allocate_report(&crowded.request()).unwrap();
    assert!(
        again.iterations < first.iterations,
        "{} steps, {} before",
        again.iterations,
        first.iterations
    );
    for (a, b) in ours.scales().iter().zip(&first_scales) {
        assert!((a - b).abs() <= 1e-6, "{a} vs {b}");
    }
    let reachable = swarm_case(3, 16, 16);
    let once = ours.allocate(&reachable.request()).unwrap();
    let AllocationOutcome::Scaled { alpha } = once.outcome else {
        panic!(
            "the streak's allocation was not skipped: {:?}",
            once.outcome
        );
    };
    assert!(alpha > 0.9, "{alpha}");
    assert_eq!(
        ours.allocate(&reachable.request()).unwrap().outcome,
        AllocationOutcome::Exact
    );
}

/// A budget of Newton steps for the attempt as asked (`with_attempt_steps`). A demand the
/// attempt meets within it gets the exact answer, bit for bit as without a budget. One step
/// short of what the attempt needs, the reachable demand gets the shortfall solve's answer:
/// every robot keeps its direction, with a scale just below 1, at the shortfall problem's
/// optimum (clarabel). An unreachable demand gets the same answer bit for bit either way.
#[test]
fn an_attempt_over_its_step_budget_is_scaled_not_waited_for() {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let budget = |steps: usize| {
        RobotScales::new().with_attempt_steps(std::num::NonZeroUsize::new(steps).unwrap())
    };
    let reachable = swarm_case(3, 16, 16);
    let free = RobotScales::new()
        .allocate_report(&reachable.request())
        .unwrap();
    assert_eq!(free.allocation.outcome, AllocationOutcome::Exact);
    let steps = free.iterations;
    assert!(steps >= 2, "{steps}");
    let within = budget(steps).allocate(&reachable.request()).unwrap();
    assert_eq!(within.outcome, AllocationOutcome::Exact);
    assert_eq!(bits(&within.currents_a), bits(&free.allocation.currents_a));
    let mut short = budget(steps - 1);
    let AllocationOutcome::Scaled { alpha } = check(&reachable, &mut short).unwrap() else {
        panic!("the attempt over its budget was waited for");
    };
    assert!(alpha > 0.9 && alpha < 1.0, "{alpha}");
    let mut unreachable = reachable.clone();
    unreachable.scale_demands(3.0);
    let a = RobotScales::new().allocate(&unreachable.request()).unwrap();
    let b = budget(steps - 1).allocate(&unreachable.request()).unwrap();
    assert!(
        matches!(a.outcome, AllocationOutcome::Scaled { .. }),
        "{:?}",
        a.outcome
    );
    assert_eq!(a.outcome, b.outcome);
    assert_eq!(bits(&a.currents_a), bits(&b.currents_a));
}

/// The shortfall solve's Newton matrix from every entry (`with_truncated_shortfall(false)`)
/// reaches the truncated matrix's optimum: 50 robots on 32 x 32 coils (150 rows, where the
/// kernel truncates) asked three times their reach, through a crowded streak. Each answer is
/// checked against clarabel (`check`), and the two agree on every robot's scale, by different
/// steps.
#[test]
fn the_shortfall_solve_reaches_one_optimum_from_either_matrix() {
    let mut case = swarm_case(5, 32, 50);
    case.scale_demands(3.0);
    let mut truncated = RobotScales::new();
    let mut full = RobotScales::new().with_truncated_shortfall(false);
    // The switch takes effect: the two take different Newton steps to the optimum (17 and 25
    // here; every robot is overloaded, where the truncated matrix is the faster one).
    let steps = |r: &RobotScales| {
        r.clone()
            .allocate_report(&case.request())
            .unwrap()
            .iterations
    };
    assert_ne!(steps(&truncated), steps(&full));
    for _ in 0..2 {
        let a = check(&case, &mut truncated).unwrap();
        let b = check(&case, &mut full).unwrap();
        assert!(matches!(a, AllocationOutcome::Scaled { .. }), "{a:?}");
        assert!(matches!(b, AllocationOutcome::Scaled { .. }), "{b:?}");
        for (s, t) in truncated.scales().iter().zip(full.scales()) {
            assert!((s - t).abs() <= 1e-6, "{s} vs {t}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4, ..ProptestConfig::default() })]

    /// 43 to 60 robots on a 32 x 32 array: 129 to 180 rows, from which the kernel solves its
    /// Newton steps by block-Jacobi conjugate gradients. Asked up to four times what the coils
    /// can make, every robot keeps its direction at the shortfall problem's optimum (clarabel),
    /// and the Cholesky factor at every step gives the same currents.
    #[test]
    fn a_swarm_of_many_rows_keeps_every_direction_at_the_optimum(seed in any::<u64>(), robots in 43usize..=60, k in 0.5f64..4.0) {
        let mut case = swarm_case(seed, 32, robots);
        case.scale_demands(k);
        prop_assert!(StackedProblem::from_request(&case.request()).unwrap().n_rows() >= 128);
        check(&case, &mut RobotScales::new())?;
        // Fresh allocators both: a second call would skip the attempt after a crowded one.
        let mut iterative = RobotScales::new();
        let mut direct = RobotScales::new().with_iterative_steps(false);
        let a = iterative.allocate(&case.request()).unwrap();
        let b = direct.allocate(&case.request()).unwrap();
        prop_assert_eq!(iterative.last_fell_back(), direct.last_fell_back());
        let largest = b.currents_a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (x, y) in a.currents_a.iter().zip(&b.currents_a) {
            prop_assert!((x - y).abs() <= 1e-7 * largest, "{} vs {}", x, y);
        }
        for (s, t) in iterative.scales().iter().zip(direct.scales()) {
            prop_assert!((s - t).abs() <= 1e-7, "scale {} vs {}", s, t);
        }
    }

    /// 12 to 60 robots on a 32 x 32 array with each robot's faint coils zeroed as the runner
    /// does, so that the scale form goes by coil straight into the kernel (no dense copy),
    /// asked up to four times what the coils can make: every robot keeps its direction at the
    /// shortfall problem's optimum (clarabel).
    #[test]
    fn a_pruned_swarm_keeps_every_direction_at_the_optimum(seed in any::<u64>(), robots in 12usize..=60, k in 0.5f64..4.0) {
        let mut case = swarm_case(seed, 32, robots);
        let density = case.prune_faint_forces(1e-4);
        prop_assert!(density < 0.35, "the case is multiplied by coil ({})", density);
        case.scale_demands(k);
        check(&case, &mut RobotScales::new())?;
    }

    /// A swarm on a 32 x 32 array (past `SPECULATIVE_ENTRIES`), asked in turn what the coils can
    /// make and several times more: the shortfall solve that runs beside the attempt as asked
    /// (and is stopped and discarded when the attempt succeeds) gives every answer bit for bit
    /// as the one run after a failed attempt, through a sequence of calls.
    #[test]
    fn the_speculative_shortfall_solve_changes_no_answer(seed in any::<u64>(), robots in 22usize..=30) {
        let base = swarm_case(seed, 32, robots);
        prop_assert!(
            StackedProblem::from_request(&base.request()).unwrap().a.len()
                >= current_opt::SPECULATIVE_ENTRIES
        );
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let mut beside = RobotScales::new();
        let mut after = RobotScales::new().with_speculative_shortfall(false);
        let mut outcomes = Vec::new();
        for k in [0.9, 4.0, 3.0, 0.5, 6.0, 0.95, 0.9] {
            let mut case = base.clone();
            case.scale_demands(k);
            let a = beside.allocate(&case.request()).unwrap();
            let b = after.allocate(&case.request()).unwrap();
            prop_assert_eq!(a.outcome, b.outcome, "k = {}", k);
            prop_assert_eq!(bits(&a.currents_a), bits(&b.currents_a), "k = {}", k);
            prop_assert_eq!(bits(beside.scales()), bits(after.scales()), "k = {}", k);
            outcomes.push(a.outcome);
        }
        // Both paths were taken: an attempt that succeeded (its shortfall solve discarded)
        // and scaled answers.
        prop_assert!(outcomes.contains(&AllocationOutcome::Exact), "{:?}", outcomes);
        prop_assert!(outcomes.iter().any(|o| matches!(o, AllocationOutcome::Scaled { .. })), "{:?}", outcomes);
        prop_assert_eq!(outcomes.last(), Some(&AllocationOutcome::Exact));
        // The last attempt succeeded and stopped its shortfall solve. A small problem next
        // (below the threshold: its shortfall solve runs alone, after the attempt) is solved
        // as by a fresh allocator: the stop does not outlive its call.
        let mut small = swarm_case(seed, 16, 16);
        small.scale_demands(4.0);
        let a = beside.allocate(&small.request()).unwrap();
        let b = RobotScales::new().allocate(&small.request()).unwrap();
        prop_assert!(!beside.last_fell_back());
        prop_assert_eq!(a.outcome, b.outcome);
        prop_assert_eq!(bits(&a.currents_a), bits(&b.currents_a));
    }
}

#[test]
fn a_residual_tolerance_must_lie_in_its_range() {
    use current_opt::{MAX_RESIDUAL_TOLERANCE, MIN_RESIDUAL_TOLERANCE};
    for tol in [
        0.0,
        -1e-9,
        f64::NAN,
        f64::INFINITY,
        0.5 * MIN_RESIDUAL_TOLERANCE,
        2.0 * MAX_RESIDUAL_TOLERANCE,
    ] {
        assert!(
            RobotScales::new().with_residual_tolerance(tol).is_err(),
            "{tol}"
        );
    }
    for tol in [MIN_RESIDUAL_TOLERANCE, 1e-9, MAX_RESIDUAL_TOLERANCE] {
        assert!(
            RobotScales::new().with_residual_tolerance(tol).is_ok(),
            "{tol}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4, ..ProptestConfig::default() })]

    /// 43 to 60 pruned robots on a 32 x 32 array (the runner's swarm path: by coil, conjugate
    /// gradients), asked up to four times what the coils can make, allocated to a relative
    /// residual of 1e-9 as the runner does: within the box, with the tight allocator's outcome,
    /// every robot's scale within 1e-7 of its answer and every current within 1e-7 of the
    /// largest.
    #[test]
    fn a_residual_tolerance_keeps_the_box_and_the_tight_answer(seed in any::<u64>(), robots in 43usize..=60, k in 0.5f64..4.0) {
        let mut case = swarm_case(seed, 32, robots);
        case.prune_faint_forces(1e-4);
        case.scale_demands(k);
        let problem = StackedProblem::from_request(&case.request()).unwrap();
        prop_assert!(problem.n_rows() >= 128);
        let mut loose = RobotScales::new().with_residual_tolerance(1e-9).unwrap();
        let mut tight = RobotScales::new();
        let a = loose.allocate(&case.request()).unwrap();
        let b = tight.allocate(&case.request()).unwrap();
        prop_assert!(problem.within_bounds(&a.currents_a));
        prop_assert_eq!(loose.last_fell_back(), tight.last_fell_back());
        prop_assert_eq!(
            std::mem::discriminant(&a.outcome),
            std::mem::discriminant(&b.outcome),
            "{:?} against {:?}", a.outcome, b.outcome
        );
        for (s, t) in loose.scales().iter().zip(tight.scales()) {
            prop_assert!((s - t).abs() <= 1e-7, "scale {} against {}", s, t);
        }
        let largest = b.currents_a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let worst = a.currents_a.iter().zip(&b.currents_a).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        prop_assert!(worst <= 1e-7 * largest, "a current off by {} of {}", worst, largest);
    }
}
