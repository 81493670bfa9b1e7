//! Recording every command and status to CSV, and replaying a recorded session.
//!
//! One record per line, no header, a variable number of fields (RFC 4180 CSV):
//!
//! * `cmd,T,N,I_1,...,I_N`: a command at time T (s), N currents (A, coil order);
//! * `status,T,ENABLED,N,I_1,...,I_N,M,TEMP_1,...,TEMP_M`: the driver's answer (M = 0: no
//!   temperatures);
//! * `error,T,MESSAGE`: the driver's error instead of a status;
//! * `estop,T`: an emergency stop (T is the time of the last command).
//!
//! Numbers use Rust's shortest round-trip form, so a replay is bit-exact.

use std::io::{Read, Write};

use magnav_core::{CoilDriver, DriverStatus, HardwareError};
use serde::{Deserialize, Serialize};

/// One recorded event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SessionEntry {
    /// A command.
    Command {
        /// Time, s.
        t_s: f64,
        /// Currents, coil order, A.
        currents_a: Vec<f64>,
    },
    /// The status the driver returned.
    Status(DriverStatus),
    /// The error the driver returned.
    Error {
        /// Time, s.
        t_s: f64,
        /// The error's message.
        message: String,
    },
    /// An emergency stop.
    EmergencyStop {
        /// Time of the last command, s.
        t_s: f64,
    },
}

/// Wraps a driver and writes every command and answer to `out`.
#[derive(Debug)]
pub struct RecordingDriver<D, W: Write> {
    inner: D,
    out: csv::Writer<W>,
    last_t: f64,
}

fn io_err(e: impl std::fmt::Display) -> HardwareError {
    HardwareError::Link(format!("recording: {e}"))
}

impl<D: CoilDriver, W: Write> RecordingDriver<D, W> {
    /// Records `inner`'s session to `out`.
    pub fn new(inner: D, out: W) -> Self {
        Self {
            inner,
            out: csv::WriterBuilder::new()
                .flexible(true)
                .has_headers(false)
                .from_writer(out),
            last_t: 0.0,
        }
    }

    /// The recorded driver.
    #[must_use]
    pub fn inner(&self) -> &D {
        &self.inner
    }

    /// Flushes and returns the driver and the writer.
    ///
    /// # Errors
    /// [`HardwareError::Link`] when flushing fails.
    pub fn finish(self) -> Result<(D, W), HardwareError> {
        let w = self.out.into_inner().map_err(io_err)?;
        Ok((self.inner, w))
    }

    fn write(&mut self, entry: &SessionEntry) -> Result<(), HardwareError> {
        let record = to_record(entry);
        self.out.write_record(&record).map_err(io_err)?;
        self.out.flush().map_err(io_err)
    }
}

fn to_record(entry: &SessionEntry) -> Vec<String> {
    let list = |r: &mut Vec<String>, v: &[f64]| {
        r.push(v.len().to_string());
        r.extend(v.iter().map(f64::to_string));
    };
    let mut r = Vec::new();
    match entry {
        SessionEntry::Command { t_s, currents_a } => {
            r.push("cmd".into());
            r.push(t_s.to_string());
            list(&mut r, currents_a);
        }
        SessionEntry::Status(s) => {
            r.push("status".into());
            r.push(s.t_s.to_string());
            r.push(u8::from(s.enabled).to_string());
            list(&mut r, &s.measured_a);
            list(&mut r, s.temperature_c.as_deref().unwrap_or(&[]));
        }
        SessionEntry::Error { t_s, message } => {
            r.push("error".into());
            r.push(t_s.to_string());
            r.push(message.clone());
        }
        SessionEntry::EmergencyStop { t_s } => {
            r.push("estop".into());
            r.push(t_s.to_string());
        }
    }
    r
}

impl<D: CoilDriver, W: Write> CoilDriver for RecordingDriver<D, W> {
    fn n_coils(&self) -> usize {
        self.inner.n_coils()
    }

    fn apply(&mut self, t_s: f64, commanded_a: &[f64]) -> Result<DriverStatus, HardwareError> {
        self.last_t = t_s;
        self.write(&SessionEntry::Command {
            t_s,
            currents_a: commanded_a.to_vec(),
        })?;
        let result = self.inner.apply(t_s, commanded_a);
        match &result {
            Ok(s) => self.write(&SessionEntry::Status(s.clone()))?,
            Err(e) => self.write(&SessionEntry::Error {
                t_s,
                message: e.to_string(),
            })?,
        }
        result
    }

    fn emergency_stop(&mut self) -> Result<(), HardwareError> {
        self.write(&SessionEntry::EmergencyStop { t_s: self.last_t })?;
        self.inner.emergency_stop()
    }
}

/// Reads a recorded session.
///
/// # Errors
/// [`HardwareError::Link`] naming the first record that does not parse.
pub fn read_session(input: impl Read) -> Result<Vec<SessionEntry>, HardwareError> {
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .has_headers(false)
        .from_reader(input);
    let mut entries = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let record = record.map_err(io_err)?;
        let entry =
            parse_record(&record).map_err(|what| io_err(format!("record {}: {what}", line + 1)))?;
        entries.push(entry);
    }
    Ok(entries)
}

/// Reads fields of one record in order.
struct Fields<'a> {
    record: &'a csv::StringRecord,
    at: usize,
}

impl<'a> Fields<'a> {
    fn next(&mut self, what: &str) -> Result<&'a str, String> {
        let f = self
            .record
            .get(self.at)
            .ok_or_else(|| format!("missing {what}"))?;
        self.at += 1;
        Ok(f)
    }

    fn num(&mut self, what: &str) -> Result<f64, String> {
        let f = self.next(what)?;
        f.parse().map_err(|_| format!("bad {what} {f:?}"))
    }

    fn list(&mut self, what: &str) -> Result<Vec<f64>, String> {
        let f = self.next(what)?;
        let n: usize = f.parse().map_err(|_| format!("bad {what} count {f:?}"))?;
        if n > self.record.len() {
            return Err(format!("{what} count {n} past the record's end"));
        }
        (0..n).map(|_| self.num(what)).collect()
    }
}

fn parse_record(record: &csv::StringRecord) -> Result<SessionEntry, String> {
    let mut f = Fields { record, at: 0 };
    let kind = f.next("kind")?;
    let t_s = f.num("time")?;
    Ok(match kind {
        "cmd" => SessionEntry::Command {
            t_s,
            currents_a: f.list("current")?,
        },
        "status" => {
            let enabled = f.next("enabled")? == "1";
            let measured_a = f.list("current")?;
            let temps = f.list("temperature")?;
            SessionEntry::Status(DriverStatus {
                t_s,
                measured_a,
                temperature_c: (!temps.is_empty()).then_some(temps),
                enabled,
            })
        }
        "error" => SessionEntry::Error {
            t_s,
            message: f.next("message")?.to_owned(),
        },
        "estop" => SessionEntry::EmergencyStop { t_s },
        other => return Err(format!("unknown kind {other:?}")),
    })
}

/// Plays a recorded session back: each `apply` returns the recorded answer to the next
/// recorded command, after checking that the command is the recorded one (bit for bit).
#[derive(Debug, Clone)]
pub struct ReplayDriver {
    entries: Vec<SessionEntry>,
    next: usize,
    n_coils: usize,
}

impl ReplayDriver {
    /// A replay of `entries`.
    #[must_use]
    pub fn new(entries: Vec<SessionEntry>) -> Self {
        let n_coils = entries
            .iter()
            .find_map(|e| match e {
                SessionEntry::Command { currents_a, .. } => Some(currents_a.len()),
                _ => None,
            })
            .unwrap_or(0);
        Self {
            entries,
            next: 0,
            n_coils,
        }
    }

    /// The recorded commands in order, to drive another driver with the same session.
    #[must_use]
    pub fn commands(&self) -> Vec<(f64, Vec<f64>)> {
        self.entries
            .iter()
            .filter_map(|e| match e {
                SessionEntry::Command { t_s, currents_a } => Some((*t_s, currents_a.clone())),
                _ => None,
            })
            .collect()
    }

    /// True when every recorded entry has been played.
    #[must_use]
    pub fn finished(&self) -> bool {
        self.next >= self.entries.len()
    }

    fn diverged(&self, what: String) -> HardwareError {
        HardwareError::Fault(format!("replay diverged at entry {}: {what}", self.next))
    }
}

impl CoilDriver for ReplayDriver {
    fn n_coils(&self) -> usize {
        self.n_coils
    }

    fn apply(&mut self, t_s: f64, commanded_a: &[f64]) -> Result<DriverStatus, HardwareError> {
        match self.entries.get(self.next) {
            Some(SessionEntry::Command {
                t_s: rt,
                currents_a,
            }) => {
                let same = rt.to_bits() == t_s.to_bits()
                    && currents_a.len() == commanded_a.len()
                    && currents_a
                        .iter()
                        .zip(commanded_a)
                        .all(|(a, b)| a.to_bits() == b.to_bits());
                if !same {
                    return Err(self.diverged(format!(
                        "recorded {currents_a:?} at {rt} s, got {commanded_a:?} at {t_s} s"
                    )));
                }
            }
            other => return Err(self.diverged(format!("expected {other:?}, got a command"))),
        }
        self.next += 1;
        let answer = self.entries.get(self.next).cloned();
        self.next += 1;
        match answer {
            Some(SessionEntry::Status(s)) => Ok(s),
            Some(SessionEntry::Error { message, .. }) => Err(HardwareError::Fault(message)),
            other => Err(self.diverged(format!("no recorded answer: {other:?}"))),
        }
    }

    fn emergency_stop(&mut self) -> Result<(), HardwareError> {
        match self.entries.get(self.next) {
            Some(SessionEntry::EmergencyStop { .. }) => {
                self.next += 1;
                Ok(())
            }
            other => Err(self.diverged(format!("expected {other:?}, got an emergency stop"))),
        }
    }
}
