//! `MinPower`, the default allocator: min sum R I^2 s.t. A I = d and the per-tick box, solved exactly.

use magnav_core::{AllocError, Allocation, AllocationOutcome, AllocationRequest, CurrentAllocator};
use serde::{Deserialize, Serialize};

use crate::dense::{axpy, box_support, dot};
use crate::dual_newton::{DualNewton, KernelProblem, KernelStatus};
use crate::problem::{StackedProblem, push_normalised_row};
use crate::report::{AllocationReport, allocation_of, report_of};
use crate::row_nonzeros::RowNonzeros;

/// What an exact allocator returns when no admissible currents meet the demand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum InfeasiblePolicy {
    /// The currents in the box closest to the demand (row-normalised least squares), outcome
    /// `LeastSquares { residual }`.
    #[default]
    LeastSquares,
    /// The previous currents brought into the box, outcome `Infeasible`.
    Hold,
}

/// The solver state shared by the allocators that need an exact min-power solve.
#[derive(Debug, Clone, Default)]
pub(crate) struct MinPowerCore {
    scale: Vec<f64>,
    a_n: Vec<f64>,
    d_n: Vec<f64>,
    d_scaled: Vec<f64>,
    zeros: Vec<f64>,
    h_ls: Vec<f64>,
    /// Where each robot's rows start (see [`KernelProblem::blocks`]).
    blocks: Vec<usize>,
    /// Multipliers of the last clean min-power solve, where a warm solve starts.
    pub(crate) warm_lambda: Vec<f64>,
    /// Whether [`Self::exact`] starts from `warm_lambda` (the last call's optimum) instead of
    /// zero. Off by default: from zero every coil whose box holds zero is free, and the first
    /// Newton step is the unconstrained min-power solution, while the last tick's saturated
    /// coils are missing from a warm start's Newton matrix, and in a closed loop its steps came
    /// out short (docs/allocation.md, "Cold starts").
    pub(crate) warm_start: bool,
    /// The linear term `c` of the objective `1/2 sum R x^2 - c.x` of [`Self::solve_scaled`]
    /// (empty: zero, plain min power).
    pub(crate) linear: Vec<f64>,
    /// The nonzeros of the last problem read ([`Self::read_nonzeros`]).
    pub(crate) rows: RowNonzeros,
    pub(crate) kernel: DualNewton,
}

impl MinPowerCore {
    /// A core whose kernel takes inexact Newton steps ([`DualNewton::forcing`]).
    pub(crate) fn forced() -> Self {
        let mut core = Self::default();
        core.kernel.forcing = true;
        core
    }

    /// The demand as asked, exactly, at minimum power, if it is reachable (from zero, or warm
    /// from the last clean solve with `warm_start`); `problem` prepared either way. Every
    /// allocator tries this first.
    pub(crate) fn exact(&mut self, problem: &StackedProblem) -> Option<Allocation> {
        self.prepare(problem);
        (self.solve_scaled(problem, 1.0, self.warm_start) == KernelStatus::Converged)
            .then(|| allocation_of(problem, self.kernel.x.clone(), AllocationOutcome::Exact))
    }

    /// Prepares the row-normalised copy of `problem` (call once per problem): by coil straight
    /// into the kernel where products by coil pay ([`Self::prepare_by_coil`]), else dense.
    pub(crate) fn prepare(&mut self, problem: &StackedProblem) {
        let (m, n) = (problem.n_rows(), problem.n_coils);
        if !(self.read_nonzeros(problem) && self.prepare_by_coil(m, n, &[], &problem.d)) {
            problem.normalised_into(&mut self.scale, &mut self.a_n, &mut self.d_n);
            self.zeros.clear();
            self.zeros.resize(n, 0.0);
        }
    }

    /// Reads the nonzeros of `problem`'s matrix by row, in one pass ([`RowNonzeros`]), where
    /// products by coil may pay; false (nothing read) for fig8's nine rows and every other
    /// small problem.
    pub(crate) fn read_nonzeros(&mut self, problem: &StackedProblem) -> bool {
        let (m, n) = (problem.n_rows(), problem.n_coils);
        if !self.kernel.takes_nonzeros(m) {
            return false;
        }
        self.rows.build(&problem.a, m, n);
        true
    }

    /// Prepares the `m x width` problem whose first columns are those of the problem last read
    /// by [`Self::read_nonzeros`] (which must have returned true) and whose further columns
    /// have the entries `extra` (`(column, row, value)`, sorted by column, then row), with the
    /// targets `d`, where products by coil pay: each nonzero is
    /// normalised into the kernel's columns ([`DualNewton::give_nonzeros`]), and `a_n` is left
    /// empty, so that no dense normalised copy is written and the kernel reads none (on a
    /// swarm's 300 x 1124 scale form the copy and the kernel's two passes over it took 1.6 ms
    /// of each allocation). The same entries as the dense preparation, divided alike; a row's
    /// norm is its stacked row's plus its extra entries. False, with nothing prepared, where
    /// products by coil do not pay.
    pub(crate) fn prepare_by_coil(
        &mut self,
        m: usize,
        width: usize,
        extra: &[(usize, usize, f64)],
        d: &[f64],
    ) -> bool {
        debug_assert_eq!(
            self.rows.rows(),
            m,
            "the nonzeros read are another problem's"
        );
        self.scale.clear();
        self.scale.extend_from_slice(self.rows.sq_norm());
        for &(_, r, v) in extra {
            self.scale[r] += v * v;
        }
        for s in &mut self.scale {
            *s = if *s > 0.0 { s.sqrt() } else { 1.0 };
        }
        let (rows, scale) = (&self.rows, &self.scale);
        if !self.kernel.give_nonzeros(m, width, |nz, capacity| {
            nz.build_scaled_from_rows(rows, width, extra, scale, capacity)
        }) {
            return false;
        }
        self.a_n.clear();
        self.d_n.clear();
        self.d_n
            .extend(d.iter().zip(&self.scale).map(|(d, s)| d / s));
        self.zeros.clear();
        self.zeros.resize(width, 0.0);
        true
    }

    /// [`Self::prepare`] for the `m x width` problem whose rows `row(r, buffer)` writes into
    /// `buffer` one at a time (returning the row's target), when the matrix itself is not
    /// needed: each row is normalised while it is in cache, and no `m x width` matrix is written
    /// and read back.
    pub(crate) fn prepare_rows(
        &mut self,
        m: usize,
        width: usize,
        mut row: impl FnMut(usize, &mut [f64]) -> f64,
    ) {
        self.scale.clear();
        self.a_n.clear();
        self.d_n.clear();
        let mut buffer = vec![0.0; width];
        for r in 0..m {
            let d = row(r, &mut buffer);
            push_normalised_row(&buffer, d, &mut self.scale, &mut self.a_n, &mut self.d_n);
        }
        self.zeros.clear();
        self.zeros.resize(width, 0.0);
    }

    /// Exact min power for the demand `alpha d`; the currents are left in `self.kernel.x`.
    /// `warm` starts the solve from the last clean optimum (if there is one), else from zero.
    pub(crate) fn solve_scaled(
        &mut self,
        problem: &StackedProblem,
        alpha: f64,
        warm: bool,
    ) -> KernelStatus {
        self.d_scaled.clear();
        self.d_scaled.extend(self.d_n.iter().map(|v| alpha * v));
        let start = warm.then_some(self.warm_lambda.as_slice());
        let status = self.kernel.solve_from(
            &KernelProblem {
                m: problem.n_rows(),
                n: problem.n_coils,
                a: &self.a_n,
                d: &self.d_scaled,
                h: &problem.resistance_ohm,
                c: if self.linear.is_empty() {
                    &self.zeros
                } else {
                    &self.linear
                },
                lo: &problem.lower_a,
                hi: &problem.upper_a,
                sigma: 0.0,
                blocks: row_blocks(&problem.robot_of_row, &mut self.blocks),
            },
            start,
        );
        // Only a clean optimum is a good start: a stagnation exit's multipliers are not.
        if status == KernelStatus::Converged && self.kernel.clean {
            self.warm_lambda.clone_from(&self.kernel.lambda);
        }
        status
    }

    /// The currents in the box nearest the demand in the row-normalised 2-norm, ties broken by
    /// a tiny power term (which keeps the problem strictly convex, so the answer is unique).
    /// An upper bound on the largest reachable scale, from the kernel's last multipliers `y`:
    /// any `I` in the box with `A I = alpha d` has `alpha d.y = (A^T y).I <= sum_l max(lo_l
    /// (A^T y)_l, hi_l (A^T y)_l)`, so alpha is at most that support value over `d.y` (when
    /// `d.y > 0`). After an infeasible solve the multipliers have run far along the ray that
    /// certifies infeasibility, and the bound is close to the largest scale.
    pub(crate) fn scale_bound(&self, problem: &StackedProblem) -> Option<f64> {
        let (m, n) = (problem.n_rows(), problem.n_coils);
        let y = &self.kernel.lambda;
        if y.len() != m {
            return None;
        }
        let z = if self.a_n.is_empty() {
            // Prepared by coil: the same sums, column by column.
            self.kernel.transposed_product(y, n)?
        } else if self.a_n.len() == m * n {
            let mut z = vec![0.0; n];
            for (r, yr) in y.iter().enumerate() {
                axpy(&mut z, *yr, &self.a_n[r * n..(r + 1) * n]);
            }
            z
        } else {
            return None;
        };
        let support = box_support(&z, &problem.lower_a, &problem.upper_a);
        let along = dot(&self.d_n, y);
        let bound = support / along;
        (along > 0.0 && bound.is_finite() && bound >= 0.0).then_some(bound)
    }

    pub(crate) fn solve_least_squares(&mut self, problem: &StackedProblem) -> KernelStatus {
        // The power weight sits eight orders below the residual's: it only breaks ties.
        self.solve_penalised(problem, 1e-8)
    }

    /// The currents in the box that minimise the row-normalised squared residual plus `rel`
    /// times a power term scaled to it (rows are unit-norm, so an average column has squared
    /// norm m / n: `rel` = 1 weighs the power like the residual).
    pub(crate) fn solve_penalised(&mut self, problem: &StackedProblem, rel: f64) -> KernelStatus {
        let n = problem.n_coils.max(1);
        let mean_r = problem.resistance_ohm.iter().sum::<f64>() / n as f64;
        let weight = rel * (problem.n_rows().max(1) as f64 / n as f64) / mean_r;
        self.h_ls.clear();
        self.h_ls
            .extend(problem.resistance_ohm.iter().map(|r| weight * r));
        self.kernel.solve_from(
            &KernelProblem {
                m: problem.n_rows(),
                n: problem.n_coils,
                a: &self.a_n,
                d: &self.d_n,
                h: &self.h_ls,
                c: &self.zeros,
                lo: &problem.lower_a,
                hi: &problem.upper_a,
                sigma: 1.0,
                blocks: row_blocks(&problem.robot_of_row, &mut self.blocks),
            },
            None,
        )
    }

    /// Lagrange multipliers of `A I = d` for the objective `sum R I^2` (W per unit of each row),
    /// valid after a converged [`MinPowerCore::solve_scaled`].
    pub(crate) fn multipliers(&self) -> Vec<f64> {
        self.kernel
            .lambda
            .iter()
            .zip(&self.scale)
            .map(|(l, s)| 2.0 * l / s)
            .collect()
    }
}

/// Writes into `out` where each robot's rows start in `robot_of_row` (the rows of one robot
/// are adjacent in a stacked problem) and returns it.
fn row_blocks<'a>(robot_of_row: &[usize], out: &'a mut Vec<usize>) -> &'a [usize] {
    out.clear();
    out.extend(
        (0..robot_of_row.len()).filter(|&r| r == 0 || robot_of_row[r] != robot_of_row[r - 1]),
    );
    out
}

/// Minimum dissipated power: `min sum_l R_l I_l^2  s.t.  A I = d,  lo <= I <= hi` (magnitude and slew).
///
/// Exact (to rounding) and fast: a dual semismooth Newton method on the m x m dual, which is the
/// closed form `I = R^-1 A^T (A R^-1 A^T)^-1 d` when no bound is active. All robots' rows are
/// one problem, so this is also the joint multi-robot allocator.
///
/// ```
/// use current_opt::MinPower;
/// use magnav_core::{Actuation, AllocationOutcome, AllocationRequest, CoilLimits, CurrentAllocator,
///     RobotDemand, RowKind};
///
/// // One force row, two equal coils: the power-optimal split is half and half.
/// let mut a = Actuation::zeros(vec![RowKind::ForceX], 2);
/// a.set(RowKind::ForceX, 0, 1e-6);
/// a.set(RowKind::ForceX, 1, 1e-6);
/// let robots = [RobotDemand { actuation: a, targets: vec![(RowKind::ForceX, 1e-6)] }];
/// let limits = [CoilLimits::new(1.0, 2.0); 2];
/// let request = AllocationRequest { robots: &robots, limits: &limits, previous_a: &[0.0; 2], dt_s: 0.01 };
/// let out = MinPower::new().allocate(&request).unwrap();
/// assert_eq!(out.outcome, AllocationOutcome::Exact);
/// assert!((out.currents_a[0] - 0.5).abs() < 1e-12 && (out.currents_a[1] - 0.5).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, Default)]
pub struct MinPower {
    /// What to return when the demand is unreachable.
    pub fallback: InfeasiblePolicy,
    problem: StackedProblem,
    core: MinPowerCore,
}

impl MinPower {
    /// The default allocator (least-squares fallback).
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// With a chosen behaviour for unreachable demands.
    #[must_use]
    pub fn with_fallback(fallback: InfeasiblePolicy) -> Self {
        Self {
            fallback,
            ..Self::default()
        }
    }

    /// Whether each solve starts from the previous call's multipliers (default `false`: from
    /// zero). Warm and cold starts reach the same optimum (to rounding). A cold start makes every
    /// answer independent of the call history, and in the runner's closed loops it was also the
    /// faster one (docs/allocation.md, "Cold starts").
    pub fn set_warm_start(&mut self, warm: bool) {
        self.core.warm_start = warm;
    }

    /// Whether problems with many rows may build the Newton matrix from their significant entries
    /// only (default `true`; `docs/allocation.md`, "Many robots"). Both reach the same optimum;
    /// `false` is the baseline the speed-up is measured against.
    pub fn set_sparse_newton(&mut self, sparse: bool) {
        self.core.kernel.exact_newton = !sparse;
    }

    /// Whether problems with many rows may solve their Newton steps by block-Jacobi conjugate
    /// gradients (default `true`; `docs/allocation.md`, "Newton steps without a factor").
    /// Both reach the same optimum; `false`, the Cholesky factor at every step, is the baseline
    /// the speed-up is measured against.
    pub fn set_iterative_steps(&mut self, iterative: bool) {
        self.core.kernel.direct_steps = !iterative;
    }

    /// Whether the last exact solve finished on the truncated Newton matrix (it hands over to the
    /// exact one when a step on an unchanged free set gains too little).
    #[must_use]
    pub fn last_solve_truncated(&self) -> bool {
        self.core.kernel.truncated
    }

    /// Newton steps of the last exact solve.
    #[must_use]
    pub fn last_iterations(&self) -> usize {
        self.core.kernel.iterations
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
        Ok(report_of(
            &self.problem,
            allocation,
            self.core.kernel.iterations,
        ))
    }

    /// Allocates for an already stacked problem (what the trait does after building it).
    #[must_use]
    pub fn allocate_problem(&mut self, problem: &StackedProblem) -> Allocation {
        solve_min_power(&mut self.core, problem, self.fallback)
    }

    /// Lagrange multipliers of the last exact solve, one per stacked row: the marginal power
    /// `d P / d d_r` (W/N for force rows) of the objective `P = sum R I^2`.
    #[must_use]
    pub fn multipliers(&self) -> Vec<f64> {
        self.core.multipliers()
    }

    /// The stacked problem of the last request.
    #[must_use]
    pub fn last_problem(&self) -> &StackedProblem {
        &self.problem
    }
}

/// The min-power solve with its fallback, shared with the allocators that start from it.
pub(crate) fn solve_min_power(
    core: &mut MinPowerCore,
    problem: &StackedProblem,
    fallback: InfeasiblePolicy,
) -> Allocation {
    if let Some(exact) = core.exact(problem) {
        return exact;
    }
    match fallback {
        InfeasiblePolicy::Hold => allocation_of(
            problem,
            problem.hold_currents(),
            AllocationOutcome::Infeasible,
        ),
        InfeasiblePolicy::LeastSquares => least_squares_allocation(core, problem),
    }
}

/// The least-squares fallback (always succeeds: the problem is strongly convex).
pub(crate) fn least_squares_allocation(
    core: &mut MinPowerCore,
    problem: &StackedProblem,
) -> Allocation {
    // Strongly concave dual: the kernel always converges; a stall can only leave a near-optimal
    // point, which is still inside the box.
    let _ = core.solve_least_squares(problem);
    let x = core.kernel.x.clone();
    let residual = problem.residual_norm(&x);
    allocation_of(problem, x, AllocationOutcome::LeastSquares { residual })
}

impl CurrentAllocator for MinPower {
    fn allocate(&mut self, request: &AllocationRequest<'_>) -> Result<Allocation, AllocError> {
        self.problem.fill_from_request(request)?;
        Ok(solve_min_power(
            &mut self.core,
            &self.problem,
            self.fallback,
        ))
    }

    /// The exact attempt alone: `None` where it fails, with the allocator's state as
    /// [`CurrentAllocator::allocate`] leaves it (the fallback never moves the warm start).
    fn allocate_without_fallback(
        &mut self,
        request: &AllocationRequest<'_>,
    ) -> Result<Option<Allocation>, AllocError> {
        self.problem.fill_from_request(request)?;
        Ok(self.core.exact(&self.problem))
    }
}
