//! Per-goal distance fields by breadth-first search (4-connected, unit steps).

use std::collections::VecDeque;

use crate::grid::{Grid, Vertex};

/// Distance of an unreachable vertex.
pub const UNREACHABLE: u32 = u32::MAX;

/// The distance from every vertex to one goal, in steps.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DistanceField {
    goal: Vertex,
    dist: Vec<u32>,
}

impl DistanceField {
    /// A breadth-first search from `goal` over the free cells.
    #[must_use]
    pub fn bfs(grid: &Grid, goal: Vertex) -> Self {
        let mut dist = vec![UNREACHABLE; grid.len()];
        if grid.is_free(goal) {
            let mut queue = VecDeque::from([goal]);
            dist[goal as usize] = 0;
            while let Some(v) = queue.pop_front() {
                let d = dist[v as usize] + 1;
                for &u in grid.neighbours(v) {
                    if dist[u as usize] == UNREACHABLE {
                        dist[u as usize] = d;
                        queue.push_back(u);
                    }
                }
            }
        }
        Self { goal, dist }
    }

    /// The goal.
    #[must_use]
    pub fn goal(&self) -> Vertex {
        self.goal
    }

    /// Steps from `v` to the goal, [`UNREACHABLE`] if none.
    #[must_use]
    pub fn get(&self, v: Vertex) -> u32 {
        self.dist.get(v as usize).copied().unwrap_or(UNREACHABLE)
    }

    /// All distances, indexed by vertex.
    #[must_use]
    pub fn as_slice(&self) -> &[u32] {
        &self.dist
    }
}

/// One distance field per agent (agents sharing a goal share the computation, not the storage).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DistanceTable {
    fields: Vec<DistanceField>,
}

impl DistanceTable {
    /// A field for each goal.
    #[must_use]
    pub fn new(grid: &Grid, goals: &[Vertex]) -> Self {
        Self {
            fields: goals.iter().map(|&g| DistanceField::bfs(grid, g)).collect(),
        }
    }

    /// A table from ready fields, one per agent.
    #[must_use]
    pub fn from_fields(fields: Vec<DistanceField>) -> Self {
        Self { fields }
    }

    /// Steps from `v` to agent `agent`'s goal.
    #[inline]
    #[must_use]
    pub fn get(&self, agent: usize, v: Vertex) -> u32 {
        self.fields[agent].dist[v as usize]
    }

    /// Agent `agent`'s field.
    #[must_use]
    pub fn field(&self, agent: usize) -> &DistanceField {
        &self.fields[agent]
    }

    /// Sum over agents of the distance from `config[i]` to goal `i` (a lower bound on the cost
    /// still to pay); saturates when a goal is unreachable.
    #[must_use]
    pub fn sum(&self, config: &[Vertex]) -> u64 {
        config
            .iter()
            .enumerate()
            .map(|(i, &v)| u64::from(self.get(i, v)))
            .fold(0u64, u64::saturating_add)
    }
}
