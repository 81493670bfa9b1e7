//! `sim-runner plot DIR` redraws a run's figures from its files, byte for byte.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::PathBuf;

use sim_runner::scenario::Scenario;

#[test]
fn figures_redrawn_from_files_equal_the_originals() {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/fig7_single_robot_4coil.ron");
    let mut scenario = Scenario::load(&path).unwrap().0;
    scenario.duration_s = 1.0;
    let run = sim_runner::sim::run(&scenario, |_| {}).unwrap();
    let dir = std::env::temp_dir().join(format!("magnav-redraw-{}", std::process::id()));
    sim_runner::outputs::write_all(&run, &scenario, &dir).unwrap();
    let original = std::fs::read(dir.join("paths.svg")).unwrap();
    let original_currents = std::fs::read(dir.join("currents.svg")).unwrap();
    std::fs::remove_file(dir.join("paths.svg")).unwrap();
    std::fs::remove_file(dir.join("currents.svg")).unwrap();
    sim_runner::outputs::redraw(&dir).unwrap();
    assert_eq!(std::fs::read(dir.join("paths.svg")).unwrap(), original);
    assert_eq!(
        std::fs::read(dir.join("currents.svg")).unwrap(),
        original_currents
    );
    // A directory without a run's files is an error naming the file, not a panic.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let err = sim_runner::outputs::redraw(&empty).unwrap_err().to_string();
    assert!(err.contains("scenario.ron"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_push_figure_redrawn_from_files_equals_the_original() {
    let mut scenario = common::shipped("fig9_formation_push.ron");
    // Approach (8.3-8.4 s) and the first second of pushing: outlines, paths and the first slots.
    scenario.duration_s = 9.5;
    let run = sim_runner::sim::run(&scenario, |_| {}).unwrap();
    let push = run.push.as_ref().unwrap();
    assert_eq!(push.rows.len(), 950);
    assert_eq!(push.slots.len(), 1, "one pushed segment begun");
    let dir = std::env::temp_dir().join(format!("magnav-redraw-push-{}", std::process::id()));
    let written = sim_runner::outputs::write_all(&run, &scenario, &dir).unwrap();
    assert!(
        written.iter().any(|f| f.ends_with("object.csv")),
        "{written:?}"
    );
    let original = std::fs::read(dir.join("paths.svg")).unwrap();
    std::fs::remove_file(dir.join("paths.svg")).unwrap();
    sim_runner::outputs::redraw(&dir).unwrap();
    assert_eq!(std::fs::read(dir.join("paths.svg")).unwrap(), original);
    std::fs::remove_dir_all(&dir).unwrap();
}
