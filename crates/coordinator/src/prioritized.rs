//! Prioritised planning: agents plan one after another with space-time A*, each avoiding the
//! paths of those before it (Silver 2005). A simple, incomplete baseline.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::time::Instant;

use crate::distance::{DistanceTable, UNREACHABLE};
use crate::grid::Vertex;
use crate::instance::Instance;
use crate::lacam::{Outcome, SearchReport};
use crate::plan::Plan;
use crate::solver::SolveConfig;

const FREE: u32 = u32::MAX;

/// What the agents planned so far occupy.
struct Reservations {
    /// `occ[t][v]`: the agent at `v` at time `t`.
    occ: Vec<Vec<u32>>,
    /// `parked[v]`: the time from which a planned agent sits at its goal `v` for good.
    parked: Vec<usize>,
    cells: usize,
}

impl Reservations {
    fn at(&self, t: usize, v: Vertex) -> u32 {
        self.occ.get(t).map_or(FREE, |o| o[v as usize])
    }

    fn reserve(&mut self, agent: usize, path: &[Vertex]) {
        for (t, &v) in path.iter().enumerate() {
            while self.occ.len() <= t {
                self.occ.push(vec![FREE; self.cells]);
            }
            self.occ[t][v as usize] = agent as u32;
        }
        if let Some(&g) = path.last() {
            self.parked[g as usize] = path.len() - 1;
        }
    }
}

/// Plans the agents in order of decreasing start-goal distance.
#[must_use]
pub fn solve_with(instance: &Instance, dist: &DistanceTable, config: &SolveConfig) -> SearchReport {
    let t0 = Instant::now();
    let n = instance.agents();
    let grid = &instance.grid;
    let mut report = SearchReport {
        outcome: Outcome::Failed,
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
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| Reverse(dist.get(i, instance.starts[i])));
    let mut res = Reservations {
        occ: Vec::new(),
        parked: vec![usize::MAX; grid.len()],
        cells: grid.len(),
    };
    let mut paths: Vec<Vec<Vertex>> = vec![Vec::new(); n];
    for &i in &order {
        if t0.elapsed() > config.time_limit {
            report.outcome = Outcome::Timeout;
            report.runtime_s = t0.elapsed().as_secs_f64();
            return report;
        }
        let Some(path) = space_time_astar(instance, dist, config, &res, i, &mut report.nodes)
        else {
            report.runtime_s = t0.elapsed().as_secs_f64();
            return report;
        };
        res.reserve(i, &path);
        paths[i] = path;
    }
    let horizon = paths.iter().map(Vec::len).max().unwrap_or(1);
    let configs = (0..horizon)
        .map(|t| paths.iter().map(|p| p[t.min(p.len() - 1)]).collect())
        .collect();
    report.outcome = Outcome::Solved(Plan { configs });
    report.first_solution_s = Some(t0.elapsed().as_secs_f64());
    report.runtime_s = t0.elapsed().as_secs_f64();
    report
}

/// Is agent `i` at `v` at time `t` (coming from `u`) clear of every reserved agent?
fn clear(
    instance: &Instance,
    config: &SolveConfig,
    res: &Reservations,
    t: usize,
    u: Vertex,
    v: Vertex,
) -> bool {
    let grid = &instance.grid;
    let rule = &config.rule;
    let r = rule.min_separation.saturating_sub(1);
    let c = grid.cell(v);
    for y in c.y.saturating_sub(r)..=(c.y + r).min(grid.height() - 1) {
        for x in c.x.saturating_sub(r)..=(c.x + r).min(grid.width() - 1) {
            let w = y * grid.width() + x;
            if res.at(t, w) != FREE || res.parked[w as usize] <= t {
                return false;
            }
        }
    }
    if rule.bans_trailing() {
        // Neither trail a planned robot (enter where one stood) nor be trailed by one (stand
        // where one enters next): the ban is symmetric in time and we plan after them.
        for y in c.y.saturating_sub(r)..=(c.y + r).min(grid.height() - 1) {
            for x in c.x.saturating_sub(r)..=(c.x + r).min(grid.width() - 1) {
                let w = y * grid.width() + x;
                if u != v && res.at(t - 1, w) != FREE {
                    return false;
                }
                let k = res.at(t + 1, w);
                if k != FREE && res.at(t, w) != k {
                    return false;
                }
            }
        }
    }
    let j = res.at(t - 1, v);
    if j != FREE && u != v {
        // Swap with j, or (under the rotation ban) following j: both are refused.
        if rule.forbid_rotations || res.at(t, u) == j {
            return false;
        }
    }
    true
}

fn space_time_astar(
    instance: &Instance,
    dist: &DistanceTable,
    config: &SolveConfig,
    res: &Reservations,
    agent: usize,
    expansions: &mut usize,
) -> Option<Vec<Vertex>> {
    let grid = &instance.grid;
    let (start, goal) = (instance.starts[agent], instance.goals[agent]);
    // After the last reservation nothing changes: waiting longer than `grid.len()` beyond it
    // cannot help, which bounds the search.
    let last_busy = res.occ.len();
    let horizon = last_busy + grid.len();
    // The goal's separation zone must stay free after arrival: the last time any reservation
    // touches a cell of it (the goal alone misses a robot passing next to a parked one under a
    // separation of 2 or more).
    let r = config.rule.min_separation.saturating_sub(1);
    let c = grid.cell(goal);
    let zone: Vec<usize> = (c.y.saturating_sub(r)..=(c.y + r).min(grid.height() - 1))
        .flat_map(|y| {
            (c.x.saturating_sub(r)..=(c.x + r).min(grid.width() - 1))
                .map(move |x| (y * grid.width() + x) as usize)
        })
        .collect();
    let goal_busy_until = (0..res.occ.len())
        .rev()
        .find(|&t| zone.iter().any(|&w| res.occ[t][w] != FREE))
        .map_or(0, |t| t + 1);
    let mut parent: HashMap<(Vertex, usize), (Vertex, usize)> = HashMap::new();
    let mut heap = BinaryHeap::new();
    heap.push(Reverse((
        dist.get(agent, start) as usize,
        Reverse(0usize),
        start,
    )));
    parent.insert((start, 0), (start, usize::MAX));
    while let Some(Reverse((_, Reverse(t), u))) = heap.pop() {
        *expansions += 1;
        if u == goal && t >= goal_busy_until {
            let mut path = vec![u];
            let mut key = (u, t);
            while let Some(&(pv, pt)) = parent.get(&key) {
                if pt == usize::MAX {
                    break;
                }
                path.push(pv);
                key = (pv, pt);
            }
            path.reverse();
            return Some(path);
        }
        if t >= horizon {
            continue;
        }
        let tn = t + 1;
        let moves = grid.neighbours(u).iter().copied().chain(std::iter::once(u));
        for v in moves {
            if !clear(instance, config, res, tn, u, v) || parent.contains_key(&(v, tn)) {
                continue;
            }
            parent.insert((v, tn), (u, t));
            let h = dist.get(agent, v) as usize;
            heap.push(Reverse((tn + h, Reverse(tn), v)));
        }
    }
    None
}
