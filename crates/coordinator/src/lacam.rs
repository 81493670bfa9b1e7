//! LaCAM (Okumura, AAAI 2023): a complete search over joint configurations that asks PIBT for one
//! successor at a time and, lazily, for more under growing sets of fixed moves; and LaCAM*
//! (IJCAI 2023), which keeps searching after the first solution and rewires the search graph so
//! the solution cost falls towards the optimum within the time budget.
//!
//! The cost is the sum of loss: a joint step costs one per agent that is not waiting at its
//! goal. Along the returned plan it equals the sum of costs except for agents that leave their
//! goal and come back, where it is smaller.

use std::collections::{HashMap, VecDeque};
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::distance::{DistanceTable, UNREACHABLE};
use crate::grid::Vertex;
use crate::instance::Instance;
use crate::pibt::Pibt;
use crate::plan::Plan;
use crate::rule::ConflictRule;

/// Settings of a LaCAM run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LacamConfig {
    /// Wall-clock budget.
    pub time_limit: Duration,
    /// Keep improving after the first solution until the budget is spent (LaCAM*).
    pub anytime: bool,
    /// The conflict rule the plan must obey.
    pub rule: ConflictRule,
    /// LaCAM2's swap emulation inside PIBT (helps in corridors).
    pub swap: bool,
    /// Probability of jumping back to the start node when a known configuration is met again
    /// (LaCAM*'s random restarts; 0 disables them).
    pub restart_rate: f64,
    /// Seed of all random tie-breaking.
    pub seed: u64,
}

impl Default for LacamConfig {
    fn default() -> Self {
        Self {
            time_limit: Duration::from_secs(10),
            anytime: false,
            rule: ConflictRule::STANDARD,
            swap: true,
            restart_rate: 0.001,
            seed: 0,
        }
    }
}

/// How a search ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Outcome {
    /// A valid plan (for LaCAM*, the best found within the budget).
    Solved(Plan),
    /// The whole reachable configuration space was searched: no plan exists.
    Unsolvable,
    /// The budget ran out first.
    Timeout,
    /// An incomplete solver (PIBT alone, prioritised planning) gave up: no proof either way.
    Failed,
}

/// The result of a search with its counters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchReport {
    /// How it ended.
    pub outcome: Outcome,
    /// Configurations generated.
    pub nodes: usize,
    /// Wall-clock time spent, s.
    pub runtime_s: f64,
    /// Time of the first solution, s, if one was found.
    pub first_solution_s: Option<f64>,
    /// Sum-of-loss cost of the first solution found.
    pub first_cost: Option<u64>,
    /// True when LaCAM* proved the returned plan optimal for the sum of loss (the search
    /// graph was exhausted under the cost bound).
    pub proved_optimal: bool,
}

struct LowNode {
    who: Vec<u32>,
    at: Vec<Vertex>,
}

struct HighNode {
    config: Vec<Vertex>,
    parent: Option<usize>,
    priorities: Vec<f32>,
    order: Vec<u32>,
    tree: VecDeque<LowNode>,
    g: u64,
    h: u64,
    neighbours: Vec<usize>,
}

/// Runs LaCAM (or LaCAM* when `config.anytime`) on an instance.
#[must_use]
pub fn solve(instance: &Instance, config: &LacamConfig) -> SearchReport {
    let dist = DistanceTable::new(&instance.grid, &instance.goals);
    solve_with(instance, &dist, config)
}

/// As [`solve`], with distance fields computed by the caller (one per agent's goal).
#[must_use]
pub fn solve_with(instance: &Instance, dist: &DistanceTable, config: &LacamConfig) -> SearchReport {
    Search::new(instance, dist, config).run()
}

struct Search<'a> {
    instance: &'a Instance,
    dist: &'a DistanceTable,
    config: LacamConfig,
    pibt: Pibt<'a>,
    rng: ChaCha8Rng,
    nodes: Vec<HighNode>,
    explored: HashMap<Vec<Vertex>, usize>,
    open: VecDeque<usize>,
    goal: Option<usize>,
}

impl<'a> Search<'a> {
    fn new(instance: &'a Instance, dist: &'a DistanceTable, config: &LacamConfig) -> Self {
        let pibt = Pibt::new(
            &instance.grid,
            &instance.goals,
            dist,
            config.rule,
            config.swap,
            config.seed,
        );
        Self {
            instance,
            dist,
            config: *config,
            pibt,
            rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0x9E37_79B9_7F4A_7C15),
            nodes: Vec::new(),
            explored: HashMap::new(),
            open: VecDeque::new(),
            goal: None,
        }
    }

    fn edge_cost(&self, from: &[Vertex], to: &[Vertex]) -> u64 {
        let goals = &self.instance.goals;
        (0..goals.len())
            .filter(|&i| !(from[i] == goals[i] && to[i] == goals[i]))
            .count() as u64
    }

    fn push_node(&mut self, config: Vec<Vertex>, parent: Option<usize>, g: u64) -> usize {
        let n = config.len();
        let cells = self.instance.grid.len() as f32;
        let priorities: Vec<f32> = match parent {
            None => (0..n)
                .map(|i| self.dist.get(i, config[i]) as f32 / cells)
                .collect(),
            Some(p) => {
                let old = &self.nodes[p].priorities;
                (0..n)
                    .map(|i| {
                        if self.dist.get(i, config[i]) != 0 {
                            old[i] + 1.0
                        } else {
                            old[i] - old[i].floor()
                        }
                    })
                    .collect()
            }
        };
        let mut order: Vec<u32> = (0..n as u32).collect();
        order.sort_by(|&a, &b| priorities[b as usize].total_cmp(&priorities[a as usize]));
        let h = self.dist.sum(&config);
        let id = self.nodes.len();
        self.explored.insert(config.clone(), id);
        self.nodes.push(HighNode {
            config,
            parent,
            priorities,
            order,
            tree: VecDeque::from([LowNode {
                who: Vec::new(),
                at: Vec::new(),
            }]),
            g,
            h,
            neighbours: Vec::new(),
        });
        id
    }

    fn run(mut self) -> SearchReport {
        let t0 = Instant::now();
        let n = self.instance.agents();
        let (grid, rule) = (&self.instance.grid, &self.config.rule);
        let unreachable = (0..n).any(|i| self.dist.get(i, self.instance.starts[i]) == UNREACHABLE)
            || rule
                .config_conflict(grid, 0, &self.instance.starts)
                .is_some()
            || rule
                .config_conflict(grid, 0, &self.instance.goals)
                .is_some();
        let mut report = SearchReport {
            outcome: Outcome::Timeout,
            nodes: 0,
            runtime_s: 0.0,
            first_solution_s: None,
            first_cost: None,
            proved_optimal: false,
        };
        if unreachable {
            report.outcome = Outcome::Unsolvable;
            report.runtime_s = t0.elapsed().as_secs_f64();
            return report;
        }
        let init = self.push_node(self.instance.starts.clone(), None, 0);
        self.open.push_front(init);
        let mut timed_out = false;
        let mut order_buf: Vec<usize> = Vec::with_capacity(n);
        let mut fixed: Vec<(usize, Vertex)> = Vec::with_capacity(n);
        while let Some(&top) = self.open.front() {
            if t0.elapsed() > self.config.time_limit {
                timed_out = true;
                break;
            }
            if self.goal.is_none() && self.nodes[top].config == self.instance.goals {
                self.goal = Some(top);
                report.first_solution_s = Some(t0.elapsed().as_secs_f64());
                report.first_cost = Some(self.nodes[top].g);
                if !self.config.anytime {
                    break;
                }
                self.open.pop_front();
                continue;
            }
            if let Some(gn) = self.goal
                && self.nodes[top].g + self.nodes[top].h >= self.nodes[gn].g
            {
                self.open.pop_front();
                continue;
            }
            let Some(low) = self.nodes[top].tree.pop_front() else {
                self.open.pop_front();
                continue;
            };
            let depth = low.who.len();
            if depth < n {
                let node = &self.nodes[top];
                let i = node.order[depth];
                let v = node.config[i as usize];
                let mut cands: Vec<Vertex> = self.instance.grid.neighbours(v).to_vec();
                cands.push(v);
                for k in (1..cands.len()).rev() {
                    let j = self.rng.random_range(0..=k);
                    cands.swap(k, j);
                }
                let node = &mut self.nodes[top];
                for u in cands {
                    let mut who = low.who.clone();
                    let mut at = low.at.clone();
                    who.push(i);
                    at.push(u);
                    node.tree.push_back(LowNode { who, at });
                }
            }
            fixed.clear();
            fixed.extend(low.who.iter().zip(&low.at).map(|(&i, &v)| (i as usize, v)));
            order_buf.clear();
            order_buf.extend(self.nodes[top].order.iter().map(|&i| i as usize));
            let Some(next) = self.pibt.step(&self.nodes[top].config, &order_buf, &fixed) else {
                continue;
            };
            if let Some(&known) = self.explored.get(&next) {
                self.rewire(top, known);
                let insert = if self.config.restart_rate > 0.0
                    && self.rng.random::<f64>() < self.config.restart_rate
                {
                    init
                } else {
                    known
                };
                let better = self.goal.is_none_or(|gn| {
                    self.nodes[insert].g + self.nodes[insert].h < self.nodes[gn].g
                });
                if better {
                    self.open.push_front(insert);
                }
            } else {
                let g = self.nodes[top].g + self.edge_cost(&self.nodes[top].config, &next);
                let id = self.push_node(next, Some(top), g);
                self.nodes[top].neighbours.push(id);
                self.open.push_front(id);
            }
        }
        report.nodes = self.nodes.len();
        report.runtime_s = t0.elapsed().as_secs_f64();
        report.outcome = match self.goal {
            Some(gn) => {
                report.proved_optimal = self.config.anytime && !timed_out;
                Outcome::Solved(self.backtrack(gn))
            }
            None if timed_out => Outcome::Timeout,
            None => Outcome::Unsolvable,
        };
        report
    }

    /// Adds the edge `from -> to` and propagates any cost decrease (Dijkstra over known edges).
    fn rewire(&mut self, from: usize, to: usize) {
        if !self.nodes[from].neighbours.contains(&to) {
            self.nodes[from].neighbours.push(to);
        }
        if !self.config.anytime {
            return;
        }
        let mut queue = VecDeque::from([from]);
        while let Some(a) = queue.pop_front() {
            for k in 0..self.nodes[a].neighbours.len() {
                let b = self.nodes[a].neighbours[k];
                let g =
                    self.nodes[a].g + self.edge_cost(&self.nodes[a].config, &self.nodes[b].config);
                if g < self.nodes[b].g {
                    self.nodes[b].g = g;
                    self.nodes[b].parent = Some(a);
                    queue.push_back(b);
                    if let Some(gn) = self.goal
                        && g + self.nodes[b].h < self.nodes[gn].g
                    {
                        self.open.push_front(b);
                    }
                }
            }
        }
    }

    fn backtrack(&self, goal: usize) -> Plan {
        let mut configs = Vec::new();
        let mut cur = Some(goal);
        while let Some(id) = cur {
            configs.push(self.nodes[id].config.clone());
            cur = self.nodes[id].parent;
        }
        configs.reverse();
        Plan { configs }
    }
}
