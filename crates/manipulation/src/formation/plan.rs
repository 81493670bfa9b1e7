//! The formation plan: the object's route and everything fixed about the formation.

use magnav_core::{Pose2, Vec2};
use planner_dstar::OccupancyGrid;

use crate::error::ManipulationError;
use crate::formation::FormationConfig;
use crate::formation::route::{inflated, object_route, planner_obstacles};
use crate::formation::slots::{Slot, formation_slots};
use crate::shape::ConvexShape;
use crate::world::StaticObstacle;

/// One straight leg of the object's route.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Segment {
    /// Start, world, m.
    pub from: Vec2,
    /// End, world, m.
    pub to: Vec2,
    /// Unit direction.
    pub dir: Vec2,
    /// Length, m.
    pub length_m: f64,
}

/// The object's route on the grid inflated by the formation's footprint, with the derived
/// quantities the controller needs (plain data once built).
#[derive(Debug, Clone)]
pub struct FormationPlan {
    config: FormationConfig,
    object: ConvexShape,
    object_heading_rad: f64,
    route: Vec<Vec2>,
    segments: Vec<Segment>,
    /// Obstacles inflated by a robot's radius plus clearance: the base of every transit plan.
    robot_grid: OccupancyGrid,
    standoff_m: f64,
    min_spacing_m: f64,
    formation_radius_m: f64,
}

impl FormationPlan {
    /// Plans the object's route from `object_pose` to `goal` on `grid` (its blocked cells and
    /// `obstacles` both count), inflated by the formation footprint: the object's bounding
    /// radius plus the standoff plus a robot's diameter plus clearance, so that the robots fit
    /// behind the object and around it wherever it goes.
    ///
    /// # Errors
    /// [`ManipulationError::InvalidParameter`] for a bad configuration,
    /// [`ManipulationError::FormationDoesNotFit`] when the robots do not fit across a face the
    /// route pushes, [`ManipulationError::NoObjectRoute`] and the inflation errors.
    pub fn new(
        grid: &OccupancyGrid,
        obstacles: &[StaticObstacle],
        object: &ConvexShape,
        object_pose: Pose2,
        goal: Vec2,
        config: FormationConfig,
    ) -> Result<Self, ManipulationError> {
        config.validate()?;
        let r = config.robot_radius_m();
        let cell_diag = grid.cell_size_m() * std::f64::consts::SQRT_2;
        // A slot must lie outside the object's inflated footprint even after snapping to a cell.
        let standoff_m = config
            .standoff_m
            .max(r - config.robot_half_extent_m + config.clearance_m + cell_diag);
        let min_spacing_m = 2.0 * r + config.clearance_m + cell_diag;
        let formation_radius_m =
            object.bounding_radius_m() + standoff_m + 2.0 * r + config.clearance_m;
        let planner_obs = planner_obstacles(obstacles);
        let object_grid = inflated(grid, &planner_obs, formation_radius_m)?;
        let route = object_route(
            &object_grid,
            object_pose.p_world,
            goal,
            config.turn_penalty_cells,
        )?;
        let segments: Vec<Segment> = route
            .windows(2)
            .filter_map(|w| {
                let d = w[1] - w[0];
                let len = d.length();
                (len > 0.0).then(|| Segment {
                    from: w[0],
                    to: w[1],
                    dir: d / len,
                    length_m: len,
                })
            })
            .collect();
        let robot_grid = inflated(grid, &planner_obs, r + config.clearance_m)?;
        let plan = Self {
            config,
            object: object.clone(),
            object_heading_rad: object_pose.heading_rad,
            route,
            segments,
            robot_grid,
            standoff_m,
            min_spacing_m,
            formation_radius_m,
        };
        // Every face the route pushes must hold the formation.
        for s in &plan.segments {
            plan.slots_at(&object_pose, s.dir)?;
        }
        Ok(plan)
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &FormationConfig {
        &self.config
    }

    /// The object's shape.
    #[must_use]
    pub fn object(&self) -> &ConvexShape {
        &self.object
    }

    /// Heading the object is meant to keep (its heading at planning time), rad.
    #[must_use]
    pub fn object_heading_rad(&self) -> f64 {
        self.object_heading_rad
    }

    /// Corner points of the route, start and goal included, m.
    #[must_use]
    pub fn route(&self) -> &[Vec2] {
        &self.route
    }

    /// The straight legs.
    #[must_use]
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The standoff in use, m (the configured one, or the grid's minimum when larger).
    #[must_use]
    pub fn standoff_m(&self) -> f64 {
        self.standoff_m
    }

    /// Smallest centre distance between adjacent slots, m (two robot radii, the clearance and a
    /// cell diagonal).
    #[must_use]
    pub fn min_spacing_m(&self) -> f64 {
        self.min_spacing_m
    }

    /// Radius of the disc the object's grid was inflated by, m.
    #[must_use]
    pub fn formation_radius_m(&self) -> f64 {
        self.formation_radius_m
    }

    /// The obstacle grid inflated for one robot (base of the transit plans).
    #[must_use]
    pub fn robot_grid(&self) -> &OccupancyGrid {
        &self.robot_grid
    }

    /// Slots for pushing along segment `segment` with the object at `object_pose`.
    ///
    /// # Errors
    /// [`ManipulationError::FormationDoesNotFit`]; an out-of-range segment gives the last one's.
    pub fn slots(
        &self,
        object_pose: &Pose2,
        segment: usize,
    ) -> Result<Vec<Slot>, ManipulationError> {
        let dir = self
            .segments
            .get(segment)
            .or(self.segments.last())
            .map_or(Vec2::X, |s| s.dir);
        self.slots_at(object_pose, dir)
    }

    fn slots_at(&self, object_pose: &Pose2, dir: Vec2) -> Result<Vec<Slot>, ManipulationError> {
        formation_slots(
            &self.object,
            object_pose,
            dir,
            &self.config,
            self.standoff_m,
            self.min_spacing_m,
        )
    }
}
