//! The one conflict rule shared by the solvers, the validator and the executor.

use serde::{Deserialize, Serialize};

use crate::grid::{Grid, Vertex};

/// Which joint moves are forbidden. Vertex and swap conflicts always are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ConflictRule {
    /// Smallest Chebyshev distance allowed between two robots at every step, cells. 1 is the
    /// standard MAPF model (distinct cells); 2 keeps robots off each other's 8-neighbourhood, for
    /// robots one microcoil would drive together or that attract each other strongly.
    pub min_separation: u32,
    /// Also forbid rotations (a cycle of robots each entering the cell the next one leaves). A
    /// plan that will be executed under delays needs this: a rotation is safe only when every robot
    /// moves at exactly the same instant. Under a separation of 2 or more, the same-step waits of
    /// the executor can also form a cycle through robots' neighbourhoods, so this then forbids
    /// every move into the zone another robot held one step before ([`Conflict::Trailing`]).
    pub forbid_rotations: bool,
}

impl Default for ConflictRule {
    /// The MAPF benchmark model: vertex and swap conflicts only.
    fn default() -> Self {
        Self::STANDARD
    }
}

/// A broken rule between two agents in the step from time `t` to `t + 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Conflict {
    /// Two agents in one cell at time `t`.
    Vertex {
        /// Time step.
        t: usize,
        /// First agent.
        a: usize,
        /// Second agent.
        b: usize,
    },
    /// Two agents exchange cells between `t` and `t + 1`.
    Swap {
        /// Time step of the departure.
        t: usize,
        /// First agent.
        a: usize,
        /// Second agent.
        b: usize,
    },
    /// Two agents closer than the separation at time `t`.
    Separation {
        /// Time step.
        t: usize,
        /// First agent.
        a: usize,
        /// Second agent.
        b: usize,
    },
    /// Agent `a` moves at `t -> t + 1` into a cell within the separation of where `b` was at `t`
    /// (only when rotations are banned and the separation is 2 or more).
    Trailing {
        /// Time step of the departure.
        t: usize,
        /// The moving agent.
        a: usize,
        /// The agent it trails.
        b: usize,
    },
    /// Agents on a rotation cycle between `t` and `t + 1` (one of them named).
    Rotation {
        /// Time step of the departure.
        t: usize,
        /// An agent on the cycle.
        a: usize,
    },
}

impl ConflictRule {
    /// Vertex and swap conflicts only.
    pub const STANDARD: Self = Self {
        min_separation: 1,
        forbid_rotations: false,
    };

    /// The rule for plans executed by the action dependency graph: no rotations.
    pub const EXECUTABLE: Self = Self {
        min_separation: 1,
        forbid_rotations: true,
    };

    /// True when moves into the zone another robot held one step before are banned.
    #[must_use]
    pub fn bans_trailing(&self) -> bool {
        self.forbid_rotations && self.min_separation >= 2
    }

    /// True when two robots at `a` and `b` (distinct agents) are too close.
    #[must_use]
    pub fn too_close(&self, grid: &Grid, a: Vertex, b: Vertex) -> bool {
        a == b || grid.chebyshev(a, b) < self.min_separation
    }

    /// The first conflict of the joint step `from -> to` (time `t -> t + 1`), checking the
    /// configuration `to` only for vertex and separation conflicts (`from` was checked at `t`).
    ///
    /// Runs in O(n * s^2) for n agents and separation s, with one occupancy array of the grid.
    #[must_use]
    pub fn step_conflict(
        &self,
        grid: &Grid,
        t: usize,
        from: &[Vertex],
        to: &[Vertex],
    ) -> Option<Conflict> {
        const NONE: usize = usize::MAX;
        let mut occ_to = vec![NONE; grid.len()];
        for (i, &v) in to.iter().enumerate() {
            let other = occ_to[v as usize];
            if other != NONE {
                return Some(Conflict::Vertex {
                    t: t + 1,
                    a: other,
                    b: i,
                });
            }
            occ_to[v as usize] = i;
        }
        if let Some(c) = self.separation_conflict(grid, t + 1, to, &occ_to) {
            return Some(c);
        }
        let mut occ_from = vec![NONE; grid.len()];
        for (i, &v) in from.iter().enumerate() {
            occ_from[v as usize] = i;
        }
        for (i, (&u, &v)) in from.iter().zip(to).enumerate() {
            let j = occ_from[v as usize];
            if u != v && j != NONE && j != i && to[j] == u {
                return Some(Conflict::Swap { t, a: i, b: j });
            }
        }
        if self.bans_trailing() {
            let r = self.min_separation - 1;
            for (i, (&u, &v)) in from.iter().zip(to).enumerate() {
                if u == v {
                    continue;
                }
                let c = grid.cell(v);
                for y in c.y.saturating_sub(r)..=(c.y + r).min(grid.height() - 1) {
                    for x in c.x.saturating_sub(r)..=(c.x + r).min(grid.width() - 1) {
                        let j = occ_from[(y * grid.width() + x) as usize];
                        if j != NONE && j != i {
                            return Some(Conflict::Trailing { t, a: i, b: j });
                        }
                    }
                }
            }
        }
        if self.forbid_rotations {
            for i in 0..from.len() {
                if on_rotation(i, from, to, &occ_from) {
                    return Some(Conflict::Rotation { t, a: i });
                }
            }
        }
        None
    }

    /// The first separation conflict in a configuration with its occupancy array.
    fn separation_conflict(
        &self,
        grid: &Grid,
        t: usize,
        config: &[Vertex],
        occ: &[usize],
    ) -> Option<Conflict> {
        if self.min_separation <= 1 {
            return None;
        }
        let r = self.min_separation - 1;
        for (i, &v) in config.iter().enumerate() {
            let c = grid.cell(v);
            for y in c.y.saturating_sub(r)..=(c.y + r).min(grid.height() - 1) {
                for x in c.x.saturating_sub(r)..=(c.x + r).min(grid.width() - 1) {
                    let j = occ[(y * grid.width() + x) as usize];
                    if j != usize::MAX && j != i {
                        return Some(Conflict::Separation {
                            t,
                            a: i.min(j),
                            b: i.max(j),
                        });
                    }
                }
            }
        }
        None
    }

    /// The first vertex or separation conflict of a single configuration at time `t`.
    #[must_use]
    pub fn config_conflict(&self, grid: &Grid, t: usize, config: &[Vertex]) -> Option<Conflict> {
        let mut occ = vec![usize::MAX; grid.len()];
        for (i, &v) in config.iter().enumerate() {
            let other = occ[v as usize];
            if other != usize::MAX {
                return Some(Conflict::Vertex { t, a: other, b: i });
            }
            occ[v as usize] = i;
        }
        self.separation_conflict(grid, t, config, &occ)
    }
}

/// True when agent `i` moves and following "who is in the cell I enter, and where does it go"
/// comes back to `i`.
fn on_rotation(i: usize, from: &[Vertex], to: &[Vertex], occ_from: &[usize]) -> bool {
    let mut a = i;
    for _ in 0..from.len() {
        if from[a] == to[a] {
            return false;
        }
        let next = occ_from[to[a] as usize];
        if next == usize::MAX {
            return false;
        }
        if next == i {
            return true;
        }
        a = next;
    }
    false
}
