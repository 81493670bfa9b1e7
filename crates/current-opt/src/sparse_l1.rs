//! `SparseL1`: fewest amperes, few active coils (the seed's Eq. 11, posed so it has an answer).

use magnav_core::{AllocError, Allocation, AllocationOutcome, AllocationRequest, CurrentAllocator};

use crate::min_power::{MinPowerCore, least_squares_allocation};
use crate::oracle::{OracleAccuracy, OracleStatus, min_l1_clarabel};
use crate::problem::StackedProblem;
use crate::report::{AllocationReport, allocation_of, report_of};

/// Relative size below which an interior-point current is rounding of an inactive coil.
const SNAP_REL: f64 = 1e-9;

/// `min sum |I_l|  s.t.  A I = d`, box: an LP solved with clarabel.
///
/// Vertices of this LP have at most as many non-zero currents as there are rows, so few coils
/// are active. Outcome `Exact` when the equality holds to clarabel's tolerance, the least-squares
/// fallback (`LeastSquares`) when the demand is unreachable.
#[derive(Debug, Clone, Default)]
pub struct SparseL1 {
    problem: StackedProblem,
    core: MinPowerCore,
    iterations: usize,
}

impl SparseL1 {
    /// A new allocator.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Allocates and returns the diagnostics as well.
    ///
    /// # Errors
    /// [`AllocError`] for non-finite or inconsistent input.
    pub fn allocate_report(
        &mut self,
        request: &AllocationRequest<'_>,
    ) -> Result<AllocationReport, AllocError> {
        let allocation = self.allocate(request)?;
        Ok(report_of(&self.problem, allocation, self.iterations))
    }

    /// Allocates for an already stacked problem.
    #[must_use]
    pub fn allocate_problem(&mut self, problem: &StackedProblem) -> Allocation {
        self.core.prepare(problem);
        let lp = match min_l1_clarabel(problem, OracleAccuracy::Default) {
            Ok(lp) if lp.status != OracleStatus::Infeasible => lp,
            _ => {
                self.iterations = 0;
                return least_squares_allocation(&mut self.core, problem);
            }
        };
        self.iterations = lp.iterations as usize;
        let peak = lp.currents_a.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let x: Vec<f64> = lp
            .currents_a
            .iter()
            .zip(problem.lower_a.iter().zip(&problem.upper_a))
            .map(|(i, (lo, hi))| {
                let snapped = if i.abs() <= SNAP_REL * peak { 0.0 } else { *i };
                snapped.clamp(*lo, *hi)
            })
            .collect();
        let scale = problem.residual_scale(&x);
        let residual = problem.residual_norm(&x);
        let outcome = if residual <= 1e-6 * scale {
            AllocationOutcome::Exact
        } else {
            AllocationOutcome::LeastSquares { residual }
        };
        allocation_of(problem, x, outcome)
    }
}

impl CurrentAllocator for SparseL1 {
    fn allocate(&mut self, request: &AllocationRequest<'_>) -> Result<Allocation, AllocError> {
        self.problem.fill_from_request(request)?;
        let problem = std::mem::take(&mut self.problem);
        let out = self.allocate_problem(&problem);
        self.problem = problem;
        Ok(out)
    }
}
