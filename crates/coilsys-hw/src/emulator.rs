//! A coil-device emulator that speaks the wire protocol over TCP (std::net, threads) and,
//! through [`EmulatorHandle::serve_stream`], over any byte stream (a pty, a serial port).
//!
//! It applies the same current dynamics and heating as [`SimDriver`] against its own clock,
//! runs a watchdog that zeroes and disables the outputs when no valid frame arrives within its
//! timeout, and can inject faults: dropped requests or replies, delayed and corrupted replies,
//! and disconnects.

use std::net::{SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::protocol::{
    DeviceStats, DeviceStatus, FAULT_ESTOP, FAULT_OVERTEMP, FAULT_WATCHDOG, LineBuffer, NakReason,
    ProtocolError, Reply, Request, decode_request, encode_reply,
};
use crate::sim_driver::{SimDriver, SimDriverConfig};
use crate::thermal::ThermalModel;
use crate::transport::ByteStream;

/// Faults the emulator injects (all probabilities per frame, from its seeded generator).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FaultConfig {
    /// Probability that a received frame is ignored (as if lost on the way in).
    pub drop_request_probability: f64,
    /// Probability that a reply is not sent.
    pub drop_reply_probability: f64,
    /// Probability that one byte of a reply is damaged.
    pub corrupt_reply_probability: f64,
    /// Probability that a reply is delayed by `delay_s`.
    pub delay_probability: f64,
    /// Reply delay, s (negative or NaN: none; at most [`crate::MAX_WAIT_S`]).
    pub delay_s: f64,
    /// Close each connection after this many replies.
    pub disconnect_after_replies: Option<u64>,
}

/// The emulated device.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EmulatorConfig {
    /// Number of channels.
    pub n_channels: usize,
    /// Current time constant L/R of every channel, s.
    pub tau_s: f64,
    /// Resistance of every channel at 20 deg C, ohm.
    pub resistance_ohm: f64,
    /// Thermal model of every channel (`None`: no temperatures, no over-temperature fault).
    pub thermal: Option<ThermalModel>,
    /// Watchdog timeout, s.
    pub watchdog_timeout_s: f64,
    /// Watchdog and dynamics tick, s.
    pub tick_s: f64,
    /// Injected faults.
    pub faults: FaultConfig,
    /// Seed of the fault injection.
    pub seed: u64,
}

impl Default for EmulatorConfig {
    /// Four 1-ohm channels with a 1 ms time constant, a 100 ms watchdog ticking every 1 ms,
    /// no thermal model, no faults.
    fn default() -> Self {
        Self {
            n_channels: 4,
            tau_s: 1e-3,
            resistance_ohm: 1.0,
            thermal: None,
            watchdog_timeout_s: 0.1,
            tick_s: 1e-3,
            faults: FaultConfig::default(),
            seed: 0,
        }
    }
}

/// What the device did, as the emulator's owner can inspect it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EmulatorSnapshot {
    /// Frame counters.
    pub stats: DeviceStats,
    /// Sequence numbers of the executed `Set` frames, in execution order.
    pub applied_seqs: Vec<u64>,
    /// Currents flowing, channel order, A.
    pub currents_a: Vec<f64>,
    /// Command being held, channel order, A.
    pub commanded_a: Vec<f64>,
    /// Output enabled.
    pub enabled: bool,
    /// Latched faults.
    pub faults: u32,
    /// Delay from the last valid frame to the last watchdog trip, s.
    pub last_watchdog_delay_s: Option<f64>,
}

struct Device {
    sim: SimDriver,
    n: usize,
    start: Instant,
    session: Option<u64>,
    last_seq: u64,
    last_valid: Instant,
    faults: u32,
    max_c: Option<f64>,
    watchdog: Duration,
    stats: DeviceStats,
    applied_seqs: Vec<u64>,
    last_watchdog_delay_s: Option<f64>,
    rng: ChaCha8Rng,
}

impl Device {
    fn now_s(&self, now: Instant) -> f64 {
        now.duration_since(self.start).as_secs_f64()
    }

    fn tick(&mut self, now: Instant) {
        let t = self.now_s(now);
        self.sim.advance(t);
        if self.sim.is_enabled() {
            let silent = now.saturating_duration_since(self.last_valid);
            if silent > self.watchdog {
                self.sim.set_enabled(false);
                self.faults |= FAULT_WATCHDOG;
                self.stats.watchdog_trips += 1;
                self.last_watchdog_delay_s = Some(silent.as_secs_f64());
            }
            if let Some(max) = self.max_c
                && self.sim.temperatures_c().iter().any(|&t| t >= max)
            {
                self.sim.set_enabled(false);
                self.faults |= FAULT_OVERTEMP;
            }
        }
    }

    fn status(&mut self, now: Instant) -> DeviceStatus {
        self.tick(now);
        let s = self.sim.status();
        DeviceStatus {
            t_s: self.now_s(now),
            enabled: s.enabled,
            faults: self.faults,
            measured_a: s.measured_a,
            temperature_c: s.temperature_c.unwrap_or_default(),
        }
    }

    fn handle(&mut self, now: Instant, seq: u64, request: Request) -> Reply {
        self.stats.frames_ok += 1;
        // Any intact frame proves the host alive.
        self.last_valid = now;
        if let Request::Hello { session } = request {
            if self.session != Some(session) {
                self.session = Some(session);
                self.last_seq = 0;
            }
            return Reply::Hello {
                last_seq: self.last_seq,
                n_channels: self.n,
            };
        }
        if seq == 0 {
            return Reply::Nak(NakReason::Syntax);
        }
        if seq < self.last_seq {
            self.stats.stale += 1;
            return Reply::Nak(NakReason::Stale);
        }
        if seq == self.last_seq {
            // A retransmission of what was executed: answer, never execute twice.
            self.stats.duplicates += 1;
            return match request {
                Request::Stats => Reply::Stats(self.stats),
                _ => Reply::Status(self.status(now)),
            };
        }
        if seq > self.last_seq + 1 {
            self.stats.gaps += 1;
        }
        self.last_seq = seq;
        self.tick(now);
        match request {
            Request::Hello { .. } | Request::Heartbeat | Request::Status => {}
            Request::Enable(on) => {
                if on {
                    self.faults = 0;
                }
                self.sim.set_enabled(on);
            }
            Request::Set(currents) => {
                if currents.len() != self.n {
                    return Reply::Nak(NakReason::Shape);
                }
                if self.sim.hold(&currents).is_err() {
                    return Reply::Nak(NakReason::Range);
                }
                self.stats.applied_sets += 1;
                self.applied_seqs.push(seq);
            }
            Request::EmergencyStop => {
                self.sim.set_enabled(false);
                self.faults |= FAULT_ESTOP;
            }
            Request::Stats => return Reply::Stats(self.stats),
        }
        Reply::Status(self.status(now))
    }
}

struct Shared {
    device: Mutex<Device>,
    faults: Mutex<FaultConfig>,
    shutdown: AtomicBool,
    generation: AtomicU64,
}

impl Shared {
    fn device(&self) -> MutexGuard<'_, Device> {
        self.device.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn faults(&self) -> FaultConfig {
        *self.faults.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// A running emulator; dropping it stops every thread.
pub struct EmulatorHandle {
    addr: SocketAddr,
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for EmulatorHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EmulatorHandle")
            .field("addr", &self.addr)
            .finish_non_exhaustive()
    }
}

/// Starts an emulator listening on `bind` (use port 0 for any free port).
///
/// # Errors
/// The socket error when binding fails, or `InvalidInput` for a bad config.
pub fn spawn_emulator(
    bind: impl ToSocketAddrs,
    config: EmulatorConfig,
) -> std::io::Result<EmulatorHandle> {
    let invalid = |e: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, e);
    let wait = |v: f64| v > 0.0 && v <= crate::MAX_WAIT_S;
    if !wait(config.watchdog_timeout_s) || !wait(config.tick_s) {
        return Err(invalid(format!(
            "watchdog timeout and tick must be in (0, {}] s, got {:?} and {:?}",
            crate::MAX_WAIT_S,
            config.watchdog_timeout_s,
            config.tick_s
        )));
    }
    let n = config.n_channels;
    if !(1..=crate::protocol::MAX_CHANNELS).contains(&n) {
        return Err(invalid(format!(
            "channels must be in 1..={}, got {n}",
            crate::protocol::MAX_CHANNELS
        )));
    }
    let f = &config.faults;
    for (name, p) in [
        ("drop_request_probability", f.drop_request_probability),
        ("drop_reply_probability", f.drop_reply_probability),
        ("corrupt_reply_probability", f.corrupt_reply_probability),
        ("delay_probability", f.delay_probability),
    ] {
        if !(0.0..=1.0).contains(&p) {
            return Err(invalid(format!("{name} must be in [0, 1], got {p:?}")));
        }
    }
    let sim = SimDriver::new(SimDriverConfig {
        tau_s: vec![config.tau_s; n],
        resistance_ohm: vec![config.resistance_ohm; n],
        thermal: config.thermal.map(|t| vec![t; n]).unwrap_or_default(),
        noise_sigma_a: 0.0,
        seed: config.seed,
    })
    .map_err(|e| invalid(e.to_string()))?;
    let listener = TcpListener::bind(bind)?;
    listener.set_nonblocking(true)?;
    let addr = listener.local_addr()?;
    let now = Instant::now();
    let mut device = Device {
        sim,
        n,
        start: now,
        session: None,
        last_seq: 0,
        last_valid: now,
        faults: 0,
        max_c: config.thermal.map(|t| t.max_c),
        watchdog: Duration::from_secs_f64(config.watchdog_timeout_s),
        stats: DeviceStats::default(),
        applied_seqs: Vec::new(),
        last_watchdog_delay_s: None,
        rng: ChaCha8Rng::seed_from_u64(config.seed),
    };
    // A device powers up with its outputs off.
    device.sim.set_enabled(false);
    device.sim.advance(0.0);
    let shared = Arc::new(Shared {
        device: Mutex::new(device),
        faults: Mutex::new(config.faults),
        shutdown: AtomicBool::new(false),
        generation: AtomicU64::new(0),
    });
    let tick = Duration::from_secs_f64(config.tick_s);
    let watchdog = {
        let shared = Arc::clone(&shared);
        std::thread::spawn(move || {
            while !shared.shutdown.load(Ordering::Relaxed) {
                shared.device().tick(Instant::now());
                std::thread::sleep(tick);
            }
        })
    };
    let acceptor = {
        let shared = Arc::clone(&shared);
        std::thread::spawn(move || accept_loop(&listener, &shared))
    };
    Ok(EmulatorHandle {
        addr,
        shared,
        threads: vec![watchdog, acceptor],
    })
}

fn accept_loop(listener: &TcpListener, shared: &Arc<Shared>) {
    let mut connections = Vec::new();
    while !shared.shutdown.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                let shared = Arc::clone(shared);
                connections.push(std::thread::spawn(move || serve(stream, &shared)));
            }
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
        connections.retain(|h: &JoinHandle<()>| !h.is_finished());
    }
    for c in connections {
        let _ = c.join();
    }
}

fn serve(mut stream: TcpStream, shared: &Shared) {
    let generation = shared.generation.load(Ordering::SeqCst);
    if stream.set_nonblocking(false).is_err() {
        return;
    }
    let _ = stream.set_nodelay(true);
    serve_lines(&mut stream, shared, Some(generation));
}

/// Answers frames on `stream` until shutdown. With a `generation` it is a connection: it ends
/// on end of stream, an I/O error, `kill_connections` or the disconnect fault. Without, it is a
/// line (a serial port): a hang-up or I/O error is waited out, since the other end may come
/// back (a replugged cable, a reopened pty), and there is no connection to disconnect.
fn serve_lines<S: ByteStream>(stream: &mut S, shared: &Shared, generation: Option<u64>) {
    if stream.set_read_timeout(Duration::from_millis(5)).is_err() {
        return;
    }
    let is_connection = generation.is_some();
    let mut lines = LineBuffer::new();
    let mut buf = vec![0u8; 16 * 1024];
    let mut replies = 0u64;
    loop {
        if shared.shutdown.load(Ordering::Relaxed)
            || generation.is_some_and(|g| shared.generation.load(Ordering::SeqCst) != g)
        {
            return;
        }
        match stream.read(&mut buf) {
            Ok(k) if k > 0 => lines.push(&buf[..k]),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                continue;
            }
            _ if is_connection => return,
            _ => {
                std::thread::sleep(Duration::from_millis(5));
                continue;
            }
        }
        while let Some(line) = lines.next_line() {
            let faults = shared.faults();
            let Some((seq, reply, delay, corrupt)) = respond(shared, &faults, line) else {
                continue;
            };
            if let Some(d) = delay {
                std::thread::sleep(d);
            }
            let mut frame = encode_reply(seq, &reply).into_bytes();
            if let Some(pos) = corrupt {
                let at = pos % (frame.len().saturating_sub(10)).max(1);
                frame[at] ^= 0x01;
            }
            if stream.write_all(&frame).is_err() {
                if is_connection {
                    return;
                }
                continue;
            }
            replies += 1;
            if is_connection
                && faults
                    .disconnect_after_replies
                    .is_some_and(|n| replies >= n)
            {
                return;
            }
        }
    }
}

type Response = (u64, Reply, Option<Duration>, Option<usize>);

/// Handles one received line under the device lock; `None` when nothing is to be sent.
fn respond(
    shared: &Shared,
    faults: &FaultConfig,
    line: Result<String, ProtocolError>,
) -> Option<Response> {
    // A blank line is not a frame: hosts send one to end a partial frame left on a serial
    // line. It neither feeds the watchdog nor draws from the fault generator.
    if line.as_ref().is_ok_and(|l| l.trim().is_empty()) {
        return None;
    }
    let mut d = shared.device();
    let now = Instant::now();
    if d.rng.random::<f64>() < faults.drop_request_probability {
        return None;
    }
    let (seq, reply) = match line.and_then(|l| decode_request(&l)) {
        Ok((seq, request)) => (seq, d.handle(now, seq, request)),
        Err(e) => {
            d.stats.frames_bad += 1;
            let reason = match e {
                ProtocolError::Checksum => NakReason::Checksum,
                ProtocolError::Syntax(_) | ProtocolError::TooLong => NakReason::Syntax,
            };
            // The sequence number of a damaged frame cannot be trusted: answer as 0.
            (0, Reply::Nak(reason))
        }
    };
    if d.rng.random::<f64>() < faults.drop_reply_probability {
        return None;
    }
    let delay = (d.rng.random::<f64>() < faults.delay_probability).then(|| {
        // Not `clamp`: a NaN delay is none, not a panic.
        let s = if faults.delay_s > 0.0 {
            faults.delay_s
        } else {
            0.0
        };
        Duration::from_secs_f64(s.min(crate::MAX_WAIT_S))
    });
    let corrupt = (d.rng.random::<f64>() < faults.corrupt_reply_probability)
        .then(|| d.rng.random_range(0..usize::MAX / 2));
    Some((seq, reply, delay, corrupt))
}

impl EmulatorHandle {
    /// The address the emulator listens on.
    #[must_use]
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// What the device has done so far.
    #[must_use]
    pub fn snapshot(&self) -> EmulatorSnapshot {
        let mut d = self.shared.device();
        d.tick(Instant::now());
        EmulatorSnapshot {
            stats: d.stats,
            applied_seqs: d.applied_seqs.clone(),
            currents_a: d.sim.currents_a().to_vec(),
            commanded_a: d.sim.commanded_a().to_vec(),
            enabled: d.sim.is_enabled(),
            faults: d.faults,
            last_watchdog_delay_s: d.last_watchdog_delay_s,
        }
    }

    /// Also serves the protocol on `stream` (a serial port, one end of a pty, a pipe), on its
    /// own thread, against the same device: a device reachable over TCP and serial at once.
    /// The stream is a line, not a connection: `disconnect_after_replies` and
    /// [`EmulatorHandle::kill_connections`] do not apply, and a hang-up is waited out.
    ///
    /// # Errors
    /// The stream's error when its read timeout cannot be set.
    pub fn serve_stream<S: ByteStream + 'static>(&mut self, mut stream: S) -> std::io::Result<()> {
        // Fail here rather than silently in the thread.
        stream.set_read_timeout(Duration::from_millis(5))?;
        let shared = Arc::clone(&self.shared);
        self.threads.push(std::thread::spawn(move || {
            serve_lines(&mut stream, &shared, None);
        }));
        Ok(())
    }

    /// Replaces the injected faults.
    pub fn set_faults(&self, faults: FaultConfig) {
        *self
            .shared
            .faults
            .lock()
            .unwrap_or_else(PoisonError::into_inner) = faults;
    }

    /// Closes every open connection (the device keeps its state, as after a cable pull).
    pub fn kill_connections(&self) {
        self.shared.generation.fetch_add(1, Ordering::SeqCst);
    }

    /// Stops the emulator and waits for its threads.
    pub fn shutdown(mut self) {
        self.stop();
    }

    fn stop(&mut self) {
        self.shared.shutdown.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for EmulatorHandle {
    fn drop(&mut self) {
        self.stop();
    }
}
