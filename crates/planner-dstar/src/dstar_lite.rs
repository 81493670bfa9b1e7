//! D* Lite (Koenig & Likhachev 2002/2005), the optimized version: a backward search from the goal
//! whose `g`/`rhs` values are repaired, not recomputed, when cells change or the robot moves.
//!
//! Faithful to the paper's Fig. 4, including what simplified write-ups drop:
//! - `k_m` grows by h(s_last, s_start) before keys are computed after the start moved, so keys
//!   already in the queue stay lower bounds (without it the queue order is wrong after a move);
//! - the loop compares the *stored* top key with the start's key, re-keying stale entries lazily;
//! - the loop runs while `rhs(start) > g(start)` too (an overconsistent start is not done yet).

use magnav_core::{Cell, CellChange, PlanError, PlanStats, Planner};

use crate::cost::{Cost, INF};
use crate::grid::OccupancyGrid;
use crate::queue::{IndexedHeap, Key};

/// Per-node values, meaningful only for nodes whose bit in `DStarLite::known` is set (`g = rhs =
/// INF` otherwise).
#[derive(Debug, Clone, Copy)]
struct Node {
    g: Cost,
    rhs: Cost,
}

/// Whether the stored values answer path queries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Status {
    /// Changes or a move since the last plan: call [`Planner::plan`].
    Stale,
    /// The last plan found a path.
    Ready,
    /// The last plan proved there is no path or ran out of budget.
    Failed,
}

/// Incremental shortest paths from a moving start to a fixed goal.
#[derive(Debug, Clone)]
pub struct DStarLite {
    grid: OccupancyGrid,
    nodes: Vec<Node>,
    /// Bit `i` set: `nodes[i]` belongs to the current search. A first search touches most of a
    /// large grid, and these bits (33 KB for 512x512) answer "INF" for an unknown node from cache,
    /// without a miss on its 16-byte node.
    known: Vec<u64>,
    queue: IndexedHeap,
    start: usize,
    goal: usize,
    /// The start when `k_m` was last brought up to date.
    last: usize,
    k_m: Cost,
    budget: Option<u64>,
    status: Status,
    last_expansions: u64,
    total_expansions: u64,
}

impl DStarLite {
    /// A planner from `start` to `goal` on `grid` (nothing is searched until [`Planner::plan`]).
    ///
    /// # Errors
    /// [`PlanError::OutOfBounds`] when either cell is outside the grid.
    pub fn new(grid: OccupancyGrid, start: Cell, goal: Cell) -> Result<Self, PlanError> {
        grid.check(start)?;
        grid.check(goal)?;
        let n = grid.padded_len();
        let mut planner = Self {
            nodes: vec![Node { g: INF, rhs: INF }; n],
            known: vec![0; n.div_ceil(64)],
            queue: IndexedHeap::new(n),
            start: 0,
            goal: 0,
            last: 0,
            k_m: 0,
            budget: None,
            status: Status::Stale,
            last_expansions: 0,
            total_expansions: 0,
            grid,
        };
        planner.reset(start, goal)?;
        Ok(planner)
    }

    /// Forgets all search state and starts over with a new start and goal (allocations are kept,
    /// so this is cheap: one bit per cell is cleared).
    ///
    /// # Errors
    /// [`PlanError::OutOfBounds`].
    pub fn reset(&mut self, start: Cell, goal: Cell) -> Result<(), PlanError> {
        self.grid.check(start)?;
        self.grid.check(goal)?;
        self.known.fill(0);
        self.queue.clear();
        self.start = self.grid.index_unchecked(start);
        self.goal = self.grid.index_unchecked(goal);
        self.last = self.start;
        self.k_m = 0;
        self.status = Status::Stale;
        let goal_i = self.goal;
        self.node_mut(goal_i).rhs = 0;
        let key = self.key(goal_i);
        self.queue.push_or_update(goal_i, key);
        Ok(())
    }

    /// Limits the expansions of each [`Planner::plan`] call (`None`: unlimited). When the budget runs
    /// out the search state stays valid and the next `plan` continues where this one stopped.
    pub fn set_budget(&mut self, budget: Option<u64>) {
        self.budget = budget;
    }

    /// The grid as the planner currently sees it.
    #[must_use]
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// The current start cell.
    #[must_use]
    pub fn start(&self) -> Cell {
        self.grid.cell_of(self.start)
    }

    /// The goal cell.
    #[must_use]
    pub fn goal(&self) -> Cell {
        self.grid.cell_of(self.goal)
    }

    /// Fixed-point cost of the shortest path from the start, after a successful plan.
    ///
    /// This is `rhs(start)`: with the optimized stopping rule the start may stay overconsistent
    /// (`rhs < g`), and `rhs` is then the exact value.
    #[must_use]
    pub fn path_cost(&self) -> Option<Cost> {
        (self.status == Status::Ready).then(|| self.rhs_at(self.start))
    }

    /// `g` of a cell (`INF` when unknown or outside), for inspection and tests.
    #[must_use]
    pub fn g(&self, cell: Cell) -> Cost {
        if self.grid.contains(cell) {
            self.g_at(self.grid.index_unchecked(cell))
        } else {
            INF
        }
    }

    /// `rhs` of a cell (`INF` when unknown or outside), for inspection and tests.
    #[must_use]
    pub fn rhs(&self, cell: Cell) -> Cost {
        if self.grid.contains(cell) {
            self.rhs_at(self.grid.index_unchecked(cell))
        } else {
            INF
        }
    }

    /// Expansions of the latest [`Planner::plan`] call (also when it failed).
    #[must_use]
    pub fn last_expansions(&self) -> u64 {
        self.last_expansions
    }

    /// Expansions over the planner's lifetime.
    #[must_use]
    pub fn total_expansions(&self) -> u64 {
        self.total_expansions
    }

    /// Number of queued (inconsistent) vertices.
    #[must_use]
    pub fn queue_len(&self) -> usize {
        self.queue.len()
    }

    // ---- internals ----

    #[inline(always)]
    fn is_known(&self, i: usize) -> bool {
        self.known[i >> 6] & (1 << (i & 63)) != 0
    }

    #[inline(always)]
    fn g_at(&self, i: usize) -> Cost {
        if self.is_known(i) {
            self.nodes[i].g
        } else {
            INF
        }
    }

    #[inline(always)]
    fn rhs_at(&self, i: usize) -> Cost {
        if self.is_known(i) {
            self.nodes[i].rhs
        } else {
            INF
        }
    }

    #[inline(always)]
    fn node_mut(&mut self, i: usize) -> &mut Node {
        if !self.is_known(i) {
            self.known[i >> 6] |= 1 << (i & 63);
            // Written whole, never read first: no wait on the line's old contents.
            self.nodes[i] = Node { g: INF, rhs: INF };
        }
        &mut self.nodes[i]
    }

    #[inline(always)]
    fn key(&self, i: usize) -> Key {
        let m = self.g_at(i).min(self.rhs_at(i));
        Key(
            m.saturating_add(self.grid.heuristic_idx(self.start, i))
                .saturating_add(self.k_m),
            m,
        )
    }

    /// Brings `k_m` up to date with the start's movement (Fig. 4, lines 36-37).
    fn sync_start(&mut self) {
        if self.last != self.start {
            self.k_m = self
                .k_m
                .saturating_add(self.grid.heuristic_idx(self.last, self.start));
            self.last = self.start;
        }
    }

    #[inline(always)]
    fn update_vertex(&mut self, i: usize) {
        if self.g_at(i) != self.rhs_at(i) {
            let k = self.key(i);
            self.queue.push_or_update(i, k);
        } else {
            self.queue.remove(i);
        }
    }

    /// The moves out of `i`: the robot's own cell has its own rule (a blocked start can be left).
    #[inline(always)]
    fn successors(&self, i: usize, out: &mut [(usize, Cost); 8]) -> usize {
        if i == self.start {
            self.grid.departures_into(i, out)
        } else {
            self.grid.neighbours_into(i, out)
        }
    }

    /// min over successors of c(i, s') + g(s').
    #[inline(always)]
    fn lookahead(&self, i: usize) -> Cost {
        let mut buf = [(0usize, 0); 8];
        let n = self.successors(i, &mut buf);
        buf[..n].iter().fold(INF, |best, &(v, c)| {
            best.min(c.saturating_add(self.g_at(v)))
        })
    }

    /// The successor minimising c(i, s') + g(s'), if finite.
    fn best_successor(&self, i: usize) -> Option<usize> {
        let mut buf = [(0usize, 0); 8];
        let n = self.successors(i, &mut buf);
        let mut best = INF;
        let mut arg = None;
        for &(v, c) in &buf[..n] {
            let total = c.saturating_add(self.g_at(v));
            if total < best {
                best = total;
                arg = Some(v);
            }
        }
        arg
    }

    /// Re-derives `rhs` of `u` from its successors and requeues it if inconsistent.
    fn refresh(&mut self, u: usize) {
        if u != self.goal {
            let r = self.lookahead(u);
            if r != self.rhs_at(u) {
                self.node_mut(u).rhs = r;
            }
        }
        self.update_vertex(u);
    }

    fn compute_shortest_path(&mut self) -> Result<u64, PlanError> {
        let mut expansions = 0u64;
        // A blocked start is nobody's successor, so the symmetric-edge trick below misses it as a
        // predecessor of its neighbours: it is handled on its own (the grid is fixed during the loop).
        let escape_start =
            (self.start != self.goal && self.grid.is_blocked_idx(self.start)).then_some(self.start);
        loop {
            let s = self.start;
            let top = self.queue.top_key();
            if !(top < self.key(s) || self.rhs_at(s) > self.g_at(s)) {
                break;
            }
            let Some((u, k_old)) = self.queue.top() else {
                // Unreachable: an inconsistent start is queued. Never loop on it.
                break;
            };
            let k_new = self.key(u);
            if k_old < k_new {
                self.queue.push_or_update(u, k_new);
                continue;
            }
            if let Some(b) = self.budget
                && expansions >= b
            {
                self.last_expansions = expansions;
                self.total_expansions += expansions;
                return Err(PlanError::BudgetExceeded { budget: b });
            }
            expansions += 1;
            let g_u = self.g_at(u);
            let rhs_u = self.rhs_at(u);
            // Edges are symmetric, so u's successors with c(u, s) are its predecessors with c(s, u);
            // the one exception is a blocked start, which may leave towards u but not be entered.
            let mut buf = [(0usize, 0); 8];
            let n = self.grid.neighbours_into(u, &mut buf);
            let start_pred = escape_start
                .map(|s| (s, self.grid.departure_step_idx(s, u)))
                .filter(|&(_, c)| c != INF);
            let preds = buf[..n].iter().copied().chain(start_pred);
            if g_u > rhs_u {
                self.node_mut(u).g = rhs_u;
                self.queue.remove(u);
                for (s, c) in preds {
                    let cand = c.saturating_add(rhs_u);
                    // UpdateVertex on an unchanged vertex would only refresh a stale key, which
                    // the stored-key check does lazily anyway: skip it.
                    if s != self.goal && cand < self.rhs_at(s) {
                        self.node_mut(s).rhs = cand;
                        self.update_vertex(s);
                    }
                }
            } else {
                let g_old = g_u;
                self.node_mut(u).g = INF;
                for (s, c) in preds {
                    if s != self.goal && self.rhs_at(s) == c.saturating_add(g_old) {
                        let r = self.lookahead(s);
                        self.node_mut(s).rhs = r;
                        self.update_vertex(s);
                    }
                }
                // rhs(u) does not depend on g(u) (no self loops): only its queue entry changes.
                self.update_vertex(u);
            }
        }
        self.last_expansions = expansions;
        self.total_expansions += expansions;
        Ok(expansions)
    }
}

impl Planner for DStarLite {
    fn plan(&mut self) -> Result<PlanStats, PlanError> {
        self.sync_start();
        self.status = Status::Failed;
        self.last_expansions = 0;
        if self.start == self.goal {
            self.status = Status::Ready;
            return Ok(PlanStats::default());
        }
        let expansions = self.compute_shortest_path()?;
        if self.rhs_at(self.start) == INF {
            return Err(PlanError::NoPath {
                start: self.start(),
                goal: self.goal(),
            });
        }
        self.status = Status::Ready;
        Ok(PlanStats { expansions })
    }

    fn update_cells(&mut self, changes: &[CellChange]) -> Result<(), PlanError> {
        for ch in changes {
            let (CellChange::Block(c) | CellChange::Unblock(c) | CellChange::Cost(c, _)) = *ch;
            self.grid.check(c)?;
        }
        self.sync_start();
        let mut affected = Vec::new();
        for ch in changes {
            if self.grid.apply(*ch)? {
                let (CellChange::Block(c) | CellChange::Unblock(c) | CellChange::Cost(c, _)) = *ch;
                // Every edge touching the cell, and every diagonal passing its corner, has both
                // ends in the 3x3 block around it.
                affected.extend(self.grid.block_3x3(c));
            }
        }
        if affected.is_empty() {
            return Ok(());
        }
        affected.sort_unstable();
        affected.dedup();
        for u in affected {
            self.refresh(u);
        }
        self.status = Status::Stale;
        Ok(())
    }

    fn move_start(&mut self, cell: Cell) -> Result<(), PlanError> {
        self.grid.check(cell)?;
        let i = self.grid.index_unchecked(cell);
        if i != self.start {
            let old = self.start;
            self.start = i;
            self.status = Status::Stale;
            // The robot's own cell is left as if free, so a blocked old or new start changes the
            // out-edges of both: repair their rhs like any edge change (k_m first, as Fig. 4 does
            // before edge changes; a key from the old k_m would only be low, so safe but re-keyed).
            if self.grid.is_blocked_idx(old) || self.grid.is_blocked_idx(i) {
                self.sync_start();
                self.refresh(old);
                self.refresh(i);
            }
        }
        Ok(())
    }

    fn path(&self) -> Option<Vec<Cell>> {
        if self.status != Status::Ready {
            return None;
        }
        let mut path = vec![self.start()];
        let mut i = self.start;
        // A path visits each cell at most once; the bound guards against corrupted values.
        let limit = self.grid.padded_len();
        while i != self.goal {
            i = self.best_successor(i)?;
            path.push(self.grid.cell_of(i));
            if path.len() > limit {
                return None;
            }
        }
        Some(path)
    }

    fn next_step(&self) -> Option<Cell> {
        if self.status != Status::Ready {
            return None;
        }
        if self.start == self.goal {
            return Some(self.start());
        }
        self.best_successor(self.start)
            .map(|i| self.grid.cell_of(i))
    }
}
