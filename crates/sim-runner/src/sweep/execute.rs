//! Running the runs: one at a time with its failures caught, many at once on a rayon pool.

use std::io::IsTerminal;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::path::Path;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use super::SweepError;
use super::plan::RunKey;
use super::record::{Outcome, RunRecord, RunStatus, fingerprint, flatten, write_atomic};
use crate::scenario::Scenario;
use crate::sim::{self, Summary};

/// The unwinding payload that stops a run at its wall-clock limit.
struct TimedOut;

/// How one run ended: its status, the reason if it failed, its summary if it ran.
pub type Ended = (RunStatus, String, Option<Summary>);

/// Runs one scenario, turning every way it can fail into data: invalid scenario
/// ([`sim::SimError::Invalid`], from `sim::run`'s own validation), any other [`sim::SimError`], a
/// panic, or going over `timeout`.
///
/// The limit is checked when the simulator reports progress (every 100 control ticks), so a run
/// stops at most that long after its limit.
#[must_use]
pub fn run_one(scenario: &Scenario, timeout: Option<Duration>) -> Ended {
    let start = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        sim::run(scenario, |_| {
            if timeout.is_some_and(|limit| start.elapsed() >= limit) {
                // `resume_unwind` skips the panic hook: a timeout prints nothing.
                resume_unwind(Box::new(TimedOut));
            }
        })
    }));
    match outcome {
        Ok(Ok(out)) => (RunStatus::Ok, String::new(), Some(out.summary)),
        Ok(Err(e)) => (RunStatus::Error, e.to_string(), None),
        Err(payload) if payload.is::<TimedOut>() => (
            RunStatus::Timeout,
            format!(
                "over the {} s wall-clock limit",
                timeout.map_or(0.0, |t| t.as_secs_f64())
            ),
            None,
        ),
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(ToString::to_string)
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown payload".to_owned());
            (RunStatus::Error, format!("panicked: {message}"), None)
        }
    }
}

/// The record of a run that ended as `ended`.
#[must_use]
pub fn record(key: RunKey, values: &[String], scenario: &Scenario, ended: Ended) -> RunRecord {
    let (status, reason, summary) = ended;
    RunRecord {
        id: key.id(),
        setting: key.setting,
        seed: key.seed,
        values: values.to_vec(),
        fingerprint: fingerprint(scenario),
        status,
        reason,
        outcome: summary.as_ref().map(Outcome::from_summary),
        metrics: summary
            .as_ref()
            .and_then(|s| serde_json::to_value(s).ok())
            .map(|v| flatten(&v))
            .unwrap_or_default(),
    }
}

/// One run still to do.
pub struct Job<'a> {
    /// Which run.
    pub key: RunKey,
    /// Its setting's override values.
    pub values: &'a [String],
    /// The scenario, seed included.
    pub scenario: Scenario,
}

/// Runs `jobs` on `threads` workers (0: every core; never more workers than runs, so that a
/// `--jobs 100000` typo does not spend minutes starting threads with nothing to do), writing
/// each record into `runs_dir` as it finishes. A progress bar (ETA, runs/s) is drawn only when asked and stderr is a terminal.
///
/// # Errors
/// [`SweepError::Pool`] when the workers cannot start, [`SweepError::Io`] when a record cannot
/// be written (the runs already written stay).
pub fn run_all(
    jobs: Vec<Job<'_>>,
    threads: usize,
    timeout: Option<Duration>,
    runs_dir: &Path,
    progress: bool,
) -> Result<(), SweepError> {
    let threads = if threads == 0 {
        0
    } else {
        threads.min(jobs.len()).max(1)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| SweepError::Pool {
            jobs: threads,
            reason: e.to_string(),
        })?;
    let bar = if progress && std::io::stderr().is_terminal() {
        let bar = ProgressBar::new(jobs.len() as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "sweep [{bar:40}] {pos}/{len} runs, {per_sec}, eta {eta} {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let result = pool.install(|| {
        jobs.into_par_iter().try_for_each(|job| {
            let ended = run_one(&job.scenario, timeout);
            let rec = record(job.key, job.values, &job.scenario, ended);
            if rec.status != RunStatus::Ok {
                bar.set_message(format!(
                    "(last failure: {} {})",
                    rec.id,
                    rec.status.as_str()
                ));
            }
            let bytes = serde_json::to_vec_pretty(&rec).map_err(|e| SweepError::Output {
                path: runs_dir.join(&rec.id),
                reason: e.to_string(),
            })?;
            write_atomic(&runs_dir.join(format!("{}.json", rec.id)), &bytes)?;
            bar.inc(1);
            Ok(())
        })
    });
    bar.finish_and_clear();
    result
}
