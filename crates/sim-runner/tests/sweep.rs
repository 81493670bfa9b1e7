//! Sweeps end to end on a tiny scenario: sharding and merging, restarts, failures as data,
//! overrides.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use sim_runner::scenario::{AllocatorSpec, CoilSystemSpec, ControllerSpec, Scenario};
use sim_runner::sweep::{
    Override, RunStatus, SeedRange, Shard, SweepError, SweepSpec, apply_overrides, merge, run_sweep,
};

/// Seed Fig. 7 cut down: one Ni/SU-8 robot on the 4-coil system, one cell to travel, 0.8 s.
const TINY: &str = r#"
Scenario(
    name: "tiny_fig7",
    coil_system: FourCoil(max_current_a: Some(5.0)),
    robots: [
        RobotSpec(
            name: "r1",
            kind: NickelSu8,
            start_um: (-5000.0, -5000.0),
            heading_deg: 45.0,
            goals_um: [(-4500.0, -5000.0)],
        ),
    ],
    obstacles: [
        Rect(min_um: (-3000.0, -7620.0), max_um: (-2000.0, 2500.0)),
    ],
    planner: PlannerSpec(connectivity: Eight, cell_um: 500.0),
    controller: Auto,
    allocator: MinPower,
    rates: RatesSpec(control_hz: 100.0, planner_hz: 50.0, substeps: 10),
    tracker: TrackerSpec(noise_um: 60.0),
    seed: 7,
    duration_s: 0.8,
)
"#;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("magnav-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn fixture(dir: &Path, text: &str) -> PathBuf {
    let file = dir.join("tiny.ron");
    std::fs::write(&file, text).unwrap();
    file
}

fn spec(file: &Path, out: &Path, sets: &[&str], seeds: &str) -> SweepSpec {
    SweepSpec {
        overrides: sets
            .iter()
            .map(|s| s.parse::<Override>().unwrap())
            .collect(),
        seeds: seeds.parse().unwrap(),
        jobs: 2,
        ..SweepSpec::new(file, out)
    }
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn run_files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// `--jobs 100000` for two runs started 100 000 threads first: the sweep did not finish
/// within a minute. The workers are now capped at the runs.
#[test]
fn regression_far_more_jobs_than_runs_start_only_what_the_runs_need() {
    let dir = scratch("jobs");
    let file = fixture(&dir, TINY);
    let mut s = spec(&file, &dir.join("out"), &["duration_s=0.05"], "0..2");
    s.jobs = 100_000;
    let report = run_sweep(&s, false).unwrap();
    assert_eq!(report.records.len(), 2);
    assert!(
        report.records.iter().all(|r| r.status == RunStatus::Ok),
        "{:?}",
        report.records
    );
}

#[test]
fn merged_shards_reproduce_the_unsharded_summary_byte_for_byte() {
    let dir = scratch("shards");
    let file = fixture(&dir, TINY);
    let sets = ["tracker.noise_um=20,80"];
    let whole = run_sweep(&spec(&file, &dir.join("whole"), &sets, "0..5"), false).unwrap();
    assert_eq!(whole.records.len(), 10);
    assert_eq!(whole.executed, 10);
    assert!(whole.missing.is_empty());

    let mut shard_dirs = Vec::new();
    let mut shard_sizes = Vec::new();
    for index in 1..=3 {
        let out = dir.join(format!("shard-{index}"));
        let mut s = spec(&file, &out, &sets, "0..5");
        s.shard = Some(Shard { index, count: 3 });
        let report = run_sweep(&s, false).unwrap();
        shard_sizes.push(report.records.len());
        shard_dirs.push(out);
    }
    // Round robin over 10 runs: 4, 3, 3, and every setting in every shard.
    assert_eq!(shard_sizes, vec![4, 3, 3]);

    let merged_dir = dir.join("merged");
    let merged = merge(&shard_dirs, &merged_dir).unwrap();
    assert!(merged.missing.is_empty());
    assert_eq!(merged.records.len(), 10);
    for name in ["summary.csv", "paired.csv"] {
        let a = read(&dir.join("whole").join(name));
        let b = read(&merged_dir.join(name));
        assert!(
            a == b,
            "{name} differs:\n{}\nvs\n{}",
            String::from_utf8_lossy(&a),
            String::from_utf8_lossy(&b)
        );
    }
    assert_eq!(run_files(&dir.join("whole")), run_files(&merged_dir));
    // The summary carries real data: two settings, five runs each.
    let summary = String::from_utf8(read(&merged_dir.join("summary.csv"))).unwrap();
    let lines: Vec<&str> = summary.lines().collect();
    assert_eq!(lines.len(), 3, "{summary}");
    assert!(lines[0].starts_with("setting,tracker.noise_um,runs,ok,"));
    assert!(lines[1].starts_with("0,20,5,5,0,0,"), "{}", lines[1]);
    assert!(lines[2].starts_with("1,80,5,5,0,0,"), "{}", lines[2]);
    assert!(merged.table().contains("tracker.noise_um=80"));

    // The merged directory is a complete sweep: the original command pointed at it runs nothing.
    let rerun = run_sweep(&spec(&file, &merged_dir, &sets, "0..5"), false).unwrap();
    assert_eq!((rerun.executed, rerun.reused), (0, 10));
    assert_eq!(
        read(&merged_dir.join("summary.csv")),
        read(&dir.join("whole/summary.csv"))
    );
    // Merging a directory into itself is harmless.
    let again = merge(std::slice::from_ref(&merged_dir), &merged_dir).unwrap();
    assert_eq!(again.records, merged.records);
}

#[test]
fn merge_reports_missing_runs_and_refuses_other_sweeps() {
    let dir = scratch("merge-mismatch");
    let file = fixture(&dir, TINY);
    let mut a = spec(&file, &dir.join("a"), &[], "0..2");
    a.shard = Some(Shard { index: 1, count: 2 });
    run_sweep(&a, false).unwrap();
    let partial = merge(&[dir.join("a")], &dir.join("partial")).unwrap();
    assert_eq!(partial.missing, vec!["s0000-seed1".to_owned()]);
    assert_eq!(partial.records.len(), 1);

    let b = spec(&file, &dir.join("b"), &[], "0..3");
    run_sweep(&b, false).unwrap();
    let err = merge(&[dir.join("a"), dir.join("b")], &dir.join("m")).unwrap_err();
    assert!(matches!(err, SweepError::Mismatch { .. }), "{err}");
    assert!(err.to_string().contains("seeds"), "{err}");
}

/// The command line says when a rerun reused its records: a finished sweep rerun into its
/// directory otherwise prints its table at once, as if it had run in no time.
#[test]
fn a_rerun_from_the_command_line_says_it_reused_its_runs() {
    let dir = scratch("cli-rerun");
    let file = fixture(&dir, TINY);
    let out = dir.join("out");
    let sweep = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_sim-runner"))
            .arg("sweep")
            .arg(&file)
            .args(["--runs", "2", "--jobs", "2", "--out"])
            .arg(&out)
            .output()
            .unwrap()
    };
    let first = sweep();
    assert!(first.status.success(), "{first:?}");
    let stderr = String::from_utf8_lossy(&first.stderr);
    assert!(!stderr.contains("reused"), "{stderr}");
    let again = sweep();
    assert!(again.status.success(), "{again:?}");
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(stderr.contains("2 of 2 runs reused from"), "{stderr}");
    assert_eq!(first.stdout, again.stdout, "the same table");
}

#[test]
fn restart_redoes_nothing_and_fills_only_the_gaps() {
    let dir = scratch("restart");
    let file = fixture(&dir, TINY);
    let out = dir.join("out");
    let s = spec(
        &file,
        &out,
        &["allocator=MinPower,DirectionPreserving"],
        "0..3",
    );
    let first = run_sweep(&s, false).unwrap();
    assert_eq!((first.executed, first.reused), (6, 0));
    let before: Vec<Vec<u8>> = run_files(&out)
        .iter()
        .map(|n| read(&out.join("runs").join(n)))
        .collect();

    // Same arguments: nothing is simulated again, no record is rewritten (a rerun would at
    // least change wall_time_s), and runs.csv has each run once.
    let again = run_sweep(&s, false).unwrap();
    assert_eq!((again.executed, again.reused), (0, 6));
    let after: Vec<Vec<u8>> = run_files(&out)
        .iter()
        .map(|n| read(&out.join("runs").join(n)))
        .collect();
    assert_eq!(before, after);
    let runs_csv = String::from_utf8(read(&out.join("runs.csv"))).unwrap();
    assert_eq!(runs_csv.lines().count(), 1 + 6);
    // Regression: the flattened summary repeated `seed`, giving runs.csv two seed columns.
    let header: Vec<&str> = runs_csv.lines().next().unwrap().split(',').collect();
    assert_eq!(
        header.iter().filter(|c| **c == "seed").count(),
        1,
        "{header:?}"
    );
    assert!(header.contains(&"robots.0.time_to_goal_s") && header.contains(&"energy_j"));

    // An interrupted sweep: two records never written, one left half-written by hand.
    std::fs::remove_file(out.join("runs/s0000-seed1.json")).unwrap();
    std::fs::remove_file(out.join("runs/s0001-seed2.json")).unwrap();
    std::fs::write(out.join("runs/s0001-seed0.json"), "{\"id\": \"s00").unwrap();
    let resumed = run_sweep(&s, false).unwrap();
    assert_eq!((resumed.executed, resumed.reused), (3, 3));
    assert_eq!(run_files(&out).len(), 6);

    // A changed scenario is a different sweep: its runs are redone, not reused.
    let changed = fixture(&dir, &TINY.replace("noise_um: 60.0", "noise_um: 40.0"));
    let redo = run_sweep(
        &spec(
            &changed,
            &out,
            &["allocator=MinPower,DirectionPreserving"],
            "0..3",
        ),
        false,
    )
    .unwrap();
    assert_eq!((redo.executed, redo.reused), (6, 0));
}

#[test]
fn failing_runs_are_recorded_not_fatal() {
    let dir = scratch("failing");
    let file = fixture(&dir, TINY);
    let out = dir.join("out");
    // A negative current limit cannot be built; the other setting runs normally.
    let s = spec(
        &file,
        &out,
        &["coil_system.FourCoil.max_current_a=-1,5"],
        "0..2",
    );
    let report = run_sweep(&s, false).unwrap();
    let failed: Vec<_> = report.records.iter().filter(|r| r.setting == 0).collect();
    assert_eq!(failed.len(), 2);
    for r in &failed {
        assert_eq!(r.status, RunStatus::Error);
        assert!(r.reason.contains("max_current_a"), "{}", r.reason);
        assert!(r.outcome.is_none() && !r.succeeded());
    }
    assert!(
        report
            .records
            .iter()
            .filter(|r| r.setting == 1)
            .all(|r| r.status == RunStatus::Ok)
    );
    assert_eq!(
        (report.settings[0].errors, report.settings[0].successes),
        (2, 0)
    );
    // The failures count in the success rate's denominator.
    assert_eq!(report.settings[0].success_rate, Some(0.0));
    let runs_csv = String::from_utf8(read(&out.join("runs.csv"))).unwrap();
    assert_eq!(
        runs_csv.lines().filter(|l| l.contains(",error,")).count(),
        2,
        "{runs_csv}"
    );
}

#[test]
fn runs_over_the_wall_clock_limit_are_recorded_as_timeouts() {
    let dir = scratch("timeout");
    let file = fixture(&dir, TINY);
    let mut s = spec(&file, &dir.join("out"), &[], "0..3");
    // A zero limit is over at the simulator's first progress report.
    s.timeout_s = Some(0.0);
    let report = run_sweep(&s, false).unwrap();
    assert_eq!(report.records.len(), 3);
    assert!(
        report
            .records
            .iter()
            .all(|r| r.status == RunStatus::Timeout),
        "{:?}",
        report.records
    );
    assert_eq!(report.settings[0].timeouts, 3);
    assert!(report.records[0].reason.contains("wall-clock"));

    s.timeout_s = Some(-1.0);
    assert!(matches!(run_sweep(&s, false), Err(SweepError::Argument(_))));
}

/// `--set duration_s=0.05,0.1 --set duration_s=0.2` ran two settings, both at 0.2 s, labelled
/// `duration_s=0.05 duration_s=0.2` and `duration_s=0.1 duration_s=0.2`.
#[test]
fn regression_a_path_set_twice_is_an_error() {
    let dir = scratch("set-twice");
    let file = fixture(&dir, TINY);
    let sets = [
        "duration_s=0.05,0.1",
        "tracker.noise_um=20",
        "duration_s=0.2",
    ];
    let err = run_sweep(&spec(&file, &dir.join("out"), &sets, "0..1"), false).unwrap_err();
    assert!(
        matches!(&err, SweepError::BadPath { path, .. } if path == "duration_s"),
        "{err}"
    );
    assert!(err.to_string().contains("more than once"), "{err}");
}

#[test]
fn bad_override_paths_and_values_are_typed_errors_naming_them() {
    let dir = scratch("bad-overrides");
    let file = fixture(&dir, TINY);
    let out = dir.join("out");
    let cases: [(&str, &str); 5] = [
        ("tracker.noise=1", "noise"),
        ("robots.3.heading_deg=0", "index 3"),
        ("controller.Pi.kp_n_per_m=1", "variant"),
        ("duration_s.x=1", "duration_s"),
        ("seed=1", "seed"),
    ];
    for (set, needle) in cases {
        let err = run_sweep(&spec(&file, &out, &[set], "0..1"), false).unwrap_err();
        assert!(matches!(err, SweepError::BadPath { .. }), "{set}: {err}");
        assert!(err.to_string().contains(needle), "{set}: {err}");
    }
    let err = run_sweep(
        &spec(&file, &out, &["tracker.noise_um=loud"], "0..1"),
        false,
    )
    .unwrap_err();
    match &err {
        SweepError::BadValue { path, value, .. } => {
            assert_eq!(
                (path.as_str(), value.as_str()),
                ("tracker.noise_um", "loud")
            );
        }
        other => panic!("{other}"),
    }
    let err = run_sweep(&spec(&file, &out, &["allocator=Fastest"], "0..1"), false).unwrap_err();
    assert!(err.to_string().contains("Fastest"), "{err}");
}

#[test]
fn enum_variants_lists_and_options_are_reachable_by_path() {
    let (base, _) = Scenario::load_str(TINY, "tiny.ron").unwrap();
    let s = apply_overrides(
        &base,
        &[
            ("allocator", "DirectionPreserving"),
            ("coil_system.FourCoil.max_current_a", "3"),
            (
                "controller",
                r#"{"Pi":{"kp_n_per_m":2e-4,"ki_n_per_m_s":1e-4}}"#,
            ),
            ("robots.0.start_um.1", "-4000.5"),
            ("planner.inflation_um", "null"),
        ],
    )
    .unwrap();
    assert_eq!(s.allocator, AllocatorSpec::DirectionPreserving);
    assert_eq!(
        s.coil_system,
        CoilSystemSpec::FourCoil {
            max_current_a: Some(3.0)
        }
    );
    assert_eq!(
        s.controller,
        ControllerSpec::Pi {
            kp_n_per_m: 2e-4,
            ki_n_per_m_s: 1e-4
        }
    );
    assert_eq!(s.robots[0].start_um, (-5000.0, -4000.5));
    assert_eq!(s.planner.inflation_um, None);
    // Once the variant is Pi, its fields are reachable.
    let s = apply_overrides(&s, &[("controller.Pi.ki_n_per_m_s", "0")]).unwrap();
    assert_eq!(
        s.controller,
        ControllerSpec::Pi {
            kp_n_per_m: 2e-4,
            ki_n_per_m_s: 0.0
        }
    );
}

#[test]
fn the_settings_are_the_cartesian_product() {
    let dir = scratch("product");
    let file = fixture(&dir, TINY);
    let s = spec(
        &file,
        &dir.join("out"),
        &["tracker.noise_um=0,40", "reference.speed_um_s=300,500,700"],
        "0..1",
    );
    let report = run_sweep(&s, false).unwrap();
    let values: Vec<Vec<String>> = report
        .plan
        .settings
        .iter()
        .map(|s| s.values.clone())
        .collect();
    let want: Vec<Vec<String>> = [
        ("0", "300"),
        ("0", "500"),
        ("0", "700"),
        ("40", "300"),
        ("40", "500"),
        ("40", "700"),
    ]
    .iter()
    .map(|(a, b)| vec![(*a).to_owned(), (*b).to_owned()])
    .collect();
    assert_eq!(values, want);
    assert_eq!(report.records.len(), 6);
    assert_eq!(
        report.paired.len(),
        5 * 6,
        "five settings against the baseline, success and five metrics"
    );
    assert!(dir.join("out/plots/success_rate.svg").exists());
    assert!(dir.join("out/plots/energy_j.svg").exists());
    assert_eq!(SeedRange::runs(3).iter().collect::<Vec<_>>(), vec![0, 1, 2]);
}

#[test]
fn regression_tracking_error_plots_read_micrometres_on_distinct_ticks() {
    // The y axis was in metres with plotters' labels: every tick of a 37-43 um axis read 0.00004.
    let dir = scratch("plot-units");
    let file = fixture(&dir, TINY);
    let s = spec(&file, &dir.join("out"), &[], "0..3");
    run_sweep(&s, false).unwrap();
    for metric in ["rms_tracking_error_m", "max_tracking_error_m"] {
        let svg = std::fs::read_to_string(dir.join(format!("out/plots/{metric}.svg"))).unwrap();
        let texts = common::svg_texts(&svg);
        assert!(
            texts.iter().any(|t| t.ends_with("tracking error (um)")),
            "{metric}: {texts:?}"
        );
        // The y ticks: the one setting's column reads `base`.
        assert!(texts.iter().any(|t| t == "base"), "{metric}: {texts:?}");
        let ticks: Vec<f64> = texts.iter().filter_map(|t| t.parse().ok()).collect();
        assert!(ticks.len() >= 3, "{metric}: {texts:?}");
        let mut distinct = ticks.clone();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        assert_eq!(distinct.len(), ticks.len(), "{metric}: {texts:?}");
        // In micrometres: a tracking error of tens of um, not a few times 1e-5.
        assert!(ticks.iter().any(|v| v.abs() >= 1.0), "{metric}: {texts:?}");
    }
}

#[test]
fn regression_sweep_plots_name_each_setting_by_its_values() {
    // The x axis read `setting` under ticks 0, 1, ...: which was which only the table said.
    let dir = scratch("plot-settings");
    let file = fixture(&dir, TINY);
    let s = spec(&file, &dir.join("out"), &["tracker.noise_um=0,40"], "0..2");
    run_sweep(&s, false).unwrap();
    for plot in ["success_rate", "energy_j", "rms_tracking_error_m"] {
        let svg = std::fs::read_to_string(dir.join(format!("out/plots/{plot}.svg"))).unwrap();
        let texts = common::svg_texts(&svg);
        assert!(
            texts.iter().any(|t| t == "tracker.noise_um"),
            "{plot}: {texts:?}"
        );
        assert!(texts.iter().any(|t| t == "40"), "{plot}: {texts:?}");
        assert!(!texts.iter().any(|t| t == "setting"), "{plot}: {texts:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn an_override_changes_its_field_and_nothing_else(noise in 0.0f64..500.0, speed in 1.0f64..5000.0) {
        let (base, _) = Scenario::load_str(TINY, "tiny.ron").unwrap();
        let noise_text = format!("{noise:?}");
        let speed_text = format!("{speed:?}");
        let s = apply_overrides(
            &base,
            &[("tracker.noise_um", noise_text.as_str()), ("reference.speed_um_s", speed_text.as_str())],
        )
        .unwrap();
        prop_assert_eq!(s.tracker.noise_um.to_bits(), noise.to_bits());
        prop_assert_eq!(s.reference.speed_um_s.to_bits(), speed.to_bits());
        let mut restored = s.clone();
        restored.tracker = base.tracker;
        restored.reference = base.reference;
        prop_assert_eq!(restored, base);
    }
}
