//! The shared vocabulary of magnav and the traits at the seams between its stages.
//!
//! magnav navigates magnetic microrobots: a planner ([`Planner`]) finds a collision-free path, a
//! controller ([`Controller`]) turns the tracking error into a force demand, a field model
//! ([`FieldModel`]) says how much force each coil makes per ampere, an allocator
//! ([`CurrentAllocator`]) finds the coil currents, and a driver ([`CoilDriver`]) applies them while a
//! tracker ([`Tracker`]) reports where the robots are. This crate holds only the plain data that
//! crosses those seams and the traits themselves; every stage lives in its own crate.
//!
//! Units are SI everywhere (m, s, A, T, T/m, N, kg, A/m, A m^2) and every number is `f64`.
//! Variable names carry their frame (`p_world`, `world_from_coil`).
//!
//! ```
//! use magnav_core::{Actuation, RowKind, Vec3, units::um};
//!
//! // Two coils; coil 0 pushes +x with 1 uN per ampere, coil 1 pushes -x with 0.5 uN per ampere.
//! let mut a = Actuation::zeros(vec![RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ], 2);
//! a.set(RowKind::ForceX, 0, 1e-6);
//! a.set(RowKind::ForceX, 1, -0.5e-6);
//! let f = a.apply(&[0.2, -0.4]);
//! assert!((f[0] - 0.4e-6).abs() < 1e-18);
//! assert_eq!(a.force_per_ampere(0), Vec3::new(1e-6, 0.0, 0.0));
//! assert_eq!(um(450.0), 450e-6);
//! ```

mod actuation;
mod allocation;
mod control;
mod field;
mod geometry;
mod hardware;
mod limits;
mod planner;
pub mod units;

pub use actuation::{Actuation, RowKind};
pub use allocation::{
    AllocError, Allocation, AllocationOutcome, AllocationRequest, CurrentAllocator, RobotDemand,
};
pub use control::{ControlError, ControlInput, ControlOutput, Controller};
pub use field::{FieldError, FieldModel, FieldSample};
pub use geometry::{Mat3, Pose2, RobotState, Vec2, Vec3};
pub use hardware::{CoilDriver, DriverStatus, HardwareError, Observation, Tracker};
pub use limits::CoilLimits;
pub use planner::{Cell, CellChange, PlanError, PlanStats, Planner};
