//! Formation pushing: slots around the object, the object's route on the grid inflated by the
//! formation footprint, robot transit paths and the state machine that steps through them.
//!
//! Pushing with frictionless contacts moves the object along the pushed face's normal, so the
//! route is axis-aligned (an axis-aligned object keeps pushing a face, never a corner) with few
//! turns, and the object's heading is the steering input: all robots press on the back face,
//! spread across it (contacts far apart resist rotation best), and a heading error is corrected
//! by pressing deeper on one side (torque -s F for a push F at lateral offset s); a lateral
//! error from the route line shifts the heading set-point. At each turn the robots back off
//! straight, travel one at a time (the others hold still, so a planned path cannot be crossed)
//! around the object's inflated footprint to the new pre-contact slots, and push again.

mod config;
mod controller;
mod follower;
mod plan;
mod regain;
mod route;
mod slots;

pub use config::FormationConfig;
pub use controller::{FormationController, FormationUpdate, Phase};
pub use follower::PathFollower;
pub use plan::{FormationPlan, Segment};
pub use route::{inflated, object_route, planner_obstacles, robot_path};
pub use slots::{Slot, formation_slots};
