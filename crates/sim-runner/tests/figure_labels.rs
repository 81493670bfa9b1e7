//! A run's figures label their axes as people write numbers: `2000`, not `2000.0`, and `0`
//! where plotters printed `-0.0` (a tick meant to be zero, a rounding error below it).
#![allow(clippy::unwrap_used)]

mod common;

#[test]
fn regression_axis_labels_read_minus_zero_and_trailing_zeros() {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/fig8_three_robots_64coil.ron");
    let mut scenario = sim_runner::scenario::Scenario::load(&path).unwrap().0;
    scenario.duration_s = 1.0;
    let run = sim_runner::sim::run(&scenario, |_| {}).unwrap();
    let dir = std::env::temp_dir().join(format!("magnav-labels-{}", std::process::id()));
    sim_runner::outputs::write_all(&run, &scenario, &dir).unwrap();
    for figure in ["paths.svg", "currents.svg"] {
        let svg = std::fs::read_to_string(dir.join(figure)).unwrap();
        let numbers: Vec<String> = common::svg_texts(&svg)
            .into_iter()
            .filter(|t| t.parse::<f64>().is_ok())
            .collect();
        // The micrometre axes of the 4 mm array and the current and time axes: a dozen each.
        assert!(numbers.len() >= 10, "{figure}: {numbers:?}");
        for n in &numbers {
            // `-0.0` fails the next test: no label ends in a zero after its point.
            assert!(n != "-0", "{figure}: {n}");
            assert!(!(n.contains('.') && n.ends_with('0')), "{figure}: {n}");
        }
        if figure == "paths.svg" {
            assert!(numbers.iter().any(|n| n == "2000"), "{numbers:?}");
        }
        if figure == "currents.svg" {
            assert!(numbers.iter().any(|n| n == "0"), "{numbers:?}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
