//! Microrobot dynamics and position controllers for magnav.
//!
//! Two halves that meet in the closed loop:
//! - the **dynamics model** the simulated world steps: a layered cuboid body
//!   ([`RobotBody`]: mass, inertia, buoyant weight) in a fluid ([`Fluid`]), with drag
//!   ([`DragModel`]: Stokes with a wall correction by default, the seed's flat-plate Eq. 12 as
//!   an opt-in), Coulomb friction with stiction ([`Friction`]), and an exact exponential
//!   integrator with substeps ([`RobotDynamics::step`]);
//! - the **controllers** of the [`magnav_core::Controller`] seam: the seed's PI (Eq. 7) and a PID,
//!   both with saturation, anti-windup, feed-forward and a measurement filter
//!   ([`PidController`]), and a helper that picks starting gains ([`suggest_gains`]).
//!
//! Formulas and validity ranges are in `docs/dynamics.md`.
//!
//! ```
//! use controller::{AppliedLoads, DynamicsConfig, RobotDynamics, Friction};
//! use magnav_core::{RobotState, Vec3};
//!
//! let mut config = DynamicsConfig::four_coil_robot();
//! config.friction = Friction::NONE;
//! let robot = RobotDynamics::new(config)?;
//! // Inertia matters for milliseconds only: the robot is overdamped at a 10 ms control period.
//! assert!(robot.inertial_time_s() < 0.01);
//!
//! // A constant 10 nN push for 1 s reaches the terminal speed F / gamma.
//! let loads = AppliedLoads { force_world: Vec3::new(10e-9, 0.0, 0.0), torque_z: 0.0 };
//! let mut state = RobotState::default();
//! for _ in 0..100 {
//!     state = robot.step(&state, &loads, 0.01, 4)?;
//! }
//! let terminal = 10e-9 / robot.drag().stokes_n_s_per_m();
//! assert!((state.v_world.x - terminal).abs() < 1e-9 * terminal);
//! # Ok::<(), controller::DynamicsError>(())
//! ```

mod body;
mod drag;
mod dynamics;
mod error;
mod filter;
mod friction;
mod gains;
mod loads;
mod material;
mod pid;

pub use body::{Layer, RobotBody};
pub use drag::{
    BLASIUS_RE_MAX, BLASIUS_RE_MIN, Drag, DragEval, DragModel, ResolvedDrag,
    SCHILLER_NAUMANN_RE_MAX, ShapeFactor, WallCorrection, rotational_wall_factor,
    translational_wall_factor,
};
pub use dynamics::{DynamicsConfig, Integrator, RobotDynamics, StepReport};
pub use error::DynamicsError;
pub use filter::{AlphaBeta, AlphaBetaFilter};
pub use friction::Friction;
pub use gains::{PlantModel, suggest_config, suggest_gains};
pub use loads::{AppliedLoads, magnetic_torque_z};
pub use material::{Fluid, NDFEB_DENSITY_KG_M3, NICKEL_DENSITY_KG_M3, SU8_DENSITY_KG_M3};
pub use pid::{AntiWindup, FeedForward, MeasurementFilter, PidConfig, PidController, PidGains};
