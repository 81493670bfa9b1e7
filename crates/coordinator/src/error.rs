//! Why coordination failed.

use thiserror::Error;

/// An error of the coordinator: malformed input, an unsolvable instance, a plan that breaks the rules.
#[derive(Debug, Error)]
pub enum CoordError {
    /// A MovingAI file could not be read or parsed.
    #[error(transparent)]
    MovingAi(#[from] planner_dstar::movingai::MovingAiError),
    /// The instance is malformed (a start on an obstacle, a cell outside the grid, too few agents).
    #[error("invalid instance: {what}")]
    InvalidInstance {
        /// What is wrong.
        what: String,
    },
    /// The plan breaks the model (see [`crate::Violation`]).
    #[error("invalid plan: {0}")]
    InvalidPlan(#[from] crate::validate::Violation),
    /// The action dependency graph of a plan has a cycle, so executing it could deadlock.
    #[error("the plan's action dependency graph has a cycle through agent {agent}")]
    DependencyCycle {
        /// One agent on the cycle.
        agent: usize,
    },
    /// Writing the summary or the plan failed.
    #[error("write failed: {0}")]
    Io(#[from] std::io::Error),
}
