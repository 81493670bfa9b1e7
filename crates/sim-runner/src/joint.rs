//! The coordinated mode of the loop: one joint MAPF plan on the planner's lattice, executed
//! through the coordinator's action dependency graph.
//!
//! Each robot tracks one move at a time, from the centre of its cell to the centre of the next.
//! A move starts only when the graph allows it (every robot scheduled in that neighbourhood before
//! it has left), and it is complete when the robot's estimate is within the goal tolerance of the
//! new cell. Physical robots arrive late or early; the graph keeps them apart regardless.

use coordinator::{
    ConflictRule, Grid, Instance, Outcome, SolveConfig, Solver, Vertex,
    adg::{Adg, Repair},
    solve,
};
use magnav_core::Vec2;
use planner_dstar::OccupancyGrid;

/// A joint plan being executed.
#[derive(Debug, Clone)]
pub struct JointPlan {
    lattice: Grid,
    occupancy: OccupancyGrid,
    config: SolveConfig,
    adg: Adg,
    completed: Vec<usize>,
    in_flight: Vec<bool>,
    goals_world: Vec<Vec2>,
    goals: Vec<Vertex>,
}

/// What the solver reported, for the events log.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanReport {
    /// Sum over robots of the steps to their goals.
    pub sum_of_costs: usize,
    /// Steps until the last robot arrives.
    pub makespan: usize,
    /// Solver wall time, ms.
    pub solve_ms: f64,
}

impl JointPlan {
    /// The plan of a scenario's `Mapf` coordination, with its defaults (robots 2 cells apart on
    /// a microcoil array, else 1; a 2 s budget; LaCAM): every robot from its start to its first
    /// goal on `occupancy`, the first robot's grid. `run` executes it; `validate` makes it too,
    /// so that a plan that does not exist is an error there.
    ///
    /// # Errors
    /// As [`JointPlan::new`]; a robot without a goal.
    pub fn for_scenario(
        scenario: &crate::scenario::Scenario,
        spec: &crate::scenario::MapfSpec,
        occupancy: &OccupancyGrid,
    ) -> Result<(Self, PlanReport), String> {
        let on_array = matches!(
            scenario.coil_system,
            crate::scenario::CoilSystemSpec::MicrocoilArray { .. }
        );
        let separation = spec
            .separation_cells
            .unwrap_or(if on_array { 2 } else { 1 });
        let starts: Vec<Vec2> = scenario
            .robots
            .iter()
            .map(|r| crate::scenario::um2(r.start_um))
            .collect();
        let goals = scenario
            .robots
            .iter()
            .map(|r| {
                r.goals_um
                    .first()
                    .map(|g| crate::scenario::um2(*g))
                    .ok_or_else(|| format!("robot `{}` has no goal", r.name))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Self::new(
            occupancy,
            &starts,
            &goals,
            separation,
            spec.time_limit_s.unwrap_or(2.0),
            spec.solver.unwrap_or(Solver::Lacam),
        )
    }

    /// Plans every robot from its start to its goal on the free cells of `occupancy`.
    ///
    /// # Errors
    /// A message when a start or goal is off the lattice, blocked, or too close to another
    /// robot's, or when no joint plan exists (LaCAM is complete: it proves that) or none was
    /// found within the time limit.
    pub fn new(
        occupancy: &OccupancyGrid,
        starts_world: &[Vec2],
        goals_world: &[Vec2],
        separation_cells: u32,
        time_limit_s: f64,
        solver: Solver,
    ) -> Result<(Self, PlanReport), String> {
        let (w, h) = (occupancy.width(), occupancy.height());
        let passable = (0..h)
            .flat_map(|y| (0..w).map(move |x| magnav_core::Cell::new(x, y)))
            .map(|c| !occupancy.is_blocked(c))
            .collect();
        let lattice = Grid::from_passable(w, h, passable).map_err(|e| e.to_string())?;
        let cells = |ps: &[Vec2], what: &str| {
            ps.iter()
                .enumerate()
                .map(|(k, p)| {
                    occupancy
                        .cell_at_world(*p)
                        .ok_or_else(|| format!("robot {k}: {what} is off the planner lattice"))
                })
                .collect::<Result<Vec<_>, String>>()
        };
        let starts = cells(starts_world, "start")?;
        let goal_cells = cells(goals_world, "goal")?;
        let instance =
            Instance::new(lattice.clone(), &starts, &goal_cells).map_err(|e| e.to_string())?;
        let config = SolveConfig {
            // `validate` bounds it; a caller that did not still gets an error, not a panic.
            time_limit: std::time::Duration::try_from_secs_f64(time_limit_s.max(1e-3))
                .map_err(|e| format!("time_limit_s {time_limit_s}: {e}"))?,
            rule: ConflictRule {
                min_separation: separation_cells.max(1),
                forbid_rotations: true,
            },
            seed: 0,
        };
        let begin = std::time::Instant::now();
        let report = solve(&instance, solver, &config);
        let solve_ms = begin.elapsed().as_secs_f64() * 1e3;
        let plan = match report.outcome {
            Outcome::Solved(plan) => plan,
            Outcome::Unsolvable => {
                return Err(format!(
                    "no joint plan exists with robots {separation_cells} cells apart (LaCAM \
                     searched every configuration)"
                ));
            }
            Outcome::Timeout | Outcome::Failed => {
                return Err(format!("no joint plan found within {time_limit_s} s"));
            }
        };
        let adg = Adg::new(&lattice, &plan, &config.rule).map_err(|e| e.to_string())?;
        let n = starts_world.len();
        let summary = PlanReport {
            sum_of_costs: plan.sum_of_costs(),
            makespan: plan.makespan(),
            solve_ms,
        };
        let goals = instance.goals.clone();
        Ok((
            Self {
                lattice,
                occupancy: occupancy.clone(),
                config,
                adg,
                completed: vec![0; n],
                in_flight: vec![false; n],
                goals_world: goals_world.to_vec(),
                goals,
            },
            summary,
        ))
    }

    fn centre(&self, robot: usize, move_index: usize) -> Vec2 {
        let route = self.adg.route(robot);
        let v = route[move_index.min(route.len() - 1)];
        // The last cell of a route is the goal's: track the goal itself, not its cell centre.
        if move_index + 1 >= route.len() {
            self.goals_world[robot]
        } else {
            self.occupancy.cell_center_world(self.lattice.cell(v))
        }
    }

    /// Advances the execution with the robots' estimated positions and returns the path each
    /// robot should track now: its current move (two points), or its cell (one point) while it
    /// waits for others or has arrived.
    pub fn step(&mut self, estimated_world: &[Vec2], tolerance_m: f64) -> Vec<Vec<Vec2>> {
        let n = self.completed.len();
        for (a, p) in estimated_world.iter().enumerate().take(n) {
            if self.in_flight[a]
                && (*p - self.centre(a, self.completed[a] + 1)).length() < tolerance_m
            {
                self.completed[a] += 1;
                self.in_flight[a] = false;
            }
        }
        for a in 0..n {
            if !self.in_flight[a]
                && self.completed[a] < self.adg.moves(a)
                && self.adg.may_advance(a, &self.completed)
            {
                self.in_flight[a] = true;
            }
        }
        (0..n)
            .map(|a| {
                let c = self.completed[a];
                if self.in_flight[a] {
                    vec![self.centre(a, c), self.centre(a, c + 1)]
                } else {
                    vec![self.centre(a, c)]
                }
            })
            .collect()
    }

    /// The whole remaining route of `robot` as world points (for figures).
    #[must_use]
    pub fn route_world(&self, robot: usize) -> Vec<Vec2> {
        (0..self.adg.route(robot).len())
            .map(|k| self.centre(robot, k))
            .collect()
    }

    /// True when every robot has completed its route.
    #[must_use]
    pub fn finished(&self) -> bool {
        self.adg.finished(&self.completed)
    }

    /// Gives `robot` a new goal: a new joint plan from the committed configuration (every robot
    /// finishes the move it is making first).
    ///
    /// # Errors
    /// A message when the goal is off the lattice or no plan exists; the old plan then stays.
    pub fn set_goal(&mut self, robot: usize, goal_world: Vec2) -> Result<PlanReport, String> {
        let cell = self
            .occupancy
            .cell_at_world(goal_world)
            .ok_or("goal is off the planner lattice")?;
        let v = self
            .lattice
            .vertex(cell)
            .ok_or("goal is off the planner lattice")?;
        let mut goals = self.goals.clone();
        goals[robot] = v;
        let committed = self.adg.committed(&self.completed, &self.in_flight);
        let begin = std::time::Instant::now();
        match coordinator::adg::repair(&self.lattice, &committed, &goals, &self.config)
            .map_err(|e| e.to_string())?
        {
            Repair::Replanned { plan, adg } => {
                let report = PlanReport {
                    sum_of_costs: plan.sum_of_costs(),
                    makespan: plan.makespan(),
                    solve_ms: begin.elapsed().as_secs_f64() * 1e3,
                };
                // Robots under way finish their move: the new routes start where they arrive.
                let n = self.completed.len();
                self.adg = adg;
                self.completed = vec![0; n];
                self.in_flight = vec![false; n];
                self.goals = goals;
                self.goals_world[robot] = goal_world;
                Ok(report)
            }
            Repair::Hold { reason } => Err(reason),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use planner_dstar::Connectivity;

    fn lattice(rows: &[&str]) -> OccupancyGrid {
        let (w, h) = (rows[0].len() as u32, rows.len() as u32);
        let mut g = OccupancyGrid::new(w, h, 1e-3, Vec2::ZERO, Connectivity::Four).unwrap();
        for (y, row) in rows.iter().enumerate() {
            for (x, c) in row.chars().enumerate() {
                if c == '@' {
                    g.set_blocked(magnav_core::Cell::new(x as u32, y as u32), true)
                        .unwrap();
                }
            }
        }
        g
    }

    fn at(g: &OccupancyGrid, x: u32, y: u32) -> Vec2 {
        g.cell_center_world(magnav_core::Cell::new(x, y))
    }

    /// Robots that move at different speeds (one cell per 1, 2 or 3 calls) follow the plan to
    /// their goals and are never closer than the separation.
    #[test]
    fn late_and_early_robots_arrive_and_keep_their_distance() {
        let g = lattice(&["......", "..@@..", "......", "......"]);
        let starts = [at(&g, 0, 0), at(&g, 5, 0), at(&g, 0, 3)];
        let goals = [at(&g, 5, 3), at(&g, 0, 3), at(&g, 5, 0)];
        let (mut plan, report) =
            JointPlan::new(&g, &starts, &goals, 2, 1.0, Solver::Lacam).unwrap();
        assert!(report.makespan >= 5);
        let mut p = starts.to_vec();
        for call in 0..400 {
            let paths = plan.step(&p, 1e-4);
            for (k, path) in paths.iter().enumerate() {
                // Robot k completes a move every k + 1 calls.
                if path.len() == 2 && call % (k + 1) == 0 {
                    p[k] = path[1];
                }
            }
            for i in 0..p.len() {
                for j in i + 1..p.len() {
                    let d = (p[i] - p[j]).abs() / 1e-3;
                    assert!(
                        d.x.max(d.y) > 1.5,
                        "call {call}: robots {i} and {j} at {d:?}"
                    );
                }
            }
        }
        assert!(plan.finished());
        assert_eq!(p, goals.to_vec());
    }

    #[test]
    fn a_swap_in_a_corridor_is_proved_impossible() {
        let g = lattice(&["....."]);
        let err = JointPlan::new(
            &g,
            &[at(&g, 0, 0), at(&g, 4, 0)],
            &[at(&g, 4, 0), at(&g, 0, 0)],
            1,
            1.0,
            Solver::Lacam,
        )
        .unwrap_err();
        assert!(err.contains("no joint plan exists"), "{err}");
    }

    /// An infinite or huge solver budget is an error, not the panic of
    /// `Duration::from_secs_f64` it was (`sim-runner run` exited with status 101).
    #[test]
    fn regression_an_infinite_mapf_budget_is_an_error_not_a_panic() {
        let g = lattice(&["....", "...."]);
        let (starts, goals) = ([at(&g, 0, 0)], [at(&g, 3, 1)]);
        for budget in [f64::INFINITY, 1e300] {
            let err = JointPlan::new(&g, &starts, &goals, 1, budget, Solver::Lacam)
                .err()
                .unwrap();
            assert!(err.contains("time_limit_s"), "{err}");
        }
        assert!(JointPlan::new(&g, &starts, &goals, 1, 1.0, Solver::Lacam).is_ok());
    }
}
