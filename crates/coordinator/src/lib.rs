//! Multi-robot coordination for magnav: many microrobots on one coil lattice, each going to its
//! own cell, without two ever meeting.
//!
//! The model is classic multi-agent path finding (MAPF) on the free lattice cells: unit-time
//! 4-neighbour moves or waits; vertex and swap conflicts are forbidden, and a [`ConflictRule`]
//! can add a minimum Chebyshev separation (one microcoil's field acts on every robot near it, and
//! robot-robot magnetic forces are large) and a ban on rotations (needed for delay-tolerant
//! execution). One rule serves the solvers, the independent [`validate`] and the executor.
//!
//! Solvers ([`Solver`]): [`lacam`] (complete; PIBT as its successor generator), LaCAM* (anytime
//! improvement), [`pibt`] alone, and [`prioritized`] planning as a baseline. [`adg`] executes a
//! plan on robots that run late or early; [`bench`](mod@bench) runs MovingAI benchmark files. The per-goal
//! distance fields ([`DistanceTable`]) are kept exact incrementally when static obstacles
//! appear or disappear ([`DistanceTable::apply`], a goal-rooted LPA*), for [`adg::repair_with`].
//!
//! ```
//! use coordinator::{ConflictRule, Grid, Instance, Outcome, SolveConfig, Solver, solve, validate};
//! use magnav_core::Cell;
//!
//! // Two robots must pass each other in a corridor with one side pocket.
//! let grid = Grid::from_rows(&["....", "@.@@"])?;
//! let instance = Instance::new(grid, &[Cell::new(0, 0), Cell::new(3, 0)], &[Cell::new(3, 0), Cell::new(0, 0)])?;
//! let report = solve(&instance, Solver::Lacam, &SolveConfig::default());
//! let Outcome::Solved(plan) = report.outcome else { panic!("solvable") };
//! validate(&instance, &plan, &ConflictRule::STANDARD)?;
//! assert!(plan.makespan() >= 5);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod adg;
pub mod bench;
mod distance;
mod error;
mod grid;
mod incremental;
mod instance;
pub mod lacam;
pub mod pibt;
mod plan;
pub mod prioritized;
mod rule;
mod solver;
mod validate;

pub use distance::{DistanceField, DistanceTable, UNREACHABLE, UpdateStats};
pub use error::CoordError;
pub use grid::{CellChange, Grid, Vertex};
pub use instance::Instance;
pub use lacam::{LacamConfig, Outcome, SearchReport};
pub use plan::Plan;
pub use rule::{Conflict, ConflictRule};
pub use solver::{SolveConfig, Solver, solve};
pub use validate::{Violation, validate};
