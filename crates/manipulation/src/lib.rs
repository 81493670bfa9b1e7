//! Coordinated manipulation for magnav: a passive (non-magnetic) body, a quasi-static overdamped
//! contact solver between robots, objects and obstacles on parry2d-f64, and the formation that
//! pushes an object along a planned route (seed Fig. 9).
//!
//! # The contact model
//!
//! At the robots' Reynolds numbers (0.03-4) and inertial times (1-14 ms) against contact
//! durations of seconds, each body moves at the velocity where its loads balance (overdamped):
//! for body i with generalised velocity V_i = (v_i, omega_i) and drag D_i = diag(c_t, c_t, c_r),
//!
//! ```text
//! D_i V_i = W_i + sum_c J_ci^T lambda_c + f_i          (force and torque balance)
//! ```
//!
//! with W_i the applied wrench (a robot's magnetic force), lambda_c >= 0 the normal force of
//! contact c (frictionless between bodies) and f_i the substrate's Coulomb friction. Over a
//! substep h every contact (signed distance d_c, normal n_c from body a to body b, lever arms
//! r_a, r_b) obeys the linear complementarity condition
//!
//! ```text
//! 0 <= lambda_c   _|_   d_c + h J_c V >= 0,     J_c V = n.(v_b + omega_b x r_b - v_a - omega_a x r_a)
//! ```
//!
//! (no overlap after the substep; a force only while touching). Friction has an ellipsoidal
//! limit surface: with u = (v, rho omega), rho the footprint's mean radius,
//!
//! ```text
//! |(f, tau_f / rho)| <= mu N;  u = 0 when the load is inside it (stiction), else f = -mu N u/|u|
//! ```
//!
//! so a body's velocity is the minimiser of 1/2 u^T D u - g^T u + mu N |u| (module `friction`).
//! mu = mu_s for a resting body (break-loose test), mu_k once it slides. The LCP is solved by
//! projected Gauss-Seidel on lambda (coordinate ascent on the concave dual), each coordinate step
//! 1 / (J D^-1 J^T); substeps are cut so that no point moves more than
//! [`SolverConfig::max_displacement_m`] and no body turns more than
//! [`SolverConfig::max_rotation_rad`], and every pair closer than twice that displacement enters as
//! a (speculative) contact: nothing tunnels. See `docs/physics.md`, "Contact and passive bodies".
//!
//! # Robots in the solve
//!
//! Robots are bodies of the same overdamped model (their Stokes gamma, gamma_r, normal load and
//! friction from the controller crate), driven by `applied_force_n` / `applied_torque_n_m`:
//! one [`QuasiStaticSolver::step`] returns new poses for everything, robots included, and the
//! time-averaged contact force and torque on every body ([`StepReport::contact_force_n`],
//! [`StepReport::pair_forces`]). A runner that must keep robot inertia may instead integrate the
//! robots itself with those contact forces added to their loads, but then non-penetration of
//! robots is no longer enforced by the solver; the overdamped robots are the supported mode.
//!
//! # How a runner calls this crate each control tick
//!
//! 1. Once: build a [`FormationPlan`] (grid, [`StaticObstacle`]s, the object's
//!    [`ConvexShape`], its start pose, goal, [`FormationConfig`]) and a
//!    [`FormationController`]; a [`ContactWorld`] with the object ([`SolverBody::passive`]),
//!    one [`SolverBody::robot`] per robot and the obstacles; a [`QuasiStaticSolver`].
//! 2. Each tick: `controller.update(&object_pose, &robot_positions)` gives a reference per
//!    robot and the [`Phase`]; the robots' position controllers turn references into force
//!    demands, the allocator into currents.
//! 3. Each physics substep (or once per tick): set each robot body's `applied_force_n` (the
//!    magnetic in-plane force at its current pose), `applied_torque_n_m` (m x B) and
//!    `normal_load_n` (buoyant weight minus F_z), call `solver.step(&mut world, h)`, read back
//!    the poses, velocities and contact forces, and feed the trackers from the new poses.
//! 4. [`metrics::PushMetrics::record`] per tick, with [`metrics::in_contact`] from the report,
//!    gives the path RMSE, formation error and contact-loss events.
//!
//! # Example: a robot pushes a free body
//!
//! ```
//! use magnav_core::{Pose2, Vec2};
//! use manipulation::{BodyState, ContactWorld, ConvexShape, QuasiStaticSolver, SolverBody,
//!     SolverConfig};
//!
//! let square = ConvexShape::rectangle(300e-6, 300e-6)?;
//! let at = |x: f64| BodyState { pose: Pose2::new(Vec2::new(x, 0.0), 0.0), ..Default::default() };
//! let mut robot = SolverBody::robot(square.clone(), at(0.0), 1e-5, 1e-11, 1e-6, 0.3, 0.15);
//! robot.applied_force_n = Vec2::new(1e-6, 0.0);
//! let object = SolverBody::robot(square, at(300e-6), 2e-5, 1e-11, 2e-6, 0.3, 0.15);
//! let mut world = ContactWorld { bodies: vec![robot, object], obstacles: vec![] };
//! let solver = QuasiStaticSolver::new(SolverConfig::default())?;
//! let report = solver.step(&mut world, 0.01)?;
//! assert!(report.max_penetration_m < 1e-9);
//! // Together at (F - mu_k (N_r + N_o)) / (c_r + c_o) = 0.55e-6 / 3e-5 m/s.
//! let v = world.bodies[1].state.v_world.x;
//! assert!((v - 0.55e-6 / 3e-5).abs() < 1e-6 * v);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod body;
mod contact;
mod error;
pub mod formation;
mod friction;
pub mod metrics;
mod shape;
mod solver;
mod world;

pub use body::{BodyState, PassiveBody, WATER_DENSITY_KG_M3};
pub use contact::{ContactPoint, Other};
pub use error::ManipulationError;
pub use formation::{FormationConfig, FormationController, FormationPlan, FormationUpdate, Phase};
pub use shape::ConvexShape;
pub use solver::{PairForce, QuasiStaticSolver, SolverConfig, StepReport};
pub use world::{BodyKind, ContactWorld, SolverBody, StaticObstacle};
