//! Incremental repair of one goal-rooted distance field after cells become blocked or free.
//!
//! This is Lifelong Planning A* (Koenig, Likhachev & Furcy, 2004) with a zero heuristic and no
//! start, which is DynamicSWSF-FP (Ramalingam & Reps, 1996) on unit step costs: every vertex
//! keeps its distance `g`; its one-step lookahead `rhs` (0 at the goal, 1 + the best free
//! neighbour's `g` elsewhere, unreachable on a blocked cell) is recomputed on demand from four
//! neighbours rather than stored. Only locally inconsistent vertices (`g != rhs`) enter the
//! queue, ordered by `min(g, rhs)`; an overconsistent one takes its `rhs`, an underconsistent
//! one is reset to unreachable and queued again. Each vertex is expanded at most twice, so the
//! work is bounded by the vertices whose distance changes and their neighbours, not the grid.
//!
//! planner-dstar's `DStarLite` is not reused: it plans one start-goal path on octile costs
//! scaled by 2^24 and stops once the start is consistent, while the coordinator needs every
//! vertex exact on unit costs.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::distance::{UNREACHABLE, UpdateStats};
use crate::grid::{Grid, Vertex};

/// The open list: `(key << 32) | vertex`, smallest first. Entries are not removed when a key
/// changes; a stale one is recognised when popped (its key is no longer the vertex's).
#[derive(Debug, Clone, Default)]
pub(crate) struct Queue {
    heap: BinaryHeap<Reverse<u64>>,
}

impl Queue {
    fn push(&mut self, key: u32, v: Vertex) {
        self.heap
            .push(Reverse((u64::from(key) << 32) | u64::from(v)));
    }

    fn pop(&mut self) -> Option<(u32, Vertex)> {
        self.heap
            .pop()
            .map(|Reverse(e)| ((e >> 32) as u32, (e & 0xffff_ffff) as u32))
    }
}

struct Lpa<'a> {
    grid: &'a Grid,
    goal: Vertex,
    g: &'a mut [u32],
    queue: &'a mut Queue,
    stats: &'a mut UpdateStats,
}

impl Lpa<'_> {
    fn rhs(&self, v: Vertex) -> u32 {
        if !self.grid.is_free(v) {
            UNREACHABLE
        } else if v == self.goal {
            0
        } else {
            self.grid
                .neighbours(v)
                .iter()
                .map(|&u| self.g[u as usize])
                .min()
                .map_or(UNREACHABLE, |d| d.saturating_add(1))
        }
    }

    /// Queues `v` under its current key if it is inconsistent. Called whenever `g` or `rhs`
    /// of `v` may have changed, so every inconsistent vertex has an entry with its current key.
    fn consider(&mut self, v: Vertex) {
        self.stats.scanned += 1;
        let (g, rhs) = (self.g[v as usize], self.rhs(v));
        if g != rhs {
            self.queue.push(g.min(rhs), v);
        }
    }

    fn run(&mut self, changed: &[Vertex]) {
        for &c in changed {
            self.consider(c);
            for u in self.grid.lattice_neighbours(c) {
                self.consider(u);
            }
        }
        while let Some((key, v)) = self.queue.pop() {
            let (g, rhs) = (self.g[v as usize], self.rhs(v));
            if g == rhs || g.min(rhs) != key {
                continue;
            }
            self.stats.expanded += 1;
            if g > rhs {
                self.g[v as usize] = rhs;
            } else {
                self.g[v as usize] = UNREACHABLE;
                self.consider(v);
            }
            let grid = self.grid;
            for &u in grid.neighbours(v) {
                self.consider(u);
            }
        }
    }
}

/// Brings `g`, the exact distance field to `goal` on the grid before the cells in `changed`
/// flipped, to the exact field on `grid` (the grid after they flipped).
pub(crate) fn repair_field(
    grid: &Grid,
    goal: Vertex,
    g: &mut [u32],
    changed: &[Vertex],
    queue: &mut Queue,
    stats: &mut UpdateStats,
) {
    queue.heap.clear();
    Lpa {
        grid,
        goal,
        g,
        queue,
        stats,
    }
    .run(changed);
}
