//! Monte Carlo sweeps: one scenario run over many seeds and over the cartesian product of
//! overridden fields, in parallel, restartable, shardable across machines, and summarised with
//! intervals (see `docs/sweeps.md`).
//!
//! Layout of an output directory:
//! - `sweep.json`: the plan (base scenario fingerprint, overrides, settings, seeds) and shard;
//! - `runs/<id>.json`: one record per run, written by temp file and rename the moment it ends;
//!   a restart with the same arguments reuses every record whose scenario is unchanged;
//! - `runs.csv`, `summary.csv`, `paired.csv`, `plots/*.svg`: aggregated from the records, so a
//!   [`merge`] of shard directories writes the same `summary.csv` as one unsharded sweep.
//!
//! ```
//! use sim_runner::sweep::{Override, SeedRange, Shard, wilson_interval};
//!
//! let set: Override = "tracker.noise_um=0,20,40".parse()?;
//! assert_eq!(set.values.len(), 3);
//! let seeds: SeedRange = "100..110".parse()?;
//! assert_eq!(seeds.len(), 10);
//! let shard: Shard = "2/4".parse()?;
//! assert!(shard.contains(1) && !shard.contains(2));
//!
//! // 8 successes out of 10 runs: the Wilson 95 % interval.
//! let ci = wilson_interval(8, 10).expect("n > 0");
//! assert!((ci.lo - 0.4902).abs() < 1e-4 && (ci.hi - 0.9433).abs() < 1e-4);
//! # Ok::<(), sim_runner::sweep::SweepError>(())
//! ```

mod aggregate;
mod args;
mod error;
mod execute;
mod overrides;
mod plan;
mod plots;
mod record;
mod spec;
mod stats;
mod tables;

use std::path::{Path, PathBuf};
use std::time::Duration;

pub use aggregate::{
    Metric, MetricSummary, PairedComparison, SettingSummary, compare_with_baseline,
    summarise_settings,
};
pub use args::{MergeArgs, SweepArgs};
pub use error::SweepError;
pub use execute::{Ended, run_one};
pub use overrides::{apply_overrides, parse_value};
pub use plan::{Manifest, RunKey, Setting, SweepPlan};
pub use record::{Outcome, RunRecord, RunStatus, fingerprint, flatten};
pub use spec::{Override, SeedRange, Shard, SweepSpec};
pub use stats::{
    BOOTSTRAP_RESAMPLES, Estimate, Interval, Statistic, Z95, bootstrap, paired_difference,
    quantile_sorted, wilson_interval, wilson_interval_z,
};

use crate::scenario::Scenario;
use execute::{Job, run_all};
use record::{read_record, write_atomic};

/// What a sweep or a merge produced.
#[derive(Debug, Clone)]
pub struct SweepReport {
    /// The sweep.
    pub plan: SweepPlan,
    /// The shard this report covers (`None`: every run).
    pub shard: Option<Shard>,
    /// Where the files are.
    pub out_dir: PathBuf,
    /// Runs simulated by this call.
    pub executed: usize,
    /// Runs whose existing record was reused.
    pub reused: usize,
    /// Ids of runs of the covered slice that have no record (a merge of incomplete shards).
    pub missing: Vec<String>,
    /// The records summarised, in plan order.
    pub records: Vec<RunRecord>,
    /// Per setting.
    pub settings: Vec<SettingSummary>,
    /// Each setting against setting 0 over shared seeds.
    pub paired: Vec<PairedComparison>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Warnings about the base scenario (`file:line:col: warning: ...`), for the user.
    pub warnings: Vec<String>,
}

impl SweepReport {
    /// The per-setting table and paired differences, for a terminal.
    #[must_use]
    pub fn table(&self) -> String {
        let mut out = tables::table(&self.settings, &self.paired);
        out.push_str(&tables::speed_table(&self.settings, &self.records));
        if !self.missing.is_empty() {
            out.push_str(&format!(
                "{} runs have no record yet (first: {})\n",
                self.missing.len(),
                self.missing[0]
            ));
        }
        out
    }
}

/// The scenario of every setting of `plan`: `base` with the setting's overrides.
///
/// # Errors
/// [`SweepError::BadPath`] / [`SweepError::BadValue`] naming the override that does not fit.
pub fn setting_scenarios(base: &Scenario, plan: &SweepPlan) -> Result<Vec<Scenario>, SweepError> {
    plan.settings
        .iter()
        .map(|s| {
            let sets: Vec<(&str, &str)> = plan
                .paths
                .iter()
                .map(String::as_str)
                .zip(s.values.iter().map(String::as_str))
                .collect();
            apply_overrides(base, &sets)
        })
        .collect()
}

/// Runs a sweep (or the shard of it `spec.shard` names) into `spec.out_dir` and summarises the
/// runs of that slice. Runs that already have a record for the same scenario are not redone.
/// `progress` draws a progress bar when stderr is a terminal.
///
/// # Errors
/// [`SweepError`] when the base scenario does not load, an argument or override is bad, or the
/// output cannot be written. A run that fails is recorded, never an error.
pub fn run_sweep(spec: &SweepSpec, progress: bool) -> Result<SweepReport, SweepError> {
    if spec.seeds.is_empty() {
        return Err(SweepError::Argument(format!(
            "no seeds to run ({})",
            spec.seeds
        )));
    }
    // Given twice, the last value won in every setting, and the settings were labelled by both.
    if let Some((_, o)) = spec
        .overrides
        .iter()
        .enumerate()
        .find(|(k, o)| spec.overrides[..*k].iter().any(|p| p.path == o.path))
    {
        return Err(SweepError::BadPath {
            path: o.path.clone(),
            reason: "set more than once: give all its values in one --set (path=v1,v2)".to_owned(),
        });
    }
    let timeout = spec
        .timeout_s
        .map(|t| {
            Duration::try_from_secs_f64(t).map_err(|_| {
                SweepError::Argument(format!("--timeout {t}: expected a number of seconds >= 0"))
            })
        })
        .transpose()?;
    let (base, warnings) = Scenario::load(&spec.file)?;
    let plan = SweepPlan::new(
        spec.file.display().to_string(),
        fingerprint(&base),
        &spec.overrides,
        spec.seeds,
    );
    let scenarios = setting_scenarios(&base, &plan)?;

    let runs_dir = spec.out_dir.join("runs");
    std::fs::create_dir_all(&runs_dir).map_err(SweepError::io(&runs_dir))?;
    write_manifest(&spec.out_dir, &plan, spec.shard)?;

    let keys = plan.shard_runs(spec.shard);
    let mut jobs = Vec::new();
    let mut reused = 0;
    for key in &keys {
        let mut scenario = scenarios[key.setting].clone();
        scenario.seed = key.seed;
        let done = match read_record(&record_path(&spec.out_dir, *key)) {
            Ok(Some(r)) => r.fingerprint == fingerprint(&scenario) && r.id == key.id(),
            // A record that does not parse is redone rather than trusted.
            Ok(None) | Err(SweepError::Corrupt { .. }) => false,
            Err(e) => return Err(e),
        };
        if done {
            reused += 1;
        } else {
            jobs.push(Job {
                key: *key,
                values: &plan.settings[key.setting].values,
                scenario,
            });
        }
    }
    let executed = jobs.len();
    run_all(jobs, spec.jobs, timeout, &runs_dir, progress)?;

    let (found, missing) = collect(std::slice::from_ref(&spec.out_dir), &keys)?;
    let records = found.into_iter().map(|(r, _)| r).collect();
    let mut report = summarise(plan, spec.shard, &spec.out_dir, records, missing)?;
    report.executed = executed;
    report.reused = reused;
    report.warnings = warnings.iter().map(ToString::to_string).collect();
    Ok(report)
}

/// Combines the output directories of one sweep's shards into `out_dir`: the records are copied
/// into `out_dir/runs/` and summarised as if one machine had run them all (same `summary.csv`,
/// byte for byte, once every shard is complete). A run found in several directories is taken
/// from the first.
///
/// # Errors
/// [`SweepError::Mismatch`] when the directories hold different sweeps, I/O and parse errors of
/// their files.
pub fn merge(dirs: &[PathBuf], out_dir: &Path) -> Result<SweepReport, SweepError> {
    let Some(first) = dirs.first() else {
        return Err(SweepError::Argument(
            "merge needs at least one directory".to_owned(),
        ));
    };
    let plan = read_manifest(first)?.plan;
    for dir in &dirs[1..] {
        if let Some(reason) = plan.difference(&read_manifest(dir)?.plan) {
            return Err(SweepError::Mismatch {
                dir: dir.clone(),
                reason,
            });
        }
    }
    let keys: Vec<RunKey> = plan.runs().collect();
    let (found, missing) = collect(dirs, &keys)?;
    let (records, sources): (Vec<RunRecord>, Vec<PathBuf>) = found.into_iter().unzip();
    let runs_dir = out_dir.join("runs");
    std::fs::create_dir_all(&runs_dir).map_err(SweepError::io(&runs_dir))?;
    let out_runs = std::fs::canonicalize(&runs_dir).map_err(SweepError::io(&runs_dir))?;
    for (r, source) in records.iter().zip(&sources) {
        // Merging a directory into itself copies nothing.
        if source
            .parent()
            .and_then(|d| std::fs::canonicalize(d).ok())
            .is_some_and(|d| d == out_runs)
        {
            continue;
        }
        // The bytes as the shard wrote them, not a re-serialisation.
        let bytes = std::fs::read(source).map_err(SweepError::io(source))?;
        write_atomic(&runs_dir.join(format!("{}.json", r.id)), &bytes)?;
    }
    write_manifest(out_dir, &plan, None)?;
    summarise(plan, None, out_dir, records, missing)
}

fn record_path(dir: &Path, key: RunKey) -> PathBuf {
    dir.join("runs").join(format!("{}.json", key.id()))
}

fn write_manifest(dir: &Path, plan: &SweepPlan, shard: Option<Shard>) -> Result<(), SweepError> {
    let manifest = Manifest {
        plan: plan.clone(),
        shard,
    };
    let path = dir.join("sweep.json");
    let bytes = serde_json::to_vec_pretty(&manifest).map_err(|e| SweepError::Output {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    write_atomic(&path, &bytes)
}

fn read_manifest(dir: &Path) -> Result<Manifest, SweepError> {
    let path = dir.join("sweep.json");
    let text = std::fs::read_to_string(&path).map_err(SweepError::io(&path))?;
    serde_json::from_str(&text).map_err(|e| SweepError::Corrupt {
        path,
        reason: e.to_string(),
    })
}

/// The records of `keys` found in `dirs` (first directory wins) with their files, and the ids of
/// those missing.
#[allow(clippy::type_complexity)]
fn collect(
    dirs: &[PathBuf],
    keys: &[RunKey],
) -> Result<(Vec<(RunRecord, PathBuf)>, Vec<String>), SweepError> {
    let mut records = Vec::with_capacity(keys.len());
    let mut missing = Vec::new();
    for key in keys {
        let mut found = None;
        for dir in dirs {
            let path = record_path(dir, *key);
            if let Some(r) = read_record(&path)? {
                if r.setting != key.setting || r.seed != key.seed {
                    return Err(SweepError::Corrupt {
                        path,
                        reason: format!("holds run {} instead of {}", r.id, key.id()),
                    });
                }
                found = Some((r, path));
                break;
            }
        }
        match found {
            Some(r) => records.push(r),
            None => missing.push(key.id()),
        }
    }
    Ok((records, missing))
}

fn summarise(
    plan: SweepPlan,
    shard: Option<Shard>,
    out_dir: &Path,
    records: Vec<RunRecord>,
    missing: Vec<String>,
) -> Result<SweepReport, SweepError> {
    let settings = summarise_settings(&plan, &records);
    let paired = compare_with_baseline(&plan, &records);
    let mut files = Vec::new();
    let path = out_dir.join("runs.csv");
    tables::write_runs_csv(&path, &plan, &records)?;
    files.push(path);
    let path = out_dir.join("summary.csv");
    tables::write_summary_csv(&path, &plan, &settings)?;
    files.push(path);
    let path = out_dir.join("paired.csv");
    tables::write_paired_csv(&path, &paired)?;
    files.push(path);
    files.extend(plots::write_plots(out_dir, &plan.paths, &settings)?);
    Ok(SweepReport {
        plan,
        shard,
        out_dir: out_dir.to_owned(),
        executed: 0,
        reused: 0,
        missing,
        records,
        settings,
        paired,
        files,
        warnings: Vec::new(),
    })
}
