//! A [`CoilDriver`](magnav_core::CoilDriver) that talks to a coil device over TCP with the
//! wire protocol: the protocol session over [`TcpTransport`].

use std::net::SocketAddr;

use magnav_core::HardwareError;
use serde::{Deserialize, Serialize};

use crate::channel_map::ChannelMap;
use crate::session::{LinkConfig, ProtocolDriver};
use crate::transport::TcpTransport;

/// How to reach a device and how hard to try.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TcpDriverConfig {
    /// Device address.
    pub addr: SocketAddr,
    /// Coil index <-> device channel.
    pub channel_map: ChannelMap,
    /// How long to wait for each reply before retransmitting, s. Keep several retries within
    /// the device's watchdog timeout, or the device disables itself while the host retries.
    pub reply_timeout_s: f64,
    /// Transmissions of one frame (first try included) before giving up.
    pub max_attempts: u32,
    /// Session identifier (a new one restarts the device's sequence numbering).
    pub session: u64,
}

impl TcpDriverConfig {
    /// `n` channels in coil order at `addr`, 20 ms reply timeout, 20 attempts, a session
    /// identifier from the clock and the process id.
    #[must_use]
    pub fn new(addr: SocketAddr, n: usize) -> Self {
        // The session defaults live in one place: LinkConfig::new.
        let link = LinkConfig::new(n);
        Self {
            addr,
            channel_map: link.channel_map,
            reply_timeout_s: link.reply_timeout_s,
            max_attempts: link.max_attempts,
            session: link.session,
        }
    }

    /// The session settings, without the address.
    #[must_use]
    pub fn link_config(&self) -> LinkConfig {
        LinkConfig {
            channel_map: self.channel_map.clone(),
            reply_timeout_s: self.reply_timeout_s,
            max_attempts: self.max_attempts,
            session: self.session,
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
        let link = config.link_config();
        Self::connect_with(TcpTransport { addr: config.addr }, link)
    }
}
