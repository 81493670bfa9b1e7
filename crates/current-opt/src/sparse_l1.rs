//! `SparseL1`: fewest amperes, few active coils (the seed's Eq. 11, posed so it has an answer).

use magnav_core::{AllocError, Allocation, AllocationOutcome, AllocationRequest, CurrentAllocator};

use crate::cholesky::Cholesky;
use crate::dense::dot;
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
        let x = onto_the_face(problem, &snapped).unwrap_or(snapped);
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

/// Currents within this fraction of the peak of a breakpoint (bound or zero) are taken to sit on
/// it: clarabel's interior point stops up to ~1e-5 of the peak away from the face it converges to.
const ON_BREAKPOINT_REL: f64 = 1e-4;

/// How much more L1 the point on the face may cost than clarabel's. clarabel stops at a
/// relative gap and infeasibility of 1e-8, so its point can undercut the exact optimum by about
/// that much: a vertex that met the rows exactly cost 3.3e-9 more than a point off them by
/// 1.2e-9 (`regression_sparse_l1_crossover_allows_for_clarabels_accuracy`).
const L1_SLACK_REL: f64 = 1e-7;

/// The interior-point solution `x` moved onto the optimal face it approximates (a crossover), or
/// `None` when that does not improve it.
///
/// clarabel stops within its tolerance of the optimal face, where a current that is zero or at a
/// bound there can still be 1e-5 of the peak away from it (a coil that should be off carries
/// microamperes). Currents that close to a breakpoint (lower bound, zero, upper bound) move onto
/// it, and the others, the free set `F`, absorb the change by the least-norm correction
/// `x_F += A_F^T (A_F A_F^T)^-1 (d - A x)`. When the optimum is a vertex, `F` is its basis; when
/// a whole face is optimal (a symmetric coil layout), the interior point's balanced currents
/// stay balanced. `None` when the result leaves the box, misses the demand or costs more
/// amperes than `x`.
fn onto_the_face(problem: &StackedProblem, x: &[f64]) -> Option<Vec<f64>> {
    let m = problem.n_rows();
    let peak = x.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    if m == 0 || peak == 0.0 {
        return None;
    }
    let near = |l: usize| {
        let (lo, hi) = (problem.lower_a[l], problem.upper_a[l]);
        let zero = (lo < 0.0 && 0.0 < hi).then_some(0.0);
        [Some(lo), Some(hi), zero]
            .into_iter()
            .flatten()
            .find(|b| (x[l] - b).abs() <= ON_BREAKPOINT_REL * peak)
    };
    let mut v = x.to_vec();
    let mut free = Vec::new();
    for (l, vl) in v.iter_mut().enumerate() {
        match near(l) {
            Some(b) => *vl = b,
            None => free.push(l),
        }
    }
    if free.len() < m {
        return None;
    }
    // Rows scaled to unit norm: force and torque rows differ by orders of magnitude.
    let norms = problem.row_norms();
    let basis: Vec<Vec<f64>> = (0..m)
        .map(|r| free.iter().map(|&l| problem.row(r)[l] / norms[r]).collect())
        .collect();
    let mut y: Vec<f64> = (0..m)
        .map(|r| (problem.d[r] - dot(problem.row(r), &v)) / norms[r])
        .collect();
    let gram: Vec<f64> = (0..m * m)
        .map(|k| dot(&basis[k / m], &basis[k % m]))
        .collect();
    let mut factor = Cholesky::default();
    factor.factor(&gram, m, 0.0, 1e-300);
    factor.solve(&mut y);
    for (j, &l) in free.iter().enumerate() {
        v[l] += (0..m).map(|r| basis[r][j] * y[r]).sum::<f64>();
    }
    let l1 = |c: &[f64]| c.iter().map(|i| i.abs()).sum::<f64>();
    let residual = problem.residual_norm(&v);
    let exact =
        residual <= 1e-9 * problem.residual_scale(&v) || residual <= problem.residual_norm(x);
    (v.iter().all(|i| i.is_finite())
        && problem.within_bounds(&v)
        && exact
        && l1(&v) <= l1(x) * (1.0 + L1_SLACK_REL))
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
