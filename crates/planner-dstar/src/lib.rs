//! Exact grid path planning for magnav: incremental D* Lite and from-scratch A* on an
//! [`OccupancyGrid`], configuration space from parry2d shapes, waypoints for the controller, and
//! MovingAI benchmark I/O.
//!
//! Costs are fixed point ([`cost`]): a straight step is [`cost::STRAIGHT`], a diagonal
//! [`cost::DIAGONAL`] = round(sqrt2 * STRAIGHT), so both planners compare costs exactly and agree
//! to the last unit with a from-scratch Dijkstra.
//!
//! ```
//! use magnav_core::{Cell, CellChange, Planner};
//! use planner_dstar::{Connectivity, DStarLite, OccupancyGrid, cost};
//!
//! let grid = OccupancyGrid::from_passable(5, 1, &[true; 5], Connectivity::Eight)?;
//! let mut planner = DStarLite::new(grid, Cell::new(0, 0), Cell::new(4, 0))?;
//! planner.plan()?;
//! assert_eq!(planner.path_cost(), Some(4 * cost::STRAIGHT));
//! assert_eq!(planner.next_step(), Some(Cell::new(1, 0)));
//!
//! // A wall appears in the only corridor: proved unreachable, not guessed.
//! planner.update_cells(&[CellChange::Block(Cell::new(2, 0))])?;
//! assert!(planner.plan().is_err());
//! planner.update_cells(&[CellChange::Unblock(Cell::new(2, 0))])?;
//! planner.plan()?;
//! assert_eq!(planner.path().map(|p| p.len()), Some(5));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod astar;
pub mod bench;
pub mod cost;
mod cspace;
pub mod dijkstra;
mod dstar_lite;
mod grid;
pub mod movingai;
mod queue;
mod waypoints;

pub use astar::AStar;
pub use cspace::{CSpaceError, Footprint, Obstacle, inflate};
pub use dstar_lite::DStarLite;
pub use grid::{Connectivity, GridError, MAX_CELLS, OccupancyGrid};
pub use waypoints::{PathViolation, path_cost, validate_path, waypoints};
