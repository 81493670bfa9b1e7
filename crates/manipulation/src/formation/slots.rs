//! Where the robots sit around the object for a push direction.

use magnav_core::{Pose2, Vec2};
use serde::{Deserialize, Serialize};

use crate::error::ManipulationError;
use crate::formation::FormationConfig;
use crate::shape::ConvexShape;

/// One robot's place for a push: on the object's back side at a lateral offset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Slot {
    /// Offset across the push direction from the object's centroid, m (along d rotated +90 deg).
    pub lateral_m: f64,
    /// Where the line of push at that offset enters the object, world, m.
    pub contact_world: Vec2,
    /// Robot centre touching the object there, world, m.
    pub touching_world: Vec2,
    /// Robot centre at the standoff behind it, world, m.
    pub pre_contact_world: Vec2,
}

/// The slots for pushing the object at `object_pose` along the unit world direction `push_dir`:
/// `config.robots` robots spread evenly across the back, the outer ones flush with the
/// object's extent (two contacts far apart hold the heading best), each at the first boundary
/// point met along the push line.
///
/// # Errors
/// [`ManipulationError::FormationDoesNotFit`] when adjacent robots would be closer than
/// `min_spacing_m` centre to centre.
pub fn formation_slots(
    shape: &ConvexShape,
    object_pose: &Pose2,
    push_dir: Vec2,
    config: &FormationConfig,
    standoff_m: f64,
    min_spacing_m: f64,
) -> Result<Vec<Slot>, ManipulationError> {
    let d = push_dir.normalize_or(Vec2::X);
    let across = d.perp();
    let to_body = Vec2::from_angle(-object_pose.heading_rad);
    let (d_b, across_b) = (to_body.rotate(d), to_body.rotate(across));
    let (lo, hi) = shape.extent_along(across_b);
    let half = config.robot_half_extent_m;
    let n = config.robots;
    let usable = hi - lo - 2.0 * half;
    let spacing = if n > 1 {
        usable / (n - 1) as f64
    } else {
        f64::INFINITY
    };
    if usable < 0.0 || spacing < min_spacing_m {
        return Err(ManipulationError::FormationDoesNotFit {
            robots: n,
            needed_m: (n.saturating_sub(1)) as f64 * min_spacing_m + 2.0 * half,
            available_m: hi - lo,
        });
    }
    let back = 2.0 * shape.bounding_radius_m() + 1.0;
    (0..n)
        .map(|k| {
            let lateral = if n == 1 {
                0.5 * (lo + hi)
            } else {
                lo + half + k as f64 * spacing
            };
            let origin = across_b * lateral - d_b * back;
            // The outermost lines are half a robot inside the extent, so they always hit.
            let t = shape.entry_parameter(origin, d_b).unwrap_or(back);
            let contact_world = object_pose.world_from_body(origin + d_b * t);
            Ok(Slot {
                lateral_m: lateral,
                contact_world,
                touching_world: contact_world - d * half,
                pre_contact_world: contact_world - d * (half + standoff_m),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn three_slots_spread_across_the_back_face() {
        let shape = ConvexShape::rectangle(1e-3, 0.9e-3).unwrap();
        let cfg = FormationConfig {
            robot_half_extent_m: 80e-6,
            ..FormationConfig::default()
        };
        let pose = Pose2::new(Vec2::new(2e-3, 1e-3), 0.0);
        let slots = formation_slots(&shape, &pose, Vec2::Y, &cfg, 80e-6, 300e-6).unwrap();
        // Pushing +y: the back face is y = 1e-3 - 0.45e-3; across is -x.
        for s in &slots {
            assert!((s.contact_world.y - 0.55e-3).abs() < 1e-12);
            assert!((s.touching_world.y - (0.55e-3 - 80e-6)).abs() < 1e-12);
            assert!((s.pre_contact_world.y - (0.55e-3 - 160e-6)).abs() < 1e-12);
        }
        let xs: Vec<f64> = slots.iter().map(|s| s.contact_world.x).collect();
        assert!((xs[0] - (2e-3 + 0.5e-3 - 80e-6)).abs() < 1e-12, "{xs:?}");
        assert!((xs[1] - 2e-3).abs() < 1e-12);
        assert!((xs[2] - (2e-3 - 0.5e-3 + 80e-6)).abs() < 1e-12);
        assert!(matches!(
            formation_slots(&shape, &pose, Vec2::Y, &cfg, 80e-6, 500e-6),
            Err(ManipulationError::FormationDoesNotFit { .. })
        ));
    }
}
