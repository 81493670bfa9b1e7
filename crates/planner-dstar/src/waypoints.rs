//! From a cell path to what the controller tracks: cell centres in metres, and path checks.

use magnav_core::{Cell, Vec2};
use thiserror::Error;

use crate::cost::Cost;
use crate::grid::OccupancyGrid;

/// Why a cell sequence is not a legal path.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum PathViolation {
    /// The path has no cells.
    #[error("empty path")]
    Empty,
    /// The first or last cell is not the expected start or goal.
    #[error("path runs {first:?}..{last:?}, expected {start:?}..{goal:?}")]
    WrongEnds {
        /// First cell of the path.
        first: Cell,
        /// Last cell of the path.
        last: Cell,
        /// Expected start.
        start: Cell,
        /// Expected goal.
        goal: Cell,
    },
    /// A step is not a legal move (not adjacent, into a blocked cell, out of a blocked cell other
    /// than the start, or a corner cut).
    #[error("step {index} from {from:?} to {to:?} is not a legal move")]
    IllegalMove {
        /// Index of the step's first cell.
        index: usize,
        /// Step origin.
        from: Cell,
        /// Step target.
        to: Cell,
    },
}

/// The cost of step `index` of a path: the first step leaves the robot's own cell, which may be
/// blocked ([`OccupancyGrid::departure_cost`]); every later one is an ordinary move.
fn step_cost_at(grid: &OccupancyGrid, index: usize, from: Cell, to: Cell) -> Option<Cost> {
    if index == 0 {
        grid.departure_cost(from, to)
    } else {
        grid.edge_cost(from, to)
    }
}

/// Sum of the step costs of a path that starts at the robot's cell, `None` if some step is not a
/// legal move.
#[must_use]
pub fn path_cost(grid: &OccupancyGrid, path: &[Cell]) -> Option<Cost> {
    path.windows(2)
        .enumerate()
        .map(|(k, w)| step_cost_at(grid, k, w[0], w[1]))
        .sum::<Option<Cost>>()
}

/// Checks that `path` runs from `start` to `goal` through legal moves; returns its cost.
///
/// Legal moves never enter a blocked cell and never cut a corner, so this also checks both. The
/// robot's own cell is traversable to itself: the first step may leave a blocked `start`, and the
/// one-cell path `[start]` with `start == goal` is legal even on a blocked cell. Re-entering a
/// blocked `start` later is illegal.
///
/// # Errors
/// The first [`PathViolation`] found.
pub fn validate_path(
    grid: &OccupancyGrid,
    path: &[Cell],
    start: Cell,
    goal: Cell,
) -> Result<Cost, PathViolation> {
    let (Some(&first), Some(&last)) = (path.first(), path.last()) else {
        return Err(PathViolation::Empty);
    };
    if first != start || last != goal {
        return Err(PathViolation::WrongEnds {
            first,
            last,
            start,
            goal,
        });
    }
    let mut total: Cost = 0;
    for (index, w) in path.windows(2).enumerate() {
        let c = step_cost_at(grid, index, w[0], w[1]).ok_or(PathViolation::IllegalMove {
            index,
            from: w[0],
            to: w[1],
        })?;
        total += c;
    }
    Ok(total)
}

/// World positions (m) of the path's cell centres; with `prune_collinear`, interior points where
/// the step direction does not change are dropped (the ends are always kept).
#[must_use]
pub fn waypoints(grid: &OccupancyGrid, path: &[Cell], prune_collinear: bool) -> Vec<Vec2> {
    let step = |a: Cell, b: Cell| {
        (
            i64::from(b.x) - i64::from(a.x),
            i64::from(b.y) - i64::from(a.y),
        )
    };
    let mut out = Vec::with_capacity(path.len());
    for (k, &cell) in path.iter().enumerate() {
        let interior = k > 0 && k + 1 < path.len();
        if prune_collinear && interior && step(path[k - 1], cell) == step(cell, path[k + 1]) {
            continue;
        }
        out.push(grid.cell_center_world(cell));
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::cost::{DIAGONAL, STRAIGHT};
    use crate::grid::Connectivity;

    fn open_grid() -> OccupancyGrid {
        OccupancyGrid::new(6, 6, 0.5e-3, Vec2::new(1e-3, 0.0), Connectivity::Eight).unwrap()
    }

    #[test]
    fn pruning_keeps_corners_and_ends() {
        let g = open_grid();
        let path: Vec<Cell> = [(0, 0), (1, 0), (2, 0), (3, 1), (4, 2), (4, 3)]
            .iter()
            .map(|&(x, y)| Cell::new(x, y))
            .collect();
        let all = waypoints(&g, &path, false);
        assert_eq!(all.len(), 6);
        assert_eq!(all[0], Vec2::new(1.25e-3, 0.25e-3));
        let pruned = waypoints(&g, &path, true);
        let expect: Vec<Vec2> = [(0, 0), (2, 0), (4, 2), (4, 3)]
            .iter()
            .map(|&(x, y)| g.cell_center_world(Cell::new(x, y)))
            .collect();
        assert_eq!(pruned, expect);
        assert!(waypoints(&g, &[], true).is_empty());
        assert_eq!(waypoints(&g, &path[..1], true).len(), 1);
    }

    #[test]
    fn validation_rejects_jumps_corner_cuts_and_wrong_ends() {
        let mut g = open_grid();
        let a = Cell::new(0, 0);
        let ok = [a, Cell::new(1, 1), Cell::new(2, 1)];
        assert_eq!(
            validate_path(&g, &ok, a, Cell::new(2, 1)),
            Ok(DIAGONAL + STRAIGHT)
        );
        let jump = [a, Cell::new(2, 0)];
        assert!(matches!(
            validate_path(&g, &jump, a, Cell::new(2, 0)),
            Err(PathViolation::IllegalMove { index: 0, .. })
        ));
        g.set_blocked(Cell::new(1, 0), true).unwrap();
        assert!(
            validate_path(&g, &ok, a, Cell::new(2, 1)).is_err(),
            "corner cut"
        );
        assert!(matches!(
            validate_path(&g, &ok, a, Cell::new(3, 1)),
            Err(PathViolation::WrongEnds { .. })
        ));
        assert_eq!(validate_path(&g, &[], a, a), Err(PathViolation::Empty));
        g.set_blocked(a, true).unwrap();
        assert_eq!(validate_path(&g, &[a], a, a), Ok(0));
    }

    #[test]
    fn a_path_may_leave_a_blocked_start_but_never_reenter_it() {
        let mut g = open_grid();
        let (s, b, c) = (Cell::new(2, 2), Cell::new(3, 2), Cell::new(3, 3));
        g.set_blocked(s, true).unwrap();
        assert_eq!(validate_path(&g, &[s, b, c], s, c), Ok(2 * STRAIGHT));
        assert_eq!(path_cost(&g, &[s, c]), Some(DIAGONAL));
        assert!(matches!(
            validate_path(&g, &[b, s, c], b, c),
            Err(PathViolation::IllegalMove { index: 0, .. })
        ));
        assert!(matches!(
            validate_path(&g, &[s, b, s], s, s),
            Err(PathViolation::IllegalMove { index: 1, .. })
        ));
        // Leaving still obeys the corner rule.
        g.set_blocked(b, true).unwrap();
        assert!(validate_path(&g, &[s, c], s, c).is_err());
    }
}
