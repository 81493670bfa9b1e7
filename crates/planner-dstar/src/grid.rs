//! The occupancy grid: free/blocked cells with traversal multipliers, world <-> cell transforms and
//! the neighbour rule both planners share.

use magnav_core::{Cell, CellChange, PlanError, Vec2};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::cost::{COST_ONE, Cost, DIAGONAL, INF, MAX_COST_MULTIPLIER, STRAIGHT, step_cost};

/// Multiplier value that marks a blocked cell in the internal array.
const BLOCKED: u32 = 0;

/// Largest number of cells a grid may have (keeps every path cost below [`INF`]).
pub const MAX_CELLS: u64 = 1 << 24;

/// Which moves the robot may make between cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Connectivity {
    /// N, S, E, W only.
    Four,
    /// Also diagonals, each only when both orthogonal neighbours are free (no corner cutting).
    Eight,
}

impl Connectivity {
    /// The number of neighbour directions.
    #[must_use]
    pub fn directions(self) -> usize {
        match self {
            Self::Four => 4,
            Self::Eight => 8,
        }
    }
}

/// Why a grid could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GridError {
    /// Width or height is zero, or the grid has more than [`MAX_CELLS`] cells.
    #[error("grid size {width}x{height} is not in 1..={max} cells", max = MAX_CELLS)]
    BadSize {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
    },
    /// The cell size is not a positive finite number of metres.
    #[error("cell size {0} m is not positive and finite")]
    BadCellSize(f64),
    /// The occupancy data has the wrong length.
    #[error("expected {expected} cells, got {got}")]
    DataLength {
        /// width * height.
        expected: usize,
        /// Length supplied.
        got: usize,
    },
}

/// Column/row deltas of the eight directions: four orthogonal first, then the diagonals.
pub(crate) const DELTAS: [(i32, i32); 8] = [
    (1, 0),
    (0, 1),
    (-1, 0),
    (0, -1),
    (1, 1),
    (-1, 1),
    (-1, -1),
    (1, -1),
];

/// For diagonal direction `4 + k`, the two orthogonal directions it passes between.
const DIAGONAL_SIDES: [(usize, usize); 4] = [(0, 1), (2, 1), (2, 3), (0, 3)];

/// A rectangular occupancy grid in the world plane.
///
/// Cell (x, y) covers `origin_world + cell_size_m * [x, x+1) x [y, y+1)`; row 0 is at the lowest y.
/// Internally the cells sit in a flat array padded by one blocked cell on each side, so neighbour
/// lookups need no bounds checks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    width: u32,
    height: u32,
    cell_size_m: f64,
    origin_world: Vec2,
    connectivity: Connectivity,
    /// Padded row-major multipliers; [`BLOCKED`] for obstacles and the border.
    multipliers: Vec<u32>,
    /// ceil(2^64 / stride): flat index -> row by multiply and shift instead of a division (the
    /// heuristic runs once per relaxed edge, and a hardware divide there costs ~30% of a search).
    row_magic: u64,
}

impl OccupancyGrid {
    /// An all-free grid.
    ///
    /// # Errors
    /// [`GridError::BadSize`] or [`GridError::BadCellSize`].
    pub fn new(
        width: u32,
        height: u32,
        cell_size_m: f64,
        origin_world: Vec2,
        connectivity: Connectivity,
    ) -> Result<Self, GridError> {
        let cells = u64::from(width) * u64::from(height);
        if width == 0 || height == 0 || cells > MAX_CELLS {
            return Err(GridError::BadSize { width, height });
        }
        if !(cell_size_m.is_finite() && cell_size_m > 0.0) {
            return Err(GridError::BadCellSize(cell_size_m));
        }
        let padded = (width as usize + 2) * (height as usize + 2);
        let mut grid = Self {
            width,
            height,
            cell_size_m,
            origin_world,
            connectivity,
            multipliers: vec![BLOCKED; padded],
            row_magic: row_magic(width as usize + 2),
        };
        for y in 0..height {
            for x in 0..width {
                let i = grid.index_unchecked(Cell::new(x, y));
                grid.multipliers[i] = COST_ONE;
            }
        }
        Ok(grid)
    }

    /// A grid from row-major passability (`passable[y * width + x]`), unit cell size, origin 0.
    ///
    /// # Errors
    /// [`GridError::BadSize`] or [`GridError::DataLength`].
    pub fn from_passable(
        width: u32,
        height: u32,
        passable: &[bool],
        connectivity: Connectivity,
    ) -> Result<Self, GridError> {
        let mut grid = Self::new(width, height, 1.0, Vec2::ZERO, connectivity)?;
        let expected = width as usize * height as usize;
        if passable.len() != expected {
            return Err(GridError::DataLength {
                expected,
                got: passable.len(),
            });
        }
        for (k, &free) in passable.iter().enumerate() {
            if !free {
                let cell = Cell::new((k % width as usize) as u32, (k / width as usize) as u32);
                let i = grid.index_unchecked(cell);
                grid.multipliers[i] = BLOCKED;
            }
        }
        Ok(grid)
    }

    /// Width in cells.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in cells.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Edge length of a cell, m.
    #[must_use]
    pub fn cell_size_m(&self) -> f64 {
        self.cell_size_m
    }

    /// World position of the lower-left corner of cell (0, 0), m.
    #[must_use]
    pub fn origin_world(&self) -> Vec2 {
        self.origin_world
    }

    /// The move rule.
    #[must_use]
    pub fn connectivity(&self) -> Connectivity {
        self.connectivity
    }

    /// True when `cell` lies inside the grid.
    #[must_use]
    pub fn contains(&self, cell: Cell) -> bool {
        cell.x < self.width && cell.y < self.height
    }

    /// `Ok(())` for a cell inside the grid, else the planner's out-of-bounds error.
    ///
    /// # Errors
    /// [`PlanError::OutOfBounds`].
    pub fn check(&self, cell: Cell) -> Result<(), PlanError> {
        if self.contains(cell) {
            Ok(())
        } else {
            Err(PlanError::OutOfBounds {
                cell,
                width: self.width,
                height: self.height,
            })
        }
    }

    /// True for an obstacle (or a cell outside the grid).
    #[must_use]
    pub fn is_blocked(&self, cell: Cell) -> bool {
        !self.contains(cell) || self.multipliers[self.index_unchecked(cell)] == BLOCKED
    }

    /// The traversal multiplier of a free cell ([`COST_ONE`] = 1.0), `None` if blocked or outside.
    #[must_use]
    pub fn multiplier(&self, cell: Cell) -> Option<u32> {
        if self.is_blocked(cell) {
            None
        } else {
            Some(self.multipliers[self.index_unchecked(cell)])
        }
    }

    /// Number of free cells.
    #[must_use]
    pub fn free_count(&self) -> usize {
        self.multipliers.iter().filter(|&&m| m != BLOCKED).count()
    }

    /// Applies one change; returns whether the cell's state actually changed.
    ///
    /// Multipliers are clamped to `COST_ONE..=MAX_COST_MULTIPLIER`.
    ///
    /// # Errors
    /// [`PlanError::OutOfBounds`] (nothing changes then).
    pub fn apply(&mut self, change: CellChange) -> Result<bool, PlanError> {
        let (cell, value) = match change {
            CellChange::Block(c) => (c, BLOCKED),
            CellChange::Unblock(c) => (c, COST_ONE),
            CellChange::Cost(c, m) => (c, m.clamp(COST_ONE, MAX_COST_MULTIPLIER)),
        };
        self.check(cell)?;
        let i = self.index_unchecked(cell);
        let changed = self.multipliers[i] != value;
        self.multipliers[i] = value;
        Ok(changed)
    }

    /// Marks a cell blocked or free (unit cost).
    ///
    /// # Errors
    /// [`PlanError::OutOfBounds`].
    pub fn set_blocked(&mut self, cell: Cell, blocked: bool) -> Result<(), PlanError> {
        let change = if blocked {
            CellChange::Block(cell)
        } else {
            CellChange::Unblock(cell)
        };
        self.apply(change).map(|_| ())
    }

    /// World position of a cell's centre, m.
    #[must_use]
    pub fn cell_center_world(&self, cell: Cell) -> Vec2 {
        self.origin_world
            + self.cell_size_m * Vec2::new(f64::from(cell.x) + 0.5, f64::from(cell.y) + 0.5)
    }

    /// The cell containing a world point, `None` outside the grid or for a non-finite point.
    #[must_use]
    pub fn cell_at_world(&self, p_world: Vec2) -> Option<Cell> {
        let p_grid = (p_world - self.origin_world) / self.cell_size_m;
        if !p_grid.is_finite() || p_grid.x < 0.0 || p_grid.y < 0.0 {
            return None;
        }
        let (x, y) = (p_grid.x.floor(), p_grid.y.floor());
        if x >= f64::from(self.width) || y >= f64::from(self.height) {
            return None;
        }
        Some(Cell::new(x as u32, y as u32))
    }

    /// Cost of the single move from `a` to the adjacent cell `b`, `None` if not a legal move.
    #[must_use]
    pub fn edge_cost(&self, a: Cell, b: Cell) -> Option<Cost> {
        if !self.contains(a) || !self.contains(b) {
            return None;
        }
        let dx = i64::from(b.x) - i64::from(a.x);
        let dy = i64::from(b.y) - i64::from(a.y);
        let dir = DELTAS[..self.connectivity.directions()]
            .iter()
            .position(|&(ddx, ddy)| i64::from(ddx) == dx && i64::from(ddy) == dy)?;
        let c = self.step(self.index_unchecked(a), dir);
        (c != INF).then_some(c)
    }

    /// Cost of the robot's move out of its own cell `start` to the adjacent cell `b`, `None` if
    /// not a legal move.
    ///
    /// The robot's own cell is traversable to itself: a blocked `start` is left as if it were free
    /// at unit multiplier (a free start keeps its multiplier, so this equals [`Self::edge_cost`]
    /// then). `b` must be free and a diagonal still needs both orthogonal neighbours free. Moves
    /// *into* a blocked start stay illegal.
    #[must_use]
    pub fn departure_cost(&self, start: Cell, b: Cell) -> Option<Cost> {
        if !self.contains(start) || !self.contains(b) {
            return None;
        }
        let c = self.departure_step_idx(self.index_unchecked(start), self.index_unchecked(b));
        (c != INF).then_some(c)
    }

    /// The legal moves out of `cell` with their costs (none when `cell` is blocked).
    #[must_use]
    pub fn neighbours(&self, cell: Cell) -> Vec<(Cell, Cost)> {
        let mut out = Vec::with_capacity(8);
        if self.contains(cell) {
            let mut buf = [(0usize, 0); 8];
            let n = self.neighbours_into(self.index_unchecked(cell), &mut buf);
            out.extend(buf[..n].iter().map(|&(v, c)| (self.cell_of(v), c)));
        }
        out
    }

    /// The robot's legal moves out of its own cell `start` (see [`Self::departure_cost`]).
    #[must_use]
    pub fn departures(&self, start: Cell) -> Vec<(Cell, Cost)> {
        let mut out = Vec::with_capacity(8);
        if self.contains(start) {
            let mut buf = [(0usize, 0); 8];
            let n = self.departures_into(self.index_unchecked(start), &mut buf);
            out.extend(buf[..n].iter().map(|&(v, c)| (self.cell_of(v), c)));
        }
        out
    }

    /// Admissible, consistent heuristic between two cells for this grid's connectivity.
    #[inline(always)]
    #[must_use]
    pub fn heuristic(&self, a: Cell, b: Cell) -> Cost {
        let dx = a.x.abs_diff(b.x);
        let dy = a.y.abs_diff(b.y);
        match self.connectivity {
            Connectivity::Eight => crate::cost::octile(dx, dy),
            Connectivity::Four => crate::cost::manhattan(dx, dy),
        }
    }

    // ---- internal flat-index interface used by the planners ----

    /// Length of the padded array (valid node indices are below it).
    pub(crate) fn padded_len(&self) -> usize {
        self.multipliers.len()
    }

    /// Padded row stride.
    #[inline(always)]
    fn stride(&self) -> usize {
        self.width as usize + 2
    }

    /// Flat index of an in-grid cell.
    #[inline(always)]
    pub(crate) fn index_unchecked(&self, cell: Cell) -> usize {
        (cell.y as usize + 1) * self.stride() + cell.x as usize + 1
    }

    /// The cell of a flat index that belongs to the grid interior.
    #[inline(always)]
    pub(crate) fn cell_of(&self, i: usize) -> Cell {
        let s = self.stride();
        Cell::new((i % s - 1) as u32, (i / s - 1) as u32)
    }

    /// True when the flat index is an interior (real) cell.
    #[inline(always)]
    pub(crate) fn is_interior(&self, i: usize) -> bool {
        let s = self.stride();
        let (x, y) = (i % s, i / s);
        x >= 1 && x <= self.width as usize && y >= 1 && y <= self.height as usize
    }

    /// Padded (column, row) of a flat index.
    #[inline(always)]
    fn padded_xy(&self, i: usize) -> (u32, u32) {
        // Exact for every i < 2^32 (Granlund-Montgomery with a 64-bit shift); see `row_magic`.
        let y = ((i as u128 * u128::from(self.row_magic)) >> 64) as usize;
        ((i - y * self.stride()) as u32, y as u32)
    }

    /// Heuristic between flat indices.
    #[inline(always)]
    pub(crate) fn heuristic_idx(&self, a: usize, b: usize) -> Cost {
        let (ax, ay) = self.padded_xy(a);
        let (bx, by) = self.padded_xy(b);
        let dx = ax.abs_diff(bx);
        let dy = ay.abs_diff(by);
        match self.connectivity {
            Connectivity::Eight => crate::cost::octile(dx, dy),
            Connectivity::Four => crate::cost::manhattan(dx, dy),
        }
    }

    /// Flat-index offset of a direction.
    #[inline(always)]
    fn offset(&self, dir: usize) -> isize {
        let (dx, dy) = DELTAS[dir];
        dy as isize * self.stride() as isize + dx as isize
    }

    /// True when the flat index is blocked (an obstacle or the border).
    #[inline(always)]
    pub(crate) fn is_blocked_idx(&self, i: usize) -> bool {
        self.multipliers[i] == BLOCKED
    }

    /// The multiplier the robot leaves its own cell with: its own, or unit cost when blocked.
    #[inline(always)]
    fn departure_multiplier(&self, u: usize) -> u32 {
        match self.multipliers[u] {
            BLOCKED => COST_ONE,
            m => m,
        }
    }

    /// Cost of the robot's move from its own cell `start` to flat index `v`, [`INF`] if `v` is
    /// not adjacent or the move is illegal.
    #[inline(always)]
    pub(crate) fn departure_step_idx(&self, start: usize, v: usize) -> Cost {
        let Some(dir) = (0..self.connectivity.directions())
            .find(|&d| start.wrapping_add_signed(self.offset(d)) == v)
        else {
            return INF;
        };
        self.step_with(start, dir, self.departure_multiplier(start))
    }

    /// Cost of the move from flat index `u` in direction `dir`, [`INF`] if illegal.
    #[inline(always)]
    pub(crate) fn step(&self, u: usize, dir: usize) -> Cost {
        let mu = self.multipliers[u];
        self.step_with(u, dir, mu)
    }

    /// [`Self::step`] with `mu` standing in for the multiplier of `u`.
    #[inline(always)]
    fn step_with(&self, u: usize, dir: usize, mu: u32) -> Cost {
        let m = &self.multipliers;
        let v = u.wrapping_add_signed(self.offset(dir));
        let mv = m[v];
        if mu == BLOCKED || mv == BLOCKED {
            return INF;
        }
        if dir < 4 {
            return step_cost(STRAIGHT, mu, mv);
        }
        let (a, b) = DIAGONAL_SIDES[dir - 4];
        if m[u.wrapping_add_signed(self.offset(a))] == BLOCKED
            || m[u.wrapping_add_signed(self.offset(b))] == BLOCKED
        {
            return INF;
        }
        step_cost(DIAGONAL, mu, mv)
    }

    /// Writes the legal moves out of flat index `u` into `out`; returns how many.
    ///
    /// A plain loop over the result beats a callback here: in the unoptimised-incremental test
    /// profile closures are often not inlined.
    #[inline(always)]
    pub(crate) fn neighbours_into(&self, u: usize, out: &mut [(usize, Cost); 8]) -> usize {
        let mu = self.multipliers[u];
        if mu == BLOCKED {
            return 0;
        }
        self.neighbours_with(u, mu, out)
    }

    /// Writes the robot's legal moves out of its own cell `u` into `out` (see
    /// [`Self::departure_cost`]); returns how many.
    #[inline(always)]
    pub(crate) fn departures_into(&self, u: usize, out: &mut [(usize, Cost); 8]) -> usize {
        self.neighbours_with(u, self.departure_multiplier(u), out)
    }

    /// The moves out of `u` with `mu` (not [`BLOCKED`]) standing in for its multiplier.
    #[inline(always)]
    fn neighbours_with(&self, u: usize, mu: u32, out: &mut [(usize, Cost); 8]) -> usize {
        let m = &self.multipliers;
        let s = self.stride();
        // Orthogonal neighbours: E, N, W, S (same order as DELTAS).
        let orth = [u + 1, u + s, u - 1, u - s];
        let mut free = [false; 4];
        let mut n = 0;
        for k in 0..4 {
            let v = orth[k];
            let mv = m[v];
            if mv != BLOCKED {
                free[k] = true;
                out[n] = (v, step_cost(STRAIGHT, mu, mv));
                n += 1;
            }
        }
        if self.connectivity == Connectivity::Four {
            return n;
        }
        let diag = [u + s + 1, u + s - 1, u - s - 1, u - s + 1];
        for k in 0..4 {
            let (a, b) = DIAGONAL_SIDES[k];
            let v = diag[k];
            let mv = m[v];
            if free[a] && free[b] && mv != BLOCKED {
                out[n] = (v, step_cost(DIAGONAL, mu, mv));
                n += 1;
            }
        }
        n
    }

    /// Flat indices of the interior cells in the 3x3 block around an in-grid cell (itself included).
    pub(crate) fn block_3x3(&self, cell: Cell) -> impl Iterator<Item = usize> + '_ {
        let c = self.index_unchecked(cell);
        let s = self.stride();
        [
            c,
            c + 1,
            c - 1,
            c + s,
            c - s,
            c + s + 1,
            c + s - 1,
            c - s + 1,
            c - s - 1,
        ]
        .into_iter()
        .filter(move |&i| self.is_interior(i))
    }
}

/// ceil(2^64 / stride) for `stride >= 3` (a padded grid is at least 3 wide).
fn row_magic(stride: usize) -> u64 {
    let s = stride as u128;
    (1u128 << 64).div_ceil(s) as u64
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn magic_row_division_is_exact() {
        for stride in [3usize, 4, 5, 7, 51, 67, 258, 514, 1000, 4097, (1 << 24) + 2] {
            let g = OccupancyGrid {
                width: stride as u32 - 2,
                height: 1,
                cell_size_m: 1.0,
                origin_world: Vec2::ZERO,
                connectivity: Connectivity::Eight,
                multipliers: Vec::new(),
                row_magic: row_magic(stride),
            };
            let max = (1usize << 32) - 1;
            for i in (0..200_000)
                .chain(max - 200_000..=max)
                .chain((0..max).step_by(stride * 7919 + 1))
            {
                assert_eq!(
                    g.padded_xy(i),
                    ((i % stride) as u32, (i / stride) as u32),
                    "stride {stride} i {i}"
                );
            }
        }
    }

    fn grid(rows: &[&str], conn: Connectivity) -> OccupancyGrid {
        let h = rows.len() as u32;
        let w = rows[0].len() as u32;
        let passable: Vec<bool> = rows
            .iter()
            .flat_map(|r| r.chars().map(|c| c == '.'))
            .collect();
        OccupancyGrid::from_passable(w, h, &passable, conn).unwrap()
    }

    #[test]
    fn world_cell_round_trip() {
        let g = OccupancyGrid::new(10, 5, 0.25e-3, Vec2::new(-1e-3, 2e-3), Connectivity::Eight)
            .unwrap();
        for y in 0..5 {
            for x in 0..10 {
                let c = Cell::new(x, y);
                assert_eq!(g.cell_at_world(g.cell_center_world(c)), Some(c));
            }
        }
        assert_eq!(g.cell_at_world(Vec2::new(-1.1e-3, 2.1e-3)), None);
        assert_eq!(g.cell_at_world(Vec2::new(-1e-3 + 2.5e-3, 2e-3)), None);
        assert_eq!(g.cell_at_world(Vec2::new(f64::NAN, 0.0)), None);
        assert_eq!(
            g.cell_center_world(Cell::new(0, 0)),
            Vec2::new(-0.875e-3, 2.125e-3)
        );
    }

    #[test]
    fn diagonal_needs_both_orthogonal_neighbours() {
        // y grows downward in these literals (row 0 first).
        let g = grid(&["..", "#."], Connectivity::Eight);
        // (0,0) -> (1,1): orthogonals (1,0) free, (0,1) blocked.
        assert_eq!(g.edge_cost(Cell::new(0, 0), Cell::new(1, 1)), None);
        let g = grid(&["..", ".."], Connectivity::Eight);
        assert_eq!(
            g.edge_cost(Cell::new(0, 0), Cell::new(1, 1)),
            Some(DIAGONAL)
        );
        assert_eq!(
            g.edge_cost(Cell::new(1, 1), Cell::new(0, 0)),
            Some(DIAGONAL)
        );
        let g4 = grid(&["..", ".."], Connectivity::Four);
        assert_eq!(g4.edge_cost(Cell::new(0, 0), Cell::new(1, 1)), None);
        assert_eq!(
            g4.edge_cost(Cell::new(0, 0), Cell::new(1, 0)),
            Some(STRAIGHT)
        );
    }

    #[test]
    fn neighbours_agree_with_edge_cost() {
        let g = grid(&["..#.", ".#..", "....", "#..."], Connectivity::Eight);
        for y in 0..4 {
            for x in 0..4 {
                let a = Cell::new(x, y);
                let n = g.neighbours(a);
                for (b, c) in &n {
                    assert_eq!(g.edge_cost(a, *b), Some(*c));
                    assert_eq!(g.edge_cost(*b, a), Some(*c), "symmetric");
                }
                let mut count = 0;
                for by in 0..4 {
                    for bx in 0..4 {
                        if g.edge_cost(a, Cell::new(bx, by)).is_some() {
                            count += 1;
                        }
                    }
                }
                assert_eq!(count, n.len());
            }
        }
    }

    #[test]
    fn blocked_start_can_be_left_but_not_entered() {
        // (1,1) blocked; (1,0) blocked too, so diagonals from (1,1) through it are corner cuts.
        let mut g = grid(&[".#.", ".#.", "..."], Connectivity::Eight);
        let s = Cell::new(1, 1);
        assert!(g.neighbours(s).is_empty());
        let mut out: Vec<(Cell, Cost)> = g.departures(s);
        out.sort_by_key(|&(c, _)| (c.y, c.x));
        assert_eq!(
            out,
            vec![
                (Cell::new(0, 1), STRAIGHT),
                (Cell::new(2, 1), STRAIGHT),
                (Cell::new(0, 2), DIAGONAL),
                (Cell::new(1, 2), STRAIGHT),
                (Cell::new(2, 2), DIAGONAL),
            ]
        );
        for &(b, c) in &out {
            assert_eq!(g.departure_cost(s, b), Some(c));
            assert_eq!(g.edge_cost(b, s), None, "a blocked start is never entered");
        }
        assert_eq!(g.departure_cost(s, Cell::new(0, 0)), None, "corner cut");
        assert_eq!(
            g.departure_cost(s, Cell::new(1, 0)),
            None,
            "into a blocked cell"
        );
        assert_eq!(g.departure_cost(s, s), None, "no self loop");
        // The neighbour's multiplier still counts; a free start keeps its own.
        g.apply(CellChange::Cost(Cell::new(0, 1), 3 * COST_ONE))
            .unwrap();
        assert_eq!(g.departure_cost(s, Cell::new(0, 1)), Some(3 * STRAIGHT));
        g.apply(CellChange::Cost(s, 2 * COST_ONE)).unwrap();
        assert_eq!(g.departure_cost(s, Cell::new(2, 1)), Some(2 * STRAIGHT));
        for y in 0..3 {
            for x in 0..3 {
                let b = Cell::new(x, y);
                assert_eq!(
                    g.departure_cost(s, b),
                    g.edge_cost(s, b),
                    "free start: {b:?}"
                );
            }
        }
    }

    #[test]
    fn cost_change_scales_edges_and_out_of_bounds_is_rejected() {
        let mut g = grid(&["...", "...", "..."], Connectivity::Eight);
        assert!(
            g.apply(CellChange::Cost(Cell::new(1, 1), 2 * COST_ONE))
                .unwrap()
        );
        assert_eq!(
            g.edge_cost(Cell::new(0, 1), Cell::new(1, 1)),
            Some(2 * STRAIGHT)
        );
        assert_eq!(
            g.edge_cost(Cell::new(0, 0), Cell::new(1, 1)),
            Some(2 * DIAGONAL)
        );
        assert!(
            !g.apply(CellChange::Cost(Cell::new(1, 1), 2 * COST_ONE))
                .unwrap()
        );
        assert!(g.apply(CellChange::Block(Cell::new(3, 0))).is_err());
        assert_eq!(g.free_count(), 9);
        // Multipliers below 1.0 would break the heuristic: clamped.
        g.apply(CellChange::Cost(Cell::new(0, 0), 1)).unwrap();
        assert_eq!(g.multiplier(Cell::new(0, 0)), Some(COST_ONE));
    }

    #[test]
    fn bad_sizes_are_errors() {
        assert!(OccupancyGrid::new(0, 3, 1.0, Vec2::ZERO, Connectivity::Four).is_err());
        assert!(OccupancyGrid::new(3, 3, 0.0, Vec2::ZERO, Connectivity::Four).is_err());
        assert!(OccupancyGrid::new(3, 3, f64::NAN, Vec2::ZERO, Connectivity::Four).is_err());
        assert!(OccupancyGrid::new(1 << 13, 1 << 13, 1.0, Vec2::ZERO, Connectivity::Four).is_err());
        assert!(OccupancyGrid::from_passable(2, 2, &[true; 3], Connectivity::Four).is_err());
    }
}
