//! Metrics of a formation push: object path error against the plan, formation error while
//! pushing, contact-loss events.

use magnav_core::Vec2;
use serde::{Deserialize, Serialize};

use crate::contact::Other;
use crate::formation::{FormationUpdate, Phase};
use crate::solver::StepReport;

/// Distance from `p` to the polyline `line` (a single point when it has one), m.
#[must_use]
pub fn distance_to_polyline(p: Vec2, line: &[Vec2]) -> f64 {
    match line {
        [] => f64::INFINITY,
        [a] => (p - *a).length(),
        _ => line
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                let ab = b - a;
                let len2 = ab.length_squared();
                let t = if len2 > 0.0 {
                    ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (a + ab * t - p).length()
            })
            .fold(f64::INFINITY, f64::min),
    }
}

/// Root-mean-square distance of `samples` from the planned polyline, m (0 for no samples).
#[must_use]
pub fn path_rmse_m(samples: &[Vec2], plan: &[Vec2]) -> f64 {
    if samples.is_empty() {
        return 0.0;
    }
    let ss: f64 = samples
        .iter()
        .map(|&p| distance_to_polyline(p, plan).powi(2))
        .sum();
    (ss / samples.len() as f64).sqrt()
}

/// Whether body `robot` pushed on body `object` during the step (a positive pair force).
#[must_use]
pub fn in_contact(report: &StepReport, robot: usize, object: usize) -> bool {
    report.pair_forces.iter().any(|f| {
        let pair = (f.body == robot && f.other == Other::Body(object))
            || (f.body == object && f.other == Other::Body(robot));
        pair && f.force_on_body_n.length() > 0.0
    })
}

/// Running metrics of one push, fed once per tick.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PushMetrics {
    /// Object positions sampled while pushing, m.
    pub object_samples: Vec<Vec2>,
    /// Largest distance of an engaged robot from its touching slot while pushing, m.
    pub max_formation_error_m: f64,
    /// Times an engaged robot lost contact with the object while its segment was still pushed.
    pub contact_loss_events: u32,
    /// Ticks spent in each phase: approach, push, reorient, done.
    pub phase_ticks: [u32; 4],
    engaged: Vec<bool>,
    last_segment: Option<usize>,
}

impl PushMetrics {
    /// Records one tick: the controller's update, the object position and each robot's position
    /// and contact state after the step.
    pub fn record(
        &mut self,
        update: &FormationUpdate,
        object: Vec2,
        robots: &[Vec2],
        contact: &[bool],
    ) {
        let k = match update.phase {
            Phase::Approach => 0,
            Phase::Push => 1,
            Phase::Reorient => 2,
            Phase::Done => 3,
        };
        self.phase_ticks[k] += 1;
        if update.phase != Phase::Push {
            self.last_segment = None;
            return;
        }
        if self.last_segment != Some(update.segment) {
            self.engaged = vec![false; robots.len()];
            self.last_segment = Some(update.segment);
        }
        self.object_samples.push(object);
        for (i, (&r, &c)) in robots.iter().zip(contact).enumerate() {
            if c {
                self.engaged[i] = true;
            } else if self.engaged[i] {
                self.contact_loss_events += 1;
                self.engaged[i] = false;
            }
            if self.engaged[i]
                && let Some(s) = update.slots.get(i)
            {
                self.max_formation_error_m = self.max_formation_error_m.max((r - *s).length());
            }
        }
    }

    /// RMSE of the sampled object positions against the plan's route, m.
    #[must_use]
    pub fn path_rmse_m(&self, route: &[Vec2]) -> f64 {
        path_rmse_m(&self.object_samples, route)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmse_of_points_off_a_corner_path() {
        let plan = [Vec2::ZERO, Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0)];
        let pts = [
            Vec2::new(0.5, 0.1),
            Vec2::new(1.2, 0.5),
            Vec2::new(1.0, 1.0),
        ];
        let expect = ((0.01 + 0.04 + 0.0) / 3.0f64).sqrt();
        assert!((path_rmse_m(&pts, &plan) - expect).abs() < 1e-15);
        assert_eq!(path_rmse_m(&[], &plan), 0.0);
    }
}
