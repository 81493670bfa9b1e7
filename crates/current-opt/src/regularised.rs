//! `Regularised`: weighted least squares with power and smoothness terms; always answers.

use magnav_core::{AllocError, Allocation, AllocationOutcome, AllocationRequest, CurrentAllocator};

use crate::config::{ConfigError, RowWeights, check_param};
use crate::dual_newton::{DualNewton, KernelProblem};
use crate::problem::StackedProblem;
use crate::report::{AllocationReport, allocation_of, report_of};

/// `min |W (A I - d)|^2 + lambda sum R I^2 + mu |I - I_prev|^2  s.t.  lo <= I <= hi`.
///
/// Strongly convex whatever the demand, so it always returns currents (outcome
/// `LeastSquares { residual }` with the raw residual norm). `lambda` has units 1/(ohm A^2) on the
/// weighted residual (so `lambda = 1e-6` trades 1 uN of error for about 1 W of power at the
/// default weights); `mu` (1/A^2) damps changes from the previous tick.
#[derive(Debug, Clone)]
pub struct Regularised {
    weights: RowWeights,
    lambda: f64,
    mu: f64,
    problem: StackedProblem,
    kernel: DualNewton,
    a_w: Vec<f64>,
    d_w: Vec<f64>,
    h: Vec<f64>,
    c: Vec<f64>,
}

impl Default for Regularised {
    fn default() -> Self {
        Self {
            weights: RowWeights::default(),
            lambda: 1e-6,
            mu: 0.0,
            problem: StackedProblem::default(),
            kernel: DualNewton::default(),
            a_w: Vec::new(),
            d_w: Vec::new(),
            h: Vec::new(),
            c: Vec::new(),
        }
    }
}

impl Regularised {
    /// With the power weight `lambda` and the smoothing weight `mu` (default row weights).
    ///
    /// # Errors
    /// [`ConfigError`] if a weight is negative or non-finite, or both are zero.
    pub fn new(lambda: f64, mu: f64) -> Result<Self, ConfigError> {
        Self::with_weights(lambda, mu, RowWeights::default())
    }

    /// With explicit row weights.
    ///
    /// # Errors
    /// As [`Regularised::new`], and for a negative or non-finite row weight.
    pub fn with_weights(lambda: f64, mu: f64, weights: RowWeights) -> Result<Self, ConfigError> {
        check_param("lambda", lambda)?;
        check_param("mu", mu)?;
        weights.check()?;
        if lambda == 0.0 && mu == 0.0 {
            return Err(ConfigError::NotStrictlyConvex);
        }
        Ok(Self {
            weights,
            lambda,
            mu,
            ..Self::default()
        })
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
        Ok(report_of(&self.problem, allocation, self.kernel.iterations))
    }

    /// Allocates for an already stacked problem.
    #[must_use]
    pub fn allocate_problem(&mut self, problem: &StackedProblem) -> Allocation {
        let (m, n) = (problem.n_rows(), problem.n_coils);
        self.a_w.clear();
        self.d_w.clear();
        for r in 0..m {
            let w = self.weights.of(problem.kinds[r]);
            self.a_w.extend(problem.row(r).iter().map(|a| w * a));
            self.d_w.push(w * problem.d[r]);
        }
        // Halving the objective: 1/2 |A_w I - d_w|^2 + 1/2 sum (lambda R + mu) I^2 - mu I_prev^T I.
        self.h.clear();
        self.h.extend(
            problem
                .resistance_ohm
                .iter()
                .map(|r| self.lambda * r + self.mu),
        );
        self.c.clear();
        self.c
            .extend(problem.previous_a.iter().map(|p| self.mu * p));
        // The dual is strongly concave: the kernel converges; its iterate is inside the box anyway.
        let _ = self.kernel.solve_from(
            &KernelProblem {
                m,
                n,
                a: &self.a_w,
                d: &self.d_w,
                h: &self.h,
                c: &self.c,
                lo: &problem.lower_a,
                hi: &problem.upper_a,
                sigma: 1.0,
                blocks: &[],
            },
            None,
        );
        let x = self.kernel.x.clone();
        let residual = problem.residual_norm(&x);
        allocation_of(problem, x, AllocationOutcome::LeastSquares { residual })
    }
}

impl CurrentAllocator for Regularised {
    fn allocate(&mut self, request: &AllocationRequest<'_>) -> Result<Allocation, AllocError> {
        self.problem.fill_from_request(request)?;
        let problem = std::mem::take(&mut self.problem);
        let out = self.allocate_problem(&problem);
        self.problem = problem;
        Ok(out)
    }
}
