//! The formation's geometry and gains.

use serde::{Deserialize, Serialize};

use crate::error::{ManipulationError, non_negative, positive};

/// How the robots are arranged around the object and how they push. SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FormationConfig {
    /// Robots in the formation (all push on the back face, spread evenly across it).
    pub robots: usize,
    /// Half the side of a robot's square footprint, m (its extent along the push direction; the
    /// planner treats a robot as the disc through its corners, radius sqrt 2 times this).
    pub robot_half_extent_m: f64,
    /// Gap between a robot and the face at its pre-contact slot, m (raised by the plan when too
    /// small for the grid to keep the slot outside the object's inflated footprint).
    pub standoff_m: f64,
    /// How far inside the face a pushing robot's reference lies, m: with a P force controller
    /// of gain k_p the push force is about k_p times this.
    pub push_depth_m: f64,
    /// Extra clearance in every planned path, m.
    pub clearance_m: f64,
    /// Carrot distance ahead of a robot on its transit path, m.
    pub lookahead_m: f64,
    /// A robot within this of a transit target has arrived, m.
    pub arrive_tolerance_m: f64,
    /// The object within this of the goal has arrived, m.
    pub goal_tolerance_m: f64,
    /// Relative change of a pusher's depth per radian of heading error per unit of normalised
    /// lateral offset (differential pushing turns the object back).
    pub heading_gain_per_rad: f64,
    /// Heading set-point change per metre of lateral error from the route, rad/m (steering: a
    /// face turned by an angle pushes the object off at that angle).
    pub lateral_gain_rad_per_m: f64,
    /// Largest steering angle, rad.
    pub max_steer_rad: f64,
    /// Cost of a turn in the object's route, in straight cells (few turns, few re-arrangements).
    pub turn_penalty_cells: u32,
    /// Smallest centre distance a travelling robot keeps from the holding ones, m (0: touching
    /// plus the clearance). Magnetic robots repel with a force growing as 1/r^4: two NdFeB
    /// robots 500 um apart push each other with several times what the coils can make.
    #[serde(default)]
    pub robot_separation_m: f64,
}

impl Default for FormationConfig {
    fn default() -> Self {
        Self {
            robots: 3,
            robot_half_extent_m: 150e-6,
            standoff_m: 80e-6,
            push_depth_m: 40e-6,
            clearance_m: 20e-6,
            lookahead_m: 100e-6,
            arrive_tolerance_m: 20e-6,
            goal_tolerance_m: 100e-6,
            heading_gain_per_rad: 10.0,
            lateral_gain_rad_per_m: 200.0,
            max_steer_rad: 0.1,
            turn_penalty_cells: 40,
            robot_separation_m: 0.0,
        }
    }
}

impl FormationConfig {
    /// Checks every field.
    ///
    /// # Errors
    /// [`ManipulationError::InvalidParameter`].
    pub fn validate(&self) -> Result<(), ManipulationError> {
        if self.robots == 0 {
            return Err(ManipulationError::InvalidParameter {
                name: "robots",
                value: 0.0,
                why: "must be >= 1",
            });
        }
        positive("robot_half_extent_m", self.robot_half_extent_m)?;
        non_negative("standoff_m", self.standoff_m)?;
        positive("push_depth_m", self.push_depth_m)?;
        non_negative("clearance_m", self.clearance_m)?;
        positive("lookahead_m", self.lookahead_m)?;
        positive("arrive_tolerance_m", self.arrive_tolerance_m)?;
        positive("goal_tolerance_m", self.goal_tolerance_m)?;
        non_negative("heading_gain_per_rad", self.heading_gain_per_rad)?;
        non_negative("lateral_gain_rad_per_m", self.lateral_gain_rad_per_m)?;
        non_negative("max_steer_rad", self.max_steer_rad)?;
        non_negative("robot_separation_m", self.robot_separation_m)?;
        Ok(())
    }

    /// Radius of the disc through a robot's corners, m.
    #[must_use]
    pub fn robot_radius_m(&self) -> f64 {
        self.robot_half_extent_m * std::f64::consts::SQRT_2
    }

    /// Radius of the disc a holding robot blocks for a travelling one, m: its own radius, or
    /// more when [`FormationConfig::robot_separation_m`] asks for a wider berth (the traveller's
    /// path is kept its radius plus the clearance outside that disc).
    #[must_use]
    pub fn keep_out_radius_m(&self) -> f64 {
        let r = self.robot_radius_m();
        r.max(self.robot_separation_m - r - self.clearance_m)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::formation::robot_path;
    use crate::shape::ConvexShape;
    use magnav_core::{Pose2, Vec2};
    use planner_dstar::{Connectivity, OccupancyGrid};

    /// Regression (fig9 runner): a travelling robot passed the holding ones at touching distance
    /// plus the clearance (~0.47 mm), where two NdFeB robots repel with ~6 uN, five times what
    /// the coils can push, and both were flung 250 um in a tick.
    #[test]
    fn regression_a_traveller_keeps_the_separation_from_holding_robots() {
        let cfg = FormationConfig {
            robot_separation_m: 900e-6,
            clearance_m: 50e-6,
            ..FormationConfig::default()
        };
        let r = cfg.robot_radius_m();
        assert!((cfg.keep_out_radius_m() - (900e-6 - r - 50e-6)).abs() < 1e-15);
        assert_eq!(FormationConfig::default().keep_out_radius_m(), r);
        let grid = OccupancyGrid::new(120, 80, 50e-6, Vec2::ZERO, Connectivity::Eight).unwrap();
        // A small object far away; a holder right on the straight line from start to goal.
        let object = ConvexShape::rectangle(200e-6, 200e-6).unwrap();
        let far = Pose2::new(Vec2::new(5.5e-3, 3.5e-3), 0.0);
        let holder = Vec2::new(3e-3, 2e-3);
        let path = robot_path(
            &grid,
            &object,
            &far,
            &[holder],
            cfg.keep_out_radius_m(),
            r + cfg.clearance_m,
            Vec2::new(0.5e-3, 2e-3),
            Vec2::new(5.5e-3, 2e-3),
            0,
        )
        .unwrap();
        // Between cell centres the path is straight: sample it finely.
        let cell_diag = 50e-6 * std::f64::consts::SQRT_2;
        for w in path.windows(2) {
            for k in 0..=20 {
                let p = w[0].lerp(w[1], f64::from(k) / 20.0);
                let d = (p - holder).length();
                assert!(d >= 900e-6 - cell_diag, "{d} m at {p:?}");
            }
        }
    }
}
