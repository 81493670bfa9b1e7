//! Shared bench helpers: loading MovingAI data.
#![allow(clippy::unwrap_used, dead_code)]

use std::path::PathBuf;

use planner_dstar::movingai::{Scenario, load_map, load_scenarios};
use planner_dstar::{Connectivity, OccupancyGrid};

/// The grid and scenarios of a MovingAI map, e.g. `("random", "random512-10-0")`.
pub fn load(set: &str, name: &str) -> (OccupancyGrid, Vec<Scenario>) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/movingai");
    let map = load_map(&dir.join(format!("maps/{set}/{name}.map"))).unwrap();
    let scen = load_scenarios(&dir.join(format!("scenarios/{set}/{name}.map.scen"))).unwrap();
    (map.to_grid(Connectivity::Eight).unwrap(), scen)
}
