//! A joint plan: one configuration (a vertex per agent) per time step.

use std::io::Write;

use serde::{Deserialize, Serialize};

use crate::grid::{Grid, Vertex};

/// A joint plan: `configs[t][i]` is the vertex of agent `i` at time `t`; `configs[0]` holds the
/// starts and the last configuration the goals.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Plan {
    /// One configuration per time step.
    pub configs: Vec<Vec<Vertex>>,
}

impl Plan {
    /// Number of agents (0 for an empty plan).
    #[must_use]
    pub fn agents(&self) -> usize {
        self.configs.first().map_or(0, Vec::len)
    }

    /// Time of the last step (0 when every agent starts at its goal).
    #[must_use]
    pub fn makespan(&self) -> usize {
        self.configs.len().saturating_sub(1)
    }

    /// The path of one agent, a vertex per time step.
    #[must_use]
    pub fn path(&self, agent: usize) -> Vec<Vertex> {
        self.configs.iter().map(|c| c[agent]).collect()
    }

    /// Cost of one agent: the time it reaches its final vertex for good.
    #[must_use]
    pub fn cost(&self, agent: usize) -> usize {
        let Some(last) = self.configs.last() else {
            return 0;
        };
        let goal = last[agent];
        self.configs
            .iter()
            .rposition(|c| c[agent] != goal)
            .map_or(0, |t| t + 1)
    }

    /// Sum over agents of [`Plan::cost`].
    #[must_use]
    pub fn sum_of_costs(&self) -> usize {
        (0..self.agents()).map(|i| self.cost(i)).sum()
    }

    /// Drops trailing configurations equal to their predecessor (everyone already waits).
    pub fn trim(&mut self) {
        while self.configs.len() >= 2
            && self.configs[self.configs.len() - 1] == self.configs[self.configs.len() - 2]
        {
            self.configs.pop();
        }
    }

    /// Writes the plan, one line per agent: `i: (x,y) (x,y) ...`, MovingAI coordinates.
    ///
    /// # Errors
    /// Any error of the writer.
    pub fn write_movingai<W: Write + ?Sized>(
        &self,
        grid: &Grid,
        out: &mut W,
    ) -> std::io::Result<()> {
        for i in 0..self.agents() {
            write!(out, "{i}:")?;
            for c in &self.configs {
                let cell = grid.cell(c[i]);
                write!(out, " ({},{})", cell.x, cell.y)?;
            }
            writeln!(out)?;
        }
        Ok(())
    }
}
