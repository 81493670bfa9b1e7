//! Plain planar geometry of the workspace and obstacles, in metres.

use magnav_core::Vec2;
use serde::{Deserialize, Serialize};

/// An axis-aligned rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Lower-left corner, m.
    pub min: Vec2,
    /// Upper-right corner, m.
    pub max: Vec2,
}

impl Rect {
    /// The rectangle between two corners.
    #[must_use]
    pub fn new(min: Vec2, max: Vec2) -> Self {
        Self { min, max }
    }

    /// A rectangle of `size` centred on `center`.
    #[must_use]
    pub fn centered(center: Vec2, size: Vec2) -> Self {
        Self::new(center - size / 2.0, center + size / 2.0)
    }

    /// True when `p` is inside or on the boundary.
    #[must_use]
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// Width and height.
    #[must_use]
    pub fn size(&self) -> Vec2 {
        self.max - self.min
    }

    /// The four corners, counter-clockwise from the lower left.
    #[must_use]
    pub fn to_polygon(&self) -> Polygon {
        Polygon::new(vec![
            self.min,
            Vec2::new(self.max.x, self.min.y),
            self.max,
            Vec2::new(self.min.x, self.max.y),
        ])
    }

    /// `[x0, x1] x [y0, y1] um`, for messages.
    #[must_use]
    pub fn describe_um(&self) -> String {
        format!(
            "[{:.0}, {:.0}] x [{:.0}, {:.0}] um",
            self.min.x * 1e6,
            self.max.x * 1e6,
            self.min.y * 1e6,
            self.max.y * 1e6
        )
    }
}

/// A polygon given by its vertices (convex and counter-clockwise where the program needs it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Polygon {
    /// Vertices, m.
    pub points: Vec<Vec2>,
}

impl Polygon {
    /// A polygon from its vertices.
    #[must_use]
    pub fn new(points: Vec<Vec2>) -> Self {
        Self { points }
    }

    fn edges(&self) -> impl Iterator<Item = (Vec2, Vec2)> + '_ {
        let n = self.points.len();
        (0..n).map(move |i| (self.points[i], self.points[(i + 1) % n]))
    }

    /// True for at least three finite vertices, strictly convex and counter-clockwise.
    #[must_use]
    pub fn is_convex_ccw(&self) -> bool {
        let n = self.points.len();
        n >= 3
            && self.points.iter().all(|p| p.is_finite())
            && (0..n).all(|i| {
                let (a, b, c) = (
                    self.points[i],
                    self.points[(i + 1) % n],
                    self.points[(i + 2) % n],
                );
                (b - a).perp_dot(c - b) > 0.0
            })
    }

    /// True when `p` is inside or on the boundary of this convex counter-clockwise polygon.
    #[must_use]
    pub fn contains(&self, p: Vec2) -> bool {
        self.points.len() >= 3 && self.edges().all(|(a, b)| (b - a).perp_dot(p - a) >= 0.0)
    }

    /// The axis-aligned bounding box.
    #[must_use]
    pub fn bounds(&self) -> Rect {
        let min = self
            .points
            .iter()
            .fold(Vec2::splat(f64::INFINITY), |m, p| m.min(*p));
        let max = self
            .points
            .iter()
            .fold(Vec2::splat(f64::NEG_INFINITY), |m, p| m.max(*p));
        Rect::new(min, max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn rectangle_and_its_polygon_agree(x in -2.0..2.0f64, y in -2.0..2.0f64) {
            let r = Rect::new(Vec2::new(-1.0, -0.5), Vec2::new(1.0, 0.5));
            let p = Vec2::new(x, y);
            prop_assert!(r.to_polygon().is_convex_ccw());
            prop_assert_eq!(r.contains(p), r.to_polygon().contains(p));
        }
    }

    #[test]
    fn clockwise_or_degenerate_polygons_are_not_convex_ccw() {
        let cw = Polygon::new(vec![Vec2::ZERO, Vec2::Y, Vec2::X]);
        assert!(!cw.is_convex_ccw());
        let line = Polygon::new(vec![Vec2::ZERO, Vec2::X, 2.0 * Vec2::X]);
        assert!(!line.is_convex_ccw());
    }
}
