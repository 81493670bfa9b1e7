//! Exact magnetic fields, gradients, forces and torques of circular coils and magnets.
//!
//! `magfield` is the physics every other magnav stage stands on: the flux density B and its full
//! gradient dB_i/dx_j of filamentary circular loops ([`CircularLoop`]) and planar microcoils
//! ([`PlanarSpiral`], concentric turns), per ampere, from the closed form in complete elliptic
//! integrals; sets of independently driven coils ([`CoilSet`], a [`magnav_core::FieldModel`]);
//! and magnets (point dipole or volume-integrated cuboid, hard or soft) with the force
//! `F = (m . grad) B`, the torque `m x B`, the linear map from coil currents to both
//! ([`actuation`], error-controlled to the magnet's [`Magnet::tolerance`]; [`actuation_volume`] is
//! the brute-force reference; [`CoilSet::with_field_tables`] tabulates each distinct coil
//! geometry once, with a checked error bound, for about an eighth of the cost, and
//! [`CoilSet::with_column_tables`] tabulates a rigid magnet's whole face-integrated column over
//! its offset and heading, for a few dozen multiply-adds a coil; coils far from
//! the magnet are cut off -- their point dipole on the magnet's moment, or zero, under a rigorous
//! bound -- so the cost follows the number of near coils, not the array's size;
//! [`actuation_every_coil`] is the uncut reference) and magnet-magnet interaction. See
//! `docs/physics.md` for the formulas.
//!
//! ```
//! use magfield::CircularLoop;
//! use magnav_core::{Vec3, units::MU0};
//!
//! // A 1 mm, 10-turn loop in the xy plane; on its axis B_z = mu0 N I R^2 / (2 (R^2 + z^2)^1.5).
//! let coil = CircularLoop::new(Vec3::ZERO, Vec3::Z, 1e-3, 10.0)?;
//! let s = coil.field_per_ampere(Vec3::new(0.0, 0.0, 0.5e-3))?;
//! let exact = MU0 * 10.0 * 1e-6 / (2.0 * (1.25e-6f64).powf(1.5));
//! assert!((s.b.z - exact).abs() < 1e-14 * exact);
//! // Free space: the gradient is symmetric and traceless.
//! let trace = s.grad.x_axis.x + s.grad.y_axis.y + s.grad.z_axis.z;
//! assert!(trace.abs() < 1e-12 * s.grad.z_axis.z.abs());
//! # Ok::<(), magnav_core::FieldError>(())
//! ```

mod axisymmetric;
mod circular_loop;
mod coil_index;
mod coil_set;
mod column_table;
pub mod elliptic;
mod frame;
mod series;
mod spiral;
#[cfg(test)]
mod test_rng;

pub use axisymmetric::ON_WIRE_RELATIVE_DISTANCE;
pub use circular_loop::{CircularLoop, LoopSpec, MAX_COIL_RADIUS_M};
pub use coil_set::{Coil, CoilSet};
pub use column_table::{COLUMN_TABLE_SAFETY, ColumnTableReport, REFERENCE_TOLERANCE};
pub use frame::CoilFrame;
pub use spiral::{PlanarSpiral, SpiralSpec};
mod actuation;
mod adaptive;
mod cutoff;
mod dipole;
mod field_table;
mod interaction;
mod magnet;
mod multipole;
pub mod quadrature;

pub use actuation::{
    Wrench, WrenchColumns, actuation, actuation_every_coil, actuation_into, actuation_rows_into,
    actuation_volume, wrench, wrench_every_coil, wrench_volume,
};
pub use adaptive::SCALE_SAFETY;
pub use dipole::{dipole_dipole_force, dipole_dipole_torque, dipole_dipole_wrench, dipole_field};
pub use field_table::{
    TABLE_ERROR_SAFETY, TABLE_LOOSE_RELATIVE_ERROR, TABLE_RELATIVE_ERROR, TableDomain, TableReport,
};
pub use interaction::{MagnetState, magnet_interaction};
pub use magnet::{
    Body, DEFAULT_CUBOID_ORDER, DEFAULT_TOLERANCE, Magnet, MagnetPose, MagnetSpec, Material,
};
