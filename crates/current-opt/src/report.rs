//! Diagnostics returned next to core's `Allocation` by every allocator's inherent `allocate_report`.

use magnav_core::{Allocation, AllocationOutcome, RowKind, Vec3};
use serde::{Deserialize, Serialize};

use crate::dense::condition_number;
use crate::problem::StackedProblem;

/// Where a coil's current ended relative to its per-tick box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BoundState {
    /// Strictly inside the box.
    Free,
    /// At the lower end (magnitude or slew bound).
    AtLower,
    /// At the upper end (magnitude or slew bound).
    AtUpper,
    /// The box is a single point (e.g. a coil held off, or slew collapsed it).
    Fixed,
}

/// An allocation with its diagnostics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AllocationReport {
    /// What the trait returns.
    pub allocation: Allocation,
    /// Per robot, the force the currents make (components of absent force rows are zero), N.
    pub achieved_force_n: Vec<Vec3>,
    /// Per coil, where its current sits in its box.
    pub bounds: Vec<BoundState>,
    /// Condition number of the stacked, row-normalised actuation matrix (infinite when rank deficient).
    pub condition_number: f64,
    /// Dissipated power `sum R I^2`, W.
    pub power_w: f64,
    /// Norm of `A I - d` over all targeted rows, raw units.
    pub residual: f64,
    /// Iterations of the method that produced the currents (Newton steps or interior-point steps).
    pub iterations: usize,
}

impl AllocationReport {
    /// Number of coils carrying a current larger than `threshold_a` in magnitude.
    #[must_use]
    pub fn active_coils(&self, threshold_a: f64) -> usize {
        self.allocation
            .currents_a
            .iter()
            .filter(|i| i.abs() > threshold_a)
            .count()
    }
}

/// Core's `Allocation` for the currents of a stacked problem.
#[must_use]
pub(crate) fn allocation_of(
    problem: &StackedProblem,
    currents_a: Vec<f64>,
    outcome: AllocationOutcome,
) -> Allocation {
    let achieved = problem.achieved_per_robot(&currents_a);
    Allocation {
        currents_a,
        outcome,
        achieved,
    }
}

/// Builds the full report for an allocation of `problem` (the condition number costs an m x m
/// eigenvalue problem, which is why the trait path skips it).
#[must_use]
pub(crate) fn report_of(
    problem: &StackedProblem,
    allocation: Allocation,
    iterations: usize,
) -> AllocationReport {
    let x = &allocation.currents_a;
    let mut forces = vec![Vec3::ZERO; problem.n_robots];
    for r in 0..problem.n_rows() {
        let v: f64 = problem.row(r).iter().zip(x).map(|(a, i)| a * i).sum();
        let f = &mut forces[problem.robot_of_row[r]];
        match problem.kinds[r] {
            RowKind::ForceX => f.x = v,
            RowKind::ForceY => f.y = v,
            RowKind::ForceZ => f.z = v,
            _ => {}
        }
    }
    let bounds = x
        .iter()
        .zip(problem.lower_a.iter().zip(&problem.upper_a))
        .map(|(i, (lo, hi))| {
            if lo == hi {
                BoundState::Fixed
            } else if i <= lo {
                BoundState::AtLower
            } else if i >= hi {
                BoundState::AtUpper
            } else {
                BoundState::Free
            }
        })
        .collect();
    let (mut scale, mut a_norm, mut d_norm) = (Vec::new(), Vec::new(), Vec::new());
    problem.normalised_into(&mut scale, &mut a_norm, &mut d_norm);
    let m = problem.n_rows();
    let condition = if m <= problem.n_coils {
        condition_number(&a_norm, m, problem.n_coils)
    } else {
        f64::INFINITY
    };
    AllocationReport {
        power_w: problem.power_w(x),
        residual: problem.residual_norm(x),
        achieved_force_n: forces,
        bounds,
        condition_number: condition,
        iterations,
        allocation,
    }
}
