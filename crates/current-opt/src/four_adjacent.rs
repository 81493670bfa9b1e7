//! `FourAdjacent`: the seed's heuristic (each robot drives only its nearest coils, all others
//! off), kept as a named option so it can be compared with the joint allocation.

use magnav_core::{
    AllocError, Allocation, AllocationOutcome, AllocationRequest, CoilLimits, CurrentAllocator,
    RobotDemand, Vec2,
};

use crate::problem::{StackedProblem, dot};
use crate::report::{AllocationReport, allocation_of, report_of};

/// How a robot's coils are chosen.
#[derive(Debug, Clone, PartialEq)]
enum Selection {
    /// The coils whose centres are nearest the robot (needs the robots' positions).
    Nearest {
        coil_centres_world: Vec<Vec2>,
        robot_positions_world: Vec<Vec2>,
    },
    /// The coils with the largest actuation columns for that robot.
    StrongestColumns,
}

/// Restricts each robot to its `coils_per_robot` (4) adjacent coils, solves each robot alone with
/// the inner allocator, and switches every other coil off.
///
/// Robots are solved in order; a coil already claimed by an earlier robot is not offered to a later
/// one. Cross-talk (one robot's coils acting on another robot) is ignored while solving, as in the
/// seed, but the reported `achieved` values and the outcome use the full currents, so the
/// comparison with the joint allocation is honest: `Exact` only when every robot's targets are
/// met with everything switched on. An "off" coil sits at the point of its box nearest zero (slew
/// can keep it on for a tick); its known contribution is subtracted from the demands.
pub struct FourAdjacent {
    selection: Selection,
    inner: Box<dyn CurrentAllocator>,
    /// How many coils each robot may use.
    pub coils_per_robot: usize,
    problem: StackedProblem,
}

impl std::fmt::Debug for FourAdjacent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FourAdjacent")
            .field("selection", &self.selection)
            .field("coils_per_robot", &self.coils_per_robot)
            .finish_non_exhaustive()
    }
}

impl FourAdjacent {
    /// Chooses each robot's coils by distance from the coil centres (world frame, m); call
    /// [`FourAdjacent::set_robot_positions`] before every allocation.
    #[must_use]
    pub fn new(coil_centres_world: Vec<Vec2>, inner: Box<dyn CurrentAllocator>) -> Self {
        Self {
            selection: Selection::Nearest {
                coil_centres_world,
                robot_positions_world: Vec::new(),
            },
            inner,
            coils_per_robot: 4,
            problem: StackedProblem::default(),
        }
    }

    /// Chooses each robot's coils by the size of their actuation columns ("maximum influence").
    #[must_use]
    pub fn by_influence(inner: Box<dyn CurrentAllocator>) -> Self {
        Self {
            selection: Selection::StrongestColumns,
            inner,
            coils_per_robot: 4,
            problem: StackedProblem::default(),
        }
    }

    /// The robots' centroids this tick, world frame, m (in request order).
    pub fn set_robot_positions(&mut self, p_world: &[Vec2]) {
        if let Selection::Nearest {
            robot_positions_world,
            ..
        } = &mut self.selection
        {
            robot_positions_world.clear();
            robot_positions_world.extend_from_slice(p_world);
        }
    }

    /// The coils each robot would use for this request, claimed in robot order.
    ///
    /// # Errors
    /// [`AllocError::Shape`] when positions or coil centres are missing or of the wrong count,
    /// [`AllocError::NonFinite`] for a non-finite position.
    pub fn selected_coils(
        &self,
        request: &AllocationRequest<'_>,
    ) -> Result<Vec<Vec<usize>>, AllocError> {
        let n = request.limits.len();
        let mut claimed = vec![false; n];
        let mut out = Vec::with_capacity(request.robots.len());
        for (k, robot) in request.robots.iter().enumerate() {
            let mut score: Vec<(f64, usize)> = match &self.selection {
                Selection::Nearest {
                    coil_centres_world,
                    robot_positions_world,
                } => {
                    if coil_centres_world.len() != n {
                        return Err(AllocError::Shape {
                            what: format!(
                                "{} coil centres for {n} coils",
                                coil_centres_world.len()
                            ),
                        });
                    }
                    let p = robot_positions_world
                        .get(k)
                        .ok_or_else(|| AllocError::Shape {
                            what: format!("no position for robot {k}: call set_robot_positions"),
                        })?;
                    if !p.is_finite() || coil_centres_world.iter().any(|c| !c.is_finite()) {
                        return Err(AllocError::NonFinite {
                            what: format!("robot {k} position or coil centres"),
                        });
                    }
                    coil_centres_world
                        .iter()
                        .enumerate()
                        .map(|(l, c)| (c.distance_squared(*p), l))
                        .collect()
                }
                Selection::StrongestColumns => (0..n)
                    .map(|l| {
                        let norm: f64 = (0..robot.actuation.rows())
                            .map(|r| robot.actuation.row(r)[l].powi(2))
                            .sum();
                        (-norm, l)
                    })
                    .collect(),
            };
            // Ties (the symmetric 2 x 2 around a robot) break by coil index: deterministic.
            score.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let chosen: Vec<usize> = score
                .into_iter()
                .map(|(_, l)| l)
                .filter(|l| !claimed[*l])
                .take(self.coils_per_robot)
                .collect();
            for &l in &chosen {
                claimed[l] = true;
            }
            out.push(chosen);
        }
        Ok(out)
    }

    /// Allocates and returns the diagnostics as well.
    ///
    /// # Errors
    /// [`AllocError`] for non-finite or inconsistent input, or missing positions.
    pub fn allocate_report(
        &mut self,
        request: &AllocationRequest<'_>,
    ) -> Result<AllocationReport, AllocError> {
        let allocation = self.allocate(request)?;
        Ok(report_of(&self.problem, allocation, 0))
    }
}

impl CurrentAllocator for FourAdjacent {
    fn allocate(&mut self, request: &AllocationRequest<'_>) -> Result<Allocation, AllocError> {
        self.problem.fill_from_request(request)?;
        let selected = self.selected_coils(request)?;
        let problem = &self.problem;
        let n = problem.n_coils;
        let mut in_any = vec![false; n];
        for &l in selected.iter().flatten() {
            in_any[l] = true;
        }
        let mut currents: Vec<f64> = (0..n)
            .map(|l| 0.0f64.clamp(problem.lower_a[l], problem.upper_a[l]))
            .collect();
        let off: Vec<f64> = (0..n)
            .map(|l| if in_any[l] { 0.0 } else { currents[l] })
            .collect();

        let mut inner_outcomes = Vec::with_capacity(selected.len());
        for (robot, coils) in request.robots.iter().zip(&selected) {
            let mut actuation =
                magnav_core::Actuation::zeros(robot.actuation.kinds().to_vec(), coils.len());
            for r in 0..robot.actuation.rows() {
                let full = robot.actuation.row(r);
                for (j, &l) in coils.iter().enumerate() {
                    actuation.row_mut(r)[j] = full[l];
                }
            }
            let targets = robot
                .targets
                .iter()
                .map(|&(kind, value)| {
                    let known = robot
                        .actuation
                        .row_of(kind)
                        .map_or(0.0, |row| dot(row, &off));
                    (kind, value - known)
                })
                .collect();
            let sub_robot = [RobotDemand { actuation, targets }];
            let sub_limits: Vec<CoilLimits> = coils.iter().map(|&l| request.limits[l]).collect();
            let sub_previous: Vec<f64> = coils.iter().map(|&l| request.previous_a[l]).collect();
            let sub = self.inner.allocate(&AllocationRequest {
                robots: &sub_robot,
                limits: &sub_limits,
                previous_a: &sub_previous,
                dt_s: request.dt_s,
            })?;
            for (j, &l) in coils.iter().enumerate() {
                // The inner allocator keeps its box; clamping again guards a misbehaving one.
                currents[l] = sub.currents_a[j].clamp(problem.lower_a[l], problem.upper_a[l]);
            }
            inner_outcomes.push(sub.outcome);
        }

        let residual = problem.residual_norm(&currents);
        let scale = problem.residual_scale(&currents);
        let outcome = if inner_outcomes.len() == 1
            && !matches!(inner_outcomes[0], AllocationOutcome::LeastSquares { .. })
        {
            // One robot: no cross-talk, the inner outcome stands.
            inner_outcomes[0]
        } else if inner_outcomes
            .iter()
            .all(|o| *o == AllocationOutcome::Infeasible)
            && !inner_outcomes.is_empty()
        {
            AllocationOutcome::Infeasible
        } else if inner_outcomes
            .iter()
            .all(|o| *o == AllocationOutcome::Exact)
            && residual <= 1e-9 * scale
        {
            AllocationOutcome::Exact
        } else {
            AllocationOutcome::LeastSquares { residual }
        };
        Ok(allocation_of(problem, currents, outcome))
    }
}
