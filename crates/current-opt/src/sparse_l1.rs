//! `SparseL1`: fewest amperes, few active coils (the seed's Eq. 11, posed so it has an answer).

use magnav_core::{AllocError, Allocation, AllocationOutcome, AllocationRequest, CurrentAllocator};

use crate::dense::{cholesky_in_place, cholesky_solve, dot};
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
        let snapped: Vec<f64> = lp
            .currents_a
            .iter()
            .zip(problem.lower_a.iter().zip(&problem.upper_a))
            .map(|(i, (lo, hi))| {
                let snapped = if i.abs() <= SNAP_REL * peak { 0.0 } else { *i };
                snapped.clamp(*lo, *hi)
            })
            .collect();
        let x = vertex_near(problem, &snapped).unwrap_or(snapped);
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

/// The LP vertex that an interior-point solution `x` approximates (a crossover), or `None`.
///
/// clarabel stops within its tolerance of the optimal face, where a current that is zero or at a
/// bound at the vertex can still be 1e-5 of the peak away from it. At a vertex at most m currents
/// lie strictly between their breakpoints (lower bound, zero, upper bound) and the others sit on
/// one. So the m currents farthest from a breakpoint stay free, the others move to their nearest
/// breakpoint, and the free ones solve the m x m system `A_B x_B = d - A_N x_N` exactly. `None`
/// when that point leaves the box, misses the demand or costs more amperes than `x`: then the
/// interior point is the better answer.
fn vertex_near(problem: &StackedProblem, x: &[f64]) -> Option<Vec<f64>> {
    let (m, n) = (problem.n_rows(), problem.n_coils);
    if m == 0 || n <= m {
        return None;
    }
    let breakpoint = |l: usize| {
        let (lo, hi) = (problem.lower_a[l], problem.upper_a[l]);
        let mut best = if (x[l] - lo).abs() <= (hi - x[l]).abs() {
            lo
        } else {
            hi
        };
        if lo < 0.0 && 0.0 < hi && x[l].abs() < (x[l] - best).abs() {
            best = 0.0;
        }
        best
    };
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        let (da, db) = ((x[a] - breakpoint(a)).abs(), (x[b] - breakpoint(b)).abs());
        db.total_cmp(&da)
    });
    let free = &order[..m];
    let mut v: Vec<f64> = (0..n).map(breakpoint).collect();
    for &l in free {
        v[l] = 0.0;
    }
    // Rows scaled to unit norm: force and torque rows differ by orders of magnitude.
    let norms = problem.row_norms();
    let basis: Vec<Vec<f64>> = (0..m)
        .map(|r| free.iter().map(|&l| problem.row(r)[l] / norms[r]).collect())
        .collect();
    let mut rhs: Vec<f64> = (0..m)
        .map(|r| (problem.d[r] - dot(problem.row(r), &v)) / norms[r])
        .collect();
    let mut gram: Vec<f64> = (0..m * m)
        .map(|k| dot(&basis[k / m], &basis[k % m]))
        .collect();
    cholesky_in_place(&mut gram, m, 1e-300);
    cholesky_solve(&gram, m, &mut rhs);
    for (j, &l) in free.iter().enumerate() {
        v[l] = (0..m).map(|r| basis[r][j] * rhs[r]).sum();
    }
    let l1 = |c: &[f64]| c.iter().map(|i| i.abs()).sum::<f64>();
    let exact = problem.residual_norm(&v) <= 1e-9 * problem.residual_scale(&v)
        || problem.residual_norm(&v) <= problem.residual_norm(x);
    (v.iter().all(|i| i.is_finite())
        && problem.within_bounds(&v)
        && exact
        && l1(&v) <= l1(x) * (1.0 + 1e-9))
        .then_some(v)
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
