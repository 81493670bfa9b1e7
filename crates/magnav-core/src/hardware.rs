//! The hardware seam: coil drivers and robot trackers, simulated or real.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::Pose2;

/// What a coil driver reports after a command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DriverStatus {
    /// Time of the report, s.
    pub t_s: f64,
    /// Currents actually flowing (measured or modelled), A.
    pub measured_a: Vec<f64>,
    /// Coil temperatures, deg C, when the driver knows them.
    pub temperature_c: Option<Vec<f64>>,
    /// True when the output stage is enabled.
    pub enabled: bool,
}

/// Why a driver or tracker failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum HardwareError {
    /// Wrong number of currents.
    #[error("expected {expected} currents, got {got}")]
    Shape {
        /// Coils the driver has.
        expected: usize,
        /// Currents given.
        got: usize,
    },
    /// A link to a device failed.
    #[error("link: {0}")]
    Link(String),
    /// The device reported a fault.
    #[error("device fault: {0}")]
    Fault(String),
}

/// Something that puts currents into coils.
pub trait CoilDriver {
    /// Number of coil channels.
    fn n_coils(&self) -> usize;

    /// Commands the currents (coil order, A) at time `t_s` and returns the status after it.
    ///
    /// # Errors
    /// [`HardwareError`] on a shape mismatch or a link/device failure.
    fn apply(&mut self, t_s: f64, commanded_a: &[f64]) -> Result<DriverStatus, HardwareError>;

    /// Drives every current to zero and disables the output, immediately.
    ///
    /// # Errors
    /// [`HardwareError`] when the device cannot be reached.
    fn emergency_stop(&mut self) -> Result<(), HardwareError>;
}

/// One robot's observed pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Time the image was taken, s (older than the call time when the tracker has latency).
    pub t_s: f64,
    /// Measured pose.
    pub pose: Pose2,
}

/// Something that tells where the robots are.
pub trait Tracker {
    /// Observes every robot at time `t_s`. `truth` is the simulated world's true poses (a real
    /// camera tracker ignores it). `None` for a robot not seen this frame (dropout, no new frame).
    ///
    /// # Errors
    /// [`HardwareError`] when the camera link fails.
    fn observe(
        &mut self,
        t_s: f64,
        truth: &[Pose2],
    ) -> Result<Vec<Option<Observation>>, HardwareError>;
}
