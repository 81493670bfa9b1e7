//! The planner seam: grid cells, changes to them, and incremental planners.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A grid cell, column `x` and row `y` (row 0 at the world's lowest y).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell {
    /// Column index.
    pub x: u32,
    /// Row index.
    pub y: u32,
}

impl Cell {
    /// A cell from column and row.
    #[must_use]
    pub const fn new(x: u32, y: u32) -> Self {
        Self { x, y }
    }
}

/// A change to the occupancy of one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CellChange {
    /// The cell becomes an obstacle.
    Block(Cell),
    /// The cell becomes free (with unit traversal cost).
    Unblock(Cell),
    /// The cell is free with this traversal cost multiplier (>= 1, in the grid's fixed point).
    Cost(Cell, u32),
}

/// Counters of one planning call.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PlanStats {
    /// Vertices expanded (popped and processed) by this call.
    pub expansions: u64,
}

/// Why no path was returned.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum PlanError {
    /// The goal cannot be reached from the start (proved, not guessed).
    #[error("no path from {start:?} to {goal:?}")]
    NoPath {
        /// Start cell.
        start: Cell,
        /// Goal cell.
        goal: Cell,
    },
    /// The expansion budget ran out before the search finished; the planner state stays valid.
    #[error("expansion budget of {budget} exceeded")]
    BudgetExceeded {
        /// The budget that was set.
        budget: u64,
    },
    /// A cell outside the grid.
    #[error("cell {cell:?} is outside the {width}x{height} grid")]
    OutOfBounds {
        /// The offending cell.
        cell: Cell,
        /// Grid width in cells.
        width: u32,
        /// Grid height in cells.
        height: u32,
    },
}

/// A path planner on a grid that can be told about changes and about the robot's progress.
pub trait Planner {
    /// Computes (or repairs) the shortest path from the current start to the goal.
    ///
    /// # Errors
    /// [`PlanError::NoPath`] when the goal is unreachable, [`PlanError::BudgetExceeded`] when a
    /// budget is set and runs out.
    fn plan(&mut self) -> Result<PlanStats, PlanError>;

    /// Applies changes to cell occupancy or cost; the next [`Planner::plan`] accounts for them.
    ///
    /// # Errors
    /// [`PlanError::OutOfBounds`] for a cell outside the grid (no change is applied then).
    fn update_cells(&mut self, changes: &[CellChange]) -> Result<(), PlanError>;

    /// Moves the start (the robot's cell) to `cell`.
    ///
    /// # Errors
    /// [`PlanError::OutOfBounds`] for a cell outside the grid.
    fn move_start(&mut self, cell: Cell) -> Result<(), PlanError>;

    /// The current best path from start to goal (both included), if one is known.
    fn path(&self) -> Option<Vec<Cell>>;

    /// The next cell to move to from the start, if a path is known (the start itself when the
    /// start is the goal).
    fn next_step(&self) -> Option<Cell>;
}
