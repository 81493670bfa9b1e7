//! Execution under delays: the Action Dependency Graph (Hönig et al., RA-L 2019).
//!
//! Each robot's plan becomes a route of moves (waits dropped). A robot may start its move into a
//! cell only once every robot the plan schedules in that cell (or, under a separation rule,
//! near it) before it has left. The order of visits is the plan's, so robots that run late or
//! early keep it: they never collide, and as the dependencies follow the plan's time (and a
//! rotation-free plan has no cycle of same-step dependencies) they never deadlock.
//!
//! The executor is a plain API: give it how many moves each robot has completed and it says who
//! may start the next one. [`repair`] replans from the committed configuration when the plan no
//! longer fits (a new goal, a robot delayed beyond slack, an unplanned obstacle); [`repair_with`]
//! does so with distance fields the caller keeps up to date as obstacles change
//! ([`DistanceTable::apply`]) instead of recomputing them.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::distance::DistanceTable;
use crate::error::CoordError;
use crate::grid::{Grid, Vertex};
use crate::instance::Instance;
use crate::lacam::Outcome;
use crate::plan::Plan;
use crate::rule::ConflictRule;
use crate::solver::{SolveConfig, Solver, solve_with};

/// "Agent `agent` has completed at least `moves` moves."
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dependency {
    /// The agent waited for.
    pub agent: usize,
    /// How many of its moves must be completed.
    pub moves: usize,
}

/// The action dependency graph of a plan.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Adg {
    /// Per agent, its cells in visiting order (consecutive duplicates removed).
    routes: Vec<Vec<Vertex>>,
    /// Per agent and move `k` (from `routes[a][k]` to `routes[a][k + 1]`), its plan start time.
    depart_t: Vec<Vec<usize>>,
    /// Per agent and move, what must be completed before it may start.
    deps: Vec<Vec<Vec<Dependency>>>,
}

impl Adg {
    /// Builds the graph of `plan` on `grid` under `rule` (the rule's separation widens "in that
    /// cell" to "within the separation of that cell").
    ///
    /// # Errors
    /// [`CoordError::DependencyCycle`] when the plan has a rotation (plan it with
    /// [`ConflictRule::EXECUTABLE`]), [`CoordError::InvalidInstance`] for an empty plan.
    pub fn new(grid: &Grid, plan: &Plan, rule: &ConflictRule) -> Result<Self, CoordError> {
        let n = plan.agents();
        if plan.configs.is_empty() {
            return Err(CoordError::InvalidInstance {
                what: "empty plan".into(),
            });
        }
        let mut routes = vec![Vec::new(); n];
        let mut enter_t = vec![Vec::new(); n];
        let mut depart_t = vec![Vec::new(); n];
        for (t, config) in plan.configs.iter().enumerate() {
            for (a, &v) in config.iter().enumerate() {
                if routes[a].last() != Some(&v) {
                    if t > 0 {
                        depart_t[a].push(t - 1);
                    }
                    routes[a].push(v);
                    enter_t[a].push(t);
                }
            }
        }
        // Visits of every cell, in plan order: (enter time, agent, index in the route).
        let mut visits: Vec<Vec<(usize, usize, usize)>> = vec![Vec::new(); grid.len()];
        for a in 0..n {
            for (p, &v) in routes[a].iter().enumerate() {
                visits[v as usize].push((enter_t[a][p], a, p));
            }
        }
        for list in &mut visits {
            list.sort_unstable();
        }
        let r = rule.min_separation.saturating_sub(1);
        let mut deps = vec![Vec::new(); n];
        for a in 0..n {
            for k in 0..routes[a].len() - 1 {
                let v = routes[a][k + 1];
                let t = enter_t[a][k + 1];
                let c = grid.cell(v);
                let mut list = Vec::new();
                for y in c.y.saturating_sub(r)..=(c.y + r).min(grid.height() - 1) {
                    for x in c.x.saturating_sub(r)..=(c.x + r).min(grid.width() - 1) {
                        let u = (y * grid.width() + x) as usize;
                        let earlier = visits[u].partition_point(|&(te, _, _)| te < t);
                        if let Some(&(_, b, p)) =
                            visits[u][..earlier].iter().rev().find(|&&(_, b, _)| b != a)
                        {
                            list.push(Dependency {
                                agent: b,
                                moves: p + 1,
                            });
                        }
                    }
                }
                deps[a].push(list);
            }
        }
        let adg = Self {
            routes,
            depart_t,
            deps,
        };
        adg.check_acyclic()?;
        Ok(adg)
    }

    /// Kahn's algorithm over moves; a leftover move lies on a cycle.
    fn check_acyclic(&self) -> Result<(), CoordError> {
        let n = self.routes.len();
        let offset: Vec<usize> = self
            .deps
            .iter()
            .scan(0, |acc, d| {
                let o = *acc;
                *acc += d.len();
                Some(o)
            })
            .collect();
        let total: usize = self.deps.iter().map(Vec::len).sum();
        let mut indegree = vec![0usize; total];
        let mut out: Vec<Vec<usize>> = vec![Vec::new(); total];
        for a in 0..n {
            for k in 0..self.deps[a].len() {
                let id = offset[a] + k;
                if k > 0 {
                    out[id - 1].push(id);
                    indegree[id] += 1;
                }
                for d in &self.deps[a][k] {
                    if d.moves > self.deps[d.agent].len() {
                        // Waits for a move that never happens: that robot parks there for good.
                        return Err(CoordError::DependencyCycle { agent: a });
                    }
                    out[offset[d.agent] + d.moves - 1].push(id);
                    indegree[id] += 1;
                }
            }
        }
        let mut queue: VecDeque<usize> = (0..total).filter(|&i| indegree[i] == 0).collect();
        let mut done = 0;
        while let Some(i) = queue.pop_front() {
            done += 1;
            for &j in &out[i] {
                indegree[j] -= 1;
                if indegree[j] == 0 {
                    queue.push_back(j);
                }
            }
        }
        if done == total {
            return Ok(());
        }
        let stuck = (0..total).find(|&i| indegree[i] > 0).unwrap_or(0);
        let agent = offset.iter().rposition(|&o| o <= stuck).unwrap_or(0);
        Err(CoordError::DependencyCycle { agent })
    }

    /// Number of agents.
    #[must_use]
    pub fn agents(&self) -> usize {
        self.routes.len()
    }

    /// An agent's cells in visiting order; it is at `route(a)[completed[a]]` between moves.
    #[must_use]
    pub fn route(&self, agent: usize) -> &[Vertex] {
        &self.routes[agent]
    }

    /// Number of moves of an agent.
    #[must_use]
    pub fn moves(&self, agent: usize) -> usize {
        self.deps[agent].len()
    }

    /// What move `k` of `agent` waits for.
    #[must_use]
    pub fn dependencies(&self, agent: usize, k: usize) -> &[Dependency] {
        &self.deps[agent][k]
    }

    /// Plan time at which move `k` of `agent` was scheduled to start.
    #[must_use]
    pub fn scheduled_start(&self, agent: usize, k: usize) -> usize {
        self.depart_t[agent][k]
    }

    /// May `agent`, standing still after `completed[agent]` moves, start its next move now?
    /// `completed` counts every agent's finished moves (a move under way is not finished).
    #[must_use]
    pub fn may_advance(&self, agent: usize, completed: &[usize]) -> bool {
        self.deps[agent].get(completed[agent]).is_some_and(|list| {
            list.iter()
                .all(|d| completed.get(d.agent).is_some_and(|&c| c >= d.moves))
        })
    }

    /// True when every agent has completed its route.
    #[must_use]
    pub fn finished(&self, completed: &[usize]) -> bool {
        (0..self.agents()).all(|a| completed.get(a).is_some_and(|&c| c >= self.moves(a)))
    }

    /// Agents whose next move should have started more than `slack` steps before plan time
    /// `now` (the trigger for [`repair`]).
    #[must_use]
    pub fn delayed_beyond(&self, completed: &[usize], now: usize, slack: usize) -> Vec<usize> {
        (0..self.agents())
            .filter(|&a| {
                self.depart_t[a]
                    .get(completed[a])
                    .is_some_and(|&t| t + slack < now)
            })
            .collect()
    }

    /// The committed configuration: every robot's cell, or for a robot under way the cell it is
    /// moving into (it will finish that move before anything new happens).
    #[must_use]
    pub fn committed(&self, completed: &[usize], in_flight: &[bool]) -> Vec<Vertex> {
        (0..self.agents())
            .map(|a| {
                let k = completed[a] + usize::from(in_flight[a]);
                self.routes[a][k.min(self.routes[a].len() - 1)]
            })
            .collect()
    }
}

/// The result of a repair.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Repair {
    /// A new plan from the committed configuration and its dependency graph.
    Replanned {
        /// The new plan (starts at the committed configuration).
        plan: Plan,
        /// Its dependency graph, to execute from zero completed moves.
        adg: Adg,
    },
    /// No plan exists or none was found in time: every robot holds where it is committed.
    Hold {
        /// Why.
        reason: String,
    },
}

/// Replans from `committed` to `goals` on `grid` (which may have new obstacles). Uses LaCAM under
/// `config.rule` with rotations always banned, so the result can be executed by an [`Adg`].
///
/// # Errors
/// [`CoordError::InvalidInstance`] when a committed cell or goal is blocked or shared.
pub fn repair(
    grid: &Grid,
    committed: &[Vertex],
    goals: &[Vertex],
    config: &SolveConfig,
) -> Result<Repair, CoordError> {
    repair_with(
        grid,
        committed,
        goals,
        &DistanceTable::new(grid, goals),
        config,
    )
}

/// As [`repair`], with `dist` the distance fields of `goals` on `grid` as kept by the caller:
/// when an unplanned obstacle appears, [`DistanceTable::apply`] updates the grid and the fields
/// incrementally, and the replan starts at once instead of recomputing one BFS per robot.
///
/// `dist` must be exact for `grid` (true of a table built on it and then changed only by
/// `apply`, or by `update` naming every changed cell); the result is then the same as
/// [`repair`]'s.
///
/// # Errors
/// As [`repair`], and [`CoordError::InvalidInstance`] when `dist` is for other goals or a grid of
/// another size.
pub fn repair_with(
    grid: &Grid,
    committed: &[Vertex],
    goals: &[Vertex],
    dist: &DistanceTable,
    config: &SolveConfig,
) -> Result<Repair, CoordError> {
    if dist.goals() != goals
        || (0..dist.len()).any(|i| dist.field(i).as_slice().len() != grid.len())
    {
        return Err(CoordError::InvalidInstance {
            what: "distance table built for other goals or another grid".into(),
        });
    }
    let cells = |vs: &[Vertex]| vs.iter().map(|&v| grid.cell(v)).collect::<Vec<_>>();
    let instance = Instance::new(grid.clone(), &cells(committed), &cells(goals))?;
    let rule = ConflictRule {
        forbid_rotations: true,
        ..config.rule
    };
    let config = SolveConfig { rule, ..*config };
    let report = solve_with(&instance, Solver::Lacam, dist, &config);
    Ok(match report.outcome {
        Outcome::Solved(plan) => {
            let adg = Adg::new(grid, &plan, &rule)?;
            Repair::Replanned { plan, adg }
        }
        Outcome::Unsolvable => Repair::Hold {
            reason: "no plan exists from the committed configuration".into(),
        },
        Outcome::Timeout | Outcome::Failed => Repair::Hold {
            reason: "no plan found within the time limit".into(),
        },
    })
}
