//! clarabel formulations: the min-power QP as an oracle and baseline, and the LPs of the
//! direction-preserving and L1 allocators.
//!
//! Every formulation works on the row-normalised stacked problem, the same one the fast solver sees.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::problem::StackedProblem;

/// How a clarabel solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum OracleStatus {
    /// Solved to clarabel's full accuracy.
    Solved,
    /// Solved to clarabel's reduced accuracy.
    AlmostSolved,
    /// clarabel certified the problem infeasible.
    Infeasible,
}

/// A clarabel solution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OracleSolution {
    /// The coil currents, A, exactly as clarabel returned them (they may leave the box by its
    /// feasibility tolerance, about 1e-8 relative).
    pub currents_a: Vec<f64>,
    /// Extra scalar variables of the formulation (the scale alpha of the direction LP), if any.
    pub extra: Vec<f64>,
    /// How the solve ended.
    pub status: OracleStatus,
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Why a clarabel solve produced nothing usable.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum OracleError {
    /// clarabel rejected the settings or the problem data.
    #[error("clarabel setup failed: {0}")]
    Setup(String),
    /// clarabel stopped without a solution or certificate (iteration limit, numerical trouble).
    #[error("clarabel did not solve the problem: {0}")]
    NotSolved(String),
}

/// Tolerances of a clarabel solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum OracleAccuracy {
    /// clarabel's defaults (gap and feasibility 1e-8): the bench baseline.
    #[default]
    Default,
    /// Gap and feasibility 1e-13: the test oracle (clarabel's default accuracy is only about
    /// 1e-7 in the currents, not enough to check a solver that is exact to rounding).
    Tight,
}

/// A conic program `min 1/2 x^T P x + q^T x  s.t.  b - A x in K` in triplet form.
pub(crate) struct Conic {
    pub(crate) n_vars: usize,
    pub(crate) p: Vec<(usize, usize, f64)>,
    pub(crate) q: Vec<f64>,
    pub(crate) a: Vec<(usize, usize, f64)>,
    pub(crate) b: Vec<f64>,
    pub(crate) cones: Vec<SupportedConeT<f64>>,
}

impl Conic {
    pub(crate) fn new(n_vars: usize) -> Self {
        Self {
            n_vars,
            p: Vec::new(),
            q: vec![0.0; n_vars],
            a: Vec::new(),
            b: Vec::new(),
            cones: Vec::new(),
        }
    }

    /// Appends the constraint row `sum coeffs x = / <= rhs`; returns its index.
    pub(crate) fn push_row(&mut self, coeffs: &[(usize, f64)], rhs: f64) -> usize {
        let row = self.b.len();
        for &(col, v) in coeffs {
            if v != 0.0 {
                self.a.push((row, col, v));
            }
        }
        self.b.push(rhs);
        row
    }

    /// Stacked rows `A_norm x (+ extra column) = rhs` as a zero cone.
    pub(crate) fn push_equalities(
        &mut self,
        problem: &StackedProblem,
        a_n: &[f64],
        rhs: &[f64],
        alpha_col: Option<(usize, &[f64])>,
    ) {
        let n = problem.n_coils;
        for r in 0..problem.n_rows() {
            let mut coeffs: Vec<(usize, f64)> = (0..n).map(|l| (l, a_n[r * n + l])).collect();
            if let Some((col, d)) = alpha_col {
                coeffs.push((col, -d[r]));
            }
            self.push_row(&coeffs, rhs[r]);
        }
        if problem.n_rows() > 0 {
            self.cones.push(SupportedConeT::ZeroConeT(problem.n_rows()));
        }
    }

    /// The box `lo <= x <= hi` on the coil variables as a nonnegative cone.
    pub(crate) fn push_box(&mut self, problem: &StackedProblem) {
        let n = problem.n_coils;
        for l in 0..n {
            self.push_row(&[(l, 1.0)], problem.upper_a[l]);
            self.push_row(&[(l, -1.0)], -problem.lower_a[l]);
        }
        self.cones.push(SupportedConeT::NonnegativeConeT(2 * n));
    }

    pub(crate) fn solve(
        self,
        accuracy: OracleAccuracy,
    ) -> Result<(Vec<f64>, OracleStatus, u32), OracleError> {
        let m = self.b.len();
        let split = |t: &[(usize, usize, f64)]| {
            let rows = t.iter().map(|e| e.0).collect::<Vec<_>>();
            let cols = t.iter().map(|e| e.1).collect::<Vec<_>>();
            let vals = t.iter().map(|e| e.2).collect::<Vec<_>>();
            (rows, cols, vals)
        };
        let (pi, pj, pv) = split(&self.p);
        let p = CscMatrix::new_from_triplets(self.n_vars, self.n_vars, pi, pj, pv);
        let (ai, aj, av) = split(&self.a);
        let a = CscMatrix::new_from_triplets(m, self.n_vars, ai, aj, av);
        let mut builder = DefaultSettingsBuilder::default();
        builder.verbose(false);
        if accuracy == OracleAccuracy::Tight {
            builder
                .tol_gap_abs(1e-13)
                .tol_gap_rel(1e-13)
                .tol_feas(1e-13)
                .tol_ktratio(1e-10)
                .max_iter(400);
        }
        let settings = builder
            .build()
            .map_err(|e| OracleError::Setup(e.to_string()))?;
        let mut solver = DefaultSolver::new(&p, &self.q, &a, &self.b, &self.cones, settings)
            .map_err(|e| OracleError::Setup(e.to_string()))?;
        solver.solve();
        let status = match solver.solution.status {
            SolverStatus::Solved => OracleStatus::Solved,
            SolverStatus::AlmostSolved => OracleStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                OracleStatus::Infeasible
            }
            other => return Err(OracleError::NotSolved(format!("{other:?}"))),
        };
        Ok((
            solver.solution.x.clone(),
            status,
            solver.solution.iterations,
        ))
    }
}

/// Solves the identical QP to [`crate::MinPower`] with clarabel: `min sum R I^2  s.t.  A I = d,
/// lo <= I <= hi` (rows normalised as the fast solver normalises them). The oracle of the tests
/// and the baseline of the benches.
///
/// # Errors
/// [`OracleError`] when clarabel fails to set up or to finish.
pub fn min_power_clarabel(
    problem: &StackedProblem,
    accuracy: OracleAccuracy,
) -> Result<OracleSolution, OracleError> {
    let n = problem.n_coils;
    let (mut scale, mut a_n, mut d_n) = (Vec::new(), Vec::new(), Vec::new());
    problem.normalised_into(&mut scale, &mut a_n, &mut d_n);
    let mut conic = Conic::new(n);
    // clarabel minimises 1/2 x^T P x: P = 2 diag(R) gives sum R x^2.
    conic.p = (0..n)
        .map(|l| (l, l, 2.0 * problem.resistance_ohm[l]))
        .collect();
    conic.push_equalities(problem, &a_n, &d_n, None);
    conic.push_box(problem);
    let (x, status, iterations) = conic.solve(accuracy)?;
    Ok(OracleSolution {
        currents_a: x,
        extra: Vec::new(),
        status,
        iterations,
    })
}

/// The direction LP: `max alpha  s.t.  A I = alpha d,  lo <= I <= hi,  0 <= alpha <= 1`.
/// `extra[0]` is alpha.
///
/// # Errors
/// [`OracleError`] when clarabel fails to set up or to finish.
pub fn max_scale_clarabel(
    problem: &StackedProblem,
    accuracy: OracleAccuracy,
) -> Result<OracleSolution, OracleError> {
    let n = problem.n_coils;
    let (mut scale, mut a_n, mut d_n) = (Vec::new(), Vec::new(), Vec::new());
    problem.normalised_into(&mut scale, &mut a_n, &mut d_n);
    let mut conic = Conic::new(n + 1);
    conic.q[n] = -1.0;
    let zeros = vec![0.0; problem.n_rows()];
    conic.push_equalities(problem, &a_n, &zeros, Some((n, &d_n)));
    for l in 0..n {
        conic.push_row(&[(l, 1.0)], problem.upper_a[l]);
        conic.push_row(&[(l, -1.0)], -problem.lower_a[l]);
    }
    conic.push_row(&[(n, 1.0)], 1.0);
    conic.push_row(&[(n, -1.0)], 0.0);
    conic
        .cones
        .push(SupportedConeT::NonnegativeConeT(2 * n + 2));
    let (mut x, status, iterations) = conic.solve(accuracy)?;
    let alpha = x.pop().unwrap_or(0.0);
    Ok(OracleSolution {
        currents_a: x,
        extra: vec![alpha],
        status,
        iterations,
    })
}

/// The L1 LP: `min sum |I_l|  s.t.  A I = d,  lo <= I <= hi` (with `t >= |I|` as extra variables).
///
/// # Errors
/// [`OracleError`] when clarabel fails to set up or to finish.
pub fn min_l1_clarabel(
    problem: &StackedProblem,
    accuracy: OracleAccuracy,
) -> Result<OracleSolution, OracleError> {
    let n = problem.n_coils;
    let (mut scale, mut a_n, mut d_n) = (Vec::new(), Vec::new(), Vec::new());
    problem.normalised_into(&mut scale, &mut a_n, &mut d_n);
    let mut conic = Conic::new(2 * n);
    for l in 0..n {
        conic.q[n + l] = 1.0;
    }
    conic.push_equalities(problem, &a_n, &d_n, None);
    for l in 0..n {
        conic.push_row(&[(l, 1.0), (n + l, -1.0)], 0.0);
        conic.push_row(&[(l, -1.0), (n + l, -1.0)], 0.0);
        conic.push_row(&[(l, 1.0)], problem.upper_a[l]);
        conic.push_row(&[(l, -1.0)], -problem.lower_a[l]);
    }
    conic.cones.push(SupportedConeT::NonnegativeConeT(4 * n));
    let (mut x, status, iterations) = conic.solve(accuracy)?;
    x.truncate(n);
    Ok(OracleSolution {
        currents_a: x,
        extra: Vec::new(),
        status,
        iterations,
    })
}
