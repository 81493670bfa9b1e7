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
        let (w, h) = (self.width, self.height);
        self.neighbours = (0..w * h)
            .map(|v| {
                if !self.passable[v as usize] {
                    return Vec::new();
                }
                let (x, y) = (v % w, v / w);
                let mut out = Vec::with_capacity(4);
                let candidates = [
                    (x + 1 < w).then(|| v + 1),
                    (x > 0).then(|| v - 1),
                    (y + 1 < h).then(|| v + w),
                    (y > 0).then(|| v - w),
                ];
                for u in candidates.into_iter().flatten() {
                    if self.passable[u as usize] {
                        out.push(u);
                    }
                }
                out
            })
            .collect();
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

    /// Marks a cell blocked or free; returns whether it changed.
    pub fn set_free(&mut self, v: Vertex, free: bool) -> bool {
        match self.passable.get_mut(v as usize) {
            Some(p) if *p != free => {
                *p = free;
                self.rebuild_neighbours();
                true
            }
            _ => false,
        }
    }
}
