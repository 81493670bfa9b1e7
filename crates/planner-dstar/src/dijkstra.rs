//! Plain Dijkstra from scratch: the reference the incremental planner is checked against.
//!
//! Deliberately independent of the planners' open list (it uses `std`'s binary heap with lazy
//! deletion) so a bug there cannot hide in the oracle.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use magnav_core::Cell;

use crate::cost::{Cost, INF};
use crate::grid::OccupancyGrid;

/// Exact cost from every cell to `target` (row-major `y * width + x`, [`INF`] when unreachable).
///
/// The graph between ordinary cells is undirected, so this is also the cost from `target` to every
/// cell. A blocked target is reached only by itself, and a blocked cell reaches nothing: for the
/// robot's own cell, which may be left even when blocked, use [`shortest_cost`].
#[must_use]
pub fn cost_field(grid: &OccupancyGrid, target: Cell) -> Vec<Cost> {
    let w = grid.width() as usize;
    let mut dist = vec![INF; w * grid.height() as usize];
    if !grid.contains(target) {
        return dist;
    }
    let at = |c: Cell| c.y as usize * w + c.x as usize;
    dist[at(target)] = 0;
    let mut heap = BinaryHeap::new();
    heap.push(Reverse((0, target)));
    while let Some(Reverse((d, u))) = heap.pop() {
        if d > dist[at(u)] {
            continue;
        }
        for (v, c) in grid.neighbours(u) {
            let nd = d + c;
            if nd < dist[at(v)] {
                dist[at(v)] = nd;
                heap.push(Reverse((nd, v)));
            }
        }
    }
    dist
}

/// Exact cost of the robot's shortest path from its cell `from` to `to`, `None` if unreachable
/// (0 when they are equal).
///
/// The robot's own cell is traversable to itself: a blocked `from` is left as if it were free at
/// unit multiplier. The oracle gets there its own way, without the planners' departure rule: it
/// frees `from` on a copy of the grid. That cannot shorten anything but the first step, because a
/// shortest path never re-enters `from`, and the only diagonals `from` could newly allow pass
/// between two of its orthogonal neighbours, each of which `from` reaches more cheaply directly.
#[must_use]
pub fn shortest_cost(grid: &OccupancyGrid, from: Cell, to: Cell) -> Option<Cost> {
    if from == to {
        return Some(0);
    }
    if !grid.contains(from) || !grid.contains(to) || grid.is_blocked(to) {
        return None;
    }
    let mut freed;
    let grid = if grid.is_blocked(from) {
        freed = grid.clone();
        freed.set_blocked(from, false).ok()?;
        &freed
    } else {
        grid
    };
    let d = cost_field(grid, to)[from.y as usize * grid.width() as usize + from.x as usize];
    (d != INF).then_some(d)
}
