//! Contact points between bodies and obstacles from parry2d-f64's polygon manifolds.

use magnav_core::{Pose2, Vec2};
use parry2d_f64::math::Pose;
use parry2d_f64::query::ContactManifold;
use parry2d_f64::query::details::contact_manifold_pfm_pfm_shapes;
use serde::{Deserialize, Serialize};

use crate::shape::ConvexShape;

/// What the second side of a contact is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Other {
    /// Another movable body (index into the world's bodies).
    Body(usize),
    /// A static obstacle (index into the world's obstacles).
    Obstacle(usize),
}

/// One contact point between body `body` (side a) and `other` (side b).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactPoint {
    /// Index of the movable body on side a.
    pub body: usize,
    /// Side b.
    pub other: Other,
    /// Point on side a's boundary, world, m.
    pub point_a_world: Vec2,
    /// Point on side b's boundary, world, m.
    pub point_b_world: Vec2,
    /// Unit normal from a to b, world.
    pub normal_world: Vec2,
    /// Signed distance along the normal, m (negative: penetration).
    pub distance_m: f64,
}

/// parry's pose of a planar pose.
pub(crate) fn parry_pose(p: &Pose2) -> Pose {
    Pose::new(p.p_world, p.heading_rad)
}

/// The manifold points (at most two) of two convex shapes closer than `margin_m`, appended to
/// `out` with the given sides.
pub(crate) fn pair_contacts(
    shape_a: &ConvexShape,
    pose_a: &Pose2,
    shape_b: &ConvexShape,
    pose_b: &Pose2,
    sides: (usize, Other),
    margin_m: f64,
    out: &mut Vec<ContactPoint>,
) {
    // Broad phase: world boxes grown by the margin (walls are long, so circles would not cull).
    let (lo_a, hi_a) = world_box(shape_a, pose_a);
    let (lo_b, hi_b) = world_box(shape_b, pose_b);
    let gap = (lo_b - hi_a).max(lo_a - hi_b);
    if gap.x > margin_m || gap.y > margin_m {
        return;
    }
    let (pa, pb) = (parry_pose(pose_a), parry_pose(pose_b));
    if manifold_points(shape_a, &pa, shape_b, &pb, Vec2::ZERO, sides, margin_m, out) {
        return;
    }
    // parry's GJK/EPA can return no manifold for shapes that touch to within rounding (the
    // simplex degenerates at zero distance). Retrying with b moved apart by a few nanometres
    // along the centre line and undoing the shift is exact for the translation.
    let u = (pose_b.p_world - pose_a.p_world).normalize_or(Vec2::X);
    let shift = u * 1e-3 * margin_m.max(1e-9);
    manifold_points(shape_a, &pa, shape_b, &pb, shift, sides, margin_m, out);
}

/// A shape's vertices in the world at parry's pose `pose`, m.
fn world_vertices(shape: &ConvexShape, pose: &Pose) -> Vec<Vec2> {
    shape
        .vertices_m()
        .iter()
        .map(|&v| pose.transform_point(v))
        .collect()
}

/// Largest separation of two convex polygons (world vertices `va`, `vb`) along any edge normal
/// of either, m (negative when they overlap: then minus the penetration depth).
fn sat_separation(va: &[Vec2], vb: &[Vec2]) -> f64 {
    let one_way = |from: &[Vec2], to: &[Vec2]| {
        let n = from.len();
        (0..n)
            .map(|i| {
                let e = from[(i + 1) % n] - from[i];
                let normal = Vec2::new(e.y, -e.x).normalize_or_zero();
                to.iter()
                    .map(|&p| normal.dot(p - from[i]))
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(f64::NEG_INFINITY, f64::max)
    };
    one_way(va, vb).max(one_way(vb, va))
}

/// How far apart the projections of two convex polygons (world vertices `va`, `vb`) onto the
/// unit direction `n` (from a to b) are, m (negative when they overlap). No larger than the
/// signed distance, and equal to it along the contact normal.
fn gap_along(va: &[Vec2], vb: &[Vec2], n: Vec2) -> f64 {
    let a_far = va
        .iter()
        .map(|&p| n.dot(p))
        .fold(f64::NEG_INFINITY, f64::max);
    let b_near = vb.iter().map(|&p| n.dot(p)).fold(f64::INFINITY, f64::min);
    b_near - a_far
}

/// Axis-aligned bounds of a shape at a pose, m.
fn world_box(shape: &ConvexShape, pose: &Pose2) -> (Vec2, Vec2) {
    shape
        .vertices_m()
        .iter()
        .map(|&v| pose.world_from_body(v))
        .fold(
            (Vec2::splat(f64::INFINITY), Vec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(p), hi.max(p)),
        )
}

/// Appends the manifold points of a and b (b's pose translated by `shift`, undone in the
/// result); false when parry found no manifold.
#[allow(clippy::too_many_arguments)]
fn manifold_points(
    shape_a: &ConvexShape,
    pa: &Pose,
    shape_b: &ConvexShape,
    pb: &Pose,
    shift: Vec2,
    sides: (usize, Other),
    margin_m: f64,
    out: &mut Vec<ContactPoint>,
) -> bool {
    let pb_shifted = Pose::from_parts(pb.translation + shift, pb.rotation);
    let pos12 = pa.inv_mul(&pb_shifted);
    let mut manifold: ContactManifold<(), ()> = ContactManifold::new();
    contact_manifold_pfm_pfm_shapes(
        &pos12,
        shape_a.polygon(),
        shape_b.polygon(),
        None,
        None,
        margin_m + shift.length(),
        &mut manifold,
    );
    let normal_world = pa.transform_vector(manifold.local_n1);
    if manifold.points.is_empty()
        || !(normal_world.is_finite() && (normal_world.length() - 1.0).abs() < 1e-6)
    {
        return false;
    }
    // Exactly coincident edges can make GJK report an overlap and EPA a depth across the whole
    // shape. The separating-axis bound catches it: for convex polygons the signed distance is
    // never below the largest separation along an edge normal (equal to it when overlapping).
    let closest = manifold
        .points
        .iter()
        .map(|c| c.dist)
        .fold(f64::INFINITY, f64::min);
    let scale = shape_a.bounding_radius_m() + shape_b.bounding_radius_m();
    let (va, vb) = (
        world_vertices(shape_a, pa),
        world_vertices(shape_b, &pb_shifted),
    );
    if closest < sat_separation(&va, &vb) - 1e-9 * scale {
        return false;
    }
    // Nearly coincident edges can also give the right distance along the wrong normal (two
    // squares side by side, their top edges a few femtometres apart: normal along y at zero
    // distance), which holds nothing against the true approach. Along a true contact normal
    // the shapes' projections are as far apart as the distance; along any other they overlap
    // more. (A normal a few nanoradians off, as parry's are after a shift, misses by
    // picometres; the sideways one by the whole shape.)
    if gap_along(&va, &vb, normal_world) < closest - 1e-6 * scale {
        return false;
    }
    for c in &manifold.points {
        let distance_m = c.dist - normal_world.dot(shift);
        if distance_m > margin_m {
            continue;
        }
        out.push(ContactPoint {
            body: sides.0,
            other: sides.1,
            point_a_world: pa.transform_point(c.local_p1),
            point_b_world: pb_shifted.transform_point(c.local_p2) - shift,
            normal_world,
            distance_m,
        });
    }
    true
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn face_to_face_gives_two_points_with_the_gap_and_the_outward_normal() {
        let a = ConvexShape::rectangle(2.0, 1.0).unwrap();
        let b = ConvexShape::rectangle(1.0, 1.0).unwrap();
        let pa = Pose2::new(Vec2::ZERO, 0.0);
        let pb = Pose2::new(Vec2::new(1.5 + 0.1, 0.2), 0.0);
        let mut out = Vec::new();
        pair_contacts(&a, &pa, &b, &pb, (0, Other::Body(1)), 0.5, &mut out);
        assert_eq!(out.len(), 2, "{out:?}");
        for c in &out {
            assert!((c.normal_world - Vec2::X).length() < 1e-12);
            assert!((c.distance_m - 0.1).abs() < 1e-12);
            assert!((c.point_a_world.x - 1.0).abs() < 1e-12);
        }
        // Penetrating by 0.05: negative distance.
        out.clear();
        let pb = Pose2::new(Vec2::new(1.45, 0.0), 0.0);
        pair_contacts(&a, &pa, &b, &pb, (0, Other::Body(1)), 0.5, &mut out);
        assert!(!out.is_empty());
        for c in &out {
            assert!((c.distance_m + 0.05).abs() < 1e-12, "{c:?}");
        }
        // Beyond the margin: nothing.
        out.clear();
        let pb = Pose2::new(Vec2::new(3.0, 0.0), 0.0);
        pair_contacts(&a, &pa, &b, &pb, (0, Other::Body(1)), 0.5, &mut out);
        assert!(out.is_empty());
    }

    /// Two equal squares side by side with coincident top and bottom edges: parry's EPA reported
    /// a 300 um overlap along y (the whole square) and the solver shoved the robot sideways.
    #[test]
    fn regression_coincident_edges_get_the_true_normal() {
        let sq = ConvexShape::rectangle(300e-6, 300e-6).unwrap();
        let pa = Pose2::new(Vec2::ZERO, 0.0);
        let pb = Pose2::new(Vec2::new(300e-6, 0.0), 0.0);
        let mut out = Vec::new();
        pair_contacts(&sq, &pa, &sq, &pb, (0, Other::Body(1)), 4.5e-6, &mut out);
        assert_eq!(out.len(), 2, "{out:?}");
        for c in &out {
            assert!((c.normal_world - Vec2::X).length() < 1e-9, "{c:?}");
            assert!(c.distance_m.abs() < 1e-15, "{c:?}");
        }
    }

    /// Two robots side by side on a wall, their bottom edges 12 fm apart in y (from a
    /// property test's push, after 0.02 s): parry's manifold had the right (zero) distance along
    /// y, and nothing held the robots apart in x; they overlapped by 3 um a step later.
    #[test]
    fn regression_nearly_coincident_edges_do_not_give_a_sideways_normal() {
        let sq = ConvexShape::rectangle(300e-6, 300e-6).unwrap();
        let pa = Pose2::new(
            Vec2::new(-549.899006751643e-6, -1350.0000000451332e-6),
            4.0455959770494735e-11,
        );
        let pb = Pose2::new(
            Vec2::new(-249.89900675175045e-6, -1350.0000000335297e-6),
            3.720720810960143e-11,
        );
        let mut out = Vec::new();
        pair_contacts(&sq, &pa, &sq, &pb, (0, Other::Body(1)), 4.5e-6, &mut out);
        assert!(!out.is_empty());
        for c in &out {
            // Along x to parry's few nanoradians (the sideways normal was off by 90 degrees).
            assert!((c.normal_world - Vec2::X).length() < 1e-6, "{c:?}");
            assert!(c.distance_m.abs() < 1e-12, "{c:?}");
        }
    }
}
