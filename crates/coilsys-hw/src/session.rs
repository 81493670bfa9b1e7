//! The protocol session over any [`Transport`]: sequence numbers, retransmission, reply
//! matching, link counters and reconnection. [`TcpDriver`](crate::TcpDriver) and
//! `SerialDriver` (feature `serial`) are this driver over their transports.

use std::io::Write;
use std::time::{Duration, Instant};

use magnav_core::{CoilDriver, DriverStatus, HardwareError};
use serde::{Deserialize, Serialize};

use crate::channel_map::ChannelMap;
use crate::protocol::{
    DeviceStats, DeviceStatus, LineBuffer, NakReason, Reply, Request, decode_reply, encode_request,
};
use crate::transport::{ByteStream, Transport};

/// What a session needs besides its transport.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkConfig {
    /// Coil index <-> device channel.
    pub channel_map: ChannelMap,
    /// How long to wait for each reply before retransmitting, s (the transport's wire time for
    /// the frame and its reply is added). Keep several retries within the device's watchdog
    /// timeout, or the device disables itself while the host retries.
    pub reply_timeout_s: f64,
    /// Transmissions of one frame (first try included) before giving up.
    pub max_attempts: u32,
    /// Session identifier (a new one restarts the device's sequence numbering).
    pub session: u64,
}

impl LinkConfig {
    /// `n` channels in coil order, 20 ms reply timeout, 20 attempts, a session identifier
    /// from the clock and the process id.
    #[must_use]
    pub fn new(n: usize) -> Self {
        Self {
            channel_map: ChannelMap::identity(n),
            reply_timeout_s: 0.02,
            max_attempts: 20,
            session: fresh_session_id(),
        }
    }
}

/// A session identifier unlikely to repeat: the clock in ns xor the process id.
#[must_use]
pub fn fresh_session_id() -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    nanos ^ (u64::from(std::process::id()) << 32)
}

/// Link counters of a [`ProtocolDriver`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LinkStats {
    /// Frames written (retransmissions included).
    pub frames_sent: u64,
    /// Retransmissions.
    pub retransmits: u64,
    /// Replies rejected for their checksum or syntax.
    pub bad_replies: u64,
    /// Replies to older frames (late duplicates), ignored.
    pub stale_replies: u64,
    /// Connections opened after the first.
    pub reconnects: u64,
}

struct Conn<S> {
    stream: S,
    lines: LineBuffer,
}

enum ReadFailure {
    Timeout,
    Closed,
}

/// A [`CoilDriver`] speaking the wire protocol over transport `T`. Each command gets the next
/// sequence number; on a timeout, a damaged reply or a dropped connection it reopens the stream
/// when needed, says `HELLO` and sends the *same* frame again, so the device executes every
/// command exactly once (it answers a repeated sequence number without executing it again).
pub struct ProtocolDriver<T: Transport> {
    transport: T,
    link: LinkConfig,
    conn: Option<Conn<T::Stream>>,
    next_seq: u64,
    connected_once: bool,
    stats: LinkStats,
    scratch: Vec<f64>,
}

impl<T: Transport> std::fmt::Debug for ProtocolDriver<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ProtocolDriver")
            .field("transport", &self.transport.describe())
            .field("next_seq", &self.next_seq)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

pub(crate) fn link(e: impl std::fmt::Display) -> HardwareError {
    HardwareError::Link(e.to_string())
}

/// Upper bound on a status reply for `n` channels, bytes: a shortest-round-trip f64 takes at
/// most 24 characters plus its separator, for n currents and n temperatures
/// ([`crate::protocol::MAX_CHANNELS`] keeps it within a frame).
fn reply_bytes_bound(n: usize) -> usize {
    96 + 2 * 25 * n
}

impl<T: Transport> ProtocolDriver<T> {
    /// Opens the transport and the session (the device's output stays as it is: call
    /// [`ProtocolDriver::enable`]).
    ///
    /// # Errors
    /// [`HardwareError::Link`] when the device cannot be reached or has another channel count.
    pub fn connect_with(transport: T, link_config: LinkConfig) -> Result<Self, HardwareError> {
        if !(link_config.reply_timeout_s > 0.0 && link_config.reply_timeout_s <= crate::MAX_WAIT_S)
        {
            return Err(link(format!(
                "reply timeout must be in (0, {}] s, got {:?}",
                crate::MAX_WAIT_S,
                link_config.reply_timeout_s
            )));
        }
        let n = link_config.channel_map.len();
        if !(1..=crate::protocol::MAX_CHANNELS).contains(&n) {
            return Err(link(format!(
                "a device needs 1..={} channels, the channel map has {n}",
                crate::protocol::MAX_CHANNELS
            )));
        }
        let mut d = Self {
            transport,
            link: link_config,
            conn: None,
            next_seq: 1,
            connected_once: false,
            stats: LinkStats::default(),
            scratch: vec![0.0; n],
        };
        let mut last = link("no attempt");
        for _ in 0..d.link.max_attempts.max(1) {
            match d.ensure_connected() {
                Ok(()) => return Ok(d),
                Err(e) => last = e,
            }
        }
        Err(last)
    }

    /// The transport.
    #[must_use]
    pub fn transport(&self) -> &T {
        &self.transport
    }

    /// Link counters.
    #[must_use]
    pub fn link_stats(&self) -> LinkStats {
        self.stats
    }

    /// The sequence number the next command will carry.
    #[must_use]
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// Closes the stream (the next command reopens it), as a pulled cable would.
    pub fn drop_connection(&mut self) {
        self.conn = None;
    }

    /// Enables or disables the device's output (enabling clears its latched faults).
    ///
    /// # Errors
    /// [`HardwareError`] on a link failure or a refusal.
    pub fn enable(&mut self, on: bool) -> Result<DeviceStatus, HardwareError> {
        self.expect_status(Request::Enable(on))
    }

    /// Feeds the device watchdog.
    ///
    /// # Errors
    /// [`HardwareError`] on a link failure.
    pub fn heartbeat(&mut self) -> Result<DeviceStatus, HardwareError> {
        self.expect_status(Request::Heartbeat)
    }

    /// The device's status, channel order.
    ///
    /// # Errors
    /// [`HardwareError`] on a link failure.
    pub fn device_status(&mut self) -> Result<DeviceStatus, HardwareError> {
        self.expect_status(Request::Status)
    }

    /// The device's frame counters.
    ///
    /// # Errors
    /// [`HardwareError`] on a link failure.
    pub fn device_stats(&mut self) -> Result<DeviceStats, HardwareError> {
        match self.transact(Request::Stats)? {
            Reply::Stats(s) => Ok(s),
            other => Err(link(format!("unexpected reply {other:?}"))),
        }
    }

    fn expect_status(&mut self, request: Request) -> Result<DeviceStatus, HardwareError> {
        match self.transact(request)? {
            Reply::Status(s) => Ok(s),
            other => Err(link(format!("unexpected reply {other:?}"))),
        }
    }

    fn timeout(&self) -> Duration {
        Duration::from_secs_f64(self.link.reply_timeout_s)
    }

    /// The reply timeout plus the wire time of a `frame_len`-byte frame and its reply.
    fn reply_budget(&self, frame_len: usize) -> Duration {
        let bytes = frame_len + reply_bytes_bound(self.link.channel_map.len());
        let wire_s = self.transport.byte_time_s() * bytes as f64;
        let wire_s = if wire_s.is_finite() && wire_s > 0.0 {
            wire_s.min(crate::MAX_WAIT_S)
        } else {
            0.0
        };
        self.timeout() + Duration::from_secs_f64(wire_s)
    }

    fn ensure_connected(&mut self) -> Result<(), HardwareError> {
        if self.conn.is_some() {
            return Ok(());
        }
        let stream = self.transport.open(self.timeout()).map_err(link)?;
        let mut conn = Conn {
            stream,
            lines: LineBuffer::new(),
        };
        let hello = encode_request(
            0,
            &Request::Hello {
                session: self.link.session,
            },
        );
        conn.stream.write_all(hello.as_bytes()).map_err(link)?;
        self.stats.frames_sent += 1;
        let deadline = Instant::now() + self.reply_budget(hello.len());
        match read_reply(&mut conn, 0, deadline, &mut self.stats) {
            Ok(Reply::Hello { n_channels, .. }) => {
                if n_channels != self.link.channel_map.len() {
                    return Err(link(format!(
                        "device has {n_channels} channels, expected {}",
                        self.link.channel_map.len()
                    )));
                }
            }
            Ok(other) => return Err(link(format!("unexpected reply to HELLO: {other:?}"))),
            Err(_) => return Err(link("no reply to HELLO")),
        }
        if self.connected_once {
            self.stats.reconnects += 1;
        }
        self.connected_once = true;
        self.conn = Some(conn);
        Ok(())
    }

    /// Sends one command until it is answered; the sequence number is fixed before the first
    /// transmission and reused for every retransmission.
    fn transact(&mut self, request: Request) -> Result<Reply, HardwareError> {
        let seq = self.next_seq;
        self.next_seq += 1;
        let frame = encode_request(seq, &request);
        let budget = self.reply_budget(frame.len());
        let mut last = link("no attempt");
        for attempt in 0..self.link.max_attempts.max(1) {
            if attempt > 0 {
                self.stats.retransmits += 1;
            }
            if let Err(e) = self.ensure_connected() {
                last = e;
                std::thread::sleep(Duration::from_millis(2));
                continue;
            }
            let deadline = Instant::now() + budget;
            let Some(conn) = self.conn.as_mut() else {
                continue;
            };
            if conn.stream.write_all(frame.as_bytes()).is_err() {
                self.conn = None;
                last = link("write failed");
                continue;
            }
            self.stats.frames_sent += 1;
            match read_reply(conn, seq, deadline, &mut self.stats) {
                Ok(Reply::Nak(NakReason::Checksum)) => last = link("device saw a damaged frame"),
                Ok(Reply::Nak(NakReason::Stale)) => {
                    return Err(link(format!(
                        "device refused sequence number {seq} as stale"
                    )));
                }
                Ok(Reply::Nak(r)) => return Err(HardwareError::Fault(format!("refused: {r:?}"))),
                Ok(reply) => return Ok(reply),
                Err(ReadFailure::Timeout) => last = link("reply timeout"),
                Err(ReadFailure::Closed) => {
                    self.conn = None;
                    last = link("connection closed");
                }
            }
        }
        Err(last)
    }
}

/// Reads until the reply to `seq` (or a checksum NAK, which carries no usable sequence number).
fn read_reply<S: ByteStream>(
    conn: &mut Conn<S>,
    seq: u64,
    deadline: Instant,
    stats: &mut LinkStats,
) -> Result<Reply, ReadFailure> {
    let mut buf = [0u8; 16 * 1024];
    loop {
        while let Some(line) = conn.lines.next_line() {
            match line.map(|l| decode_reply(&l)) {
                Ok(Ok((s, reply))) if s == seq => return Ok(reply),
                Ok(Ok((_, Reply::Nak(NakReason::Checksum)))) => {
                    return Ok(Reply::Nak(NakReason::Checksum));
                }
                Ok(Ok(_)) => stats.stale_replies += 1,
                _ => stats.bad_replies += 1,
            }
        }
        let now = Instant::now();
        if now >= deadline {
            return Err(ReadFailure::Timeout);
        }
        if conn
            .stream
            .set_read_timeout((deadline - now).max(Duration::from_millis(1)))
            .is_err()
        {
            return Err(ReadFailure::Closed);
        }
        match conn.stream.read(&mut buf) {
            Ok(0) => return Err(ReadFailure::Closed),
            Ok(k) => conn.lines.push(&buf[..k]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return Err(ReadFailure::Timeout);
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => return Err(ReadFailure::Closed),
        }
    }
}

impl<T: Transport> CoilDriver for ProtocolDriver<T> {
    fn n_coils(&self) -> usize {
        self.link.channel_map.len()
    }

    fn apply(&mut self, t_s: f64, commanded_a: &[f64]) -> Result<DriverStatus, HardwareError> {
        let n = self.n_coils();
        if commanded_a.len() != n {
            return Err(HardwareError::Shape {
                expected: n,
                got: commanded_a.len(),
            });
        }
        let mut channels = std::mem::take(&mut self.scratch);
        self.link
            .channel_map
            .coil_to_channel(commanded_a, &mut channels);
        let result = self.expect_status(Request::Set(channels.clone()));
        self.scratch = channels;
        let s = result?;
        if s.measured_a.len() != n {
            return Err(link(format!("status with {} currents", s.measured_a.len())));
        }
        let mut measured_a = vec![0.0; n];
        self.link
            .channel_map
            .channel_to_coil(&s.measured_a, &mut measured_a);
        let temperature_c = (s.temperature_c.len() == n).then(|| {
            let mut t = vec![0.0; n];
            self.link
                .channel_map
                .channel_to_coil(&s.temperature_c, &mut t);
            t
        });
        Ok(DriverStatus {
            t_s,
            measured_a,
            temperature_c,
            enabled: s.enabled,
        })
    }

    fn emergency_stop(&mut self) -> Result<(), HardwareError> {
        self.expect_status(Request::EmergencyStop).map(|_| ())
    }
}
