//! A [`CoilDriver`](magnav_core::CoilDriver) that talks to a coil device over TCP with the
//! wire protocol: the protocol session over [`TcpTransport`].

use std::net::SocketAddr;

use magnav_core::HardwareError;
use serde::{Deserialize, Serialize};

use crate::session::{LinkConfig, ProtocolDriver};
use crate::transport::TcpTransport;

/// How to reach a device and how hard to try.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TcpDriverConfig {
    /// Device address.
    pub addr: SocketAddr,
    /// Channel map, reply timeout, attempts and session (written inline in a config file).
    /// Keep several retries within the device's watchdog timeout, or the device disables
    /// itself while the host retries.
    #[serde(flatten)]
    pub link: LinkConfig,
}

impl TcpDriverConfig {
    /// `n` channels in coil order at `addr`, with [`LinkConfig::new`]'s session defaults
    /// (20 ms reply timeout, 20 attempts, a session identifier from the clock and the process id).
    #[must_use]
    pub fn new(addr: SocketAddr, n: usize) -> Self {
        Self {
            addr,
            link: LinkConfig::new(n),
        }
    }
}

/// The TCP client: [`ProtocolDriver`] over [`TcpTransport`] (see there for retransmission
/// and reconnection).
pub type TcpDriver = ProtocolDriver<TcpTransport>;

impl ProtocolDriver<TcpTransport> {
    /// Connects and opens the session (the device's output stays as it is: call
    /// [`ProtocolDriver::enable`]).
    ///
    /// # Errors
    /// [`HardwareError::Link`] when the device cannot be reached or has another channel count.
    pub fn connect(config: TcpDriverConfig) -> Result<Self, HardwareError> {
        Self::connect_with(TcpTransport { addr: config.addr }, config.link)
    }
}
