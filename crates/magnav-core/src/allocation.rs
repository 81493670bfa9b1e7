//! The allocation seam: from every robot's demand to one vector of coil currents.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::actuation::{Actuation, RowKind};
use crate::limits::CoilLimits;

/// One robot's part of an allocation: its actuation rows and the values wanted for some of them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotDemand {
    /// Per-ampere rows of this robot at its current pose (all robots share the coil columns).
    pub actuation: Actuation,
    /// The wanted value of each constrained row (N for force rows, T for field rows). Rows not
    /// listed are free. Known feed-forward terms (robot-robot forces) are already subtracted.
    pub targets: Vec<(RowKind, f64)>,
}

/// A full allocation problem for one control tick.
#[derive(Debug, Clone, Copy)]
pub struct AllocationRequest<'a> {
    /// Every robot's demand; all share the same coils.
    pub robots: &'a [RobotDemand],
    /// Limits of every coil, in the coil order of the actuation columns.
    pub limits: &'a [CoilLimits],
    /// The currents commanded at the previous tick, A (for slew bounds and smoothing).
    pub previous_a: &'a [f64],
    /// Length of the control tick, s (turns slew rates into per-tick bounds).
    pub dt_s: f64,
}

/// How well an allocation met its demand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum AllocationOutcome {
    /// Every target met exactly (to solver tolerance) within all bounds.
    Exact,
    /// Every target met after scaling all demands by `alpha` in [0, 1): direction kept.
    Scaled {
        /// The scale factor applied to the demands.
        alpha: f64,
    },
    /// Targets not met; the currents minimise the weighted residual within the bounds.
    LeastSquares {
        /// Norm of (achieved - wanted) over the constrained rows.
        residual: f64,
    },
    /// No admissible currents do what was asked; the currents returned are a safe fallback
    /// (the previous currents brought within bounds, never silent zeros).
    Infeasible,
}

/// The result of an allocation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Allocation {
    /// One current per coil, A, always within the request's bounds.
    pub currents_a: Vec<f64>,
    /// How well the demands were met.
    pub outcome: AllocationOutcome,
    /// Per robot, the achieved value of each targeted row, in the order of its `targets`.
    pub achieved: Vec<Vec<f64>>,
}

/// Why an allocation request was rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AllocError {
    /// A NaN or infinite entry in the request.
    #[error("non-finite input: {what}")]
    NonFinite {
        /// Where.
        what: String,
    },
    /// Shapes disagree (coil counts, limits, previous currents, a target row the actuation lacks).
    #[error("inconsistent request: {what}")]
    Shape {
        /// What disagrees.
        what: String,
    },
}

/// Turns demands into coil currents.
pub trait CurrentAllocator {
    /// Computes the currents for one tick.
    ///
    /// # Errors
    /// [`AllocError`] for malformed input only; an unreachable demand is an
    /// [`AllocationOutcome`], not an error.
    fn allocate(&mut self, request: &AllocationRequest<'_>) -> Result<Allocation, AllocError>;

    /// [`CurrentAllocator::allocate`] for a caller with its own answer to an unreachable
    /// demand: an allocator may return `None` there instead of computing a fallback (a
    /// least-squares solve can cost more than the exact attempt) that the caller would only
    /// replace. `Some` holds what `allocate` returns, whatever its outcome. The default is
    /// always `Some`.
    ///
    /// # Errors
    /// As [`CurrentAllocator::allocate`].
    fn allocate_without_fallback(
        &mut self,
        request: &AllocationRequest<'_>,
    ) -> Result<Option<Allocation>, AllocError> {
        self.allocate(request).map(Some)
    }
}
