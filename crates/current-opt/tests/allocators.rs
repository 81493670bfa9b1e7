//! Regularised, DirectionPreserving, SparseL1 and FourAdjacent on random and structured problems.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

mod common;

use common::{Demand, random_case, swarm_case};
use current_opt::{
    DirectionPreserving, FourAdjacent, MinPower, OracleAccuracy, OracleStatus, Regularised,
    SparseL1, StackedProblem, max_scale_clarabel, subtract_feed_forward,
};
use magnav_core::{
    Actuation, AllocationOutcome, AllocationRequest, CoilLimits, CurrentAllocator, RobotDemand,
    RowKind, Vec2, Vec3,
};
use proptest::prelude::*;

fn demand_of(i: u8) -> Demand {
    [
        Demand::Reachable,
        Demand::Unreachable,
        Demand::Zero,
        Demand::Huge,
    ][i as usize % 4]
}

fn abs_scale(problem: &StackedProblem, x: &[f64]) -> f64 {
    (0..problem.n_rows())
        .map(|r| {
            problem.d[r].abs()
                + problem
                    .row(r)
                    .iter()
                    .zip(x)
                    .map(|(a, i)| (a * i).abs())
                    .sum::<f64>()
        })
        .sum::<f64>()
        .max(1e-300)
}

/// clarabel's largest scale and its relative accuracy: a fully solved LP is good to 1e-6, one
/// clarabel only `AlmostSolved` to its reduced tolerances (5e-5 on the gap) to 1e-4. A
/// `Solved` answer is preferred, from the tight settings first.
fn largest_scale(problem: &StackedProblem) -> (f64, f64) {
    let mut almost = None;
    for accuracy in [OracleAccuracy::Tight, OracleAccuracy::Default] {
        match max_scale_clarabel(problem, accuracy) {
            Ok(lp) if lp.status == OracleStatus::Solved => return (lp.extra[0], 1e-6),
            Ok(lp) if lp.status == OracleStatus::AlmostSolved => {
                almost.get_or_insert(lp.extra[0]);
            }
            _ => {}
        }
    }
    (almost.expect("clarabel solves the direction LP"), 1e-4)
}

/// Solves a random `Regularised` case and checks the box, the reported residual and that the
/// projected gradient of the objective vanishes.
fn regularised_stationarity(
    seed: u64,
    n: usize,
    demand: Demand,
    ill: bool,
    mu: f64,
) -> Result<(), String> {
    let case = random_case(seed, n, 3, 1, ill, true, demand);
    let problem = StackedProblem::from_request(&case.request()).unwrap();
    let lambda = 1e-6;
    let out = Regularised::new(lambda, mu)
        .unwrap()
        .allocate(&case.request())
        .unwrap();
    let x = &out.currents_a;
    if !problem.within_bounds(x) {
        return Err("outside the box".into());
    }
    let AllocationOutcome::LeastSquares { residual } = out.outcome else {
        return Err(format!("outcome {:?}", out.outcome));
    };
    if (residual - problem.residual_norm(x)).abs() > 1e-12 * residual.max(1e-30) {
        return Err(format!(
            "residual {residual} is not the currents' {}",
            problem.residual_norm(x)
        ));
    }
    // Projected gradient of |W(Ax - d)|^2 + lambda sum R x^2 + mu |x - p|^2 vanishes.
    let w = 1e6;
    let e: Vec<f64> = problem
        .apply(x)
        .iter()
        .zip(&problem.d)
        .map(|(a, b)| w * (a - b))
        .collect();
    for l in 0..n {
        let grad = 2.0 * (0..3).map(|r| w * problem.row(r)[l] * e[r]).sum::<f64>()
            + 2.0 * (lambda * problem.resistance_ohm[l] + mu) * x[l]
            - 2.0 * mu * problem.previous_a[l];
        let tol = 1e-7 * (1.0 + grad.abs().max(e.iter().fold(0.0f64, |a, b| a.max(b.abs()))));
        let (lo, hi) = (problem.lower_a[l], problem.upper_a[l]);
        let bad = if x[l] <= lo {
            grad < -tol
        } else if x[l] >= hi {
            grad > tol
        } else {
            grad.abs() > tol
        };
        if bad {
            return Err(format!(
                "coil {l} at {} in [{lo}, {hi}] has gradient {grad} (tol {tol})",
                x[l]
            ));
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn regularised_never_fails_and_is_stationary(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 16, 64]), d in 0u8..4, ill in any::<bool>(), mu in prop::sample::select(vec![0.0, 1e-3])) {
        if let Err(why) = regularised_stationarity(seed, n, demand_of(d), ill, mu) {
            prop_assert!(false, "{}", why);
        }
    }

    /// With a coarse tolerance the answer keeps the direction exactly and its alpha is within
    /// the tolerance below the largest reachable one.
    #[test]
    fn direction_preserving_with_a_coarse_tolerance_is_within_it(seed in any::<u64>(), n in prop::sample::select(vec![16usize, 64]), rel in prop::sample::select(vec![1e-3, 1e-2])) {
        let case = random_case(seed, n, 3, 1, false, false, Demand::Unreachable);
        let problem = StackedProblem::from_request(&case.request()).unwrap();
        let out = DirectionPreserving::new().with_tolerance(rel).unwrap().allocate(&case.request()).unwrap();
        let x = &out.currents_a;
        prop_assert!(problem.within_bounds(x));
        if let AllocationOutcome::Scaled { alpha } = out.outcome {
            let achieved = problem.apply(x);
            let err: f64 = achieved.iter().zip(&problem.d).map(|(a, b)| (a - alpha * b).powi(2)).sum::<f64>().sqrt();
            prop_assert!(err <= 1e-9 * abs_scale(&problem, x), "off direction by {}", err);
            let mut rescaled = problem.clone();
            for v in &mut rescaled.d { *v *= alpha; }
            let lp = max_scale_clarabel(&rescaled, OracleAccuracy::Tight).or_else(|_| max_scale_clarabel(&rescaled, OracleAccuracy::Default)).unwrap();
            // lp.extra[0] is the largest reachable alpha over the one returned.
            prop_assert!(lp.extra[0] >= 1.0 - 1e-6, "alpha {alpha} is not reachable");
            prop_assert!(lp.extra[0] <= 1.0 + 2.0 * rel + 1e-6, "alpha {alpha} is {} below the largest", lp.extra[0] - 1.0);
        } else {
            prop_assert_eq!(out.outcome, AllocationOutcome::Exact);
        }
    }

    #[test]
    fn direction_preserving_rejects_a_bad_tolerance(rel in prop::sample::select(vec![0.0, -1e-3, 0.9, f64::NAN])) {
        prop_assert!(DirectionPreserving::new().with_tolerance(rel).is_err());
    }

    #[test]
    fn direction_preserving_keeps_the_direction(seed in any::<u64>(), n in prop::sample::select(vec![4usize, 16, 64]), d in 0u8..4, slew in any::<bool>()) {
        let case = random_case(seed, n, 3, 1, false, slew, demand_of(d));
        let problem = StackedProblem::from_request(&case.request()).unwrap();
        let out = DirectionPreserving::new().allocate(&case.request()).unwrap();
        let x = &out.currents_a;
        prop_assert!(problem.within_bounds(x));
        let achieved = problem.apply(x);
        match out.outcome {
            AllocationOutcome::Exact => {
                prop_assert!(problem.residual_norm(x) <= 1e-9 * abs_scale(&problem, x));
            }
            AllocationOutcome::Scaled { alpha } => {
                prop_assert!((0.0..1.0).contains(&alpha));
                let err: f64 = achieved.iter().zip(&problem.d).map(|(a, b)| (a - alpha * b).powi(2)).sum::<f64>().sqrt();
                prop_assert!(err <= 1e-9 * abs_scale(&problem, x), "off direction by {}", err);
                // No larger alpha is reachable. clarabel's tolerance is absolute in alpha, so ask
                // it about the demand rescaled to 1.001 alpha d, where the answer is O(1).
                let mut rescaled = problem.clone();
                for v in &mut rescaled.d { *v *= alpha * 1.001; }
                let lp = max_scale_clarabel(&rescaled, OracleAccuracy::Tight).or_else(|_| max_scale_clarabel(&rescaled, OracleAccuracy::Default)).unwrap();
                prop_assert!((lp.extra[0] * 1.001 - 1.0).abs() <= 1e-6, "alpha {} vs LP {}", alpha, lp.extra[0] * 1.001 * alpha);
            }
            AllocationOutcome::LeastSquares { .. } => {
                // Only when even alpha = 0 is unreachable (slew bounds exclude A I = 0).
                prop_assert!(slew);
                let lp = max_scale_clarabel(&problem, OracleAccuracy::Default);
                prop_assert!(lp.map(|s| s.status == OracleStatus::Infeasible).unwrap_or(true));
            }
            AllocationOutcome::Infeasible => prop_assert!(false, "never Infeasible"),
        }
        if matches!(demand_of(d), Demand::Reachable) {
            prop_assert_eq!(out.outcome, AllocationOutcome::Exact);
        }
    }

    #[test]
    fn sparse_l1_uses_few_coils_and_fewest_amperes(seed in any::<u64>(), n in prop::sample::select(vec![8usize, 16, 64])) {
        let case = random_case(seed, n, 3, 1, false, false, Demand::Reachable);
        let problem = StackedProblem::from_request(&case.request()).unwrap();
        let out = SparseL1::new().allocate(&case.request()).unwrap();
        let x = &out.currents_a;
        prop_assert!(problem.within_bounds(x));
        prop_assert_eq!(out.outcome, AllocationOutcome::Exact);
        let l1: f64 = x.iter().map(|v| v.abs()).sum();
        let min_power = MinPower::new().allocate(&case.request()).unwrap();
        let l1_mp: f64 = min_power.currents_a.iter().map(|v| v.abs()).sum();
        prop_assert!(l1 <= l1_mp * (1.0 + 1e-6));
        // An LP vertex has at most m currents strictly between their bounds and non-zero.
        let peak = x.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let interior = (0..n).filter(|&l| {
            let t = 1e-5 * peak;
            x[l].abs() > t && x[l] > problem.lower_a[l] + t && x[l] < problem.upper_a[l] - t
        }).count();
        prop_assert!(interior <= 3, "{} interior non-zero currents", interior);
    }

    #[test]
    fn four_adjacent_is_min_power_on_a_four_coil_system(seed in any::<u64>()) {
        let case = random_case(seed, 4, 3, 1, false, true, Demand::Reachable);
        let joint = MinPower::new().allocate(&case.request()).unwrap();
        let mut heuristic = FourAdjacent::by_influence(Box::new(MinPower::new()));
        let out = heuristic.allocate(&case.request()).unwrap();
        prop_assert_eq!(out.outcome, joint.outcome);
        for (a, b) in out.currents_a.iter().zip(&joint.currents_a) {
            prop_assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    // 12 to 20 robots (36 to 60 rows) on a 16 x 16 array asked 1.2 to 3 times what the coils can
    // make together: alpha is found by the exact solver alone, without clarabel. It must be
    // certified (the direction exact, the box kept), never above the LP's largest scale, and at
    // most 2 % below it (probes near the edge that stall count as unreachable).
    #[test]
    fn direction_preserving_on_a_swarm_finds_a_certified_scale_near_the_largest(seed in any::<u64>(), robots in 12usize..=20, k in 1.2f64..3.0, pruned in any::<bool>()) {
        // Pruned as the runner's swarm, on a 32 x 32 array, the rows go by coil straight into
        // the kernel, and the search's bound from the multipliers is summed by coil.
        let mut case = swarm_case(seed, if pruned { 32 } else { 16 }, robots);
        if pruned {
            let density = case.prune_faint_forces(1e-4);
            prop_assert!(density < 0.35, "the case is multiplied by coil ({})", density);
        }
        case.scale_demands(k);
        let problem = StackedProblem::from_request(&case.request()).unwrap();
        prop_assert!(problem.n_rows() >= 32, "the case exercises the kernel-only search");
        let (largest, accuracy) = largest_scale(&problem);
        let largest = largest.min(1.0);
        let out = DirectionPreserving::new().allocate(&case.request()).unwrap();
        let x = &out.currents_a;
        prop_assert!(problem.within_bounds(x));
        match out.outcome {
            AllocationOutcome::Exact => prop_assert!(largest >= 1.0 - accuracy, "exact where the LP says {}", largest),
            AllocationOutcome::Scaled { alpha } => {
                let achieved = problem.apply(x);
                let err: f64 = achieved.iter().zip(&problem.d).map(|(a, b)| (a - alpha * b).powi(2)).sum::<f64>().sqrt();
                prop_assert!(err <= 1e-9 * abs_scale(&problem, x), "off direction by {}", err);
                prop_assert!(alpha <= largest * (1.0 + accuracy), "alpha {} above the LP's {} (to {})", alpha, largest, accuracy);
                prop_assert!(alpha >= 0.98 * largest, "alpha {} far below the LP's {}", alpha, largest);
            }
            other => prop_assert!(false, "{:?}", other),
        }
    }
}

/// clarabel stopped 1e-5 of the peak away from the LP vertex, so a coil that is off at the vertex
/// carried 12 uA and four currents were interior. The crossover moves it onto the vertex (and
/// `every_allocator_makes_the_two_plus_two_pattern_on_the_microcoils` checks that a whole optimal
/// face keeps the interior point's balanced currents instead of jumping to one of its vertices).
#[test]
fn regression_sparse_l1_returns_the_vertex_not_the_interior_point_near_it() {
    let case = random_case(
        18376694588783076716,
        8,
        3,
        1,
        false,
        false,
        Demand::Reachable,
    );
    let problem = StackedProblem::from_request(&case.request()).unwrap();
    let out = SparseL1::new().allocate(&case.request()).unwrap();
    let x = &out.currents_a;
    assert_eq!(out.outcome, AllocationOutcome::Exact);
    assert!(problem.within_bounds(x));
    let on_breakpoint =
        |l: usize| x[l] == 0.0 || x[l] == problem.lower_a[l] || x[l] == problem.upper_a[l];
    let interior = (0..8).filter(|&l| !on_breakpoint(l)).count();
    assert!(
        interior <= 3,
        "{interior} currents off every breakpoint: {x:?}"
    );
    assert!(problem.residual_norm(x) <= 1e-9 * problem.residual_scale(x));
}

/// Force per ampere on a -z magnet (moment `m_robot`) above a planar coil modelled as a vertical
/// dipole: F = m_robot . grad B_z with the moment down, by central differences. Synthetic but with
/// the right symmetry and decay.
fn dipole_force_per_ampere(coil: Vec2, robot: Vec3, m_coil: f64, m_robot: f64) -> Vec3 {
    let bz = |p: Vec3| {
        let r = p - Vec3::new(coil.x, coil.y, 0.0);
        let d = r.length();
        1e-7 * m_coil * (3.0 * r.z * r.z / d.powi(5) - 1.0 / d.powi(3))
    };
    let h = 1e-7;
    let g = |e: Vec3| (bz(robot + e * h) - bz(robot - e * h)) / (2.0 * h);
    // U = -m.B with m = -m_robot z: U = m_robot Bz, F = -grad U.
    -m_robot * Vec3::new(g(Vec3::X), g(Vec3::Y), g(Vec3::Z))
}

/// An 8 x 8 array, 500 um pitch, robot in the middle of the four centre coils at 275 um.
fn array_case(robot_xy: &[Vec2], force: Vec3) -> (Vec<RobotDemand>, Vec<Vec2>) {
    let pitch = 500e-6;
    let centres: Vec<Vec2> = (0..64)
        .map(|l| {
            Vec2::new(
                ((l % 8) as f64 - 3.5) * pitch,
                ((l / 8) as f64 - 3.5) * pitch,
            )
        })
        .collect();
    let robots = robot_xy
        .iter()
        .map(|p| {
            let mut a =
                Actuation::zeros(vec![RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ], 64);
            for (l, c) in centres.iter().enumerate() {
                let f = dipole_force_per_ampere(*c, Vec3::new(p.x, p.y, 275e-6), 3e-7, 1.1e-6);
                a.set(RowKind::ForceX, l, f.x);
                a.set(RowKind::ForceY, l, f.y);
                a.set(RowKind::ForceZ, l, f.z);
            }
            RobotDemand {
                actuation: a,
                targets: vec![
                    (RowKind::ForceX, force.x),
                    (RowKind::ForceY, force.y),
                    (RowKind::ForceZ, force.z),
                ],
            }
        })
        .collect();
    (robots, centres)
}

#[test]
fn array_pure_x_force_gives_the_two_plus_two_pattern() {
    let (robots, centres) = array_case(&[Vec2::ZERO], Vec3::new(0.7e-6, 0.0, 0.0));
    let limits = vec![CoilLimits::new(1.0, 1.0); 64];
    let previous = vec![0.0; 64];
    let request = AllocationRequest {
        robots: &robots,
        limits: &limits,
        previous_a: &previous,
        dt_s: 0.01,
    };
    let mut heuristic = FourAdjacent::new(centres.clone(), Box::new(MinPower::new()));
    heuristic.set_robot_positions(&[Vec2::ZERO]);
    let four = heuristic.allocate_report(&request).unwrap();
    assert_eq!(four.allocation.outcome, AllocationOutcome::Exact);
    let near = heuristic.selected_coils(&request).unwrap()[0].clone();
    let mut near_sorted = near.clone();
    near_sorted.sort_unstable();
    assert_eq!(near_sorted, vec![27, 28, 35, 36]);
    let i = &four.allocation.currents_a;
    // Left pair (x < 0: coils 27, 35) one sign, right pair (28, 36) the other, equal magnitude.
    assert!(i[27].abs() > 1e-3);
    for (l, want) in [(27, i[27]), (35, i[27]), (28, -i[27]), (36, -i[27])] {
        assert!(
            (i[l] - want).abs() <= 1e-9 * i[27].abs(),
            "coil {l}: {} vs {want}",
            i[l]
        );
    }
    assert_eq!(four.active_coils(1e-12), 4);

    // The joint optimum over all 64 coils keeps the mirror symmetry and needs less power.
    let joint = MinPower::new().allocate_report(&request).unwrap();
    assert_eq!(joint.allocation.outcome, AllocationOutcome::Exact);
    let j = &joint.allocation.currents_a;
    for l in 0..64 {
        let (col, row) = (l % 8, l / 8);
        let mirror_x = row * 8 + (7 - col);
        let mirror_y = (7 - row) * 8 + col;
        assert!(
            (j[l] + j[mirror_x]).abs() <= 1e-9 * j[27].abs(),
            "x mirror at {l}"
        );
        assert!(
            (j[l] - j[mirror_y]).abs() <= 1e-9 * j[27].abs(),
            "y mirror at {l}"
        );
    }
    assert!(joint.power_w < four.power_w);
}

#[test]
fn four_adjacent_ignores_cross_talk_that_joint_allocation_handles() {
    // Two robots 1 mm apart: each robot's four coils push the other one too.
    let p = [Vec2::new(0.0, 0.0), Vec2::new(1e-3, 0.0)];
    let (robots, centres) = array_case(&p, Vec3::new(0.5e-6, 0.0, 0.0));
    let limits = vec![CoilLimits::new(1.0, 1.0); 64];
    let previous = vec![0.0; 64];
    let request = AllocationRequest {
        robots: &robots,
        limits: &limits,
        previous_a: &previous,
        dt_s: 0.01,
    };
    let joint = MinPower::new().allocate_report(&request).unwrap();
    assert_eq!(joint.allocation.outcome, AllocationOutcome::Exact);
    let mut heuristic = FourAdjacent::new(centres, Box::new(MinPower::new()));
    heuristic.set_robot_positions(&p);
    let four = heuristic.allocate_report(&request).unwrap();
    let AllocationOutcome::LeastSquares { residual } = four.allocation.outcome else {
        panic!(
            "cross-talk should spoil the heuristic: {:?}",
            four.allocation.outcome
        )
    };
    assert!(residual > 1e-3 * 0.5e-6, "residual {residual}");
    assert!(joint.residual <= 1e-9 * residual);
}

#[test]
fn four_adjacent_without_positions_is_a_shape_error() {
    let (robots, centres) = array_case(&[Vec2::ZERO], Vec3::new(0.7e-6, 0.0, 0.0));
    let limits = vec![CoilLimits::new(1.0, 1.0); 64];
    let previous = vec![0.0; 64];
    let request = AllocationRequest {
        robots: &robots,
        limits: &limits,
        previous_a: &previous,
        dt_s: 0.01,
    };
    let mut heuristic = FourAdjacent::new(centres, Box::new(MinPower::new()));
    assert!(matches!(
        heuristic.allocate(&request),
        Err(magnav_core::AllocError::Shape { .. })
    ));
}

#[test]
fn feed_forward_subtracts_known_forces_from_force_targets_only() {
    let mut demand = RobotDemand {
        actuation: Actuation::zeros(vec![RowKind::ForceX, RowKind::FieldZ], 2),
        targets: vec![(RowKind::ForceX, 1e-6), (RowKind::FieldZ, 1e-3)],
    };
    subtract_feed_forward(&mut demand, Vec3::new(0.25e-6, 9.0, 9.0));
    assert_eq!(
        demand.targets,
        vec![(RowKind::ForceX, 0.75e-6), (RowKind::FieldZ, 1e-3)]
    );
}

#[test]
fn regularised_rejects_a_degenerate_objective() {
    assert!(Regularised::new(0.0, 0.0).is_err());
    assert!(Regularised::new(f64::NAN, 0.0).is_err());
    assert!(Regularised::new(-1.0, 0.0).is_err());
}

/// Regression: the bisection's probes near the edge of the reachable set warm-started from each
/// other stopped at a 1e-9 residual, failed the 1e-10 certificate, and a reachable scaled demand
/// fell back to least squares. Probes now start cold.
#[test]
fn regression_direction_probes_start_cold() {
    for seed in [508742597771032262u64, 508609448718989235] {
        let case = common::random_case(seed, 16, 3, 1, false, true, Demand::Huge);
        let out = DirectionPreserving::new()
            .allocate(&case.request())
            .unwrap();
        assert!(
            matches!(out.outcome, AllocationOutcome::Scaled { .. }),
            "seed {seed}: {:?}",
            out.outcome
        );
    }
}

/// CI drew a zero demand on an ill-conditioned 16-coil problem where the kernel stalled and
/// `Regularised` returned its unconverged iterate: a coil on its lower bound with a gradient
/// pushing it inwards.
#[test]
fn regression_regularised_does_not_return_a_stalled_iterate() {
    regularised_stationarity(14_559_776_251_184_364_483, 16, Demand::Zero, true, 0.0).unwrap();
}

/// A 1000-case run of `direction_preserving_on_a_swarm_finds_a_certified_scale_near_the_largest`
/// drew a swarm whose probe at alpha = 0.800 (the largest is 0.828) stalled: one residual step
/// from the optimum, the full Newton step's gain fell below the rounding of the dual value, the
/// Armijo test rejected it and the tiny steps it accepted instead never converged. The search
/// then took 0.800 as unreachable.
#[test]
fn regression_swarm_probe_accepts_the_full_step_below_the_dual_rounding() {
    let mut case = swarm_case(1_219_862_932_742_989_644, 16, 12);
    for demand in &mut case.robots {
        for target in &mut demand.targets {
            target.1 *= 1.615_322_775_861_923_7;
        }
    }
    let problem = StackedProblem::from_request(&case.request()).unwrap();
    let (largest, accuracy) = largest_scale(&problem);
    let out = DirectionPreserving::new()
        .allocate(&case.request())
        .unwrap();
    let AllocationOutcome::Scaled { alpha } = out.outcome else {
        panic!("{:?}", out.outcome)
    };
    let x = &out.currents_a;
    assert!(problem.within_bounds(x));
    let err: f64 = problem
        .apply(x)
        .iter()
        .zip(&problem.d)
        .map(|(a, b)| (a - alpha * b).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        err <= 1e-9 * abs_scale(&problem, x),
        "off direction by {err}"
    );
    assert!(alpha <= largest * (1.0 + accuracy));
    assert!(alpha >= 0.99 * largest, "alpha {alpha}, largest {largest}");
}

/// A 1000-case run of `sparse_l1_uses_few_coils_and_fewest_amperes` drew a problem where the
/// crossover found the vertex (coil 61's 31 uA to zero) but rejected it: it met the rows exactly
/// and cost 3.3e-9 more amperes than clarabel's point, which missed them by 1.2e-9, within
/// clarabel's 1e-8 tolerance. Four currents stayed strictly inside their box.
#[test]
fn regression_sparse_l1_crossover_allows_for_clarabels_accuracy() {
    let case = random_case(
        14_659_644_370_161_028_973,
        64,
        3,
        1,
        false,
        false,
        Demand::Reachable,
    );
    let problem = StackedProblem::from_request(&case.request()).unwrap();
    let x = SparseL1::new()
        .allocate(&case.request())
        .unwrap()
        .currents_a;
    assert!(problem.within_bounds(&x));
    assert!(problem.residual_norm(&x) <= 1e-9 * problem.residual_scale(&x));
    let peak = x.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let t = 1e-5 * peak;
    let interior = (0..x.len())
        .filter(|&l| {
            x[l].abs() > t && x[l] > problem.lower_a[l] + t && x[l] < problem.upper_a[l] - t
        })
        .count();
    assert!(interior <= 3, "{interior} interior non-zero currents");
}
