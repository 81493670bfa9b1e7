//! Per-goal distance fields (4-connected, unit steps): built by breadth-first search, kept
//! exact by incremental repair when static obstacles appear or disappear.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::error::CoordError;
use crate::grid::{CellChange, Grid, Vertex};
use crate::incremental::{Queue, repair_field};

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

    /// Repairs the field after the cells of `changes` flipped; `grid` is the grid after the
    /// changes (as left by [`Grid::apply`]). The result equals [`DistanceField::bfs`] on `grid`;
    /// the work is bounded by the vertices whose distance changes and their neighbours.
    ///
    /// Only which cells changed is read from `changes`, their new state comes from `grid`, so a
    /// batch may name a cell twice or name a cell that did not change. A cell that changed but
    /// is not named leaves the field wrong.
    ///
    /// # Errors
    /// [`CoordError::InvalidInstance`] when the field was built for a grid of another size or a
    /// change lies outside the grid; the field is then left untouched.
    pub fn update(
        &mut self,
        grid: &Grid,
        changes: &[CellChange],
    ) -> Result<UpdateStats, CoordError> {
        check(grid, self.dist.len(), changes)?;
        let changed: Vec<Vertex> = changes.iter().map(|c| c.vertex).collect();
        let mut stats = UpdateStats::default();
        repair_field(
            grid,
            self.goal,
            &mut self.dist,
            &changed,
            &mut Queue::default(),
            &mut stats,
        );
        Ok(stats)
    }
}

/// The work an incremental update did, summed over the fields it repaired.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Vertices taken off the priority queue and given a new distance (at most two per vertex
    /// and field).
    pub expanded: usize,
    /// Consistency checks (each reads the distances of at most four neighbours).
    pub scanned: usize,
}

fn check(grid: &Grid, field_len: usize, changes: &[CellChange]) -> Result<(), CoordError> {
    if field_len != grid.len() {
        return Err(CoordError::InvalidInstance {
            what: format!(
                "distance field of {field_len} cells updated on a grid of {} cells",
                grid.len()
            ),
        });
    }
    if let Some(c) = changes.iter().find(|c| c.vertex as usize >= grid.len()) {
        return Err(CoordError::InvalidInstance {
            what: format!("changed cell {} outside the grid", c.vertex),
        });
    }
    Ok(())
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

    /// Repairs every field after the cells of `changes` flipped on `grid` (the grid after the
    /// changes); see [`DistanceField::update`]. One priority queue serves all fields.
    ///
    /// # Errors
    /// As [`DistanceField::update`]; no field is touched then.
    pub fn update(
        &mut self,
        grid: &Grid,
        changes: &[CellChange],
    ) -> Result<UpdateStats, CoordError> {
        for f in &self.fields {
            check(grid, f.dist.len(), changes)?;
        }
        let changed: Vec<Vertex> = changes.iter().map(|c| c.vertex).collect();
        let mut stats = UpdateStats::default();
        let mut queue = Queue::default();
        for f in &mut self.fields {
            repair_field(grid, f.goal, &mut f.dist, &changed, &mut queue, &mut stats);
        }
        Ok(stats)
    }

    /// Applies `changes` to `grid` and repairs every field: the grid and the table cannot drift
    /// apart this way.
    ///
    /// ```
    /// use coordinator::{CellChange, DistanceField, DistanceTable, Grid, UNREACHABLE};
    ///
    /// // A wall with one gap at (2, 1); the goal is (0, 0).
    /// let mut grid = Grid::from_rows(&["....", "@@.@", "...."])?;
    /// let mut table = DistanceTable::new(&grid, &[0]);
    /// assert_eq!(table.get(0, 8), 6); // (0, 2): through the gap
    /// let stats = table.apply(&mut grid, &[CellChange::block(6)])?; // close the gap
    /// assert_eq!(table.get(0, 8), UNREACHABLE);
    /// assert_eq!(table.field(0), &DistanceField::bfs(&grid, 0));
    /// assert!(stats.expanded <= 2 * 6, "only the cut-off cells and the gap are expanded");
    /// # Ok::<(), coordinator::CoordError>(())
    /// ```
    ///
    /// # Errors
    /// As [`DistanceTable::update`]; neither the grid nor the table is touched then.
    pub fn apply(
        &mut self,
        grid: &mut Grid,
        changes: &[CellChange],
    ) -> Result<UpdateStats, CoordError> {
        for f in &self.fields {
            check(grid, f.dist.len(), changes)?;
        }
        grid.apply(changes);
        self.update(grid, changes)
    }

    /// Number of fields (agents).
    #[must_use]
    pub fn len(&self) -> usize {
        self.fields.len()
    }

    /// True when the table has no field.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.fields.is_empty()
    }

    /// The goal of every field, in agent order.
    #[must_use]
    pub fn goals(&self) -> Vec<Vertex> {
        self.fields.iter().map(|f| f.goal).collect()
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
