//! Byte-stream transports under the wire protocol: what the session needs from TCP, a serial
//! port or anything else that carries bytes both ways.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// A bidirectional byte stream whose reads can be bounded in time.
pub trait ByteStream: Read + Write + Send {
    /// Bounds the following reads: a read that sees no byte for `timeout` fails with
    /// [`io::ErrorKind::TimedOut`] or [`io::ErrorKind::WouldBlock`] instead of blocking.
    ///
    /// # Errors
    /// The stream's error when the timeout cannot be set.
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()>;
}

impl ByteStream for TcpStream {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        // A zero timeout means "block forever" to std: never pass one.
        TcpStream::set_read_timeout(self, Some(timeout.max(Duration::from_millis(1))))
    }
}

/// Opens byte streams to one device: once to connect, again after every lost connection.
pub trait Transport {
    /// The stream it opens.
    type Stream: ByteStream;

    /// Opens a fresh stream, spending at most about `timeout` on it.
    ///
    /// # Errors
    /// The I/O error when the device cannot be reached.
    fn open(&mut self, timeout: Duration) -> io::Result<Self::Stream>;

    /// Time one byte takes on the wire, s. Slow links (a serial port at 115200 baud moves a
    /// byte in 87 us) add it to the reply timeout for the bytes of the frame and its reply, so
    /// long frames are not retransmitted while they are still being clocked out.
    fn byte_time_s(&self) -> f64 {
        0.0
    }

    /// Where the streams go, for messages.
    fn describe(&self) -> String;
}

/// TCP to one address, with Nagle's algorithm off (frames are small and latency-bound).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TcpTransport {
    /// Device address.
    pub addr: SocketAddr,
}

impl Transport for TcpTransport {
    type Stream = TcpStream;

    fn open(&mut self, timeout: Duration) -> io::Result<TcpStream> {
        let stream = TcpStream::connect_timeout(&self.addr, timeout)?;
        stream.set_nodelay(true)?;
        Ok(stream)
    }

    fn describe(&self) -> String {
        format!("tcp://{}", self.addr)
    }
}

#[cfg(unix)]
impl ByteStream for std::os::unix::net::UnixStream {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        std::os::unix::net::UnixStream::set_read_timeout(
            self,
            Some(timeout.max(Duration::from_millis(1))),
        )
    }
}
