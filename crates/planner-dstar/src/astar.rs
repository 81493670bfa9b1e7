//! A* from scratch on the occupancy grid: the baseline D* Lite is measured against and a test oracle.

use magnav_core::{Cell, CellChange, PlanError, PlanStats, Planner};

use crate::cost::{Cost, INF};
use crate::grid::OccupancyGrid;
use crate::queue::{IndexedHeap, Key};

/// Per-node search state; valid only when `generation` matches the planner's current search.
#[derive(Debug, Clone, Copy, Default)]
struct Node {
    g: Cost,
    generation: u32,
    parent: u32,
}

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
#[derive(Debug, Clone)]
pub struct AStar {
    grid: OccupancyGrid,
    start: Cell,
    goal: Cell,
    nodes: Vec<Node>,
    generation: u32,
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
            nodes: vec![Node::default(); n],
            generation: 0,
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

    fn next_generation(&mut self) {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            // Wrapped: stale stamps could collide, so really clear once every 2^32 searches.
            self.nodes.fill(Node::default());
            self.generation = 1;
        }
        self.open.clear();
    }

    #[inline]
    fn g(&self, i: usize) -> Cost {
        let n = self.nodes[i];
        if n.generation == self.generation {
            n.g
        } else {
            INF
        }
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
        self.next_generation();
        let s = self.grid.index_unchecked(self.start);
        let t = self.grid.index_unchecked(self.goal);
        self.nodes[s] = Node {
            g: 0,
            generation: self.generation,
            parent: s as u32,
        };
        self.open
            .push_or_update(s, Key(self.grid.heuristic_idx(s, t), INF));
        let mut expansions = 0u64;
        while let Some((u, _)) = self.open.pop() {
            let g_u = self.nodes[u].g;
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
            let generation = self.generation;
            let mut buf = [(0usize, 0); 8];
            let n = if u == s {
                self.grid.departures_into(u, &mut buf)
            } else {
                self.grid.neighbours_into(u, &mut buf)
            };
            for &(v, c) in &buf[..n] {
                let g_new = g_u + c;
                let node = &mut self.nodes[v];
                if node.generation != generation || g_new < node.g {
                    *node = Node {
                        g: g_new,
                        generation,
                        parent: u as u32,
                    };
                    // Ties on f go to the deeper node (larger g): fewer expansions in open areas.
                    let f = g_new + self.grid.heuristic_idx(v, t);
                    self.open.push_or_update(v, Key(f, INF - g_new));
                }
            }
        }
        self.total_expansions += expansions;
        Err(no_path)
    }

    fn reconstruct(&self) -> Vec<Cell> {
        let s = self.grid.index_unchecked(self.start);
        let mut i = self.grid.index_unchecked(self.goal);
        let mut path = vec![self.goal];
        while i != s {
            i = self.nodes[i].parent as usize;
            path.push(self.grid.cell_of(i));
        }
        path.reverse();
        path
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
            self.reconstruct()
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
