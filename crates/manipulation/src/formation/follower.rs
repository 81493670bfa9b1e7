//! A carrot on a polyline that only moves forward.

use magnav_core::Vec2;
use serde::{Deserialize, Serialize};

/// Follows a polyline: the reference is the point `lookahead` of arc length ahead of the
/// robot's (monotone) projection onto the path, clamped to the end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathFollower {
    points: Vec<Vec2>,
    /// Cumulative arc length at each point, m.
    arc: Vec<f64>,
    progress_m: f64,
    lookahead_m: f64,
}

impl PathFollower {
    /// A follower on `points` (at least one).
    #[must_use]
    pub fn new(points: Vec<Vec2>, lookahead_m: f64) -> Self {
        let mut arc = Vec::with_capacity(points.len());
        let mut s = 0.0;
        for (k, p) in points.iter().enumerate() {
            if k > 0 {
                s += (*p - points[k - 1]).length();
            }
            arc.push(s);
        }
        Self {
            points,
            arc,
            progress_m: 0.0,
            lookahead_m,
        }
    }

    /// The path's end.
    #[must_use]
    pub fn end(&self) -> Vec2 {
        self.points.last().copied().unwrap_or(Vec2::ZERO)
    }

    /// The path's points.
    #[must_use]
    pub fn points(&self) -> &[Vec2] {
        &self.points
    }

    fn point_at(&self, s: f64) -> Vec2 {
        let k = self.arc.partition_point(|&a| a <= s);
        if k == 0 {
            return self.points.first().copied().unwrap_or(Vec2::ZERO);
        }
        if k >= self.points.len() {
            return self.end();
        }
        let (a, b) = (self.points[k - 1], self.points[k]);
        let len = self.arc[k] - self.arc[k - 1];
        if len <= 0.0 {
            return b;
        }
        a + (b - a) * ((s - self.arc[k - 1]) / len)
    }

    /// Advances the projection of `robot` (searching only forward, on segments that start within
    /// two lookaheads, so a path that doubles back is not short-cut) and returns the carrot.
    pub fn reference(&mut self, robot: Vec2) -> Vec2 {
        let window = self.progress_m + 2.0 * self.lookahead_m;
        let mut best = (f64::INFINITY, self.progress_m);
        for k in 1..self.points.len() {
            if self.arc[k] < self.progress_m || self.arc[k - 1] > window {
                continue;
            }
            let (a, b) = (self.points[k - 1], self.points[k]);
            let len = self.arc[k] - self.arc[k - 1];
            let t_min = if len > 0.0 {
                ((self.progress_m - self.arc[k - 1]) / len).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t = if len > 0.0 {
                ((robot - a).dot(b - a) / (len * len)).clamp(t_min, 1.0)
            } else {
                0.0
            };
            let dist = (a + (b - a) * t - robot).length();
            let s = self.arc[k - 1] + t * len;
            if dist < best.0 {
                best = (dist, s);
            }
        }
        self.progress_m = best.1.max(self.progress_m);
        self.point_at(self.progress_m + self.lookahead_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn carrot_leads_the_robot_and_never_goes_back() {
        let mut f = PathFollower::new(
            vec![Vec2::ZERO, Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0)],
            0.2,
        );
        assert_eq!(f.reference(Vec2::new(0.0, 0.1)), Vec2::new(0.2, 0.0));
        let r = f.reference(Vec2::new(0.9, 0.0));
        assert!((r - Vec2::new(1.0, 0.1)).length() < 1e-12, "{r:?}");
        // Stepping back does not pull the carrot back.
        let r2 = f.reference(Vec2::new(0.1, 0.0));
        assert!((r2 - r).length() < 1e-12);
        assert_eq!(f.reference(Vec2::new(1.0, 1.0)), Vec2::new(1.0, 1.0));
    }
}
