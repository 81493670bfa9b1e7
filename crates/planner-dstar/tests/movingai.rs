//! Every row of every MovingAI scenario file: D* Lite and A* find the published optimal length
//! (within max(1e-3, 5e-6 * optimal)) along a valid path.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use magnav_core::Planner;
use planner_dstar::bench::{PlannerKind, run, tolerance};
use planner_dstar::cost::cost_to_cells;
use planner_dstar::movingai::{load_map, load_scenarios};
use planner_dstar::{AStar, Connectivity, DStarLite, validate_path};

fn data(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/movingai")
        .join(rel)
}

/// Runs both planners on every row of one map's scenario file; returns the row count.
fn check_map(set: &str, name: &str) -> usize {
    check_rows(set, name, 0, 1)
}

/// Runs both planners on rows `part, part + parts, ...` (tests split big files to use every core).
fn check_rows(set: &str, name: &str, part: usize, parts: usize) -> usize {
    let map = load_map(&data(&format!("maps/{set}/{name}.map"))).unwrap();
    let all = load_scenarios(&data(&format!("scenarios/{set}/{name}.map.scen"))).unwrap();
    let scens: Vec<_> = all.into_iter().skip(part).step_by(parts).collect();
    assert!(!scens.is_empty());
    let grid = map.to_grid(Connectivity::Eight).unwrap();
    let first = scens[0].start;
    let mut dstar = DStarLite::new(grid.clone(), first, first).unwrap();
    let mut astar = AStar::new(grid.clone(), first, first).unwrap();
    let mut failures = Vec::new();
    for s in &scens {
        assert_eq!(
            (s.map_width, s.map_height),
            (map.width, map.height),
            "line {}",
            s.line
        );
        dstar.reset(s.start, s.goal).unwrap();
        astar.reset(s.start, s.goal).unwrap();
        dstar
            .plan()
            .unwrap_or_else(|e| panic!("{name} line {}: D* Lite {e}", s.line));
        astar
            .plan()
            .unwrap_or_else(|e| panic!("{name} line {}: A* {e}", s.line));
        for (who, path, cost) in [
            ("D* Lite", dstar.path().unwrap(), dstar.path_cost().unwrap()),
            ("A*", astar.path().unwrap(), astar.path_cost().unwrap()),
        ] {
            let walked = validate_path(&grid, &path, s.start, s.goal)
                .unwrap_or_else(|e| panic!("{name} line {}: {who} path invalid: {e}", s.line));
            assert_eq!(
                walked, cost,
                "{name} line {}: {who} reported cost != path cost",
                s.line
            );
            let len = cost_to_cells(cost);
            if (len - s.optimal).abs() > tolerance(s.optimal) {
                failures.push(format!(
                    "line {}: {who} {len} vs optimal {}",
                    s.line, s.optimal
                ));
            }
        }
        // The two planners agree to the last fixed-point unit.
        assert_eq!(
            dstar.path_cost(),
            astar.path_cost(),
            "{name} line {}",
            s.line
        );
    }
    assert!(
        failures.is_empty(),
        "{name}: {} mismatches, first: {:?}",
        failures.len(),
        &failures[..failures.len().min(5)]
    );
    scens.len()
}

#[test]
fn arena_all_rows() {
    assert_eq!(check_map("dao", "arena"), 160);
}

#[test]
fn den312d_all_rows() {
    assert_eq!(check_map("dao", "den312d"), 320);
}

#[test]
fn berlin_all_rows() {
    assert_eq!(check_map("cities", "Berlin_0_256"), 930);
}

#[test]
fn rooms_all_rows() {
    assert_eq!(check_map("rooms", "8room_000"), 1940);
}

// The maze holds 11,960 of the 16,980 rows and its searches are the longest: four interleaved
// quarters, so the test harness spreads them over the cores.
#[test]
fn maze_rows_part_0() {
    assert_eq!(check_rows("mazes", "maze512-1-0", 0, 4), 2990);
}

#[test]
fn maze_rows_part_1() {
    assert_eq!(check_rows("mazes", "maze512-1-0", 1, 4), 2990);
}

#[test]
fn maze_rows_part_2() {
    assert_eq!(check_rows("mazes", "maze512-1-0", 2, 4), 2990);
}

#[test]
fn maze_rows_part_3() {
    assert_eq!(check_rows("mazes", "maze512-1-0", 3, 4), 2990);
}

#[test]
fn random_all_rows() {
    assert_eq!(check_map("random", "random512-10-0"), 1670);
}

#[test]
fn bench_report_format_and_zero_mismatches() {
    let mut out = Vec::new();
    let summary = run(
        &data("maps/dao/arena.map"),
        &data("scenarios/dao/arena.map.scen"),
        PlannerKind::DStar,
        Connectivity::Eight,
        &mut out,
    )
    .unwrap();
    assert_eq!((summary.rows, summary.mismatches), (160, 0));
    let text = String::from_utf8(out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 162);
    assert_eq!(
        lines[0],
        "row,start_x,start_y,goal_x,goal_y,optimal,found,expansions,micros"
    );
    // Scenario line 4: "0 maps/dao/arena.map 49 49 1 13 4 12 3.41421".
    let f: Vec<&str> = lines[3].split(',').collect();
    assert_eq!(&f[..6], &["2", "1", "13", "4", "12", "3.41421"]);
    assert!((f[6].parse::<f64>().unwrap() - (1.0 + 2f64.sqrt() * 1.0 + 1.0)).abs() < 1e-6);
    assert!(lines[161].starts_with("rows 160, mismatches 0, total_search_s "));

    // 4-connected: the published lengths are lower bounds, never beaten.
    let mut out4 = Vec::new();
    let s4 = run(
        &data("maps/dao/arena.map"),
        &data("scenarios/dao/arena.map.scen"),
        PlannerKind::AStar,
        Connectivity::Four,
        &mut out4,
    )
    .unwrap();
    assert_eq!((s4.rows, s4.mismatches), (160, 0));
}

#[test]
fn bench_reports_malformed_input_with_file_and_line() {
    let dir = std::env::temp_dir().join(format!("planner-dstar-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scen = dir.join("bad.scen");
    std::fs::write(
        &scen,
        "version 1\n0\tmaps/dao/arena.map\t49\t49\t1\t11\t1\n",
    )
    .unwrap();
    let err = run(
        &data("maps/dao/arena.map"),
        &scen,
        PlannerKind::AStar,
        Connectivity::Eight,
        &mut Vec::new(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("bad.scen:2:"), "{err}");
    let wrong_size = dir.join("size.scen");
    std::fs::write(
        &wrong_size,
        "version 1\n0\tmaps/dao/arena.map\t50\t49\t1\t11\t1\t12\t1\n",
    )
    .unwrap();
    let err = run(
        &data("maps/dao/arena.map"),
        &wrong_size,
        PlannerKind::AStar,
        Connectivity::Eight,
        &mut Vec::new(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("size.scen:2:"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
