//! Convex polygons in a body frame whose origin is the centroid.

use magnav_core::Vec2;
use parry2d_f64::shape::ConvexPolygon;
use serde::{Deserialize, Serialize};

use crate::error::ManipulationError;

/// A convex polygon in its body frame, m, counter-clockwise, with the origin at its area centroid.
/// Serialised as its vertex list; deserialisation validates and re-centres it.
///
/// The centroid is the origin because the overdamped model rotates a body about its centroid
/// (the centre of drag and of substrate friction for a uniform plate); [`ConvexShape::new`]
/// therefore re-centres whatever points it is given and reports the shift.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "Vec<Vec2>", into = "Vec<Vec2>")]
pub struct ConvexShape {
    vertices_m: Vec<Vec2>,
    polygon: ConvexPolygon,
    area_m2: f64,
    bounding_radius_m: f64,
    mean_radius_m: f64,
}

impl PartialEq for ConvexShape {
    fn eq(&self, other: &Self) -> bool {
        self.vertices_m == other.vertices_m
    }
}

impl TryFrom<Vec<Vec2>> for ConvexShape {
    type Error = ManipulationError;
    fn try_from(points: Vec<Vec2>) -> Result<Self, Self::Error> {
        Self::new(&points).map(|(s, _)| s)
    }
}

impl From<ConvexShape> for Vec<Vec2> {
    fn from(shape: ConvexShape) -> Self {
        shape.vertices_m
    }
}

impl ConvexShape {
    /// The convex hull of `points`, re-centred on its centroid; also returns the centroid of the
    /// hull in the points' frame (the shift applied), m.
    ///
    /// # Errors
    /// [`ManipulationError::DegenerateShape`] for non-finite points or a hull without area.
    pub fn new(points: &[Vec2]) -> Result<(Self, Vec2), ManipulationError> {
        if points.len() < 3 || points.iter().any(|p| !p.is_finite()) {
            return Err(ManipulationError::DegenerateShape);
        }
        let hull =
            ConvexPolygon::from_convex_hull(points).ok_or(ManipulationError::DegenerateShape)?;
        let (area, centroid) = area_and_centroid(hull.points());
        let scale = hull.points().iter().map(|p| p.length()).fold(0.0, f64::max);
        if area.is_nan() || area <= 1e-12 * scale * scale {
            return Err(ManipulationError::DegenerateShape);
        }
        let vertices: Vec<Vec2> = hull.points().iter().map(|&p| p - centroid).collect();
        let polygon = ConvexPolygon::from_convex_polyline_unmodified(vertices.clone())
            .ok_or(ManipulationError::DegenerateShape)?;
        let bounding_radius_m = vertices.iter().map(|p| p.length()).fold(0.0, f64::max);
        let mean_radius_m = polar_moment_abs(&vertices) / area;
        Ok((
            Self {
                vertices_m: vertices,
                polygon,
                area_m2: area,
                bounding_radius_m,
                mean_radius_m,
            },
            centroid,
        ))
    }

    /// An axis-aligned rectangle `length_x_m` x `length_y_m` centred on the origin.
    ///
    /// # Errors
    /// [`ManipulationError::DegenerateShape`] unless both lengths are finite and > 0.
    pub fn rectangle(length_x_m: f64, length_y_m: f64) -> Result<Self, ManipulationError> {
        if !(length_x_m.is_finite()
            && length_y_m.is_finite()
            && length_x_m > 0.0
            && length_y_m > 0.0)
        {
            return Err(ManipulationError::DegenerateShape);
        }
        let (hx, hy) = (0.5 * length_x_m, 0.5 * length_y_m);
        let pts = [
            Vec2::new(-hx, -hy),
            Vec2::new(hx, -hy),
            Vec2::new(hx, hy),
            Vec2::new(-hx, hy),
        ];
        Self::new(&pts).map(|(s, _)| s)
    }

    /// Vertices, counter-clockwise, body frame, m.
    #[must_use]
    pub fn vertices_m(&self) -> &[Vec2] {
        &self.vertices_m
    }

    /// Area, m^2.
    #[must_use]
    pub fn area_m2(&self) -> f64 {
        self.area_m2
    }

    /// Largest distance from the centroid to the boundary, m.
    #[must_use]
    pub fn bounding_radius_m(&self) -> f64 {
        self.bounding_radius_m
    }

    /// Mean distance from the centroid over the area, (1/A) integral |r| dA, m: the lever arm of
    /// the substrate's friction torque under uniform pressure.
    #[must_use]
    pub fn mean_radius_m(&self) -> f64 {
        self.mean_radius_m
    }

    /// The parry polygon (deserialisation goes through [`ConvexShape::new`], so it always exists).
    #[must_use]
    pub fn polygon(&self) -> &ConvexPolygon {
        &self.polygon
    }

    /// Extent along a unit direction in the body frame: (min, max) of vertex projections, m.
    #[must_use]
    pub fn extent_along(&self, dir_body: Vec2) -> (f64, f64) {
        self.vertices_m
            .iter()
            .map(|p| p.dot(dir_body))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x), hi.max(x))
            })
    }

    /// The first boundary point met by the line `origin + t dir` (body frame) for increasing t,
    /// as the parameter t; `None` when the line misses the polygon.
    #[must_use]
    pub fn entry_parameter(&self, origin: Vec2, dir: Vec2) -> Option<f64> {
        // Cyrus-Beck clipping against the edges' outward half-planes.
        let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
        let n = self.vertices_m.len();
        for i in 0..n {
            let a = self.vertices_m[i];
            let b = self.vertices_m[(i + 1) % n];
            let e = b - a;
            let normal = Vec2::new(e.y, -e.x);
            let denom = normal.dot(dir);
            let num = normal.dot(a - origin);
            if denom.abs() < 1e-300 {
                if num < 0.0 {
                    return None;
                }
                continue;
            }
            let t = num / denom;
            if denom < 0.0 {
                t_in = t_in.max(t);
            } else {
                t_out = t_out.min(t);
            }
        }
        (t_in <= t_out && t_in.is_finite()).then_some(t_in)
    }
}

/// Area and centroid of a counter-clockwise polygon (shoelace).
fn area_and_centroid(pts: &[Vec2]) -> (f64, Vec2) {
    let n = pts.len();
    let (mut a2, mut c) = (0.0, Vec2::ZERO);
    let o = pts[0];
    for i in 0..n {
        let p = pts[i] - o;
        let q = pts[(i + 1) % n] - o;
        let cross = p.perp_dot(q);
        a2 += cross;
        c += (p + q) * cross;
    }
    let area = 0.5 * a2;
    if area.abs() < f64::MIN_POSITIVE {
        return (0.0, o);
    }
    (area.abs(), o + c / (3.0 * a2))
}

/// integral of |r| dA over a convex polygon containing the origin, exactly: each fan triangle
/// (0, a, b) contributes (p^3 / 3) integral sec^3(phi) dphi, with p the distance from the origin
/// to the line ab and phi measured from its foot.
fn polar_moment_abs(vertices: &[Vec2]) -> f64 {
    let sec3 = |phi: f64| {
        let (s, c) = phi.sin_cos();
        0.5 * (s / (c * c) + ((1.0 + s) / c).ln())
    };
    let n = vertices.len();
    let mut total = 0.0;
    for i in 0..n {
        let a = vertices[i];
        let b = vertices[(i + 1) % n];
        let e = b - a;
        let len = e.length();
        if len == 0.0 {
            continue;
        }
        let t = e / len;
        let p = a.perp_dot(t).abs();
        if p == 0.0 {
            continue;
        }
        // Signed tangential coordinates of a and b from the foot of the perpendicular.
        let (ta, tb) = (a.dot(t), b.dot(t));
        let (phi_a, phi_b) = ((ta / p).atan(), (tb / p).atan());
        total += p.powi(3) / 3.0 * (sec3(phi_b) - sec3(phi_a));
    }
    total
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn square_mean_radius_matches_the_closed_form() {
        // Unit square: (1/A) integral |r| dA = (sqrt2 + ln(1 + sqrt2)) / 6.
        let s = ConvexShape::rectangle(1.0, 1.0).unwrap();
        let exact = (2f64.sqrt() + (1.0 + 2f64.sqrt()).ln()) / 6.0;
        assert!(
            (s.mean_radius_m() - exact).abs() < 1e-14,
            "{}",
            s.mean_radius_m()
        );
        assert!((s.area_m2() - 1.0).abs() < 1e-15);
        assert!((s.bounding_radius_m() - 0.5 * 2f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn new_recentres_on_the_centroid_and_serde_round_trips() {
        let pts = [
            Vec2::new(1.0, 1.0),
            Vec2::new(4.0, 1.0),
            Vec2::new(1.0, 4.0),
        ];
        let (s, c) = ConvexShape::new(&pts).unwrap();
        assert!((c - Vec2::new(2.0, 2.0)).length() < 1e-14);
        let (_, c2) = ConvexShape::new(s.vertices_m()).unwrap();
        assert!(c2.length() < 1e-14);
        let json = serde_json_like(&s);
        assert_eq!(json.len(), 3);
        assert!(ConvexShape::new(&[Vec2::ZERO, Vec2::X, Vec2::new(2.0, 0.0)]).is_err());
    }

    fn serde_json_like(s: &ConvexShape) -> Vec<Vec2> {
        let v: Vec<Vec2> = s.clone().into();
        let back = ConvexShape::try_from(v.clone()).unwrap();
        assert_eq!(&back, s);
        v
    }

    #[test]
    fn entry_parameter_hits_the_back_face() {
        let s = ConvexShape::rectangle(2.0, 1.0).unwrap();
        let t = s.entry_parameter(Vec2::new(-5.0, 0.2), Vec2::X).unwrap();
        assert!((t - 4.0).abs() < 1e-14);
        assert!(s.entry_parameter(Vec2::new(-5.0, 0.6), Vec2::X).is_none());
    }
}
