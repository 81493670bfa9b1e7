//! The validator: checks a plan against an instance and a rule, independently of the solvers.
//!
//! It compares every pair of agents at every step (O(T n^2)) instead of sharing the solvers'
//! occupancy arrays, so a bug in their fast checks cannot hide in here as well.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::grid::Vertex;
use crate::instance::Instance;
use crate::plan::Plan;
use crate::rule::{Conflict, ConflictRule};

/// What is wrong with a plan.
#[derive(Debug, Clone, PartialEq, Eq, Error, Serialize, Deserialize)]
pub enum Violation {
    /// The plan has no configuration or the wrong number of agents.
    #[error("plan has {got} agents, instance has {want}")]
    Shape {
        /// Agents in the plan.
        got: usize,
        /// Agents in the instance.
        want: usize,
    },
    /// An agent does not start at its start.
    #[error("agent {agent} does not start at its start")]
    WrongStart {
        /// The agent.
        agent: usize,
    },
    /// An agent does not end at its goal.
    #[error("agent {agent} does not end at its goal")]
    WrongGoal {
        /// The agent.
        agent: usize,
    },
    /// An agent jumps, or stands on a blocked cell.
    #[error("agent {agent} makes an illegal move at time {t}")]
    IllegalMove {
        /// The agent.
        agent: usize,
        /// Time of the departure.
        t: usize,
    },
    /// Two agents conflict.
    #[error("{0:?}")]
    Conflict(Conflict),
}

/// Checks starts, goals, moves (4-adjacent or wait, on free cells) and every conflict of `rule`.
///
/// # Errors
/// The first [`Violation`] found.
pub fn validate(instance: &Instance, plan: &Plan, rule: &ConflictRule) -> Result<(), Violation> {
    let n = instance.agents();
    let grid = &instance.grid;
    if plan.configs.is_empty() || plan.configs.iter().any(|c| c.len() != n) {
        return Err(Violation::Shape {
            got: plan.agents(),
            want: n,
        });
    }
    let (first, last) = (&plan.configs[0], &plan.configs[plan.configs.len() - 1]);
    for i in 0..n {
        if first[i] != instance.starts[i] {
            return Err(Violation::WrongStart { agent: i });
        }
        if last[i] != instance.goals[i] {
            return Err(Violation::WrongGoal { agent: i });
        }
    }
    for (t, config) in plan.configs.iter().enumerate() {
        for i in 0..n {
            if !grid.is_free(config[i]) {
                return Err(Violation::IllegalMove { agent: i, t });
            }
            for j in i + 1..n {
                if config[i] == config[j] {
                    return Err(Violation::Conflict(Conflict::Vertex { t, a: i, b: j }));
                }
                if rule.too_close(grid, config[i], config[j]) {
                    return Err(Violation::Conflict(Conflict::Separation { t, a: i, b: j }));
                }
            }
        }
    }
    for (t, pair) in plan.configs.windows(2).enumerate() {
        let (from, to) = (&pair[0], &pair[1]);
        for i in 0..n {
            if !grid.is_step(from[i], to[i]) {
                return Err(Violation::IllegalMove { agent: i, t });
            }
            for j in i + 1..n {
                if from[i] != to[i] && from[i] == to[j] && from[j] == to[i] {
                    return Err(Violation::Conflict(Conflict::Swap { t, a: i, b: j }));
                }
                if rule.bans_trailing() {
                    for (a, b) in [(i, j), (j, i)] {
                        if from[a] != to[a] && rule.too_close(grid, to[a], from[b]) {
                            return Err(Violation::Conflict(Conflict::Trailing { t, a, b }));
                        }
                    }
                }
            }
        }
        if rule.forbid_rotations
            && let Some(a) = rotation_member(from, to)
        {
            return Err(Violation::Conflict(Conflict::Rotation { t, a }));
        }
    }
    Ok(())
}

/// An agent on a cycle of the "moves into the cell agent j leaves" relation, if any.
fn rotation_member(from: &[Vertex], to: &[Vertex]) -> Option<usize> {
    let n = from.len();
    // successor[i] = the agent whose current cell i enters (quadratic on purpose, see module doc).
    let successor: Vec<Option<usize>> = (0..n)
        .map(|i| {
            if from[i] == to[i] {
                None
            } else {
                (0..n).find(|&j| j != i && from[j] == to[i])
            }
        })
        .collect();
    (0..n).find(|&start| {
        let mut a = start;
        for _ in 0..n {
            match successor[a] {
                Some(b) if b == start => return true,
                Some(b) => a = b,
                None => return false,
            }
        }
        false
    })
}
