//! A MAPF instance: a grid and one start and goal per agent.

use std::path::Path;

use magnav_core::Cell;
use planner_dstar::movingai;

use crate::error::CoordError;
use crate::grid::{Grid, Vertex};

/// A MAPF instance. Agent `i` starts at `starts[i]` and must end, and stay, at `goals[i]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Instance {
    /// The graph.
    pub grid: Grid,
    /// Start vertex of every agent.
    pub starts: Vec<Vertex>,
    /// Goal vertex of every agent.
    pub goals: Vec<Vertex>,
}

impl Instance {
    /// An instance from cells, checked: every start and goal is a free cell, starts are distinct,
    /// goals are distinct.
    ///
    /// # Errors
    /// [`CoordError::InvalidInstance`] naming the first bad agent.
    pub fn new(grid: Grid, starts: &[Cell], goals: &[Cell]) -> Result<Self, CoordError> {
        if starts.len() != goals.len() {
            return Err(invalid(format!(
                "{} starts but {} goals",
                starts.len(),
                goals.len()
            )));
        }
        let to_vertices = |cells: &[Cell], what: &str| -> Result<Vec<Vertex>, CoordError> {
            let mut seen = vec![false; grid.len()];
            cells
                .iter()
                .enumerate()
                .map(|(i, &c)| {
                    let v = grid
                        .vertex(c)
                        .filter(|&v| grid.is_free(v))
                        .ok_or_else(|| invalid(format!("{what} of agent {i} {c:?} is not free")))?;
                    if std::mem::replace(&mut seen[v as usize], true) {
                        return Err(invalid(format!("{what} of agent {i} {c:?} is shared")));
                    }
                    Ok(v)
                })
                .collect()
        };
        let starts = to_vertices(starts, "start")?;
        let goals = to_vertices(goals, "goal")?;
        Ok(Self {
            grid,
            starts,
            goals,
        })
    }

    /// The instance of the first `agents` rows of a parsed scenario on a parsed map.
    ///
    /// # Errors
    /// [`CoordError::InvalidInstance`] when the scenario has fewer rows or does not fit the map.
    pub fn from_movingai(
        map: &movingai::MovingAiMap,
        scenarios: &[movingai::Scenario],
        agents: usize,
    ) -> Result<Self, CoordError> {
        if scenarios.len() < agents {
            return Err(invalid(format!(
                "{agents} agents asked for, the scenario has {}",
                scenarios.len()
            )));
        }
        let rows = &scenarios[..agents];
        if let Some(s) = rows
            .iter()
            .find(|s| s.map_width != map.width || s.map_height != map.height)
        {
            return Err(invalid(format!(
                "scenario line {} expects a {}x{} map, the map is {}x{}",
                s.line, s.map_width, s.map_height, map.width, map.height
            )));
        }
        let starts: Vec<Cell> = rows.iter().map(|s| s.start).collect();
        let goals: Vec<Cell> = rows.iter().map(|s| s.goal).collect();
        Self::new(Grid::from_movingai(map)?, &starts, &goals)
    }

    /// Loads a `.map` and the first `agents` rows of a `.scen` file.
    ///
    /// # Errors
    /// [`CoordError::MovingAi`] for unreadable files, else as [`Instance::from_movingai`].
    pub fn load(map: &Path, scen: &Path, agents: usize) -> Result<Self, CoordError> {
        let map = movingai::load_map(map)?;
        let scenarios = movingai::load_scenarios(scen)?;
        Self::from_movingai(&map, &scenarios, agents)
    }

    /// Number of agents.
    #[must_use]
    pub fn agents(&self) -> usize {
        self.starts.len()
    }
}

fn invalid(what: String) -> CoordError {
    CoordError::InvalidInstance { what }
}
