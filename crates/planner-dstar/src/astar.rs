//! A* from scratch on the occupancy grid: the baseline D* Lite is measured against and a test oracle.

use magnav_core::{Cell, CellChange, PlanError, PlanStats, Planner};

use crate::cost::{Cost, INF};
use crate::grid::OccupancyGrid;
use crate::queue::{IndexedHeap, Key};

/// The result of the latest [`Planner::plan`] call.
#[derive(Debug, Clone, PartialEq)]
enum Outcome {
    /// Nothing planned since the last change.
    Stale,
    /// A shortest path and its cost.
    Found(Vec<Cell>, Cost),
    /// The last plan failed.
    Failed,
}

/// A* with the octile (8-connected) or Manhattan (4-connected) heuristic, flat arrays and an
/// indexed 4-ary heap; every [`Planner::plan`] searches from scratch.
///
/// Search state is a bare `g` array plus one "reached" bit per node. A search of a large grid
/// first-touches most of it, and what it costs is those cache misses: with the bits (33 KB for
/// 512x512) the test for an unreached node stays in cache and its `g` is only written. There is no
/// parent array: the path is recovered by descending `g` from the goal.
#[derive(Debug, Clone)]
pub struct AStar {
    grid: OccupancyGrid,
    start: Cell,
    goal: Cell,
    /// `g` of the nodes reached by the current search (garbage elsewhere).
    g: Vec<Cost>,
    /// Bit `i` set: node `i` was reached by the current search.
    reached: Vec<u64>,
    open: IndexedHeap,
    budget: Option<u64>,
    outcome: Outcome,
    total_expansions: u64,
}

impl AStar {
    /// A planner from `start` to `goal` on `grid`.
    ///
    /// # Errors
    /// [`PlanError::OutOfBounds`] when either cell is outside the grid.
    pub fn new(grid: OccupancyGrid, start: Cell, goal: Cell) -> Result<Self, PlanError> {
        grid.check(start)?;
        grid.check(goal)?;
        let n = grid.padded_len();
        Ok(Self {
            grid,
            start,
            goal,
            g: vec![INF; n],
            reached: vec![0; n.div_ceil(64)],
            open: IndexedHeap::new(n),
            budget: None,
            outcome: Outcome::Stale,
            total_expansions: 0,
        })
    }

    /// Sets a new start and goal, keeping the grid and the allocations.
    ///
    /// # Errors
    /// [`PlanError::OutOfBounds`].
    pub fn reset(&mut self, start: Cell, goal: Cell) -> Result<(), PlanError> {
        self.grid.check(start)?;
        self.grid.check(goal)?;
        self.start = start;
        self.goal = goal;
        self.outcome = Outcome::Stale;
        Ok(())
    }

    /// Limits the expansions of each [`Planner::plan`] call (`None`: unlimited).
    pub fn set_budget(&mut self, budget: Option<u64>) {
        self.budget = budget;
    }

    /// The grid the planner searches.
    #[must_use]
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// The current start cell.
    #[must_use]
    pub fn start(&self) -> Cell {
        self.start
    }

    /// The goal cell.
    #[must_use]
    pub fn goal(&self) -> Cell {
        self.goal
    }

    /// Fixed-point cost of the path found by the last successful plan.
    #[must_use]
    pub fn path_cost(&self) -> Option<Cost> {
        match &self.outcome {
            Outcome::Found(_, c) => Some(*c),
            _ => None,
        }
    }

    /// Expansions over the planner's lifetime.
    #[must_use]
    pub fn total_expansions(&self) -> u64 {
        self.total_expansions
    }

    /// Forgets the previous search (n/8 bytes of bits, not the `g` array).
    fn clear_search(&mut self) {
        self.reached.fill(0);
        self.open.clear();
    }

    #[inline(always)]
    fn is_reached(&self, i: usize) -> bool {
        self.reached[i >> 6] & (1 << (i & 63)) != 0
    }

    #[inline(always)]
    fn g(&self, i: usize) -> Cost {
        if self.is_reached(i) { self.g[i] } else { INF }
    }

    #[inline(always)]
    fn set_g(&mut self, i: usize, g: Cost) {
        self.reached[i >> 6] |= 1 << (i & 63);
        self.g[i] = g;
    }

    fn search(&mut self) -> Result<(Cost, u64), PlanError> {
        let no_path = PlanError::NoPath {
            start: self.start,
            goal: self.goal,
        };
        if self.start == self.goal {
            return Ok((0, 0));
        }
        // A blocked start is fine: the robot's own cell can always be left (see
        // `OccupancyGrid::departure_cost`). A blocked goal can never be entered.
        if self.grid.is_blocked(self.goal) {
            return Err(no_path);
        }
        self.clear_search();
        let s = self.grid.index_unchecked(self.start);
        let t = self.grid.index_unchecked(self.goal);
        self.set_g(s, 0);
        self.open
            .push_or_update(s, Key(self.grid.heuristic_idx(s, t), INF));
        let mut expansions = 0u64;
        while let Some((u, _)) = self.open.pop() {
            let g_u = self.g[u];
            if u == t {
                self.total_expansions += expansions;
                return Ok((g_u, expansions));
            }
            if self.budget.is_some_and(|b| expansions >= b) {
                self.total_expansions += expansions;
                return Err(PlanError::BudgetExceeded {
                    budget: self.budget.unwrap_or(0),
                });
            }
            expansions += 1;
            let mut buf = [(0usize, 0); 8];
            let n = if u == s {
                self.grid.departures_into(u, &mut buf)
            } else {
                self.grid.neighbours_into(u, &mut buf)
            };
            for &(v, c) in &buf[..n] {
                let g_new = g_u + c;
                // Unreached: g[v] is not read, so its cache line is only written.
                if !self.is_reached(v) || g_new < self.g[v] {
                    self.set_g(v, g_new);
                    // Ties on f go to the deeper node (larger g): fewer expansions in open areas.
                    let f = g_new + self.grid.heuristic_idx(v, t);
                    self.open.push_or_update(v, Key(f, INF - g_new));
                }
            }
        }
        self.total_expansions += expansions;
        Err(no_path)
    }

    /// The path to the goal, by descending `g`: from each node, a reached neighbour `v` with
    /// g(v) + c(v, i) = g(i).
    ///
    /// One always exists: the node that last lowered g(i) was being expanded, hence closed, and
    /// with a consistent heuristic a closed node's `g` never changes again. Costs are positive,
    /// so `g` falls strictly and the descent ends at the start (the only node with g = 0).
    fn reconstruct(&self) -> Option<Vec<Cell>> {
        let s = self.grid.index_unchecked(self.start);
        let escape_start = self.grid.is_blocked_idx(s);
        let mut i = self.grid.index_unchecked(self.goal);
        let mut path = vec![self.goal];
        while i != s {
            let g_i = self.g(i);
            let mut buf = [(0usize, 0); 8];
            let n = self.grid.neighbours_into(i, &mut buf);
            // Edges are symmetric except out of a blocked start, which neighbours_into omits.
            let from_start = escape_start.then(|| (s, self.grid.departure_step_idx(s, i)));
            i = buf[..n]
                .iter()
                .copied()
                .chain(from_start)
                .find(|&(v, c)| {
                    c != INF && self.is_reached(v) && self.g[v].checked_add(c) == Some(g_i)
                })?
                .0;
            path.push(self.grid.cell_of(i));
        }
        path.reverse();
        Some(path)
    }
}

impl Planner for AStar {
    fn plan(&mut self) -> Result<PlanStats, PlanError> {
        self.outcome = Outcome::Failed;
        let (cost, expansions) = self.search()?;
        let path = if self.start == self.goal {
            vec![self.start]
        } else {
            debug_assert!(self.g(self.grid.index_unchecked(self.goal)) == cost);
            // Cannot fail (see `reconstruct`); were it to, report no path rather than a wrong one.
            self.reconstruct().ok_or(PlanError::NoPath {
                start: self.start,
                goal: self.goal,
            })?
        };
        self.outcome = Outcome::Found(path, cost);
        Ok(PlanStats { expansions })
    }

    fn update_cells(&mut self, changes: &[CellChange]) -> Result<(), PlanError> {
        for ch in changes {
            let (CellChange::Block(c) | CellChange::Unblock(c) | CellChange::Cost(c, _)) = *ch;
            self.grid.check(c)?;
        }
        for ch in changes {
            if self.grid.apply(*ch)? {
                self.outcome = Outcome::Stale;
            }
        }
        Ok(())
    }

    fn move_start(&mut self, cell: Cell) -> Result<(), PlanError> {
        self.grid.check(cell)?;
        if cell != self.start {
            self.start = cell;
            self.outcome = Outcome::Stale;
        }
        Ok(())
    }

    fn path(&self) -> Option<Vec<Cell>> {
        match &self.outcome {
            Outcome::Found(p, _) => Some(p.clone()),
            _ => None,
        }
    }

    fn next_step(&self) -> Option<Cell> {
        match &self.outcome {
            Outcome::Found(p, _) => p.get(1).or(p.first()).copied(),
            _ => None,
        }
    }
}
