//! The `sim-runner mapf` subcommand as a library call: benchmark files in, a summary line and a
//! checkable plan out.

use std::io::Write;
use std::path::Path;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::error::CoordError;
use crate::instance::Instance;
use crate::lacam::Outcome;
use crate::rule::ConflictRule;
use crate::solver::{SolveConfig, Solver, solve};
use crate::validate::validate;

/// The figures of one benchmark run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapfSummary {
    /// True when a plan was found (and passed the validator).
    pub solved: bool,
    /// Number of agents.
    pub agents: usize,
    /// Sum over agents of the arrival time for good (0 when unsolved).
    pub sum_of_costs: usize,
    /// Last arrival time (0 when unsolved).
    pub makespan: usize,
    /// Wall-clock solver time, s.
    pub runtime_s: f64,
    /// How the search ended.
    pub outcome: String,
}

/// Runs `solver` on the first `agents` rows of `scen` on `map`, prints
/// `solved=<bool> agents=<n> sum_of_costs=<soc> makespan=<m> runtime_s=<s>` to `out`, and writes
/// the plan (one line per agent, `i: (x,y) ...`) to `plan_out` when given and solved.
///
/// The plan is checked by [`validate`] before it is reported as solved.
///
/// # Errors
/// [`CoordError`] for unreadable or inconsistent files, a failed write, or (a bug) a plan the
/// validator rejects.
pub fn run_mapf(
    map: &Path,
    scen: &Path,
    agents: usize,
    solver: Solver,
    time_limit: Duration,
    plan_out: Option<&mut dyn Write>,
    out: &mut dyn Write,
) -> Result<MapfSummary, CoordError> {
    let instance = Instance::load(map, scen, agents)?;
    run_instance(&instance, solver, time_limit, plan_out, out)
}

/// As [`run_mapf`] on an instance already loaded.
///
/// # Errors
/// As [`run_mapf`].
pub fn run_instance(
    instance: &Instance,
    solver: Solver,
    time_limit: Duration,
    plan_out: Option<&mut dyn Write>,
    out: &mut dyn Write,
) -> Result<MapfSummary, CoordError> {
    let config = SolveConfig {
        time_limit,
        ..SolveConfig::default()
    };
    let report = solve(instance, solver, &config);
    let mut summary = MapfSummary {
        solved: false,
        agents: instance.agents(),
        sum_of_costs: 0,
        makespan: 0,
        runtime_s: report.runtime_s,
        outcome: match &report.outcome {
            Outcome::Solved(_) => "solved",
            Outcome::Unsolvable => "unsolvable",
            Outcome::Timeout => "timeout",
            Outcome::Failed => "failed",
        }
        .to_owned(),
    };
    if let Outcome::Solved(plan) = &report.outcome {
        validate(instance, plan, &ConflictRule::STANDARD)?;
        summary.solved = true;
        summary.sum_of_costs = plan.sum_of_costs();
        summary.makespan = plan.makespan();
        if let Some(w) = plan_out {
            plan.write_movingai(&instance.grid, w)?;
        }
    }
    writeln!(
        out,
        "solved={} agents={} sum_of_costs={} makespan={} runtime_s={:.6}",
        summary.solved, summary.agents, summary.sum_of_costs, summary.makespan, summary.runtime_s
    )?;
    Ok(summary)
}
