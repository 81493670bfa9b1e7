//! What `validate` passes, `run` runs: a shipped scenario with one number replaced by NaN, an
//! infinity, zero, a negative, a tiny or a huge value, or a nearby one, is either refused with
//! `file:line:col` or runs its first ticks without an error. Before the field domains, `run`
//! refused, hung on or panicked on a dozen such files that `validate` had passed.
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use sim_runner::scenario::{Scenario, ScenarioError};

const FIG7: &str = include_str!("../../scenarios/fig7_single_robot_4coil.ron");
const FIG8: &str = include_str!("../../scenarios/fig8_three_robots_64coil.ron");

/// Numbers a scenario can hold, each the first of its kind after the given text.
const FIG7_NUMBERS: &[&str] = &[
    "max_current_a: Some(",
    "start_um: (",
    "heading_deg: ",
    "goals_um: [(",
    "min_um: (",
    "max_um: (",
    "cell_um: ",
    "inflation_um: Some(",
    "speed_um_s: ",
    "lead_um: ",
    "control_hz: ",
    "planner_hz: ",
    "substeps: ",
    "noise_um: ",
    "duration_s: ",
];
const FIG8_NUMBERS: &[&str] = &[
    "rows: ",
    "cols: ",
    "pitch_um: Some(",
    "max_current_a: Some(",
    "start_um: (",
    "goals_um: [(",
    "min_um: (",
    "max_um: (",
    "cell_um: ",
    "inflation_um: Some(",
    "control_hz: ",
    "substeps: ",
    "separation_cells: Some(",
    "time_limit_s: Some(",
    "noise_um: ",
];

const SPECIAL: &[&str] = &[
    "NaN", "inf", "-inf", "-1.0", "0.0", "1e-300", "1e300", "0", "7",
];

/// `base` with the number after the first `prefix` replaced by `value` (`None`: the prefix or a
/// number after it is missing from the file).
fn with_number(base: &str, prefix: &str, value: &str) -> Option<String> {
    let at = base.find(prefix)? + prefix.len();
    let len = base[at..]
        .find(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c)))
        .filter(|n| *n > 0)?;
    Some(format!("{}{value}{}", &base[..at], &base[at + len..]))
}

/// The number after `prefix`, scaled.
fn scaled(base: &str, prefix: &str, factor: f64) -> Option<String> {
    let at = base.find(prefix)? + prefix.len();
    let len = base[at..].find(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c)))?;
    let v: f64 = base[at..at + len].parse().ok()?;
    Some(format!("{:?}", v * factor))
}

/// One run's worth of ticks: long enough to plan, control, allocate and step the world.
fn short(text: &str) -> String {
    let at = text.rfind("duration_s: ").unwrap() + "duration_s: ".len();
    let len = text[at..]
        .find(|c: char| !(c.is_ascii_digit() || "+-.eEaNinf".contains(c)))
        .unwrap();
    let v: f64 = text[at..at + len].parse().unwrap_or(f64::NAN);
    // A duration under test keeps its value; a valid one is cut to 50 ms.
    let kept = if v.is_finite() && v > 0.05 {
        "0.05".to_owned()
    } else {
        text[at..at + len].to_owned()
    };
    format!("{}{kept}{}", &text[..at], &text[at + len..])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn whatever_validates_runs(
        fig8 in any::<bool>(),
        field in 0usize..64,
        value in 0usize..(SPECIAL.len() + 2),
    ) {
        // fig8 plans with MAPF: its budget and separation are under test there.
        let fig8_mapf = FIG8.replacen(
            "MapfSpec()",
            "MapfSpec(separation_cells: Some(2), time_limit_s: Some(2.0))",
            1,
        );
        let (base, numbers) = if fig8 {
            (fig8_mapf.as_str(), FIG8_NUMBERS)
        } else {
            (FIG7, FIG7_NUMBERS)
        };
        let prefix = numbers[field % numbers.len()];
        let value = match value.checked_sub(SPECIAL.len()) {
            None => Some(SPECIAL[value].to_owned()),
            Some(0) => scaled(base, prefix, 0.5),
            Some(_) => scaled(base, prefix, 2.0),
        };
        let Some(text) = value.and_then(|v| with_number(base, prefix, &v)) else {
            return Ok(());
        };
        let text = short(&text);
        match Scenario::load_str(&text, "t.ron") {
            Ok((scenario, _)) => {
                let run = sim_runner::sim::run(&scenario, |_| {});
                prop_assert!(run.is_ok(), "{prefix}: validated, then {:?}", run.err());
            }
            Err(ScenarioError::Syntax { .. } | ScenarioError::Invalid { .. }) => {}
            Err(e @ ScenarioError::Io { .. }) => prop_assert!(false, "{e}"),
        }
    }
}

/// A scenario made in code never met `validate`: an infinite moving obstacle hung `sim::run`
/// (it covered cells from -2^63 to 2^63). `run` validates it first now.
#[test]
fn regression_a_scenario_made_in_code_is_validated_by_run() {
    let (mut scenario, _) = Scenario::load_str(FIG7, "fig7.ron").unwrap();
    scenario.moving_obstacles = vec![sim_runner::scenario::MovingObstacleSpec {
        size_um: (f64::INFINITY, 100.0),
        path: vec![(0.0, 0.0, 0.0)],
    }];
    match sim_runner::sim::run(&scenario, |_| {}) {
        Err(sim_runner::sim::SimError::Invalid(message)) => {
            assert!(message.contains("moving obstacle size"), "{message}");
        }
        other => panic!(
            "expected SimError::Invalid, got {:?}",
            other.map(|r| r.summary)
        ),
    }
}
