//! The formation's state machine: approach, push, re-orient at each turn, done.

use magnav_core::{Pose2, Vec2};
use serde::{Deserialize, Serialize};

use crate::error::ManipulationError;
use crate::formation::follower::PathFollower;
use crate::formation::plan::FormationPlan;
use crate::formation::regain::{Regain, regain_reference};
use crate::formation::route::robot_path;

/// What the formation is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// Robots travel from their starts to the first pre-contact slots, one at a time.
    Approach,
    /// Robots press on the back face; the object moves along the current segment.
    Push,
    /// At a turn: robots back off, then travel one at a time to the new pre-contact slots.
    Reorient,
    /// The object is at the goal; robots hold backed off.
    Done,
}

/// The controller's answer for one tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FormationUpdate {
    /// Phase after this update.
    pub phase: Phase,
    /// Index of the route segment being pushed or prepared.
    pub segment: usize,
    /// Point each robot should track, world, m.
    pub references: Vec<Vec2>,
    /// Each robot's slot (touching position while pushing, transit target otherwise), world, m:
    /// what the formation error is measured against.
    pub slots: Vec<Vec2>,
    /// Heading error of the object against its set-point while pushing, rad.
    pub heading_error_rad: f64,
    /// Per robot: on its way back to a pushed face it had lost (the others hold meanwhile).
    #[serde(default)]
    pub regaining: Vec<bool>,
}

/// Stage of a transit.
#[derive(Debug, Clone, PartialEq)]
enum Stage {
    /// Straight back from the face to these points (all robots at once: same direction); each
    /// robot's flag latches once it has been within the arrival tolerance of its point.
    BackOff(Vec<Vec2>, Vec<bool>),
    /// One robot at a time to its target.
    Move,
}

#[derive(Debug, Clone, PartialEq)]
struct Transit {
    stage: Stage,
    targets: Vec<Vec2>,
    holds: Vec<Vec2>,
    done: Vec<bool>,
    mover: Option<(usize, PathFollower)>,
}

/// Steps a [`FormationPlan`]: call [`FormationController::update`] once per control tick with
/// the measured object pose and robot positions.
#[derive(Debug, Clone)]
pub struct FormationController {
    plan: FormationPlan,
    phase: Phase,
    segment: usize,
    /// Slot index of each robot for the current segment.
    assignment: Vec<usize>,
    transit: Option<Transit>,
    holds: Vec<Vec2>,
    /// Per robot, its way back to the face when it has lost it while pushing.
    regain: Vec<Option<Regain>>,
}

impl FormationController {
    /// A controller at the start of `plan` (phase [`Phase::Approach`]).
    #[must_use]
    pub fn new(plan: FormationPlan) -> Self {
        let n = plan.config().robots;
        Self {
            plan,
            phase: Phase::Approach,
            segment: 0,
            assignment: (0..n).collect(),
            transit: None,
            holds: Vec::new(),
            regain: vec![None; n],
        }
    }

    /// The plan.
    #[must_use]
    pub fn plan(&self) -> &FormationPlan {
        &self.plan
    }

    /// Current phase.
    #[must_use]
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Current segment.
    #[must_use]
    pub fn segment(&self) -> usize {
        self.segment
    }

    /// Slot index of each robot.
    #[must_use]
    pub fn assignment(&self) -> &[usize] {
        &self.assignment
    }

    /// The references for this tick from the measured object pose and robot positions.
    ///
    /// # Errors
    /// [`ManipulationError::RobotCount`], [`ManipulationError::NoRobotPath`] when no robot can
    /// reach its slot, and the slot and grid errors.
    pub fn update(
        &mut self,
        object_pose: &Pose2,
        robots: &[Vec2],
    ) -> Result<FormationUpdate, ManipulationError> {
        let n = self.plan.config().robots;
        if robots.len() != n {
            return Err(ManipulationError::RobotCount {
                expected: n,
                got: robots.len(),
            });
        }
        if !object_pose.is_finite() || robots.iter().any(|p| !p.is_finite()) {
            return Err(ManipulationError::NonFinite {
                what: "measured pose",
            });
        }
        match self.phase {
            Phase::Approach | Phase::Reorient => self.transit_update(object_pose, robots),
            Phase::Push => self.push_update(object_pose, robots),
            Phase::Done => Ok(self.answer(self.holds.clone(), self.holds.clone(), 0.0)),
        }
    }

    fn answer(
        &self,
        references: Vec<Vec2>,
        slots: Vec<Vec2>,
        heading_error_rad: f64,
    ) -> FormationUpdate {
        FormationUpdate {
            phase: self.phase,
            segment: self.segment,
            references,
            slots,
            heading_error_rad,
            regaining: self.regain.iter().map(Option::is_some).collect(),
        }
    }

    /// Starts a transit to the pre-contact slots of the current segment.
    fn begin_transit(
        &mut self,
        object_pose: &Pose2,
        robots: &[Vec2],
        back_off: Option<Vec2>,
    ) -> Result<(), ManipulationError> {
        let slots = self.plan.slots(object_pose, self.segment)?;
        let pre: Vec<Vec2> = slots.iter().map(|s| s.pre_contact_world).collect();
        // Where the robots will be when they start moving: after the back-off, if any.
        let cfg = *self.plan.config();
        let back = cfg.push_depth_m + self.plan.standoff_m() + cfg.arrive_tolerance_m;
        let starts: Vec<Vec2> = match back_off {
            Some(d) => robots.iter().map(|&p| p - d * back).collect(),
            None => robots.to_vec(),
        };
        self.assignment = best_assignment(&starts, &pre);
        self.regain = vec![None; robots.len()];
        let targets: Vec<Vec2> = self.assignment.iter().map(|&k| pre[k]).collect();
        self.transit = Some(Transit {
            stage: match back_off {
                Some(_) => Stage::BackOff(starts.clone(), vec![false; robots.len()]),
                None => Stage::Move,
            },
            targets,
            holds: starts,
            done: vec![false; robots.len()],
            mover: None,
        });
        Ok(())
    }

    fn transit_update(
        &mut self,
        object_pose: &Pose2,
        robots: &[Vec2],
    ) -> Result<FormationUpdate, ManipulationError> {
        if self.transit.is_none() {
            self.begin_transit(object_pose, robots, None)?;
        }
        let cfg = *self.plan.config();
        let tol = cfg.arrive_tolerance_m;
        let Some(mut t) = self.transit.take() else {
            return Err(ManipulationError::NoRobotPath { remaining: vec![] });
        };
        if let Stage::BackOff(points, reached) = &mut t.stage {
            // Latched per robot: holders hunt about their points by more than the tolerance
            // (20 um against throws of 100-300 um on the array), and waiting for all of them
            // to be within it at the same tick took 13 s of a 32 s re-orientation (fig9 seed 2).
            for ((r, p), done) in robots.iter().zip(points.iter()).zip(reached.iter_mut()) {
                *done |= (*r - *p).length() <= tol;
            }
            if !reached.iter().all(|d| *d) {
                let refs = points.clone();
                let slots = t.targets.clone();
                self.transit = Some(t);
                return Ok(self.answer(refs, slots, 0.0));
            }
            t.holds = points.clone();
            t.stage = Stage::Move;
        }
        // The mover arrived: it holds its target from now on.
        if let Some((m, f)) = &t.mover
            && (robots[*m] - f.end()).length() <= tol
        {
            t.holds[*m] = f.end();
            t.done[*m] = true;
            t.mover = None;
        }
        for (i, r) in robots.iter().enumerate() {
            if !t.done[i] && t.mover.is_none() && (*r - t.targets[i]).length() <= tol {
                t.done[i] = true;
                t.holds[i] = t.targets[i];
            }
        }
        if t.mover.is_none() {
            let remaining: Vec<usize> = (0..robots.len()).filter(|&i| !t.done[i]).collect();
            if remaining.is_empty() {
                self.phase = Phase::Push;
                self.transit = None;
                self.regain = vec![None; robots.len()];
                return self.push_update(object_pose, robots);
            }
            // Robots whose target is clear of every holder first, then farthest first; the first
            // robot with a path moves while the others hold. A target next to a holder (a start
            // beside another robot's slot) leaves the mover touching distance plus a few um
            // from it, and any overshoot touches: that robot waits until the holder has left.
            let r = cfg.robot_radius_m();
            let crowded = |i: usize| {
                (0..robots.len())
                    .filter(|&j| j != i && !t.done[j])
                    .any(|j| (t.holds[j] - t.targets[i]).length() < self.plan.min_spacing_m())
            };
            let mut order = remaining.clone();
            order.sort_by(|&a, &b| {
                let da = (robots[a] - t.targets[a]).length();
                let db = (robots[b] - t.targets[b]).length();
                crowded(a).cmp(&crowded(b)).then(db.total_cmp(&da))
            });
            let margin = r + cfg.clearance_m + self.plan.robot_grid().cell_size_m() * 2.0;
            // The wide berth first; a robot that has drifted into another's berth (or a target
            // inside one) would find no path at all, so the berth shrinks to what the start
            // allows, and as a last resort to touching plus the clearance.
            'search: for wide in [true, false] {
                for &i in &order {
                    let others: Vec<Vec2> = (0..robots.len())
                        .filter(|&j| j != i)
                        .map(|j| t.holds[j])
                        .collect();
                    let nearest = others
                        .iter()
                        .map(|o| (*o - robots[i]).length())
                        .fold(f64::INFINITY, f64::min);
                    let keep_out = if wide {
                        cfg.keep_out_radius_m().min(nearest - margin).max(r)
                    } else {
                        r
                    };
                    if let Ok(path) = robot_path(
                        self.plan.robot_grid(),
                        self.plan.object(),
                        object_pose,
                        &others,
                        keep_out,
                        r + cfg.clearance_m,
                        robots[i],
                        t.targets[i],
                        i,
                    ) {
                        t.mover = Some((i, PathFollower::new(path, cfg.lookahead_m)));
                        break 'search;
                    }
                }
            }
            if t.mover.is_none() {
                return Err(ManipulationError::NoRobotPath { remaining });
            }
        }
        let mut refs = t.holds.clone();
        if let Some((m, f)) = &mut t.mover {
            refs[*m] = f.reference(robots[*m]);
        }
        let slots = t.targets.clone();
        self.transit = Some(t);
        Ok(self.answer(refs, slots, 0.0))
    }

    fn push_update(
        &mut self,
        object_pose: &Pose2,
        robots: &[Vec2],
    ) -> Result<FormationUpdate, ManipulationError> {
        let cfg = *self.plan.config();
        let segments = self.plan.segments();
        let Some(&seg) = segments.get(self.segment) else {
            self.finish(robots, Vec2::ZERO);
            return Ok(self.answer(self.holds.clone(), self.holds.clone(), 0.0));
        };
        let last = self.segment + 1 == segments.len();
        let rel = object_pose.p_world - seg.from;
        let progress = rel.dot(seg.dir);
        let at_goal = last && (object_pose.p_world - seg.to).length() <= 0.5 * cfg.goal_tolerance_m;
        if at_goal || progress >= seg.length_m {
            if last {
                self.finish(robots, seg.dir);
                return Ok(self.answer(self.holds.clone(), self.holds.clone(), 0.0));
            }
            self.segment += 1;
            self.phase = Phase::Reorient;
            self.begin_transit(object_pose, robots, Some(seg.dir))?;
            return self.transit_update(object_pose, robots);
        }
        // Steering: a heading set-point that turns the pushed face towards the route line.
        let lateral = rel.dot(seg.dir.perp());
        let steer =
            (-cfg.lateral_gain_rad_per_m * lateral).clamp(-cfg.max_steer_rad, cfg.max_steer_rad);
        let heading_error = wrap(self.plan.object_heading_rad() + steer - object_pose.heading_rad);
        let slots = self.plan.slots(object_pose, self.segment)?;
        let half_width = slots
            .iter()
            .map(|s| s.lateral_m.abs())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        // A pusher that has lost the face goes back round to its slot while the others hold
        // the object without pressing (pushing on with a face short of a pusher turns it).
        let regaining: Vec<Option<Vec2>> = self
            .assignment
            .iter()
            .zip(robots)
            .zip(self.regain.iter_mut())
            .map(|((&k, &robot), state)| {
                regain_reference(
                    state,
                    robot,
                    &slots[k],
                    seg.dir,
                    cfg.robot_half_extent_m,
                    cfg.arrive_tolerance_m,
                )
            })
            .collect();
        if regaining.iter().any(Option::is_some) {
            let refs = self
                .assignment
                .iter()
                .zip(&regaining)
                .map(|(&k, r)| r.unwrap_or(slots[k].touching_world))
                .collect();
            let touching = self
                .assignment
                .iter()
                .map(|&k| slots[k].touching_world)
                .collect();
            return Ok(self.answer(refs, touching, heading_error));
        }
        let mut refs = Vec::with_capacity(robots.len());
        let mut touching = Vec::with_capacity(robots.len());
        for &k in &self.assignment {
            let s = slots[k];
            // A push along d at lateral offset s gives torque -s F: press harder on the side
            // that turns the object towards its set-point.
            let centre = slots.iter().map(|s| s.lateral_m).sum::<f64>() / slots.len() as f64;
            let sigma = (s.lateral_m - centre) / half_width;
            let factor = (1.0 - cfg.heading_gain_per_rad * heading_error * sigma).clamp(0.0, 2.0);
            let depth = cfg.push_depth_m * factor;
            refs.push(s.contact_world - seg.dir * (cfg.robot_half_extent_m - depth));
            touching.push(s.touching_world);
        }
        Ok(self.answer(refs, touching, heading_error))
    }

    fn finish(&mut self, robots: &[Vec2], dir: Vec2) {
        self.regain = vec![None; robots.len()];
        let back = self.plan.config().push_depth_m + self.plan.standoff_m();
        self.holds = robots.iter().map(|&p| p - dir * back).collect();
        self.phase = Phase::Done;
    }
}

/// Angle wrapped to (-pi, pi].
fn wrap(a: f64) -> f64 {
    let t = a.rem_euclid(std::f64::consts::TAU);
    if t > std::f64::consts::PI {
        t - std::f64::consts::TAU
    } else {
        t
    }
}

/// The robot-to-slot assignment with the least total distance (exhaustive up to 7 robots,
/// greedy beyond).
fn best_assignment(robots: &[Vec2], slots: &[Vec2]) -> Vec<usize> {
    let n = robots.len().min(slots.len());
    if n > 7 {
        let mut free: Vec<usize> = (0..slots.len()).collect();
        return robots
            .iter()
            .map(|r| {
                let (k, _) = free
                    .iter()
                    .enumerate()
                    .min_by(|a, b| {
                        (*r - slots[*a.1])
                            .length()
                            .total_cmp(&(*r - slots[*b.1]).length())
                    })
                    .map_or((0, 0), |(k, &s)| (k, s));
                free.swap_remove(k.min(free.len().saturating_sub(1)))
            })
            .collect();
    }
    let mut perm: Vec<usize> = (0..n).collect();
    let mut best = (f64::INFINITY, perm.clone());
    permute(&mut perm, 0, &mut |p| {
        let cost: f64 = p
            .iter()
            .enumerate()
            .map(|(i, &k)| (robots[i] - slots[k]).length())
            .sum();
        if cost < best.0 {
            best = (cost, p.to_vec());
        }
    });
    best.1
}

fn permute(p: &mut [usize], k: usize, visit: &mut impl FnMut(&[usize])) {
    if k == p.len() {
        visit(p);
        return;
    }
    for i in k..p.len() {
        p.swap(k, i);
        permute(p, k + 1, visit);
        p.swap(k, i);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn assignment_minimises_total_distance_and_wrap_is_principal() {
        let robots = [
            Vec2::new(0.0, 0.0),
            Vec2::new(10.0, 0.0),
            Vec2::new(5.0, 5.0),
        ];
        let slots = [
            Vec2::new(5.0, 6.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(10.0, 1.0),
        ];
        assert_eq!(best_assignment(&robots, &slots), vec![1, 2, 0]);
        assert!((wrap(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap(-0.1) + 0.1).abs() < 1e-15);
    }
}
