//! One entry point for every MAPF solver of the crate.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::distance::{DistanceTable, UNREACHABLE};
use crate::instance::Instance;
use crate::lacam::{self, LacamConfig, Outcome, SearchReport};
use crate::pibt::Pibt;
use crate::plan::Plan;
use crate::prioritized;
use crate::rule::ConflictRule;

/// Which MAPF solver to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Solver {
    /// LaCAM: complete, returns the first solution.
    Lacam,
    /// LaCAM*: LaCAM that keeps improving the sum of costs until the time limit.
    LacamStar,
    /// PIBT alone: fast, incomplete (may livelock; fails at the time limit).
    Pibt,
    /// Prioritised planning with space-time A*: simple baseline, incomplete.
    Prioritized,
}

impl Solver {
    /// The name used on the command line (`lacam`, `lacam-star`, `pibt`, `prioritized`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Lacam => "lacam",
            Self::LacamStar => "lacam-star",
            Self::Pibt => "pibt",
            Self::Prioritized => "prioritized",
        }
    }

    /// Parses a command-line name.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Lacam, Self::LacamStar, Self::Pibt, Self::Prioritized]
            .into_iter()
            .find(|s| s.name() == name)
    }
}

/// Settings shared by the solvers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolveConfig {
    /// Wall-clock budget.
    pub time_limit: Duration,
    /// The conflict rule the plan must obey.
    pub rule: ConflictRule,
    /// Seed of the random tie-breaking.
    pub seed: u64,
}

impl Default for SolveConfig {
    fn default() -> Self {
        Self {
            time_limit: Duration::from_secs(10),
            rule: ConflictRule::STANDARD,
            seed: 0,
        }
    }
}

/// Runs a solver; the plan, when there is one, is trimmed of trailing all-wait steps.
#[must_use]
pub fn solve(instance: &Instance, solver: Solver, config: &SolveConfig) -> SearchReport {
    let dist = DistanceTable::new(&instance.grid, &instance.goals);
    solve_with(instance, solver, &dist, config)
}

/// As [`solve`] with distance fields kept by the caller: `dist` must hold one exact field per
/// agent's goal on `instance.grid` (callers check, see [`crate::adg::repair_with`]).
pub(crate) fn solve_with(
    instance: &Instance,
    solver: Solver,
    dist: &DistanceTable,
    config: &SolveConfig,
) -> SearchReport {
    let rule = &config.rule;
    if rule
        .config_conflict(&instance.grid, 0, &instance.starts)
        .is_some()
        || rule
            .config_conflict(&instance.grid, 0, &instance.goals)
            .is_some()
    {
        // Starts or goals already break the rule: no plan can be valid.
        return SearchReport {
            outcome: Outcome::Unsolvable,
            nodes: 0,
            runtime_s: 0.0,
            first_solution_s: None,
            first_cost: None,
            proved_optimal: false,
        };
    }
    let mut report = match solver {
        Solver::Lacam | Solver::LacamStar => {
            let lc = LacamConfig {
                time_limit: config.time_limit,
                anytime: solver == Solver::LacamStar,
                rule: config.rule,
                seed: config.seed,
                ..LacamConfig::default()
            };
            lacam::solve_with(instance, dist, &lc)
        }
        Solver::Pibt => pibt_only(instance, dist, config),
        Solver::Prioritized => prioritized::solve_with(instance, dist, config),
    };
    if let Outcome::Solved(plan) = &mut report.outcome {
        plan.trim();
    }
    report
}

/// PIBT run step after step, priorities rising while an agent is away from its goal.
fn pibt_only(instance: &Instance, dist: &DistanceTable, config: &SolveConfig) -> SearchReport {
    let t0 = Instant::now();
    let n = instance.agents();
    let mut report = SearchReport {
        outcome: Outcome::Timeout,
        nodes: 0,
        runtime_s: 0.0,
        first_solution_s: None,
        first_cost: None,
        proved_optimal: false,
    };
    if (0..n).any(|i| dist.get(i, instance.starts[i]) == UNREACHABLE) {
        report.outcome = Outcome::Unsolvable;
        return report;
    }
    let mut pibt = Pibt::new(
        &instance.grid,
        &instance.goals,
        dist,
        config.rule,
        true,
        config.seed,
    );
    let cells = instance.grid.len() as f32;
    let mut priorities: Vec<f32> = (0..n)
        .map(|i| dist.get(i, instance.starts[i]) as f32 / cells)
        .collect();
    let mut configs = vec![instance.starts.clone()];
    let mut order: Vec<usize> = (0..n).collect();
    while t0.elapsed() <= config.time_limit {
        let Some(current) = configs.last() else { break };
        if *current == instance.goals {
            report.first_solution_s = Some(t0.elapsed().as_secs_f64());
            report.outcome = Outcome::Solved(Plan {
                configs: std::mem::take(&mut configs),
            });
            break;
        }
        order.sort_by(|&a, &b| priorities[b].total_cmp(&priorities[a]));
        let Some(next) = pibt.step(current, &order, &[]) else {
            // Only possible under separation or rotation rules: PIBT has no fallback.
            report.outcome = Outcome::Timeout;
            break;
        };
        for i in 0..n {
            priorities[i] = if dist.get(i, next[i]) != 0 {
                priorities[i] + 1.0
            } else {
                priorities[i] - priorities[i].floor()
            };
        }
        configs.push(next);
        report.nodes += 1;
    }
    report.runtime_s = t0.elapsed().as_secs_f64();
    report
}
