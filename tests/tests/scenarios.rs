//! Every shipped scenario validates; broken ones fail with `file:line:col` and no panic.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use sim_runner::scenario::{Scenario, ScenarioError, Severity};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn every_shipped_scenario_validates() {
    let dir = root().join("scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.file_name().is_some_and(|n| n == "table2.ron") {
            let text = std::fs::read_to_string(&path).unwrap();
            sim_runner::table2::load_str(&text, "table2.ron").unwrap();
            n += 1;
        } else if path.extension().is_some_and(|e| e == "ron") {
            let (_, diagnostics) = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(
                diagnostics.iter().all(|d| d.severity != Severity::Error),
                "{path:?}"
            );
            n += 1;
        }
    }
    assert!(n >= 2, "expected the shipped scenarios in {dir:?}");
}

fn broken(name: &str) -> String {
    let path = root().join("tests/data/scenarios").join(name);
    match Scenario::load(&path) {
        Ok(_) => panic!("{name} should not load"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn unknown_field_is_named_with_its_position() {
    let msg = broken("unknown_field.ron");
    assert!(msg.contains("unknown_field.ron:4:"), "{msg}");
    assert!(msg.contains("colour"), "{msg}");
}

#[test]
fn wrong_type_is_named_with_its_position() {
    let msg = broken("wrong_type.ron");
    assert!(msg.contains("wrong_type.ron:5:"), "{msg}");
}

#[test]
fn overlapping_starts_are_an_error_at_the_second_robot() {
    let path = root().join("tests/data/scenarios/overlapping_start.ron");
    let Err(ScenarioError::Invalid { diagnostics }) = Scenario::load(&path) else {
        panic!("overlapping starts must be invalid");
    };
    let d = diagnostics
        .iter()
        .find(|d| d.message.contains("overlap"))
        .unwrap();
    assert_eq!((d.line, d.severity), (6, Severity::Error), "{d}");
}

#[test]
fn start_inside_an_obstacle_is_an_error() {
    let msg = broken("start_in_obstacle.ron");
    assert!(
        msg.contains("start_in_obstacle.ron:4:") && msg.contains("inside obstacle 1"),
        "{msg}"
    );
    assert!(
        msg.contains("outside the workspace"),
        "the goal at 9 mm is outside too: {msg}"
    );
}
