//! What the world applies to a robot over one step.

use magnav_core::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// Loads held constant over one call of [`crate::RobotDynamics::step`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AppliedLoads {
    /// Total applied force (magnetic and any other), world frame, N. The z component
    /// (positive up) lightens the normal load; the in-plane part drives the robot.
    pub force_world: Vec3,
    /// Applied torque about world +z, N m.
    pub torque_z: f64,
}

impl AppliedLoads {
    /// True when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.force_world.is_finite() && self.torque_z.is_finite()
    }

    /// The in-plane part of the force, N.
    #[must_use]
    pub fn force_xy(&self) -> Vec2 {
        self.force_world.truncate()
    }
}

/// The z torque of `m x B` on a magnet whose moment (`moment_a_m2`, A m^2) lies along the body
/// +x axis at heading `heading_rad`, in the field `b_world` (T): m (cos t B_y - sin t B_x).
///
/// Positive when B lies counter-clockwise of the heading, so it turns the heading towards B.
#[must_use]
pub fn magnetic_torque_z(moment_a_m2: f64, heading_rad: f64, b_world: Vec3) -> f64 {
    let (s, c) = heading_rad.sin_cos();
    moment_a_m2 * (c * b_world.y - s * b_world.x)
}
