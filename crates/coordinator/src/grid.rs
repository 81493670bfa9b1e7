//! The MAPF graph: free lattice cells and their 4-neighbours.

use magnav_core::Cell;
use serde::{Deserialize, Serialize};

use crate::error::CoordError;

/// A vertex of the MAPF graph: the row-major index `y * width + x` of a cell.
pub type Vertex = u32;

/// A 4-connected grid of free and blocked cells (MovingAI coordinates: x = column, y = row).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Grid {
    width: u32,
    height: u32,
    passable: Vec<bool>,
    /// Free 4-neighbours of every vertex (empty for blocked cells), in E, W, S, N order.
    neighbours: Vec<Vec<Vertex>>,
}

impl Grid {
    /// A grid from row-major passability, `passable[y * width + x]`.
    ///
    /// # Errors
    /// [`CoordError::InvalidInstance`] when the data length is not `width * height` or the grid is
    /// empty or too large for `u32` vertex ids.
    pub fn from_passable(width: u32, height: u32, passable: Vec<bool>) -> Result<Self, CoordError> {
        let n = u64::from(width) * u64::from(height);
        if n == 0 || n >= u64::from(u32::MAX) || passable.len() as u64 != n {
            return Err(CoordError::InvalidInstance {
                what: format!(
                    "grid {width}x{height} with {} passability entries",
                    passable.len()
                ),
            });
        }
        let mut grid = Self {
            width,
            height,
            passable,
            neighbours: Vec::new(),
        };
        grid.rebuild_neighbours();
        Ok(grid)
    }

    /// A grid from rows of text, `.` free and anything else blocked (first row is y = 0).
    ///
    /// # Errors
    /// [`CoordError::InvalidInstance`] for ragged or empty rows.
    pub fn from_rows(rows: &[&str]) -> Result<Self, CoordError> {
        let width = rows.first().map_or(0, |r| r.len());
        if rows.iter().any(|r| r.len() != width) {
            return Err(CoordError::InvalidInstance {
                what: "ragged grid rows".into(),
            });
        }
        let passable = rows
            .iter()
            .flat_map(|r| r.bytes().map(|b| b == b'.'))
            .collect();
        Self::from_passable(width as u32, rows.len() as u32, passable)
    }

    /// The grid of a parsed MovingAI map.
    ///
    /// # Errors
    /// As [`Grid::from_passable`].
    pub fn from_movingai(map: &planner_dstar::movingai::MovingAiMap) -> Result<Self, CoordError> {
        Self::from_passable(map.width, map.height, map.passable.clone())
    }

    fn rebuild_neighbours(&mut self) {
        self.neighbours = (0..self.width * self.height)
            .map(|v| self.free_neighbours_of(v))
            .collect();
    }

    /// The lattice 4-neighbours of `v` inside the grid, free or not, in E, W, S, N order.
    pub(crate) fn lattice_neighbours(&self, v: Vertex) -> impl Iterator<Item = Vertex> + use<> {
        let (w, h) = (self.width, self.height);
        let (x, y) = (v % w, v / w);
        [
            (x + 1 < w).then(|| v + 1),
            (x > 0).then(|| v - 1),
            (y + 1 < h).then(|| v + w),
            (y > 0).then(|| v - w),
        ]
        .into_iter()
        .flatten()
    }

    fn free_neighbours_of(&self, v: Vertex) -> Vec<Vertex> {
        if !self.passable[v as usize] {
            return Vec::new();
        }
        self.lattice_neighbours(v)
            .filter(|&u| self.passable[u as usize])
            .collect()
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

    /// Number of cells (free or not), the size of per-vertex arrays.
    #[must_use]
    pub fn len(&self) -> usize {
        self.passable.len()
    }

    /// Never true: a grid has at least one cell.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.passable.is_empty()
    }

    /// Number of free cells.
    #[must_use]
    pub fn free_count(&self) -> usize {
        self.passable.iter().filter(|p| **p).count()
    }

    /// True when `v` is a free cell of this grid.
    #[must_use]
    pub fn is_free(&self, v: Vertex) -> bool {
        self.passable.get(v as usize).copied().unwrap_or(false)
    }

    /// The free 4-neighbours of `v` (none for a blocked or outside vertex).
    #[must_use]
    pub fn neighbours(&self, v: Vertex) -> &[Vertex] {
        self.neighbours.get(v as usize).map_or(&[], Vec::as_slice)
    }

    /// The vertex of a cell, if the cell lies inside the grid.
    #[must_use]
    pub fn vertex(&self, cell: Cell) -> Option<Vertex> {
        (cell.x < self.width && cell.y < self.height).then(|| cell.y * self.width + cell.x)
    }

    /// The cell of a vertex.
    #[must_use]
    pub fn cell(&self, v: Vertex) -> Cell {
        Cell::new(v % self.width, v / self.width)
    }

    /// Chebyshev (king-move) distance between two vertices.
    #[must_use]
    pub fn chebyshev(&self, a: Vertex, b: Vertex) -> u32 {
        let (ca, cb) = (self.cell(a), self.cell(b));
        ca.x.abs_diff(cb.x).max(ca.y.abs_diff(cb.y))
    }

    /// True when `a` and `b` are equal or 4-adjacent free cells (a legal wait or move).
    #[must_use]
    pub fn is_step(&self, a: Vertex, b: Vertex) -> bool {
        self.is_free(a) && (a == b || self.neighbours(a).contains(&b))
    }

    /// Marks a cell blocked or free; returns whether it changed. Only the neighbour lists of
    /// the cell and its 4-neighbours are rebuilt, so a change costs O(1), not O(cells): the
    /// incremental distance oracle relies on it.
    pub fn set_free(&mut self, v: Vertex, free: bool) -> bool {
        match self.passable.get_mut(v as usize) {
            Some(p) if *p != free => {
                *p = free;
                for u in std::iter::once(v).chain(self.lattice_neighbours(v)) {
                    self.neighbours[u as usize] = self.free_neighbours_of(u);
                }
                true
            }
            _ => false,
        }
    }

    /// Applies a batch of changes in order (a later change of the same cell wins) and returns
    /// how many of them changed a cell. Changes of cells outside the grid are ignored; see
    /// [`crate::DistanceTable::apply`] to keep distance fields up to date at the same time.
    pub fn apply(&mut self, changes: &[CellChange]) -> usize {
        changes
            .iter()
            .filter(|c| self.set_free(c.vertex, c.free))
            .count()
    }
}

/// A static obstacle appearing or disappearing: cell `vertex` becomes free or blocked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct CellChange {
    /// The cell.
    pub vertex: Vertex,
    /// Its new state: true for free, false for blocked.
    pub free: bool,
}

impl CellChange {
    /// Cell `vertex` becomes blocked.
    #[must_use]
    pub fn block(vertex: Vertex) -> Self {
        Self {
            vertex,
            free: false,
        }
    }

    /// Cell `vertex` becomes free.
    #[must_use]
    pub fn unblock(vertex: Vertex) -> Self {
        Self { vertex, free: true }
    }
}
