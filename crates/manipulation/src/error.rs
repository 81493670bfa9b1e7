//! The crate's error type.

use thiserror::Error;

/// Why a body, a world, a step or a formation plan was rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ManipulationError {
    /// A parameter outside its domain.
    #[error("{name} = {value} is invalid: {why}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// What the domain is.
        why: &'static str,
    },
    /// A shape with fewer than three non-collinear points, or a non-finite point.
    #[error("the points do not span a convex polygon of positive area")]
    DegenerateShape,
    /// A non-finite state or load.
    #[error("non-finite {what}")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
    },
    /// The robots do not fit side by side on the pushed face.
    #[error(
        "{robots} robots need {needed_m} m of face, the object offers {available_m} m across the push direction"
    )]
    FormationDoesNotFit {
        /// Robots requested.
        robots: usize,
        /// Face length they need, m.
        needed_m: f64,
        /// Face length available, m.
        available_m: f64,
    },
    /// A point (object start, goal, a robot) outside the planning grid.
    #[error("{what} at ({x}, {y}) m is outside the planning grid")]
    OutsideGrid {
        /// Which point.
        what: &'static str,
        /// x, m.
        x: f64,
        /// y, m.
        y: f64,
    },
    /// No route for the object on the grid inflated by the formation footprint.
    #[error("no route for the object from its start to the goal with the formation around it")]
    NoObjectRoute,
    /// No robot can reach its slot with the others held where they are.
    #[error("no robot can reach its slot (robots still to move: {remaining:?})")]
    NoRobotPath {
        /// Indices of the robots that still had to move.
        remaining: Vec<usize>,
    },
    /// The number of robot poses does not match the formation.
    #[error("expected {expected} robot poses, got {got}")]
    RobotCount {
        /// Robots in the formation.
        expected: usize,
        /// Poses supplied.
        got: usize,
    },
    /// Configuration-space inflation failed in the planner crate.
    #[error("inflation failed: {0}")]
    Inflation(String),
}

/// `Ok` for a finite value > 0.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<(), ManipulationError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ManipulationError::InvalidParameter {
            name,
            value,
            why: "must be finite and > 0",
        })
    }
}

/// `Ok` for a finite value >= 0.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<(), ManipulationError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ManipulationError::InvalidParameter {
            name,
            value,
            why: "must be finite and >= 0",
        })
    }
}
