//! The passive object of a formation push (seed Fig. 9), as the scenario file states it.

use serde::{Deserialize, Serialize};

use super::spec::Um2;

/// A non-magnetic object that a formation of robots pushes from its start to its goal.
///
/// The formation translates the object along an axis-aligned route and holds its heading, so
/// the goal heading is the start heading (checked by `validate`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Footprint, centred on its area centroid.
    pub shape: ObjectShape,
    /// Height of the prism, um.
    pub thickness_um: f64,
    /// Density, kg/m^3 (default SU-8, 1190); give this or `mass_mg`, not both.
    #[serde(default)]
    pub density_kg_m3: Option<f64>,
    /// Mass, mg; give this or `density_kg_m3`, not both.
    #[serde(default)]
    pub mass_mg: Option<f64>,
    /// Static friction coefficient against the floor (default 0.3, the seed's Table 1).
    #[serde(default = "default_mu_static")]
    pub mu_static: f64,
    /// Kinetic friction coefficient (default 0.15).
    #[serde(default = "default_mu_kinetic")]
    pub mu_kinetic: f64,
    /// Thickness of the liquid film the object slides on, um (default 1, as the robots'):
    /// translational drag mu A / gap, rotational mu J / gap.
    #[serde(default = "default_film_gap_um")]
    pub film_gap_um: f64,
    /// Start position of the centroid, um.
    pub start_um: Um2,
    /// Start heading, degrees counter-clockwise from +x.
    #[serde(default)]
    pub start_heading_deg: f64,
    /// Goal position of the centroid, um.
    pub goal_um: Um2,
    /// Goal heading, degrees (default: the start heading, which the formation holds).
    #[serde(default)]
    pub goal_heading_deg: Option<f64>,
    /// When the object counts as delivered.
    #[serde(default)]
    pub tolerance: ObjectTolerance,
    /// How the robots push.
    #[serde(default)]
    pub formation: FormationSpec,
}

/// The object's footprint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ObjectShape {
    /// A rectangle, `(length along x, width along y)` at heading 0, um.
    Rect {
        /// Side lengths, um.
        size_um: Um2,
    },
    /// A convex polygon, counter-clockwise vertices in the body frame, um (re-centred on its
    /// area centroid).
    Polygon {
        /// The vertices, um.
        points_um: Vec<Um2>,
    },
}

/// Goal tolerances of the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectTolerance {
    /// Distance of the centroid from the goal, um (default 150).
    #[serde(default = "default_position_um")]
    pub position_um: f64,
    /// Heading error, degrees (default 5).
    #[serde(default = "default_heading_deg")]
    pub heading_deg: f64,
}

impl Default for ObjectTolerance {
    fn default() -> Self {
        Self {
            position_um: default_position_um(),
            heading_deg: default_heading_deg(),
        }
    }
}

/// Formation options (the rest of `manipulation::FormationConfig` keeps its defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationSpec {
    /// Gap between a robot and the face at its pre-contact slot, um (default 150; raised by the
    /// plan when the grid needs more).
    #[serde(default = "default_standoff_um")]
    pub standoff_um: f64,
    /// How far inside the face a pushing robot's reference lies, um (default 100).
    #[serde(default = "default_push_depth_um")]
    pub push_depth_um: f64,
    /// Force of each pusher at the nominal depth, uN (default 0.6): the pushers' proportional
    /// gain is this over the depth.
    #[serde(default = "default_push_force_un")]
    pub push_force_un: f64,
    /// Extra clearance in every planned path, um (default 50).
    #[serde(default = "default_clearance_um")]
    pub clearance_um: f64,
    /// A robot within this of a transit target has arrived, um (default 40: twice the filtered
    /// tracker's error at the seed's 20 um noise).
    #[serde(default = "default_arrive_um")]
    pub arrive_tolerance_um: f64,
    /// Cost of a turn of the object's route, in planner cells (default 40).
    #[serde(default = "default_turn_penalty")]
    pub turn_penalty_cells: u32,
    /// Smallest centre distance a travelling robot keeps from the holding ones, um (default
    /// 900: two NdFeB robots repel with ~0.6 uN there, ~6 uN at 500 um).
    #[serde(default = "default_separation_um")]
    pub separation_um: f64,
}

impl Default for FormationSpec {
    fn default() -> Self {
        Self {
            standoff_um: default_standoff_um(),
            push_depth_um: default_push_depth_um(),
            push_force_un: default_push_force_un(),
            clearance_um: default_clearance_um(),
            arrive_tolerance_um: default_arrive_um(),
            turn_penalty_cells: default_turn_penalty(),
            separation_um: default_separation_um(),
        }
    }
}

fn default_mu_static() -> f64 {
    0.3
}
fn default_mu_kinetic() -> f64 {
    0.15
}
fn default_film_gap_um() -> f64 {
    1.0
}
fn default_position_um() -> f64 {
    150.0
}
fn default_heading_deg() -> f64 {
    5.0
}
fn default_standoff_um() -> f64 {
    150.0
}
fn default_push_depth_um() -> f64 {
    100.0
}
fn default_push_force_un() -> f64 {
    0.6
}
fn default_clearance_um() -> f64 {
    50.0
}
fn default_arrive_um() -> f64 {
    40.0
}
fn default_separation_um() -> f64 {
    900.0
}
fn default_turn_penalty() -> u32 {
    40
}
