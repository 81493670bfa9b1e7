//! A [`CoilDriver`](magnav_core::CoilDriver) that talks to a coil device over a serial port
//! (feature `serial`): the same protocol session as [`TcpDriver`](crate::TcpDriver) over a
//! [`serialport`] port opened by path, 8 data bits, no parity, 1 stop bit, no flow control.

use std::io::{self, Read, Write};
use std::time::Duration;

use magnav_core::HardwareError;
use serde::{Deserialize, Serialize};
use serialport::{ClearBuffer, DataBits, FlowControl, Parity, SerialPort, StopBits};

use crate::session::{LinkConfig, ProtocolDriver};
use crate::transport::{ByteStream, Transport};

/// Bits on the wire per byte with 8N1 framing: start, 8 data, stop.
const BITS_PER_BYTE: f64 = 10.0;

/// How to reach a device on a serial port and how hard to try.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SerialDriverConfig {
    /// Port path: `/dev/ttyUSB0`, `/dev/ttyACM0`, `/dev/serial/by-id/...`, `COM3`, or a
    /// pseudo-terminal such as `/dev/pts/5`.
    pub path: String,
    /// Baud rate, bit/s (8N1 framing, so a byte takes 10 bits).
    pub baud_rate: u32,
    /// Lock the port against other openers (`TIOCEXCL` and `flock` on Unix) so no second
    /// program can command the coils.
    pub exclusive: bool,
    /// Channel map, reply timeout (on top of the wire time of the frame and its reply at
    /// `baud_rate`), attempts and session (written inline in a config file).
    #[serde(flatten)]
    pub link: LinkConfig,
}

impl SerialDriverConfig {
    /// `n` channels in coil order on `path` at 115200 baud, exclusive, with [`LinkConfig::new`]'s
    /// session defaults (20 ms reply timeout plus wire time, 20 attempts, a session identifier
    /// from the clock and the process id).
    #[must_use]
    pub fn new(path: impl Into<String>, n: usize) -> Self {
        Self {
            path: path.into(),
            baud_rate: 115_200,
            exclusive: true,
            link: LinkConfig::new(n),
        }
    }
}

/// A serial port opened by path; every (re)connection reopens it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SerialTransport {
    /// Port path.
    pub path: String,
    /// Baud rate, bit/s.
    pub baud_rate: u32,
    /// Lock the port against other openers.
    pub exclusive: bool,
}

#[cfg(unix)]
type NativePort = serialport::TTYPort;
#[cfg(windows)]
type NativePort = serialport::COMPort;

/// An open serial port.
pub struct SerialStream {
    port: NativePort,
}

impl Drop for SerialStream {
    fn drop(&mut self) {
        // TIOCEXCL outlives this descriptor while anything else holds the tty open (the master
        // side of a pty, a getty): lift it, or the next reconnect is refused with EBUSY.
        #[cfg(unix)]
        if self.port.exclusive() {
            let _ = self.port.set_exclusive(false);
        }
    }
}

impl std::fmt::Debug for SerialStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialStream")
            .field("name", &self.port.name())
            .finish_non_exhaustive()
    }
}

impl Read for SerialStream {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.port.read(buf)
    }
}

impl Write for SerialStream {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.port.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.port.flush()
    }
}

/// The port's timeout bounds reads and, in `serialport`, writes waiting for buffer space too.
impl ByteStream for SerialStream {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.port
            .set_timeout(timeout.max(Duration::from_millis(1)))
            .map_err(io::Error::from)
    }
}

impl ByteStream for Box<dyn SerialPort> {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.set_timeout(timeout.max(Duration::from_millis(1)))
            .map_err(io::Error::from)
    }
}

#[cfg(unix)]
impl ByteStream for serialport::TTYPort {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        SerialPort::set_timeout(self, timeout.max(Duration::from_millis(1)))
            .map_err(io::Error::from)
    }
}

impl Transport for SerialTransport {
    type Stream = SerialStream;

    fn open(&mut self, timeout: Duration) -> io::Result<SerialStream> {
        let mut port = serialport::new(self.path.as_str(), self.baud_rate)
            .data_bits(DataBits::Eight)
            .parity(Parity::None)
            .stop_bits(StopBits::One)
            .flow_control(FlowControl::None)
            .exclusive(self.exclusive)
            .timeout(timeout)
            .open_native()
            .map_err(io::Error::from)?;
        // Bytes that arrived before this session (a previous host's replies, noise while the
        // line settled) would only be rejected one by one: drop them.
        port.clear(ClearBuffer::Input).map_err(io::Error::from)?;
        // A newline ends whatever partial frame the device holds from before, so the HELLO
        // that follows is read whole (devices ignore blank lines).
        port.write_all(b"\n")?;
        Ok(SerialStream { port })
    }

    fn byte_time_s(&self) -> f64 {
        if self.baud_rate == 0 {
            0.0
        } else {
            BITS_PER_BYTE / f64::from(self.baud_rate)
        }
    }

    fn describe(&self) -> String {
        format!("serial://{}@{}", self.path, self.baud_rate)
    }
}

/// The serial client: [`ProtocolDriver`] over [`SerialTransport`] (see there for
/// retransmission and reconnection).
///
/// Against the emulator behind a pseudo-terminal (a real device: its path instead):
///
/// ```
/// # #[cfg(unix)] {
/// use coilsys_hw::{EmulatorConfig, SerialDriver, SerialDriverConfig, spawn_emulator};
/// use magnav_core::CoilDriver;
/// use serialport::SerialPort;
///
/// let mut emu = spawn_emulator("127.0.0.1:0", EmulatorConfig::default())?;
/// let (master, slave) = serialport::TTYPort::pair()?;
/// emu.serve_stream(master)?;
/// let path = slave.name().unwrap_or_default();
/// let mut driver = SerialDriver::open(SerialDriverConfig::new(path, 4))?;
/// driver.enable(true)?;
/// driver.apply(0.0, &[0.5, 0.0, -0.5, 0.25])?;
/// assert_eq!(emu.snapshot().commanded_a, vec![0.5, 0.0, -0.5, 0.25]);
/// # }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub type SerialDriver = ProtocolDriver<SerialTransport>;

impl ProtocolDriver<SerialTransport> {
    /// Opens the port and the session (the device's output stays as it is: call
    /// [`ProtocolDriver::enable`]).
    ///
    /// # Errors
    /// [`HardwareError::Link`] for a zero baud rate, when the port cannot be opened, or when
    /// the device does not answer or has another channel count.
    pub fn open(config: SerialDriverConfig) -> Result<Self, HardwareError> {
        if config.baud_rate == 0 {
            return Err(HardwareError::Link("baud rate must be > 0".into()));
        }
        Self::connect_with(
            SerialTransport {
                path: config.path,
                baud_rate: config.baud_rate,
                exclusive: config.exclusive,
            },
            config.link,
        )
    }
}
