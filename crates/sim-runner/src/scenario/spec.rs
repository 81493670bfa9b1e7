//! The scenario data model, field by field as it is written in the file.

use magnav_core::{Vec2, units::um};
pub use planner_dstar::Connectivity;
use serde::{Deserialize, Serialize};

/// A point or size in micrometres, written `(x, y)`.
pub type Um2 = (f64, f64);

/// Converts an `(x, y)` in micrometres to metres.
#[must_use]
pub fn um2(p: Um2) -> Vec2 {
    Vec2::new(um(p.0), um(p.1))
}

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name; outputs go to `out/<name>/`.
    pub name: String,
    /// What the scenario shows, for people.
    #[serde(default)]
    pub description: String,
    /// The coils.
    pub coil_system: CoilSystemSpec,
    /// The robots, at least one.
    pub robots: Vec<RobotSpec>,
    /// Static obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Obstacles that move along a timed path.
    #[serde(default)]
    pub moving_obstacles: Vec<MovingObstacleSpec>,
    /// The grid planner.
    pub planner: PlannerSpec,
    /// How robots share the workspace: each plans alone (the seed), or one joint plan.
    #[serde(default)]
    pub coordination: Coordination,
    /// The tracking controller.
    #[serde(default)]
    pub controller: ControllerSpec,
    /// The current allocator.
    #[serde(default)]
    pub allocator: AllocatorSpec,
    /// Loop rates.
    #[serde(default)]
    pub rates: RatesSpec,
    /// How the reference moves along the planned path.
    #[serde(default)]
    pub reference: ReferenceSpec,
    /// The camera model.
    #[serde(default)]
    pub tracker: TrackerSpec,
    /// A passive object the robots push to its goal as a formation (seed Fig. 9); the robots'
    /// own goals are then unused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object: Option<super::object::ObjectSpec>,
    /// Seed of every random stream (ChaCha8).
    #[serde(default)]
    pub seed: u64,
    /// Simulated time, s.
    pub duration_s: f64,
}

/// The coil system: a built-in with optional overrides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum CoilSystemSpec {
    /// Four 250-turn coils around a 15.24 mm workspace (seed section 6).
    FourCoil {
        /// Current limit per coil, A (default 5).
        #[serde(default)]
        max_current_a: Option<f64>,
    },
    /// A planar array of microcoils (seed section 6: 8 x 8, 10 turns, 1 A).
    MicrocoilArray {
        /// Rows of coils (along y).
        rows: u32,
        /// Columns of coils (along x).
        cols: u32,
        /// Centre-to-centre distance, um (default 500).
        #[serde(default)]
        pitch_um: Option<f64>,
        /// Current limit per coil, A (default 1).
        #[serde(default)]
        max_current_a: Option<f64>,
    },
}

/// The two robots of the seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RobotKind {
    /// 450 x 150 x 50.5 um SU-8 with a 500 nm nickel film: soft-magnetic, for the 4-coil system.
    NickelSu8,
    /// 300 x 300 x 250 um bonded NdFeB: a hard magnet magnetised along -z, for the microcoil array.
    NdFeB,
}

/// One robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Name in outputs.
    pub name: String,
    /// Body and magnet.
    pub kind: RobotKind,
    /// Start position, um.
    pub start_um: Um2,
    /// Start heading, degrees counter-clockwise from +x.
    #[serde(default)]
    pub heading_deg: f64,
    /// Goals visited in order, um (at least one).
    pub goals_um: Vec<Um2>,
}

/// A static obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ObstacleSpec {
    /// An axis-aligned rectangle given by two corners, um.
    Rect {
        /// Lower-left corner, um.
        min_um: Um2,
        /// Upper-right corner, um.
        max_um: Um2,
    },
    /// A convex polygon, counter-clockwise vertices, um.
    Polygon {
        /// The vertices, um.
        points_um: Vec<Um2>,
    },
}

/// An obstacle that moves: a rectangle whose centre follows timed waypoints (linear in between).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingObstacleSpec {
    /// Width and height, um.
    pub size_um: Um2,
    /// `(t_s, x_um, y_um)` of the centre, increasing in time.
    pub path: Vec<(f64, f64, f64)>,
}

/// The planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSpec {
    /// Moves allowed.
    pub connectivity: Connectivity,
    /// Cell size, um. On a microcoil array, the pitch puts every cell centre between four coils.
    pub cell_um: f64,
    /// Obstacles are inflated by this margin, um (default: the robot's bounding radius).
    #[serde(default)]
    pub inflation_um: Option<f64>,
    /// A robot plans around every cell whose centre is closer than this to another robot, um.
    /// Default: touching distance (the two bounding radii) on the 4-coil system; 1.5 cells on
    /// a microcoil array, which keeps robots two cells apart: two NdFeB robots one pitch apart
    /// repel with ~6 uN, five times what the coils can push, and at two pitches with ~0.4 uN.
    #[serde(default)]
    pub separation_um: Option<f64>,
}

/// How the robots' paths are made.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum Coordination {
    /// The seed: every robot plans with D* Lite and sees the others as moving obstacles. Robots
    /// can block each other's goals or meet head-on (deadlock) and nothing resolves it.
    #[default]
    Independent,
    /// One joint plan on the planner's lattice (LaCAM, complete), executed through an action
    /// dependency graph: a robot enters a cell only after the robots scheduled there before it
    /// have left, so late or early robots never collide and never deadlock.
    Mapf(MapfSpec),
}

/// Settings of the joint plan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MapfSpec {
    /// Smallest Chebyshev distance between two robots, cells (default: 2 on a microcoil array,
    /// where neighbouring robots repel with several times what the coils can push; else 1).
    #[serde(default)]
    pub separation_cells: Option<u32>,
    /// Time budget of the solver, s (default 2).
    #[serde(default)]
    pub time_limit_s: Option<f64>,
    /// The solver (default `Lacam`: complete, first solution; `LacamStar` improves it for the
    /// whole time budget; `Pibt` and `Prioritized` are incomplete).
    #[serde(default)]
    pub solver: Option<coordinator::Solver>,
}

/// The controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub enum ControllerSpec {
    /// Gains picked from the robot's drag and the control rate.
    #[default]
    Auto,
    /// The seed's PI (Eq. 7).
    Pi {
        /// Proportional gain, N/m.
        kp_n_per_m: f64,
        /// Integral gain, N/(m s).
        ki_n_per_m_s: f64,
    },
    /// PID.
    Pid {
        /// Proportional gain, N/m.
        kp_n_per_m: f64,
        /// Integral gain, N/(m s).
        ki_n_per_m_s: f64,
        /// Derivative gain, N s/m.
        kd_n_s_per_m: f64,
    },
}

/// The current allocator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum AllocatorSpec {
    /// Minimum power, exact, bounded (the default).
    #[default]
    MinPower,
    /// Scale the demands down rather than bend them when the coils saturate.
    DirectionPreserving,
    /// Least squares with a power penalty: always answers, trades force accuracy for current.
    Regularised,
}

/// Loop rates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RatesSpec {
    /// Control and allocation rate, Hz (seed: 100).
    #[serde(default = "default_control_hz")]
    pub control_hz: f64,
    /// Replanning rate, Hz (seed: 50).
    #[serde(default = "default_planner_hz")]
    pub planner_hz: f64,
    /// Physics substeps per control tick.
    #[serde(default = "default_substeps")]
    pub substeps: u32,
}

fn default_control_hz() -> f64 {
    100.0
}
fn default_planner_hz() -> f64 {
    50.0
}
fn default_substeps() -> u32 {
    10
}

impl Default for RatesSpec {
    fn default() -> Self {
        Self {
            control_hz: default_control_hz(),
            planner_hz: default_planner_hz(),
            substeps: default_substeps(),
        }
    }
}

/// The camera model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerSpec {
    /// Standard deviation of the position noise, um (seed: 20).
    #[serde(default = "default_noise_um")]
    pub noise_um: f64,
}

fn default_noise_um() -> f64 {
    20.0
}

impl Default for TrackerSpec {
    fn default() -> Self {
        Self {
            noise_um: default_noise_um(),
        }
    }
}

/// The moving reference the controller tracks: a point a short lead ahead of the robot's
/// projection on its planned path, moving at a cruise speed. Tracking the next cell centre
/// instead asks for a whole cell of error at once, which at these drag levels means metres per
/// second and overshoot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    /// Cruise speed along the path, um/s.
    #[serde(default = "default_speed_um_s")]
    pub speed_um_s: f64,
    /// Lead of the reference ahead of the robot's projection on the path, um.
    #[serde(default = "default_lead_um")]
    pub lead_um: f64,
}

fn default_speed_um_s() -> f64 {
    500.0
}
fn default_lead_um() -> f64 {
    100.0
}

impl Default for ReferenceSpec {
    fn default() -> Self {
        Self {
            speed_um_s: default_speed_um_s(),
            lead_um: default_lead_um(),
        }
    }
}
