//! Known robot-robot magnetic forces fed forward into the demands of a joint allocation.

use magnav_core::{RobotDemand, RowKind, Vec3};

/// Subtracts a known external force (e.g. the magnetic pull of the other robots, N, world frame)
/// from a robot's force targets, so that coils supply only the rest: `d_k <- d_k - F_known`.
///
/// Components whose row is not targeted are left alone (they are free rows).
pub fn subtract_feed_forward(demand: &mut RobotDemand, known_force_n: Vec3) {
    for (kind, value) in &mut demand.targets {
        match kind {
            RowKind::ForceX => *value -= known_force_n.x,
            RowKind::ForceY => *value -= known_force_n.y,
            RowKind::ForceZ => *value -= known_force_n.z,
            _ => {}
        }
    }
}
