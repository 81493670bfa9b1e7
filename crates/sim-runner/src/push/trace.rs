//! What a formation push records: the object's metrics for `summary.json`, its trace for
//! `object.csv` and the plan for the figure.

use magnav_core::Vec2;
use serde::{Deserialize, Serialize};

/// The pushed object's results in `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectSummary {
    /// The object ended within the position and heading tolerances of its goal.
    pub success: bool,
    /// Distance of the final centroid from the goal, m.
    pub final_error_m: f64,
    /// Final heading error against the goal heading, rad.
    pub final_heading_error_rad: f64,
    /// RMS distance of the object's centroid from its planned route while it was pushed, m.
    pub path_rmse_m: f64,
    /// Time the formation declared the object delivered, s (none if it never did).
    pub completion_time_s: Option<f64>,
    /// Largest distance of an engaged pusher from its touching slot while pushing, m.
    pub max_formation_error_m: f64,
    /// Times an engaged pusher lost contact with the object while its segment was pushed.
    pub contact_loss_events: u32,
    /// Robot-obstacle contacts begun (any is a failure).
    pub robot_obstacle_collisions: usize,
    /// Robot-robot contacts begun.
    pub robot_robot_collisions: usize,
    /// Object-obstacle contacts begun.
    pub object_obstacle_contacts: usize,
    /// Turns of the object's route.
    pub route_turns: usize,
    /// Length of the object's route, m.
    pub route_length_m: f64,
    /// Simulated time in each phase (approach, push, reorient, done), s.
    pub phase_time_s: [f64; 4],
    /// Deepest overlap of any two shapes after a contact step, m.
    pub max_penetration_m: f64,
}

/// One row of `object.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectRow {
    /// Time, s.
    pub t_s: f64,
    /// Centroid, m.
    pub x_m: f64,
    /// Centroid, m.
    pub y_m: f64,
    /// Heading, rad.
    pub heading_rad: f64,
}

/// The object's trace and plan, for figures.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PushTrace {
    /// The object's pose per tick.
    pub rows: Vec<ObjectRow>,
    /// The object's footprint, body frame, m.
    pub outline: Vec<Vec2>,
    /// Corner points of the planned route, m.
    pub route: Vec<Vec2>,
    /// The touching slots of each pushed segment when its push began: (segment, slot per robot).
    pub slots: Vec<(usize, Vec<Vec2>)>,
}
