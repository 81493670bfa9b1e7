//! The solvers against a brute-force oracle, the validator and hand-made instances.
#![allow(clippy::unwrap_used, missing_docs)]

use std::collections::{HashSet, VecDeque};
use std::time::Duration;

use coordinator::{
    ConflictRule, Grid, Instance, Outcome, SolveConfig, Solver, Vertex, solve, validate,
};
use magnav_core::Cell;
use proptest::prelude::*;

fn cells(p: &[(u32, u32)]) -> Vec<Cell> {
    p.iter().map(|&(x, y)| Cell::new(x, y)).collect()
}

fn config(rule: ConflictRule) -> SolveConfig {
    SolveConfig {
        time_limit: Duration::from_secs(5),
        rule,
        seed: 7,
    }
}

/// Breadth-first search over joint configurations: is the goal configuration reachable?
fn joint_reachable(inst: &Instance, rule: &ConflictRule) -> bool {
    let g = &inst.grid;
    let n = inst.agents();
    if rule.config_conflict(g, 0, &inst.starts).is_some() {
        return false;
    }
    let mut seen: HashSet<Vec<Vertex>> = HashSet::from([inst.starts.clone()]);
    let mut queue = VecDeque::from([inst.starts.clone()]);
    while let Some(c) = queue.pop_front() {
        if c == inst.goals {
            return true;
        }
        let opts: Vec<Vec<Vertex>> = c
            .iter()
            .map(|&u| {
                let mut o = g.neighbours(u).to_vec();
                o.push(u);
                o
            })
            .collect();
        let mut idx = vec![0usize; n];
        loop {
            let next: Vec<Vertex> = (0..n).map(|i| opts[i][idx[i]]).collect();
            if rule.step_conflict(g, 0, &c, &next).is_none() && seen.insert(next.clone()) {
                queue.push_back(next);
            }
            let mut k = 0;
            while k < n {
                idx[k] += 1;
                if idx[k] < opts[k].len() {
                    break;
                }
                idx[k] = 0;
                k += 1;
            }
            if k == n {
                break;
            }
        }
    }
    false
}

#[test]
fn lacam_proves_a_corridor_swap_unsolvable() {
    let grid = Grid::from_rows(&["...."]).unwrap();
    let inst = Instance::new(grid, &cells(&[(0, 0), (3, 0)]), &cells(&[(3, 0), (0, 0)])).unwrap();
    let r = solve(&inst, Solver::Lacam, &config(ConflictRule::STANDARD));
    assert_eq!(r.outcome, Outcome::Unsolvable);
    assert!(!joint_reachable(&inst, &ConflictRule::STANDARD));
}

#[test]
fn every_solver_passes_two_robots_through_a_pocket() {
    let grid = Grid::from_rows(&["....", "@.@@"]).unwrap();
    let inst = Instance::new(grid, &cells(&[(0, 0), (3, 0)]), &cells(&[(3, 0), (0, 0)])).unwrap();
    for solver in [
        Solver::Lacam,
        Solver::LacamStar,
        Solver::Pibt,
        Solver::Prioritized,
    ] {
        let r = solve(&inst, solver, &config(ConflictRule::STANDARD));
        match r.outcome {
            Outcome::Solved(plan) => validate(&inst, &plan, &ConflictRule::STANDARD).unwrap(),
            // The baselines are incomplete; only LaCAM must succeed.
            other => assert!(
                matches!(solver, Solver::Pibt | Solver::Prioritized),
                "{solver:?}: {other:?}"
            ),
        }
    }
}

#[test]
fn lacam_star_never_worse_than_lacam_and_optimal_on_a_tiny_instance() {
    // Three robots on a 3x3 open grid: LaCAM* exhausts the search and proves its plan optimal.
    let grid = Grid::from_rows(&["...", "...", "..."]).unwrap();
    let inst = Instance::new(
        grid,
        &cells(&[(0, 0), (2, 0), (1, 2)]),
        &cells(&[(2, 2), (0, 2), (1, 0)]),
    )
    .unwrap();
    let first = solve(&inst, Solver::Lacam, &config(ConflictRule::STANDARD));
    let best = solve(&inst, Solver::LacamStar, &config(ConflictRule::STANDARD));
    let (Outcome::Solved(p1), Outcome::Solved(p2)) = (&first.outcome, &best.outcome) else {
        panic!("solvable");
    };
    validate(&inst, p2, &ConflictRule::STANDARD).unwrap();
    assert!(best.proved_optimal);
    assert!(p2.sum_of_costs() <= p1.sum_of_costs());
    // Lower bound: individual shortest paths 4 + 4 + 2 = 10; they must interact in the middle.
    assert!(p2.sum_of_costs() >= 10);
}

fn arb_instance() -> impl Strategy<Value = Instance> {
    (2u32..5, 2u32..5, 1usize..4, any::<u64>()).prop_filter_map(
        "enough free cells",
        |(w, h, n, seed)| {
            let mut s = seed;
            let mut rnd = |m: u64| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 33) % m
            };
            let passable: Vec<bool> = (0..w * h).map(|_| rnd(100) < 80).collect();
            let grid = Grid::from_passable(w, h, passable).ok()?;
            let free: Vec<u32> = (0..grid.len() as u32)
                .filter(|&v| grid.is_free(v))
                .collect();
            if free.len() < n {
                return None;
            }
            let pick = |rnd: &mut dyn FnMut(u64) -> u64| {
                let mut f = free.clone();
                (0..n)
                    .map(|_| grid.cell(f.remove(rnd(f.len() as u64) as usize)))
                    .collect::<Vec<_>>()
            };
            let starts = pick(&mut rnd);
            let goals = pick(&mut rnd);
            Instance::new(grid.clone(), &starts, &goals).ok()
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// LaCAM is complete: it solves exactly the instances the joint-space BFS can solve, under
    /// every rule, and each plan passes the validator.
    #[test]
    fn lacam_agrees_with_joint_bfs(inst in arb_instance(), sep in 1u32..3, rot in any::<bool>()) {
        let rule = ConflictRule { min_separation: sep, forbid_rotations: rot };
        let reachable = joint_reachable(&inst, &rule);
        let r = solve(&inst, Solver::Lacam, &config(rule));
        match r.outcome {
            Outcome::Solved(plan) => {
                prop_assert!(reachable);
                prop_assert!(validate(&inst, &plan, &rule).is_ok(), "{:?}", validate(&inst, &plan, &rule));
            }
            Outcome::Unsolvable => prop_assert!(!reachable),
            other => prop_assert!(false, "unexpected {:?}", other),
        }
    }

    /// Every plan of the incomplete solvers is valid too.
    #[test]
    fn baselines_return_only_valid_plans(inst in arb_instance(), sep in 1u32..3) {
        let rule = ConflictRule { min_separation: sep, forbid_rotations: false };
        for solver in [Solver::Pibt, Solver::Prioritized, Solver::LacamStar] {
            let cfg = SolveConfig { time_limit: Duration::from_millis(200), ..config(rule) };
            if let Outcome::Solved(plan) = solve(&inst, solver, &cfg).outcome {
                prop_assert!(validate(&inst, &plan, &rule).is_ok(), "{:?} {:?}", solver, validate(&inst, &plan, &rule));
            }
        }
    }
}

/// Regression: starts closer than the separation used to come back "solved" with a plan the
/// validator rejects at t = 0; now every solver reports the instance unsolvable.
#[test]
fn regression_starts_breaking_separation_are_unsolvable() {
    let grid = Grid::from_rows(&["....", "...."]).unwrap();
    let inst = Instance::new(grid, &cells(&[(0, 0), (1, 1)]), &cells(&[(3, 0), (0, 1)])).unwrap();
    let rule = ConflictRule {
        min_separation: 2,
        forbid_rotations: false,
    };
    for solver in [
        Solver::Lacam,
        Solver::LacamStar,
        Solver::Pibt,
        Solver::Prioritized,
    ] {
        assert_eq!(
            solve(&inst, solver, &config(rule)).outcome,
            Outcome::Unsolvable,
            "{solver:?}"
        );
    }
    assert!(!joint_reachable(&inst, &rule));
}

/// Regression (found by `baselines_return_only_valid_plans`): prioritised planning let a robot
/// park on its goal while a robot planned before it still passed next to that goal, a separation
/// conflict under `min_separation: 2`. The goal's whole separation zone must stay free; with
/// it, the incomplete planner finds no plan here (it may fail, it may not return a wrong one).
#[test]
fn regression_prioritized_goal_zone_stays_free_after_arrival() {
    let grid = Grid::from_rows(&["...", "..@", "...", "..."]).unwrap();
    // Vertices 11 = (2, 3), 6 = (0, 2); goals 0 = (0, 0), 9 = (0, 3).
    let inst = Instance::new(
        grid,
        &[Cell::new(2, 3), Cell::new(0, 2)],
        &[Cell::new(0, 0), Cell::new(0, 3)],
    )
    .unwrap();
    let rule = ConflictRule {
        min_separation: 2,
        forbid_rotations: false,
    };
    let cfg = SolveConfig {
        time_limit: Duration::from_millis(200),
        ..config(rule)
    };
    if let Outcome::Solved(plan) = solve(&inst, Solver::Prioritized, &cfg).outcome {
        assert!(
            validate(&inst, &plan, &rule).is_ok(),
            "{:?}",
            validate(&inst, &plan, &rule)
        );
    }
}
