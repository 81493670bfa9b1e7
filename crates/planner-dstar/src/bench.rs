//! The `bench-planner` workload: run a planner on every row of a MovingAI scenario file and report
//! one CSV line per row plus a summary (what `sim-runner bench-planner` prints).

use std::io::Write;
use std::path::Path;
use std::str::FromStr;
use std::time::Instant;

use magnav_core::{PlanError, Planner};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::cost::cost_to_cells;
use crate::grid::{Connectivity, OccupancyGrid};
use crate::movingai::{MovingAiError, Scenario, load_map, load_scenarios};
use crate::{AStar, DStarLite};

/// Which planner to benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlannerKind {
    /// [`DStarLite`] (a fresh search per row, allocations reused).
    DStar,
    /// [`AStar`].
    AStar,
}

impl FromStr for PlannerKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "dstar" => Ok(Self::DStar),
            "astar" => Ok(Self::AStar),
            other => Err(format!(
                "unknown planner `{other}` (expected dstar or astar)"
            )),
        }
    }
}

/// Totals over a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BenchSummary {
    /// Rows run.
    pub rows: usize,
    /// Rows whose result disagrees with the file's optimal length (see [`is_match`]).
    pub mismatches: usize,
    /// Search time summed over rows (parsing and output excluded), s.
    pub total_search_s: f64,
}

/// Why a benchmark could not run.
#[derive(Debug, Error)]
pub enum BenchError {
    /// A missing or malformed map or scenario file (the runner exits with status 2).
    #[error(transparent)]
    Input(#[from] MovingAiError),
    /// Writing the report failed.
    #[error("writing the report: {0}")]
    Output(#[from] std::io::Error),
}

/// The comparison tolerance for an optimal length: the files print 6 significant digits.
#[must_use]
pub fn tolerance(optimal: f64) -> f64 {
    (5e-6 * optimal).max(1e-3)
}

/// Whether a found length agrees with a scenario's optimal length.
///
/// 8-connected: equal within [`tolerance`]. 4-connected: the file's value is only a lower bound,
/// so the path must exist and be no shorter than it (a shorter one would be a bug).
#[must_use]
pub fn is_match(found: Option<f64>, optimal: f64, connectivity: Connectivity) -> bool {
    match (found, connectivity) {
        (None, _) => false,
        (Some(f), Connectivity::Eight) => (f - optimal).abs() <= tolerance(optimal),
        (Some(f), Connectivity::Four) => f >= optimal - tolerance(optimal),
    }
}

enum Engine {
    DStar(DStarLite),
    AStar(AStar),
}

/// Runs `kind` on every row of `scen_path` over `map_path` and writes the report to `out`:
/// a header `row,start_x,start_y,goal_x,goal_y,optimal,found,expansions,micros`, one line per row
/// (`found` is the length in cells or `none`), then `rows N, mismatches K, total_search_s T`.
///
/// # Errors
/// [`BenchError::Input`] (with file and line) for unreadable or malformed input, or a scenario
/// whose map size or cells do not fit the map; [`BenchError::Output`] if writing fails.
pub fn run(
    map_path: &Path,
    scen_path: &Path,
    kind: PlannerKind,
    connectivity: Connectivity,
    out: &mut impl Write,
) -> Result<BenchSummary, BenchError> {
    let map = load_map(map_path)?;
    let scenarios = load_scenarios(scen_path)?;
    let scen_file = scen_path.display().to_string();
    for s in &scenarios {
        if (s.map_width, s.map_height) != (map.width, map.height) {
            return Err(MovingAiError::Parse {
                file: scen_file,
                line: s.line,
                message: format!(
                    "scenario is for a {}x{} map, {} is {}x{}",
                    s.map_width,
                    s.map_height,
                    map_path.display(),
                    map.width,
                    map.height
                ),
            }
            .into());
        }
    }
    let grid = map
        .to_grid(connectivity)
        .map_err(|source| MovingAiError::Grid {
            file: map_path.display().to_string(),
            source,
        })?;
    run_scenarios(grid, &scenarios, kind, out)
}

/// [`run`] on an already-loaded grid and scenario list.
///
/// # Errors
/// [`BenchError::Output`] if writing fails; [`BenchError::Input`] if a scenario cell is outside
/// the grid.
pub fn run_scenarios(
    grid: OccupancyGrid,
    scenarios: &[Scenario],
    kind: PlannerKind,
    out: &mut impl Write,
) -> Result<BenchSummary, BenchError> {
    let connectivity = grid.connectivity();
    let origin = magnav_core::Cell::new(0, 0);
    let mut engine = match kind {
        PlannerKind::DStar => {
            Engine::DStar(DStarLite::new(grid, origin, origin).map_err(bad_cell)?)
        }
        PlannerKind::AStar => Engine::AStar(AStar::new(grid, origin, origin).map_err(bad_cell)?),
    };
    writeln!(
        out,
        "row,start_x,start_y,goal_x,goal_y,optimal,found,expansions,micros"
    )?;
    let mut summary = BenchSummary {
        rows: 0,
        mismatches: 0,
        total_search_s: 0.0,
    };
    for (row, s) in scenarios.iter().enumerate() {
        let t0 = Instant::now();
        let (result, cost) = match &mut engine {
            Engine::DStar(p) => {
                p.reset(s.start, s.goal).map_err(bad_cell)?;
                let r = p.plan();
                (r, p.path_cost())
            }
            Engine::AStar(p) => {
                p.reset(s.start, s.goal).map_err(bad_cell)?;
                let r = p.plan();
                (r, p.path_cost())
            }
        };
        let elapsed = t0.elapsed().as_secs_f64();
        let expansions = match &engine {
            Engine::DStar(p) => p.last_expansions(),
            Engine::AStar(_) => result.as_ref().map_or(0, |st| st.expansions),
        };
        let found = match result {
            Ok(_) => cost.map(cost_to_cells),
            Err(PlanError::NoPath { .. } | PlanError::BudgetExceeded { .. }) => None,
            Err(e @ PlanError::OutOfBounds { .. }) => return Err(bad_cell(e)),
        };
        summary.rows += 1;
        summary.total_search_s += elapsed;
        if !is_match(found, s.optimal, connectivity) {
            summary.mismatches += 1;
        }
        let found_text = found.map_or_else(|| "none".to_owned(), |f| format!("{f:.6}"));
        writeln!(
            out,
            "{row},{},{},{},{},{},{found_text},{expansions},{:.1}",
            s.start.x,
            s.start.y,
            s.goal.x,
            s.goal.y,
            s.optimal,
            elapsed * 1e6
        )?;
    }
    writeln!(
        out,
        "rows {}, mismatches {}, total_search_s {:.6}",
        summary.rows, summary.mismatches, summary.total_search_s
    )?;
    Ok(summary)
}

fn bad_cell(e: PlanError) -> BenchError {
    BenchError::Input(MovingAiError::Parse {
        file: "scenario".to_owned(),
        line: 0,
        message: e.to_string(),
    })
}
