//! The coil-device wire protocol: one ASCII line per frame, sequence numbers, CRC-32.
//!
//! A frame is `BODY*CCCCCCCC\n`, where `BODY` is `SEQ VERB ARGS...` (single spaces) and
//! `CCCCCCCC` is the CRC-32 (IEEE 802.3, the zlib one) of `BODY`'s bytes in lowercase hex.
//! Numbers are decimal; currents and temperatures are written in Rust's shortest round-trip
//! form, so values cross the wire bit for bit. See `docs/hardware.md` for the full grammar.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Longest frame accepted, bytes (a 1024-channel status fits with room to spare).
pub const MAX_FRAME_BYTES: usize = 128 * 1024;

/// Most channels a device may have: its status reply (every current and temperature, at most
/// 25 bytes each, and 96 bytes of the rest) must fit in [`MAX_FRAME_BYTES`]. 2619, more than
/// twice the 100-robot scenario's 1024 coils.
pub const MAX_CHANNELS: usize = (MAX_FRAME_BYTES - 96) / 50;

/// Fault bit: the device watchdog zeroed the outputs (no valid frame within its timeout).
pub const FAULT_WATCHDOG: u32 = 1;
/// Fault bit: an emergency stop was received.
pub const FAULT_ESTOP: u32 = 2;
/// Fault bit: a coil reached its maximum temperature.
pub const FAULT_OVERTEMP: u32 = 4;

/// What the host asks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Request {
    /// Opens or resumes a session (always sequence number 0): the device answers with the
    /// last sequence number it executed in that session.
    Hello {
        /// Session identifier chosen by the host; a new one resets the device's sequence.
        session: u64,
    },
    /// Enables (clearing latched faults) or disables the output stage.
    Enable(bool),
    /// Currents for every channel, channel order, A.
    Set(Vec<f64>),
    /// Keeps the watchdog fed without changing anything.
    Heartbeat,
    /// Asks for the status.
    Status,
    /// Zeroes everything and disables the output until the next `Enable(true)`.
    EmergencyStop,
    /// Asks for the device's frame counters.
    Stats,
}

/// The state a device reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeviceStatus {
    /// Device clock, s since it started.
    pub t_s: f64,
    /// Output stage enabled.
    pub enabled: bool,
    /// Latched fault bits (`FAULT_*`).
    pub faults: u32,
    /// Measured currents, channel order, A.
    pub measured_a: Vec<f64>,
    /// Coil temperatures, channel order, deg C (may be empty).
    pub temperature_c: Vec<f64>,
}

/// A device's frame counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct DeviceStats {
    /// Frames that passed the checksum and parsed.
    pub frames_ok: u64,
    /// Frames rejected for their checksum, syntax or length.
    pub frames_bad: u64,
    /// Retransmissions of the last executed frame (answered, not executed again).
    pub duplicates: u64,
    /// Frames older than the last executed one (refused).
    pub stale: u64,
    /// `Set` frames executed.
    pub applied_sets: u64,
    /// Frames whose sequence number skipped ahead (a lost frame).
    pub gaps: u64,
    /// Times the watchdog zeroed the outputs.
    pub watchdog_trips: u64,
}

/// Why a device refused a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NakReason {
    /// The checksum did not match (the frame was damaged).
    Checksum,
    /// The frame did not parse.
    Syntax,
    /// The sequence number is older than the last executed one.
    Stale,
    /// Wrong number of currents.
    Shape,
    /// A current was not finite.
    Range,
}

impl NakReason {
    fn as_str(self) -> &'static str {
        match self {
            NakReason::Checksum => "checksum",
            NakReason::Syntax => "syntax",
            NakReason::Stale => "stale",
            NakReason::Shape => "shape",
            NakReason::Range => "range",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "checksum" => NakReason::Checksum,
            "syntax" => NakReason::Syntax,
            "stale" => NakReason::Stale,
            "shape" => NakReason::Shape,
            "range" => NakReason::Range,
            _ => return None,
        })
    }
}

/// What the device answers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Reply {
    /// Answer to `Hello`.
    Hello {
        /// Last sequence number executed in this session (0: none).
        last_seq: u64,
        /// Number of channels.
        n_channels: usize,
    },
    /// Answer to every other command but `Stats`.
    Status(DeviceStatus),
    /// Answer to `Stats`.
    Stats(DeviceStats),
    /// A refusal.
    Nak(NakReason),
}

/// A frame that could not be read.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ProtocolError {
    /// No `*CCCCCCCC` trailer, or it did not match the body.
    #[error("checksum mismatch")]
    Checksum,
    /// The body did not parse.
    #[error("syntax: {0}")]
    Syntax(String),
    /// A line longer than [`MAX_FRAME_BYTES`].
    #[error("frame longer than {MAX_FRAME_BYTES} bytes")]
    TooLong,
}

const CRC_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// CRC-32 (IEEE 802.3, reflected, init and final xor 0xFFFFFFFF): `crc32(b"123456789") == 0xCBF43926`.
#[must_use]
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c = CRC_TABLE[((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8);
    }
    c ^ 0xFFFF_FFFF
}

fn seal(body: &str) -> String {
    format!("{body}*{:08x}\n", crc32(body.as_bytes()))
}

/// Checks the trailer and returns the body.
fn unseal(line: &str) -> Result<&str, ProtocolError> {
    let line = line.trim_end_matches(['\n', '\r']);
    let (body, crc) = line.rsplit_once('*').ok_or(ProtocolError::Checksum)?;
    // Exactly the form we write: a damaged trailer is damage even if it parses to the same value.
    if crc.len() != 8
        || !crc
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
    {
        return Err(ProtocolError::Checksum);
    }
    let crc = u32::from_str_radix(crc, 16).map_err(|_| ProtocolError::Checksum)?;
    if crc != crc32(body.as_bytes()) {
        return Err(ProtocolError::Checksum);
    }
    Ok(body)
}

fn push_list(out: &mut String, values: &[f64]) {
    let _ = write!(out, " {}", values.len());
    for v in values {
        let _ = write!(out, " {v}");
    }
}

/// Encodes a request frame (with its trailing newline).
#[must_use]
pub fn encode_request(seq: u64, request: &Request) -> String {
    let mut body = seq.to_string();
    match request {
        Request::Hello { session } => {
            let _ = write!(body, " HELLO {session:016x}");
        }
        Request::Enable(on) => {
            let _ = write!(body, " ENABLE {}", u8::from(*on));
        }
        Request::Set(currents) => {
            body.push_str(" SET");
            push_list(&mut body, currents);
        }
        Request::Heartbeat => body.push_str(" HB"),
        Request::Status => body.push_str(" STATUS"),
        Request::EmergencyStop => body.push_str(" ESTOP"),
        Request::Stats => body.push_str(" STATS"),
    }
    seal(&body)
}

/// Encodes a reply frame (with its trailing newline).
#[must_use]
pub fn encode_reply(seq: u64, reply: &Reply) -> String {
    let mut body = seq.to_string();
    match reply {
        Reply::Hello {
            last_seq,
            n_channels,
        } => {
            let _ = write!(body, " HELLO {last_seq} {n_channels}");
        }
        Reply::Status(s) => {
            let _ = write!(body, " ST {} {} {:x}", s.t_s, u8::from(s.enabled), s.faults);
            push_list(&mut body, &s.measured_a);
            push_list(&mut body, &s.temperature_c);
        }
        Reply::Stats(s) => {
            let _ = write!(
                body,
                " STATS {} {} {} {} {} {} {}",
                s.frames_ok,
                s.frames_bad,
                s.duplicates,
                s.stale,
                s.applied_sets,
                s.gaps,
                s.watchdog_trips
            );
        }
        Reply::Nak(r) => {
            let _ = write!(body, " NAK {}", r.as_str());
        }
    }
    seal(&body)
}

/// Splits a verified body into tokens.
struct Tokens<'a> {
    it: std::str::SplitAsciiWhitespace<'a>,
}

impl<'a> Tokens<'a> {
    fn next(&mut self, what: &str) -> Result<&'a str, ProtocolError> {
        self.it
            .next()
            .ok_or_else(|| ProtocolError::Syntax(format!("missing {what}")))
    }

    fn parse<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, ProtocolError> {
        let tok = self.next(what)?;
        tok.parse()
            .map_err(|_| ProtocolError::Syntax(format!("bad {what}: {tok:?}")))
    }

    fn list(&mut self, what: &str) -> Result<Vec<f64>, ProtocolError> {
        let n: usize = self.parse(what)?;
        if n > MAX_FRAME_BYTES / 2 {
            return Err(ProtocolError::Syntax(format!("{what} count {n}")));
        }
        (0..n).map(|_| self.parse(what)).collect()
    }

    fn end(mut self) -> Result<(), ProtocolError> {
        match self.it.next() {
            None => Ok(()),
            Some(t) => Err(ProtocolError::Syntax(format!("trailing {t:?}"))),
        }
    }
}

fn open(line: &str) -> Result<(u64, &str, Tokens<'_>), ProtocolError> {
    if line.len() > MAX_FRAME_BYTES {
        return Err(ProtocolError::TooLong);
    }
    let body = unseal(line)?;
    let mut t = Tokens {
        it: body.split_ascii_whitespace(),
    };
    let seq = t.parse("sequence number")?;
    let verb = t.next("verb")?;
    Ok((seq, verb, t))
}

/// Decodes a request frame.
///
/// # Errors
/// [`ProtocolError`] for a damaged or malformed frame.
pub fn decode_request(line: &str) -> Result<(u64, Request), ProtocolError> {
    let (seq, verb, mut t) = open(line)?;
    let request = match verb {
        "HELLO" => {
            let tok = t.next("session")?;
            let session = u64::from_str_radix(tok, 16)
                .map_err(|_| ProtocolError::Syntax(format!("bad session {tok:?}")))?;
            Request::Hello { session }
        }
        "ENABLE" => match t.next("flag")? {
            "0" => Request::Enable(false),
            "1" => Request::Enable(true),
            other => return Err(ProtocolError::Syntax(format!("bad flag {other:?}"))),
        },
        "SET" => Request::Set(t.list("current")?),
        "HB" => Request::Heartbeat,
        "STATUS" => Request::Status,
        "ESTOP" => Request::EmergencyStop,
        "STATS" => Request::Stats,
        other => return Err(ProtocolError::Syntax(format!("unknown verb {other:?}"))),
    };
    t.end()?;
    Ok((seq, request))
}

/// Decodes a reply frame.
///
/// # Errors
/// [`ProtocolError`] for a damaged or malformed frame.
pub fn decode_reply(line: &str) -> Result<(u64, Reply), ProtocolError> {
    let (seq, verb, mut t) = open(line)?;
    let reply = match verb {
        "HELLO" => Reply::Hello {
            last_seq: t.parse("last sequence number")?,
            n_channels: t.parse("channel count")?,
        },
        "ST" => {
            let t_s = t.parse("time")?;
            let enabled = match t.next("enabled")? {
                "0" => false,
                "1" => true,
                other => return Err(ProtocolError::Syntax(format!("bad flag {other:?}"))),
            };
            let tok = t.next("faults")?;
            let faults = u32::from_str_radix(tok, 16)
                .map_err(|_| ProtocolError::Syntax(format!("bad faults {tok:?}")))?;
            Reply::Status(DeviceStatus {
                t_s,
                enabled,
                faults,
                measured_a: t.list("current")?,
                temperature_c: t.list("temperature")?,
            })
        }
        "STATS" => Reply::Stats(DeviceStats {
            frames_ok: t.parse("counter")?,
            frames_bad: t.parse("counter")?,
            duplicates: t.parse("counter")?,
            stale: t.parse("counter")?,
            applied_sets: t.parse("counter")?,
            gaps: t.parse("counter")?,
            watchdog_trips: t.parse("counter")?,
        }),
        "NAK" => {
            let tok = t.next("reason")?;
            Reply::Nak(
                NakReason::parse(tok)
                    .ok_or_else(|| ProtocolError::Syntax(format!("bad reason {tok:?}")))?,
            )
        }
        other => return Err(ProtocolError::Syntax(format!("unknown verb {other:?}"))),
    };
    t.end()?;
    Ok((seq, reply))
}

/// Splits a byte stream into lines; a line longer than [`MAX_FRAME_BYTES`] is reported once
/// and skipped up to its newline.
#[derive(Debug, Default)]
pub struct LineBuffer {
    buf: Vec<u8>,
    skipping: bool,
}

impl LineBuffer {
    /// An empty buffer.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete line (without its newline), if any. Invalid UTF-8 is reported as a
    /// checksum error: it cannot be a frame that was sent.
    pub fn next_line(&mut self) -> Option<Result<String, ProtocolError>> {
        loop {
            match self.buf.iter().position(|&b| b == b'\n') {
                Some(pos) => {
                    let line: Vec<u8> = self.buf.drain(..=pos).collect();
                    if std::mem::take(&mut self.skipping) {
                        continue;
                    }
                    let line = &line[..line.len() - 1];
                    if line.len() > MAX_FRAME_BYTES {
                        return Some(Err(ProtocolError::TooLong));
                    }
                    return Some(
                        String::from_utf8(line.to_vec()).map_err(|_| ProtocolError::Checksum),
                    );
                }
                None if self.buf.len() > MAX_FRAME_BYTES => {
                    self.buf.clear();
                    if !self.skipping {
                        self.skipping = true;
                        return Some(Err(ProtocolError::TooLong));
                    }
                    return None;
                }
                None => return None,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn crc32_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn frame_layout_is_as_documented() {
        let f = encode_request(7, &Request::Set(vec![0.5, -1.25]));
        let body = "7 SET 2 0.5 -1.25";
        assert_eq!(f, format!("{body}*{:08x}\n", crc32(body.as_bytes())));
    }

    #[test]
    fn every_single_bit_flip_is_detected() {
        let f = encode_request(42, &Request::Set(vec![0.125, -0.75, 1e-3]));
        let bytes = f.trim_end().as_bytes().to_vec();
        for i in 0..bytes.len() {
            for bit in 0..8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                if let Ok(s) = String::from_utf8(b) {
                    assert!(decode_request(&s).is_err(), "flip {i}:{bit} accepted: {s}");
                }
            }
        }
    }

    #[test]
    fn regression_uppercase_checksum_digits_are_rejected() {
        // Bug: the trailer was parsed case-insensitively, so flipping bit 5 of a hex letter
        // (a -> A) went unnoticed. Found by the round-trip property test.
        let body = "5 HB";
        let crc = format!("{:08x}", crc32(body.as_bytes()));
        assert!(
            crc.bytes().any(|b| b.is_ascii_alphabetic()),
            "pick a body with a letter: {crc}"
        );
        assert!(decode_request(&format!("{body}*{crc}")).is_ok());
        assert!(decode_request(&format!("{body}*{}", crc.to_uppercase())).is_err());
        assert!(decode_request(&format!("{body}*+{}", &crc[1..])).is_err());
    }

    #[test]
    fn line_buffer_splits_and_skips_overlong() {
        let mut lb = LineBuffer::new();
        lb.push(b"a\nb");
        assert_eq!(lb.next_line(), Some(Ok("a".into())));
        assert_eq!(lb.next_line(), None);
        lb.push(&vec![b'x'; MAX_FRAME_BYTES + 10]);
        assert_eq!(lb.next_line(), Some(Err(ProtocolError::TooLong)));
        lb.push(b"yy\nc\n");
        assert_eq!(lb.next_line(), Some(Ok("c".into())));
    }
}
