//! Coil systems and the hardware boundary of magnav.
//!
//! This crate describes the coil systems magnav drives ([`CoilSystem`]: the reconstruction's
//! 4-coil system and N x M microcoil arrays, with resistance, inductance and a thermal model per
//! coil) and everything behind the [`magnav_core::CoilDriver`] and [`magnav_core::Tracker`]
//! traits: a simulated driver with L/R current dynamics ([`SimDriver`]), a simulated camera
//! ([`SimTracker`]), the [`SafetyGuard`] that every command should pass through, a line-based
//! wire protocol whose session ([`ProtocolDriver`]) runs over any byte-stream [`Transport`]:
//! TCP ([`TcpDriver`]) and, with the `serial` feature, serial ports (`SerialDriver`); a device
//! emulator serving TCP and any byte stream (a pty); and CSV recording and replay. See
//! `docs/hardware.md`.
//!
//! ```
//! use coilsys_hw::{CoilSystem, SafetyConfig, SafetyGuard, SimDriver};
//! use magnav_core::CoilDriver;
//!
//! let system = CoilSystem::microcoil_8x8()?;
//! // The 1 A microcoil dissipates ~2.7 W: more than it can shed for long.
//! let p = system.power_w(0, 1.0).unwrap_or_default();
//! assert!((p - 2.69).abs() < 0.01);
//! assert!(system.max_continuous_current_a(0).unwrap_or_default() < 1.0);
//!
//! let driver = SimDriver::from_system(&system, 0.0, 7)?;
//! let mut guard = SafetyGuard::new(driver, SafetyConfig::from_system(&system, 0.05))?;
//! let mut command = vec![0.0; 64];
//! command[0] = 5.0; // far above the 1 A limit
//! guard.apply(0.0, &command)?;
//! guard.apply(0.01, &command)?;
//! assert!(guard.sent_a()[0] <= 1.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod channel_map;
mod coil_system;
pub mod conductor;
mod emulator;
pub mod protocol;
mod recording;
mod safety;
#[cfg(feature = "serial")]
mod serial_driver;
mod session;
mod sim_driver;
mod sim_tracker;
mod tcp_driver;
mod thermal;
mod transport;

pub use channel_map::{ChannelMap, ChannelMapError};
pub use coil_system::{CoilChannel, CoilSystem, SpiralTrack, SystemError, Workspace};
pub use emulator::{EmulatorConfig, EmulatorHandle, EmulatorSnapshot, FaultConfig, spawn_emulator};
pub use recording::{RecordingDriver, ReplayDriver, SessionEntry, read_session};
pub use safety::{SafetyConfig, SafetyEvent, SafetyEventKind, SafetyGuard, TripCause};
#[cfg(feature = "serial")]
pub use serial_driver::{SerialDriver, SerialDriverConfig, SerialStream, SerialTransport};
pub use session::{LinkConfig, LinkStats, ProtocolDriver, fresh_session_id};
pub use sim_driver::{LagFactors, SimDriver, SimDriverConfig, first_order_mean, first_order_step};
pub use sim_tracker::{SimTracker, TrackerConfig};
pub use tcp_driver::{TcpDriver, TcpDriverConfig};
pub use thermal::ThermalModel;
pub use transport::{ByteStream, TcpTransport, Transport};

/// Longest reply timeout, watchdog timeout, tick or injected delay, s (an hour). The link waits
/// with `std::time::Duration`, which a value of 1e300 s overflowed: the driver or emulator
/// panicked where it now refuses the config.
pub const MAX_WAIT_S: f64 = 3600.0;
