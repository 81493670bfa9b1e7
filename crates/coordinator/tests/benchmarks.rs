//! The MovingAI MAPF benchmark files: every scenario of `empty-8-8` and `random-32-32-10`, with
//! the number of agents increased until the scenario runs out, every plan validated.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;
use std::time::Duration;

use coordinator::bench::run_mapf;
use coordinator::{ConflictRule, Instance, Outcome, SolveConfig, Solver, solve, validate};

fn data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

fn scenarios(map: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for kind in ["even", "random"] {
        for k in 1..=5 {
            out.push(data().join(format!("scen-{kind}/{map}-{kind}-{k}.scen")));
        }
    }
    out
}

/// Agent counts from `step` up to all `max`, the benchmark protocol's increasing N.
fn counts(max: usize, step: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (1..=max / step).map(|k| k * step).collect();
    if v.last() != Some(&max) {
        v.push(max);
    }
    v
}

fn sweep(map: &str, step: usize) -> usize {
    let map_path = data().join(format!("maps/{map}.map"));
    let mut solved = 0;
    for scen in scenarios(map) {
        let all = planner_dstar::movingai::load_scenarios(&scen)
            .unwrap()
            .len();
        for n in counts(all, step) {
            let inst = Instance::load(&map_path, &scen, n).unwrap();
            let cfg = SolveConfig {
                time_limit: Duration::from_secs(10),
                ..SolveConfig::default()
            };
            let r = solve(&inst, Solver::Lacam, &cfg);
            let Outcome::Solved(plan) = r.outcome else {
                panic!("{} with {n} agents: {:?}", scen.display(), r.outcome);
            };
            validate(&inst, &plan, &ConflictRule::STANDARD).unwrap();
            // Sum of costs is at least the sum of 4-connected individual shortest paths.
            let lb: usize = (0..n)
                .map(|i| {
                    coordinator::DistanceField::bfs(&inst.grid, inst.goals[i]).get(inst.starts[i])
                        as usize
                })
                .sum();
            assert!(plan.sum_of_costs() >= lb);
            solved += 1;
        }
    }
    solved
}

#[test]
fn lacam_solves_every_empty_8_8_scenario_up_to_32_agents() {
    // 10 scenarios x N = 1..=32: every instance, including the half-full grid.
    assert_eq!(sweep("empty-8-8", 1), 10 * 32);
}

#[test]
fn lacam_solves_every_random_32_32_10_scenario_up_to_all_agents() {
    // Even scenarios have 90, 110, 110, 110, 100 agents (3 + 4 + 4 + 4 + 4 counts in steps of
    // 30), random ones 461, half the free cells (16 counts each).
    assert_eq!(sweep("random-32-32-10", 30), 19 + 5 * 16);
}

#[test]
fn all_461_agents_within_1_2x_of_lacam3() {
    let map = data().join("maps/random-32-32-10.map");
    let scen = data().join("scen-random/random-32-32-10-random-1.scen");
    let mut plan_text = Vec::new();
    let mut line = Vec::new();
    let s = run_mapf(
        &map,
        &scen,
        461,
        Solver::Lacam,
        Duration::from_secs(10),
        Some(&mut plan_text),
        &mut line,
    )
    .unwrap();
    assert!(s.solved);
    // lacam3's first solution on this instance has sum of costs 21,943.
    assert!(
        s.sum_of_costs as f64 <= 1.2 * 21_943.0,
        "{}",
        s.sum_of_costs
    );
    let line = String::from_utf8(line).unwrap();
    assert!(
        line.starts_with("solved=true agents=461 sum_of_costs="),
        "{line}"
    );
    // The plan file parses back into a plan the validator accepts.
    let text = String::from_utf8(plan_text).unwrap();
    let inst = Instance::load(&map, &scen, 461).unwrap();
    let paths: Vec<Vec<u32>> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let (id, cells) = l.split_once(':').unwrap();
            assert_eq!(id.parse::<usize>().unwrap(), i);
            cells
                .split_whitespace()
                .map(|c| {
                    let (x, y) = c
                        .trim_matches(|ch| ch == '(' || ch == ')')
                        .split_once(',')
                        .unwrap();
                    inst.grid
                        .vertex(magnav_core::Cell::new(
                            x.parse().unwrap(),
                            y.parse().unwrap(),
                        ))
                        .unwrap()
                })
                .collect()
        })
        .collect();
    assert_eq!(paths.len(), 461);
    let configs = (0..paths[0].len())
        .map(|t| paths.iter().map(|p| p[t]).collect())
        .collect();
    let plan = coordinator::Plan { configs };
    validate(&inst, &plan, &ConflictRule::STANDARD).unwrap();
    assert_eq!(plan.sum_of_costs(), s.sum_of_costs);
    assert_eq!(plan.makespan(), s.makespan);
}
