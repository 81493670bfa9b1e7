//! The controller seam: from a measured position and a reference to a force demand.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::Vec2;

/// What a controller sees at one control tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControlInput {
    /// Time of this tick, s.
    pub t_s: f64,
    /// Measured (noisy, possibly delayed) position, world frame, m.
    pub measured_p_world: Vec2,
    /// Reference position (the waypoint being tracked), world frame, m.
    pub reference_p_world: Vec2,
    /// Reference velocity for feed-forward, world frame, m/s (zero when tracking a fixed point).
    pub reference_v_world: Vec2,
    /// The in-plane force the allocator actually achieved at the previous tick, N, when known:
    /// lets the controller stop integrating while the coils saturate (anti-windup).
    pub achieved_force_world: Option<Vec2>,
}

/// What a controller asks for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControlOutput {
    /// Demanded in-plane magnetic force, world frame, N.
    pub force_world: Vec2,
}

/// Why a controller could not be built or stepped.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ControlError {
    /// A parameter is out of its domain (negative mass, NaN gain, zero period).
    #[error("invalid parameter {name} = {value}: {why}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// What the valid range is.
        why: &'static str,
    },
    /// A non-finite input at run time.
    #[error("non-finite input: {what}")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
}

/// A feedback controller for one robot.
pub trait Controller {
    /// Computes the force demand for this tick.
    ///
    /// # Errors
    /// [`ControlError::NonFinite`] for a NaN or infinite input; the controller state is unchanged.
    fn command(&mut self, input: &ControlInput) -> Result<ControlOutput, ControlError>;

    /// Forgets the integral and filter state (a new segment, a re-plan that jumps).
    fn reset(&mut self);
}
