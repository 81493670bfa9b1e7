//! Vectors, matrices and poses (glam's f64 types, the glam that parry2d-f64 uses).

use serde::{Deserialize, Serialize};

/// A 2-vector in metres (or N, m/s: the name says which).
pub type Vec2 = glam::DVec2;
/// A 3-vector.
pub type Vec3 = glam::DVec3;
/// A 3x3 matrix (column-major, as glam stores it).
pub type Mat3 = glam::DMat3;

/// A planar pose: position in the world frame (m) and heading (rad, counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    /// Position of the body's centroid in the world frame, m.
    pub p_world: Vec2,
    /// Heading of the body's +x axis, rad, counter-clockwise from the world +x axis.
    pub heading_rad: f64,
}

impl Pose2 {
    /// A pose from a position and a heading.
    #[must_use]
    pub fn new(p_world: Vec2, heading_rad: f64) -> Self {
        Self {
            p_world,
            heading_rad,
        }
    }

    /// The body +x axis in the world frame (unit vector).
    #[must_use]
    pub fn heading_dir(&self) -> Vec2 {
        Vec2::new(self.heading_rad.cos(), self.heading_rad.sin())
    }

    /// Maps a point from the body frame to the world frame.
    #[must_use]
    pub fn world_from_body(&self, p_body: Vec2) -> Vec2 {
        self.p_world + Vec2::from_angle(self.heading_rad).rotate(p_body)
    }

    /// True when both coordinates and the heading are finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.p_world.is_finite() && self.heading_rad.is_finite()
    }
}

/// The full planar state of one robot.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RobotState {
    /// Pose in the world frame.
    pub pose: Pose2,
    /// Velocity of the centroid in the world frame, m/s.
    pub v_world: Vec2,
    /// Angular velocity about +z, rad/s.
    pub omega_rad_s: f64,
}
