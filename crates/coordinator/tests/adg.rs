//! Executing plans on robots that run late: the action dependency graph.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;
use std::time::Duration;

use coordinator::adg::{Adg, Repair, repair, repair_with};
use coordinator::{
    CellChange, ConflictRule, CoordError, DistanceTable, Grid, Instance, Outcome, Plan,
    SolveConfig, Solver, solve, validate,
};
use magnav_core::Cell;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Result of a simulated execution.
struct Run {
    ticks: usize,
    collisions: usize,
    arrived: bool,
}

/// Runs the ADG tick by tick: each move takes 1 to `max_ticks` ticks (random, the delays), and a
/// robot that may start sometimes hesitates. Counts ticks at which two robots' occupied cells
/// (both ends of a move under way) come closer than the rule allows.
fn execute(grid: &Grid, adg: &Adg, rule: &ConflictRule, seed: u64, max_ticks: u32) -> Run {
    let n = adg.agents();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut completed = vec![0usize; n];
    let mut remaining = vec![0u32; n]; // ticks left of the move under way, 0 when idle
    let mut collisions = 0;
    let limit = 100 + 10 * max_ticks as usize * (0..n).map(|a| adg.moves(a)).sum::<usize>().max(1);
    for tick in 0..limit {
        if adg.finished(&completed) {
            return Run {
                ticks: tick,
                collisions,
                arrived: true,
            };
        }
        let starters: Vec<usize> = (0..n)
            .filter(|&a| remaining[a] == 0 && adg.may_advance(a, &completed))
            .collect();
        for a in starters {
            if rng.random::<f64>() < 0.2 {
                continue; // a late robot
            }
            remaining[a] = rng.random_range(1..=max_ticks);
        }
        // Occupancy during this tick.
        let occupied: Vec<Vec<u32>> = (0..n)
            .map(|a| {
                let r = adg.route(a);
                let mut cells = vec![r[completed[a]]];
                if remaining[a] > 0 {
                    cells.push(r[completed[a] + 1]);
                }
                cells
            })
            .collect();
        let mut owner = vec![usize::MAX; grid.len()];
        for (a, cells) in occupied.iter().enumerate() {
            for &v in cells {
                owner[v as usize] = a;
            }
        }
        let r = rule.min_separation.saturating_sub(1);
        'robots: for (a, cells) in occupied.iter().enumerate() {
            for &v in cells {
                let c = grid.cell(v);
                for y in c.y.saturating_sub(r)..=(c.y + r).min(grid.height() - 1) {
                    for x in c.x.saturating_sub(r)..=(c.x + r).min(grid.width() - 1) {
                        let u = grid.vertex(Cell::new(x, y)).unwrap();
                        let b = owner[u as usize];
                        if b != usize::MAX && b != a && occupied[b].contains(&u) {
                            collisions += 1;
                            break 'robots;
                        }
                    }
                }
            }
        }
        for a in 0..n {
            if remaining[a] > 0 {
                remaining[a] -= 1;
                if remaining[a] == 0 {
                    completed[a] += 1;
                }
            }
        }
    }
    Run {
        ticks: limit,
        collisions,
        arrived: false,
    }
}

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

fn executable_plan(inst: &Instance, rule: ConflictRule) -> Plan {
    let cfg = SolveConfig {
        time_limit: Duration::from_secs(10),
        rule,
        seed: 1,
    };
    let Outcome::Solved(plan) = solve(inst, Solver::Lacam, &cfg).outcome else {
        panic!("solvable");
    };
    validate(inst, &plan, &rule).unwrap();
    plan
}

#[test]
fn two_hundred_robots_with_random_delays_never_collide_and_all_arrive() {
    let inst = Instance::load(
        &data().join("maps/random-32-32-10.map"),
        &data().join("scen-random/random-32-32-10-random-1.scen"),
        200,
    )
    .unwrap();
    let rule = ConflictRule::EXECUTABLE;
    let plan = executable_plan(&inst, rule);
    let adg = Adg::new(&inst.grid, &plan, &rule).unwrap();
    for seed in 0..24 {
        let run = execute(&inst.grid, &adg, &rule, seed, 4);
        assert_eq!(run.collisions, 0, "seed {seed}");
        assert!(run.arrived, "seed {seed}: deadlock");
        // Every robot ends at its goal.
        for a in 0..inst.agents() {
            assert_eq!(*adg.route(a).last().unwrap(), inst.goals[a]);
        }
        assert!(run.ticks >= plan.makespan());
    }
}

#[test]
fn without_the_dependencies_delayed_robots_collide() {
    // The control for the test above: robots that follow their timed plan blindly (start each
    // move at its plan time, whatever the others do) collide once delays are injected.
    let inst = Instance::load(
        &data().join("maps/random-32-32-10.map"),
        &data().join("scen-random/random-32-32-10-random-1.scen"),
        200,
    )
    .unwrap();
    let plan = executable_plan(&inst, ConflictRule::EXECUTABLE);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    // Each robot is late by a random whole number of steps, held for the whole run.
    let lag: Vec<usize> = (0..inst.agents())
        .map(|_| rng.random_range(0..3usize))
        .collect();
    let at = |a: usize, t: usize| plan.configs[t.saturating_sub(lag[a]).min(plan.makespan())][a];
    let collided = (0..plan.makespan() + 3).any(|t| {
        let config: Vec<u32> = (0..inst.agents()).map(|a| at(a, t)).collect();
        ConflictRule::STANDARD
            .config_conflict(&inst.grid, t, &config)
            .is_some()
    });
    assert!(collided);
}

#[test]
fn separation_two_is_kept_during_delayed_execution() {
    let grid = Grid::from_passable(16, 16, vec![true; 256]).unwrap();
    let rule = ConflictRule {
        min_separation: 2,
        forbid_rotations: true,
    };
    // Twelve robots on every other cell of two rows cross to the opposite rows.
    let starts: Vec<Cell> = (0..6)
        .flat_map(|k| [Cell::new(2 * k + 2, 2), Cell::new(2 * k + 2, 13)])
        .collect();
    let goals: Vec<Cell> = (0..6)
        .flat_map(|k| [Cell::new(2 * k + 3, 13), Cell::new(2 * k + 3, 2)])
        .collect();
    let inst = Instance::new(grid.clone(), &starts, &goals).unwrap();
    let plan = executable_plan(&inst, rule);
    let adg = Adg::new(&grid, &plan, &rule).unwrap();
    for seed in 0..16 {
        let run = execute(&grid, &adg, &rule, seed, 3);
        assert_eq!(run.collisions, 0, "seed {seed}");
        assert!(run.arrived, "seed {seed}");
    }
}

#[test]
fn a_rotation_is_refused_as_a_dependency_cycle() {
    let grid = Grid::from_passable(2, 2, vec![true; 4]).unwrap();
    let plan = Plan {
        configs: vec![vec![0, 1, 3, 2], vec![1, 3, 2, 0]],
    };
    assert!(matches!(
        Adg::new(&grid, &plan, &ConflictRule::STANDARD),
        Err(CoordError::DependencyCycle { .. })
    ));
}

#[test]
fn following_robot_waits_for_the_leader_to_leave() {
    let grid = Grid::from_passable(4, 1, vec![true; 4]).unwrap();
    // Robot 1 leads from cell 1 to 2; robot 0 follows from 0 into 1 in the same step.
    let plan = Plan {
        configs: vec![vec![0, 1], vec![1, 2]],
    };
    let adg = Adg::new(&grid, &plan, &ConflictRule::STANDARD).unwrap();
    assert!(!adg.may_advance(0, &[0, 0]));
    assert!(adg.may_advance(1, &[0, 0]));
    assert!(adg.may_advance(0, &[0, 1]));
    assert!(adg.finished(&[1, 1]));
    assert_eq!(adg.committed(&[0, 0], &[false, true]), vec![0, 2]);
    assert_eq!(adg.delayed_beyond(&[0, 0], 3, 1), vec![0, 1]);
}

#[test]
fn repair_replans_around_a_new_obstacle_or_holds() {
    let mut grid = Grid::from_rows(&["....", "...."]).unwrap();
    let cfg = SolveConfig {
        time_limit: Duration::from_secs(2),
        ..SolveConfig::default()
    };
    // Committed: robots at (0,0) and (3,1), goals swapped corners; block (1,0).
    let v = |g: &Grid, x, y| g.vertex(Cell::new(x, y)).unwrap();
    let committed = [v(&grid, 0, 0), v(&grid, 3, 1)];
    let goals = [v(&grid, 3, 1), v(&grid, 0, 0)];
    grid.set_free(v(&grid, 1, 0), false);
    match repair(&grid, &committed, &goals, &cfg).unwrap() {
        Repair::Replanned { plan, adg } => {
            let inst = Instance::new(
                grid.clone(),
                &[Cell::new(0, 0), Cell::new(3, 1)],
                &[Cell::new(3, 1), Cell::new(0, 0)],
            )
            .unwrap();
            validate(&inst, &plan, &ConflictRule::EXECUTABLE).unwrap();
            assert_eq!(adg.agents(), 2);
        }
        Repair::Hold { reason } => panic!("{reason}"),
    }
    // Block (1,1) too: the two halves are cut apart, no plan exists, robots hold.
    grid.set_free(v(&grid, 1, 1), false);
    assert!(matches!(
        repair(&grid, &committed, &goals, &cfg).unwrap(),
        Repair::Hold { .. }
    ));
}

/// Mid-execution, obstacles appear on `random-32-32-10` with 100 robots: the replan from fields
/// kept by the incremental oracle is the replan from fields recomputed by BFS, and it is valid
/// on the changed map.
#[test]
fn repair_with_the_incremental_table_equals_repair_from_scratch() {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let inst = Instance::load(
        &d.join("maps/random-32-32-10.map"),
        &d.join("scen-random/random-32-32-10-random-1.scen"),
        100,
    )
    .unwrap();
    let cfg = SolveConfig {
        rule: ConflictRule::EXECUTABLE,
        ..SolveConfig::default()
    };
    let Outcome::Solved(plan) = solve(&inst, Solver::Lacam, &cfg).outcome else {
        panic!("solvable")
    };
    // Halfway through the plan (a configuration every robot can be in at once).
    let committed = plan.configs[plan.makespan() / 2].clone();
    let mut grid = inst.grid.clone();
    let mut table = DistanceTable::new(&grid, &inst.goals);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut replanned = 0;
    for _ in 0..4 {
        // Three new obstacles on free cells nobody stands on or heads for.
        let mut changes = Vec::new();
        while changes.len() < 3 {
            let c = rng.random_range(0..grid.len() as u32);
            if grid.is_free(c) && !committed.contains(&c) && !inst.goals.contains(&c) {
                changes.push(CellChange::block(c));
            }
        }
        table.apply(&mut grid, &changes).unwrap();
        let incremental = repair_with(&grid, &committed, &inst.goals, &table, &cfg).unwrap();
        assert_eq!(
            incremental,
            repair(&grid, &committed, &inst.goals, &cfg).unwrap()
        );
        if let Repair::Replanned { plan, .. } = incremental {
            let cells = |vs: &[u32]| vs.iter().map(|&v| grid.cell(v)).collect::<Vec<_>>();
            let now = Instance::new(grid.clone(), &cells(&committed), &cells(&inst.goals)).unwrap();
            validate(&now, &plan, &ConflictRule::EXECUTABLE).unwrap();
            replanned += 1;
        }
    }
    assert!(replanned > 0, "some repair must find a plan");
}

#[test]
fn repair_with_rejects_a_table_for_other_goals() {
    let grid = Grid::from_rows(&["....", "...."]).unwrap();
    let table = DistanceTable::new(&grid, &[0, 7]);
    let cfg = SolveConfig::default();
    assert!(repair_with(&grid, &[0, 7], &[7, 0], &table, &cfg).is_err());
    assert!(repair_with(&grid, &[0, 7], &[0, 7], &table, &cfg).is_ok());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// On random open instances, any delays: zero collisions and everyone arrives.
    #[test]
    fn random_instances_execute_safely(seed in any::<u64>(), n in 2usize..24, sep in 1u32..3) {
        let grid = Grid::from_passable(12, 12, vec![true; 144]).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut pick = |n: usize, step: u32| {
            let mut cells: Vec<Cell> = (0..144u32 / step / step)
                .map(|k| Cell::new(k % (12 / step) * step, k / (12 / step) * step))
                .collect();
            (0..n).map(|_| { let j = rng.random_range(0..cells.len()); cells.swap_remove(j) }).collect::<Vec<_>>()
        };
        // Under separation 2 a robot claims a 3x3 block: keep the grid at most a third claimed.
        let n = if sep == 2 { n.min(8) } else { n };
        let starts = pick(n, sep);
        let goals = pick(n, sep);
        let inst = Instance::new(grid.clone(), &starts, &goals).unwrap();
        let rule = ConflictRule { min_separation: sep, forbid_rotations: true };
        // LaCAM is complete, but a corner packed with goals under separation 2 took it 120 000
        // configurations and 9.6 s (`regression_a_corner_packed_with_goals_is_solved`): 5 s
        // was a claim about its speed that a random draw refuted, not about its plans.
        let cfg = SolveConfig { time_limit: Duration::from_secs(60), rule, seed };
        let Outcome::Solved(plan) = solve(&inst, Solver::Lacam, &cfg).outcome else {
            return Err(TestCaseError::fail("open 12x12 instance not solved"));
        };
        let adg = Adg::new(&grid, &plan, &rule).unwrap();
        let run = execute(&grid, &adg, &rule, seed, 3);
        prop_assert_eq!(run.collisions, 0);
        prop_assert!(run.arrived);
    }
}

/// Regression (a random draw of `random_instances_execute_safely`, seed 3303966591247390006,
/// 8 robots, separation 2): five goals packed two cells apart in a corner of the open 12 x 12
/// grid. A robot can enter (10, 8) only while (10, 6) or (10, 10) is still empty, so the goals
/// must fill in order; LaCAM found that order after 120 000 configurations, in 9.6 s, past the
/// 5 s the property test allowed. Its plan must execute safely under delays.
#[test]
fn regression_a_corner_packed_with_goals_is_solved() {
    let cell = |(x, y): (u32, u32)| Cell::new(x, y);
    let starts: Vec<Cell> = [
        (6, 0),
        (10, 8),
        (8, 6),
        (6, 6),
        (4, 8),
        (2, 8),
        (10, 2),
        (6, 10),
    ]
    .map(cell)
    .to_vec();
    let goals: Vec<Cell> = [
        (2, 6),
        (8, 8),
        (10, 6),
        (6, 2),
        (4, 4),
        (8, 10),
        (10, 8),
        (10, 10),
    ]
    .map(cell)
    .to_vec();
    let grid = Grid::from_passable(12, 12, vec![true; 144]).unwrap();
    let inst = Instance::new(grid.clone(), &starts, &goals).unwrap();
    let rule = ConflictRule {
        min_separation: 2,
        forbid_rotations: true,
    };
    let seed = 3_303_966_591_247_390_006;
    let cfg = SolveConfig {
        time_limit: Duration::from_secs(60),
        rule,
        seed,
    };
    let Outcome::Solved(plan) = solve(&inst, Solver::Lacam, &cfg).outcome else {
        panic!("the packed corner is solvable (LaCAM found a plan of makespan 27)");
    };
    validate(&inst, &plan, &rule).unwrap_or_else(|e| panic!("{e:?}"));
    let adg = Adg::new(&grid, &plan, &rule).unwrap();
    let run = execute(&grid, &adg, &rule, seed, 3);
    assert_eq!(run.collisions, 0);
    assert!(run.arrived);
}

/// Regression: under separation 2, moves in the same step could wait on each other through
/// their neighbourhoods (the ADG refused this plan as cyclic); the rotation ban now also bans
/// trailing, so LaCAM's plan for this instance executes.
#[test]
fn regression_separation_two_plan_has_acyclic_dependencies() {
    let grid = Grid::from_passable(12, 12, vec![true; 144]).unwrap();
    let (seed, n) = (9u64, 11usize);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pick = |n: usize| {
        let mut cells: Vec<Cell> = (0..36u32)
            .map(|k| Cell::new(k % 6 * 2, k / 6 * 2))
            .collect();
        (0..n)
            .map(|_| {
                let j = rng.random_range(0..cells.len());
                cells.swap_remove(j)
            })
            .collect::<Vec<_>>()
    };
    let starts = pick(n);
    let goals = pick(n);
    let inst = Instance::new(grid.clone(), &starts, &goals).unwrap();
    let rule = ConflictRule {
        min_separation: 2,
        forbid_rotations: true,
    };
    let cfg = SolveConfig {
        time_limit: Duration::from_secs(5),
        rule,
        seed,
    };
    let Outcome::Solved(plan) = solve(&inst, Solver::Lacam, &cfg).outcome else {
        panic!("solvable");
    };
    validate(&inst, &plan, &rule).unwrap();
    let adg = Adg::new(&grid, &plan, &rule).unwrap();
    let run = execute(&grid, &adg, &rule, seed, 3);
    assert_eq!(run.collisions, 0);
    assert!(run.arrived);
}
