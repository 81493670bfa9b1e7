//! The bodies, robots and obstacles the contact solver moves.

use magnav_core::{Pose2, Vec2};
use serde::{Deserialize, Serialize};

use crate::body::{BodyState, PassiveBody};
use crate::contact::{ContactPoint, Other, pair_contacts};
use crate::error::{ManipulationError, non_negative, positive};
use crate::friction::Mobility;
use crate::shape::ConvexShape;

/// What a movable body is (the solver treats both alike; the tag is for reports).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BodyKind {
    /// A passive object.
    Passive,
    /// A robot, driven by an applied (magnetic) force.
    Robot,
}

/// One movable body in the overdamped model: shape, state, drag, substrate friction and the
/// external load held over a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverBody {
    /// Passive object or robot.
    pub kind: BodyKind,
    /// Footprint, body frame (origin at the centroid), m.
    pub shape: ConvexShape,
    /// Pose and the velocities of the last substep (they decide static vs kinetic friction).
    pub state: BodyState,
    /// Translational drag, N s/m.
    pub drag_n_s_per_m: f64,
    /// Rotational drag, N m s/rad.
    pub rotational_drag_n_m_s: f64,
    /// Normal load on the substrate, N (for a robot: buoyant weight minus the magnetic F_z).
    pub normal_load_n: f64,
    /// Static friction coefficient.
    pub mu_static: f64,
    /// Kinetic friction coefficient.
    pub mu_kinetic: f64,
    /// External in-plane force, world, N (a robot's magnetic force; zero for a passive body).
    pub applied_force_n: Vec2,
    /// External torque about +z, N m.
    pub applied_torque_n_m: f64,
}

impl SolverBody {
    /// A passive body at `state` with no external load.
    #[must_use]
    pub fn passive(body: &PassiveBody, state: BodyState) -> Self {
        Self {
            kind: BodyKind::Passive,
            shape: body.shape.clone(),
            state,
            drag_n_s_per_m: body.drag_n_s_per_m,
            rotational_drag_n_m_s: body.rotational_drag_n_m_s,
            normal_load_n: body.normal_load_n(),
            mu_static: body.mu_static,
            mu_kinetic: body.mu_kinetic,
            applied_force_n: Vec2::ZERO,
            applied_torque_n_m: 0.0,
        }
    }

    /// A robot with its footprint, drag (the controller crate's Stokes gamma and gamma_r),
    /// normal load and friction, at `state`, with no load yet.
    #[must_use]
    pub fn robot(
        shape: ConvexShape,
        state: BodyState,
        drag_n_s_per_m: f64,
        rotational_drag_n_m_s: f64,
        normal_load_n: f64,
        mu_static: f64,
        mu_kinetic: f64,
    ) -> Self {
        Self {
            kind: BodyKind::Robot,
            shape,
            state,
            drag_n_s_per_m,
            rotational_drag_n_m_s,
            normal_load_n,
            mu_static,
            mu_kinetic,
            applied_force_n: Vec2::ZERO,
            applied_torque_n_m: 0.0,
        }
    }

    /// Checks the parameters and the state.
    ///
    /// # Errors
    /// [`ManipulationError::InvalidParameter`] or [`ManipulationError::NonFinite`].
    pub fn validate(&self) -> Result<(), ManipulationError> {
        positive("drag_n_s_per_m", self.drag_n_s_per_m)?;
        positive("rotational_drag_n_m_s", self.rotational_drag_n_m_s)?;
        non_negative("normal_load_n", self.normal_load_n)?;
        non_negative("mu_static", self.mu_static)?;
        non_negative("mu_kinetic", self.mu_kinetic)?;
        if self.mu_kinetic > self.mu_static {
            return Err(ManipulationError::InvalidParameter {
                name: "mu_kinetic",
                value: self.mu_kinetic,
                why: "must not exceed mu_static",
            });
        }
        let s = &self.state;
        if !(s.pose.is_finite() && s.v_world.is_finite() && s.omega_rad_s.is_finite()) {
            return Err(ManipulationError::NonFinite { what: "body state" });
        }
        if !(self.applied_force_n.is_finite() && self.applied_torque_n_m.is_finite()) {
            return Err(ManipulationError::NonFinite {
                what: "applied load",
            });
        }
        Ok(())
    }

    pub(crate) fn mobility(&self) -> Mobility {
        Mobility {
            c_t: self.drag_n_s_per_m,
            c_r: self.rotational_drag_n_m_s,
            rho: self.shape.mean_radius_m(),
        }
    }
}

/// A fixed convex obstacle (a wall, a post), world pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StaticObstacle {
    /// Shape in its own frame, m.
    pub shape: ConvexShape,
    /// Where it is.
    pub pose: Pose2,
}

impl StaticObstacle {
    /// An axis-aligned box from its lower-left and upper-right corners, m.
    ///
    /// # Errors
    /// [`ManipulationError::DegenerateShape`] for an empty box.
    pub fn aabb(lo: Vec2, hi: Vec2) -> Result<Self, ManipulationError> {
        let size = hi - lo;
        Ok(Self {
            shape: ConvexShape::rectangle(size.x, size.y)?,
            pose: Pose2::new(0.5 * (lo + hi), 0.0),
        })
    }

    /// The obstacle in the planner crate's form (for grid inflation).
    #[must_use]
    pub fn to_planner(&self) -> planner_dstar::Obstacle {
        planner_dstar::Obstacle {
            world_from_shape: crate::contact::parry_pose(&self.pose),
            shape: parry2d_f64::shape::SharedShape::new(self.shape.polygon().clone()),
        }
    }
}

/// Everything the contact solver moves or collides with.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ContactWorld {
    /// Movable bodies: passive objects and robots.
    pub bodies: Vec<SolverBody>,
    /// Static obstacles.
    pub obstacles: Vec<StaticObstacle>,
}

impl ContactWorld {
    /// Every contact point closer than `margin_m` (body-body pairs once, with the lower index on
    /// side a; body-obstacle pairs with the body on side a).
    #[must_use]
    pub fn contacts(&self, margin_m: f64) -> Vec<ContactPoint> {
        let mut out = Vec::new();
        for (i, a) in self.bodies.iter().enumerate() {
            for (j, b) in self.bodies.iter().enumerate().skip(i + 1) {
                pair_contacts(
                    &a.shape,
                    &a.state.pose,
                    &b.shape,
                    &b.state.pose,
                    (i, Other::Body(j)),
                    margin_m,
                    &mut out,
                );
            }
            for (k, o) in self.obstacles.iter().enumerate() {
                pair_contacts(
                    &a.shape,
                    &a.state.pose,
                    &o.shape,
                    &o.pose,
                    (i, Other::Obstacle(k)),
                    margin_m,
                    &mut out,
                );
            }
        }
        out
    }

    /// The deepest penetration between any two shapes, m (0 when nothing overlaps).
    #[must_use]
    pub fn max_penetration_m(&self) -> f64 {
        self.contacts(0.0)
            .iter()
            .map(|c| -c.distance_m)
            .fold(0.0, f64::max)
    }
}
