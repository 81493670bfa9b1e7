//! One run's result file, `runs/<id>.json`, written whole or not at all.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use super::SweepError;
use crate::sim::Summary;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// It ran to its end (whether or not the robots succeeded).
    Ok,
    /// The scenario was invalid, could not be built, failed at run time, or panicked.
    Error,
    /// It went over the per-run wall-clock limit.
    Timeout,
}

impl RunStatus {
    /// `ok`, `error` or `timeout`.
    #[must_use]
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Ok => "ok",
            RunStatus::Error => "error",
            RunStatus::Timeout => "timeout",
        }
    }
}

/// The per-run numbers the sweep summarises, reduced over robots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The run's success flag (every robot at its goal, no collision, no limit violation).
    pub success: bool,
    /// When the last robot reached its last goal, s; `None` unless every robot did.
    pub time_to_goal_s: Option<f64>,
    /// RMS over robots of each robot's RMS tracking error, m.
    pub rms_tracking_error_m: f64,
    /// The largest tracking error of any robot, m; `None` in records written before it was
    /// kept.
    #[serde(default)]
    pub max_tracking_error_m: Option<f64>,
    /// Coil energy, J.
    pub energy_j: f64,
    /// Fraction of ticks whose allocation was not exact.
    pub saturated_fraction: f64,
}

impl Outcome {
    /// Reduces a run summary.
    #[must_use]
    pub fn from_summary(summary: &Summary) -> Self {
        let times: Option<Vec<f64>> = summary.robots.iter().map(|r| r.time_to_goal_s).collect();
        let n = summary.robots.len().max(1) as f64;
        let mean_sq = summary
            .robots
            .iter()
            .map(|r| r.rms_tracking_error_m * r.rms_tracking_error_m)
            .sum::<f64>()
            / n;
        Self {
            success: summary.success,
            time_to_goal_s: times.and_then(|t| t.into_iter().reduce(f64::max)),
            rms_tracking_error_m: mean_sq.sqrt(),
            max_tracking_error_m: Some(
                summary
                    .robots
                    .iter()
                    .map(|r| r.max_tracking_error_m)
                    .fold(0.0, f64::max),
            ),
            energy_j: summary.energy_j,
            saturated_fraction: summary.saturated_fraction,
        }
    }
}

/// `runs/<id>.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// [`super::RunKey::id`].
    pub id: String,
    /// The setting's index.
    pub setting: usize,
    /// The seed.
    pub seed: u64,
    /// The setting's override values, as written.
    pub values: Vec<String>,
    /// Fingerprint of the exact scenario run: a restart redoes the run when it changed.
    pub fingerprint: String,
    /// How it ended.
    pub status: RunStatus,
    /// Why it failed; empty when it did not.
    pub reason: String,
    /// The reduced numbers, for `ok` runs.
    pub outcome: Option<Outcome>,
    /// Every field of the run's summary, flattened (`robots.0.time_to_goal_s`), for `ok` runs.
    pub metrics: Map<String, Value>,
}

impl RunRecord {
    /// The success flag of `ok` runs; failed runs did not succeed.
    #[must_use]
    pub fn succeeded(&self) -> bool {
        self.outcome.as_ref().is_some_and(|o| o.success)
    }
}

/// Flattens nested objects and lists into dotted keys.
#[must_use]
pub fn flatten(value: &Value) -> Map<String, Value> {
    fn walk(prefix: &str, value: &Value, out: &mut Map<String, Value>) {
        let key = |k: &str| {
            if prefix.is_empty() {
                k.to_owned()
            } else {
                format!("{prefix}.{k}")
            }
        };
        match value {
            Value::Object(map) => map.iter().for_each(|(k, v)| walk(&key(k), v, out)),
            Value::Array(items) => items
                .iter()
                .enumerate()
                .for_each(|(i, v)| walk(&key(&i.to_string()), v, out)),
            leaf => {
                out.insert(prefix.to_owned(), leaf.clone());
            }
        }
    }
    let mut out = Map::new();
    walk("", value, &mut out);
    out
}

/// A stable 64-bit FNV-1a fingerprint, in hex, of a value's compact JSON (stable across Rust
/// versions, unlike `DefaultHasher`).
#[must_use]
pub fn fingerprint(value: &impl Serialize) -> String {
    let text = serde_json::to_string(value).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename, so a
/// reader (or a restart after a kill) sees the old file or the whole new one, never a part.
///
/// # Errors
/// [`SweepError::Io`] when writing or renaming fails.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp: PathBuf = path.with_file_name(format!(
        ".{name}.tmp-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::write(&tmp, bytes).map_err(SweepError::io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(SweepError::io(path))
}

/// Reads a record; `Ok(None)` when there is none.
///
/// # Errors
/// [`SweepError::Io`] when it exists but cannot be read, [`SweepError::Corrupt`] when it does
/// not parse.
pub fn read_record(path: &Path) -> Result<Option<RunRecord>, SweepError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(SweepError::io(path)(e)),
    };
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| SweepError::Corrupt {
            path: path.to_owned(),
            reason: e.to_string(),
        })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::sweep::aggregate::Metric;

    /// A run summary of two robots whose largest errors are 120 and 310 um.
    fn two_robots() -> Summary {
        let robot = |name: &str, max_um: f64| {
            serde_json::json!({
                "name": name, "reached_goal": true, "time_to_goal_s": 10.0,
                "rms_tracking_error_m": 4e-5, "max_tracking_error_m": max_um * 1e-6,
                "path_length_m": 0.01,
            })
        };
        serde_json::from_value(serde_json::json!({
            "scenario": "s", "seed": 1, "success": true,
            "robots": [robot("a", 120.0), robot("b", 310.0)],
            "collisions": 0, "max_current_a": 0.5, "current_limit_violations": 0,
            "energy_j": 1.0, "saturated_fraction": 0.0, "planner_ms_p50": 0.0,
            "planner_ms_p99": 0.0, "tick_us_p50": 1.0, "tick_us_p99": 2.0,
            "sim_time_s": 20.0, "wall_time_s": 0.1,
        }))
        .unwrap()
    }

    /// The sweep's largest tracking error is the worst robot's, not a mean over them.
    #[test]
    fn the_max_tracking_error_is_the_worst_robots() {
        let o = Outcome::from_summary(&two_robots());
        assert_eq!(o.max_tracking_error_m, Some(310e-6));
        assert_eq!(Metric::MaxTrackingError.of(&o), Some(310e-6));
    }

    /// A record written before the metric was kept resumes with the metric undefined (left
    /// out of its statistics), not as a zero error.
    #[test]
    fn an_older_record_has_no_max_tracking_error() {
        let o: Outcome = serde_json::from_value(serde_json::json!({
            "success": true, "time_to_goal_s": 14.2, "rms_tracking_error_m": 4e-5,
            "energy_j": 19.0, "saturated_fraction": 0.001,
        }))
        .unwrap();
        assert_eq!(o.max_tracking_error_m, None);
        assert_eq!(Metric::MaxTrackingError.of(&o), None);
        assert_eq!(Metric::RmsTrackingError.of(&o), Some(4e-5));
    }
}
