//! The exact solver: a dual semismooth Newton method for separable box QPs with m linking rows.
//!
//! Solves
//!
//! ```text
//! min_x  1/2 sum_i h_i x_i^2 - c^T x + 1/(2 sigma) |A x - d|^2     (sigma > 0)
//!        1/2 sum_i h_i x_i^2 - c^T x   s.t. A x = d                 (sigma = 0)
//! s.t.   lo <= x <= hi,  h > 0
//! ```
//!
//! through its dual `max_lambda g(lambda)`, where `x(lambda) = clip((c + A^T lambda) / h, lo, hi)`
//! minimises the Lagrangian coordinate by coordinate. `g` is concave, piecewise quadratic and
//! continuously differentiable with gradient `d - A x(lambda) - sigma lambda`; its generalised
//! Hessian is `-(A D H^-1 A^T + sigma I)` with `D` the indicator of the coils strictly inside
//! their box. Each Newton step solves one m x m system; an Armijo line search on `g` makes the
//! method globally convergent, and once the set of saturated coils is right a full step lands on
//! the optimum exactly (the dual is quadratic on that piece). See docs/allocation.md.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::block_cg::BlockCg;
use crate::by_coil::ByCoil;
use crate::cholesky::Cholesky;
use crate::dense::{axpy, box_support, dot, max_abs, weighted_sq_norm};

/// Iteration cap; healthy problems take 1 to 10 steps.
const MAX_ITERATIONS: usize = 100;
/// Armijo sufficient-increase constant.
const ARMIJO: f64 = 1e-4;
/// Largest number of step halvings in one line search.
const MAX_HALVINGS: usize = 60;
/// Stationarity tolerance relative to the problem's scale.
const REL_TOL: f64 = 1e-12;
/// Residual accepted when Newton steps stagnate (only rounding can stop them that early).
const STAGNATION_TOL: f64 = 1e-9;
/// From this many rows on, the Newton matrix is built from the significant entries only.
const SPARSE_NEWTON_MIN_ROWS: usize = 32;
/// An entry is significant when it exceeds this times its row's largest entry.
const SPARSE_NEWTON_DROP: f64 = 1e-3;
/// From [`SPARSE_NEWTON_MIN_ROWS`] rows, a linking matrix with at most this fraction of
/// nonzeros is multiplied by coil ([`ByCoil`]): a swarm's rows are zero over most of a large
/// array (the field's cutoff), and every product then costs its nonzeros.
const BY_COIL_MAX_DENSITY: f64 = 0.35;
/// A truncated Newton step must shrink the residual at least this much, else the exact matrix
/// takes over for the rest of the solve.
const SPARSE_NEWTON_MIN_GAIN: f64 = 0.25;
/// A truncated iteration still running after this many steps hands over to the exact matrix:
/// at about three digits a step it would have converged long before, so the free set is
/// cycling (a swarm's shortfall problem did this for 100 steps, then again from cold, on
/// dozens of ticks in a row). On the 100-robot run's crowded ticks a cap of 10 finishes those
/// solves in 13 steps at the median and 28 at most (33 / 55 ms median / p99), a cap of 30 in 20
/// and 56 (43 / 107 ms); the swarm's ordinary solves converge truncated well within 10.
const SPARSE_NEWTON_MAX_STEPS: usize = 10;
/// From this many rows the Newton step is solved by block-Jacobi conjugate gradients
/// ([`BlockCg`]) instead of a dense Cholesky factor (a 100-robot swarm's 300; a 16-robot one's
/// 48 keep the factor, whose `m^3 / 3` is small there).
const ITERATIVE_MIN_ROWS: usize = 128;
/// Relative residual a conjugate-gradient step on the exact Newton matrix must meet: three
/// orders above the direct solve's rounding, so that a step onto the optimum's piece lands as
/// the factored one did.
const CG_REL_TOL: f64 = 1e-12;
/// Relative residual of a conjugate-gradient step on the truncated Newton matrix, whose dropped
/// entries ([`SPARSE_NEWTON_DROP`]) make the step three digits short anyway: solved further,
/// the step gains digits the matrix does not have. (At 1e-6, the 100-robot run's slowest
/// allocations took 9 % longer to the same optimum, to 6e-13 of the largest current.)
const CG_TRUNCATED_REL_TOL: f64 = 1e-3;
/// Relative residual of a conjugate-gradient step of the final polish: each of its rounds of
/// iterative refinement gains what its step gets right, and three rounds of four digits take
/// the residual to rounding (with the Cholesky factor a round cost two triangular solves; to
/// the Newton steps' 1e-12 it took half of the swarm's conjugate-gradient iterations).
const CG_POLISH_REL_TOL: f64 = 1e-4;
/// Largest forcing term of a forced solve ([`DualNewton::forcing`]): its conjugate gradients
/// stop at `min(FORCING_MAX, relative residual)` of the step's right-hand side.
const FORCING_MAX: f64 = 0.1;
/// Conjugate-gradient iterations after which the Newton step is solved directly after all (the
/// 100-robot run's steps need 11.5 on average on the truncated matrix, 26 on the exact one).
const CG_MAX_ITERATIONS: usize = 60;

/// Entries of an `m x n` linking matrix up to which it is multiplied by coil.
fn by_coil_capacity(m: usize, n: usize) -> usize {
    (BY_COIL_MAX_DENSITY * (m * n) as f64) as usize
}

/// One box QP for the kernel. `a` is row-major `m x n`, or empty after
/// [`DualNewton::give_nonzeros`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct KernelProblem<'a> {
    /// Rows.
    pub m: usize,
    /// Coils.
    pub n: usize,
    /// Row-major linking matrix.
    pub a: &'a [f64],
    /// Right-hand side.
    pub d: &'a [f64],
    /// Positive quadratic weights.
    pub h: &'a [f64],
    /// Linear term (objective has `- c^T x`).
    pub c: &'a [f64],
    /// Lower bounds.
    pub lo: &'a [f64],
    /// Upper bounds.
    pub hi: &'a [f64],
    /// Penalty parameter: 0 for hard equality rows.
    pub sigma: f64,
    /// Where each robot's rows start (ascending from 0), the blocks that precondition an
    /// iterative Newton step ([`BlockCg`]); empty: each row on its own.
    pub blocks: &'a [usize],
}

/// How the kernel ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum KernelStatus {
    /// Stationary: `x` is the optimum.
    Converged,
    /// The dual value exceeded every primal value on the box: `A x = d` has no solution in the box.
    Infeasible,
    /// No progress (iteration cap or line search failure) without a certificate either way.
    Stalled,
    /// [`DualNewton::stop`] was raised: the caller no longer wants the answer.
    Stopped,
}

/// Reusable workspace of the dual Newton method (no allocation once warm).
///
/// `A` stays row-major (rows are the long, contiguous direction: `A^T lambda` is m axpys and
/// `A x` m dot products over n coils, both SIMD-friendly). The Newton matrix of the free set is
/// kept unfactored in `gram_raw` and updated by rank-1 terms for the coils that entered or left
/// the free set since the last step; it is refactored (m^3/6) only when the free set changed.
/// From [`ITERATIVE_MIN_ROWS`] rows it is not factored: each step is solved by conjugate
/// gradients preconditioned by every robot's diagonal block ([`BlockCg`]), and by the factor
/// only where they do not converge.
///
/// Many rows (a swarm on a large array, m >= [`SPARSE_NEWTON_MIN_ROWS`]): a coil's pull on a
/// robot falls like the fourth power of the distance, so each row has a few dozen significant
/// entries among a thousand coils. The Newton matrix is then built column by column from the
/// entries above [`SPARSE_NEWTON_DROP`] times their row's largest (`sum_i nnz_i^2` instead of
/// `m^2 n`), while the dual value, its gradient and every stopping test use every entry: the
/// iteration is an inexact Newton method with an exact fixed point, the optimum of the full
/// problem, and converges linearly at a rate set by the dropped part (about three digits per
/// step). A step that gains less than [`SPARSE_NEWTON_MIN_GAIN`] hands over to the exact matrix.
#[derive(Debug, Clone, Default)]
pub(crate) struct DualNewton {
    /// Dual variables at the current iterate.
    pub lambda: Vec<f64>,
    trial_lambda: Vec<f64>,
    /// Primal minimiser at the current iterate.
    pub x: Vec<f64>,
    trial_x: Vec<f64>,
    z: Vec<f64>,
    trial_z: Vec<f64>,
    r: Vec<f64>,
    trial_r: Vec<f64>,
    step: Vec<f64>,
    /// `1 / h`.
    h_inv: Vec<f64>,
    /// Scratch: weighted rows for the full Gram build, or `A^T step` in the polish.
    scratch: Vec<f64>,
    /// Lower triangle of `A D H^-1 A^T` for the free set in `gram_free` (no regularisation).
    gram_raw: Vec<f64>,
    /// Cholesky factor of `gram_raw + (sigma + eps) I`, when `factor_current`.
    factor: Cholesky,
    /// The block-Jacobi conjugate gradients on `gram_raw + (sigma + eps) I`, when
    /// `iterative_ready` (from [`ITERATIVE_MIN_ROWS`] rows).
    cg: BlockCg,
    iterative_ready: bool,
    factor_current: bool,
    /// Never solve the Newton step iteratively (the baseline of [`BlockCg`]).
    pub direct_steps: bool,
    /// Conjugate-gradient iterations, and Newton steps the conjugate gradients left to the
    /// direct factor, in the last solve.
    pub cg_iterations: usize,
    /// See `cg_iterations`.
    pub cg_fallbacks: usize,
    /// The free set `gram_raw` describes.
    gram_free: Vec<bool>,
    /// Scratch of `factor_gram`: the coils whose terms `w a_i a_i^T` go into `gram_raw`.
    terms: Vec<(usize, f64)>,
    /// Whether the Newton matrix is built from the significant entries (`sig_*`) only (at the
    /// end of a solve: whether it finished that way).
    pub truncated: bool,
    /// Never truncate the Newton matrix (the baseline).
    pub exact_newton: bool,
    /// Never multiply by coil (the baseline of [`ByCoil`]).
    pub dense_products: bool,
    /// Steps after which a truncated iteration hands over to the exact matrix (`None`:
    /// [`SPARSE_NEWTON_MAX_STEPS`]).
    pub truncated_step_cap: Option<usize>,
    /// The relative residual at which a solve has converged (`None`: [`REL_TOL`], and the
    /// converged solve is then polished to the rounding of `A x`). A looser one is not
    /// polished, and its steps on the exact Newton matrix need only a tenth of it from
    /// conjugate gradients: a closed loop whose matrix is only known to a few digits (the
    /// runner's columns to 1e-4 of the largest) gets the digits it can use
    /// ([`crate::RobotScales::with_residual_tolerance`]).
    pub tolerance: Option<f64>,
    /// Whether the Newton steps on the exact matrix that conjugate gradients solve are inexact
    /// Newton steps (Dembo, Eisenstat and Steihaug, "Inexact Newton methods", SIAM J. Numer.
    /// Anal. 19, 1982): solved to a relative residual `eta = min(FORCING_MAX, r)`, with `r` the
    /// iterate's relative residual, rather than to the tolerance's tenth at every step. A step
    /// far from the optimum mostly finds the next free set, which a few digits find as well as
    /// ten; `eta = O(r)` keeps the local quadratic rate, so the last steps are as accurate as
    /// before, and no step is solved past a tenth of what would meet the tolerance. The
    /// optimum is the same to the tolerance; on the 100-robot run's crowded streaks, solve for
    /// solve, it halved the conjugate-gradient iterations for one more Newton step and cut the
    /// solves' time by a fifth (the slowest 2 % by 28 %; docs/allocation.md, "Inexact Newton
    /// steps for the shortfall solve").
    pub forcing: bool,
    /// Newton steps after which a solve stops as [`KernelStatus::Stalled`] (`None`:
    /// [`MAX_ITERATIONS`]): a budget for a solve whose caller has an answer without it
    /// ([`crate::RobotScales::with_attempt_steps`]).
    pub max_iterations: Option<usize>,
    /// The significant entries by coil.
    sig: ByCoil,
    /// Every nonzero by coil, when `by_coil`.
    nz: ByCoil,
    /// Whether the products with `A` go through `nz` (a large, sparse problem).
    by_coil: bool,
    /// Whether `nz` was built by the caller ([`Self::give_nonzeros`]), for the problems
    /// without a dense matrix that follow.
    nonzeros_given: bool,
    /// Whether `gram_raw` / `gram` describe `gram_free` in this solve.
    raw_valid: bool,
    factor_valid: bool,
    /// Newton steps taken by the last solve.
    pub iterations: usize,
    /// Whether the last solve met the plain relative tolerance (not only the rounding-floor or
    /// stagnation exits).
    pub clean: bool,
    /// Gram builds from scratch and rank-1 updated refactorisations in the last solve.
    pub gram_builds: usize,
    /// Scratch of the exact line search: the breakpoints of the dual along the step, as (step
    /// length, change of curvature).
    breakpoints: Vec<(f64, f64)>,
    /// Sum of the magnitudes of the terms of the last accepted dual value.
    g_magnitude: f64,
    /// Raised by another thread when this solve's answer is no longer wanted (a speculative
    /// solve, see [`crate::RobotScales`]): looked at before every Newton step and every trial
    /// of its line search.
    pub stop: Option<Arc<AtomicBool>>,
}

impl DualNewton {
    /// Solves `p` from `lambda = 0`; the optimum (or the last iterate) is left in `self.x` and
    /// `self.lambda`.
    #[cfg(test)]
    pub(crate) fn solve(&mut self, p: &KernelProblem<'_>) -> KernelStatus {
        self.solve_from(p, None)
    }

    /// Solves `p` starting from the multipliers `start` (when given, of length m and finite),
    /// else from zero. A start near the optimum (the previous tick's) usually sits on the right
    /// piece of the dual already, so one Newton step lands on the optimum.
    pub(crate) fn solve_from(
        &mut self,
        p: &KernelProblem<'_>,
        start: Option<&[f64]>,
    ) -> KernelStatus {
        let (m, n) = (p.m, p.n);
        for v in [
            &mut self.lambda,
            &mut self.trial_lambda,
            &mut self.r,
            &mut self.trial_r,
            &mut self.step,
        ] {
            v.clear();
            v.resize(m, 0.0);
        }
        if let Some(start) = start
            && start.len() == m
            && start.iter().all(|v| v.is_finite())
        {
            self.lambda.copy_from_slice(start);
        }
        for v in [
            &mut self.x,
            &mut self.trial_x,
            &mut self.z,
            &mut self.trial_z,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        self.h_inv.clear();
        self.h_inv.extend(p.h.iter().map(|h| 1.0 / h));
        // Only ever read after a build from scratch, which writes or zeroes its lower triangle
        // (the upper one is never read): a swarm's 720 kB are not zeroed at every solve.
        if self.gram_raw.len() != m * m {
            self.gram_raw.clear();
            self.gram_raw.resize(m * m, 0.0);
        }
        self.gram_free.clear();
        self.gram_free.resize(n, false);
        self.raw_valid = false;
        self.factor_valid = false;
        self.truncated = m >= SPARSE_NEWTON_MIN_ROWS && !self.exact_newton;
        // Many rows: the products go by coil from the first step when `A` is sparse enough.
        // The nonzeros' count is the build's first pass, so a dense `A` is read once and not
        // copied.
        // Nonzeros given by coil ([`Self::give_nonzeros`]) serve the problem without a matrix;
        // a problem with one forgets them.
        self.nonzeros_given &= p.a.is_empty();
        debug_assert!(self.nonzeros_given || p.a.len() == m * n);
        self.by_coil = self.nonzeros_given
            || m >= SPARSE_NEWTON_MIN_ROWS
                && !self.dense_products
                && self
                    .nz
                    .build_within(p.a, m, n, &vec![0.0; m], by_coil_capacity(m, n));
        if self.truncated {
            self.build_significant(p);
        }
        self.iterations = 0;
        self.gram_builds = 0;
        self.cg_iterations = 0;
        self.cg_fallbacks = 0;
        self.clean = false;

        // Regularisation of the generalised Hessian, relative to its largest possible diagonal:
        // keeps the step defined when fewer than m coils are free.
        let mut diag_max = 0.0f64;
        let mut row_norm_max = 0.0f64;
        if self.by_coil {
            let (mut weighted, mut plain) = (vec![0.0; m], vec![0.0; m]);
            for i in 0..n {
                let (rows, vals) = self.nz.column(i);
                for (r, v) in rows.iter().zip(vals) {
                    weighted[*r] += v * v * self.h_inv[i];
                    plain[*r] += v * v;
                }
            }
            diag_max = weighted.iter().copied().fold(0.0, f64::max);
            row_norm_max = plain.iter().copied().fold(0.0, f64::max);
        } else {
            for r in 0..m {
                let row = &p.a[r * n..(r + 1) * n];
                diag_max = diag_max.max(weighted_sq_norm(row, &self.h_inv));
                row_norm_max = row_norm_max.max(dot(row, row));
            }
        }
        // Residual at which `A x` itself is only known to rounding: nothing to polish below it.
        let row_norm_max = row_norm_max.sqrt();
        let eps = (1e-14 * diag_max).max(1e-300);
        let d_norm = max_abs(p.d);
        // Weak duality: g(lambda) <= primal value <= the largest objective on the box.
        let p_max: f64 = (0..n)
            .map(|i| {
                let f = |x: f64| 0.5 * p.h[i] * x * x - p.c[i] * x;
                f(p.lo[i]).max(f(p.hi[i]))
            })
            .sum();
        let p_max_margin = p_max.abs() * 1e-9 + 1e-300;

        let mut best_r = f64::INFINITY;
        let mut stagnant = 0usize;
        let (mut g, g_mag) = evaluate(
            p,
            self.by_coil.then_some(&self.nz),
            &self.h_inv,
            &self.lambda,
            &mut self.z,
            &mut self.x,
            &mut self.r,
        );
        self.g_magnitude = g_mag;
        loop {
            let x_norm = self.x.iter().map(|v| v * v).sum::<f64>().sqrt();
            let base_tol = self.tolerance.unwrap_or(REL_TOL) * (d_norm + x_norm) + 1e-300;
            let r_max = max_abs(&self.r);
            // The rounding floor costs an m x n pass: only needed when the plain test fails. It
            // is what Newton steps cannot get under, so it counts only once one was tried: a
            // warm start with large multipliers would otherwise accept the previous tick's
            // optimum for a slightly different demand.
            // Weak duality first: a dual value above every primal value certifies that no point
            // of the box meets the rows, whatever the residual looks like (with huge multipliers
            // the rounding floor below would otherwise excuse a large one). The margin covers
            // rounding of g, whose terms cancel when the multipliers are large.
            if p.sigma == 0.0
                && (g > p_max + p_max_margin + 1e-10 * self.g_magnitude || self.separates(p))
            {
                return KernelStatus::Infeasible;
            }
            // The floor never excuses more than the stagnation tolerance, so far above it (even
            // for the looser test of a failed line search) it need not be computed.
            let cap = STAGNATION_TOL * (d_norm + x_norm);
            let tol = if r_max <= base_tol || self.iterations == 0 || r_max > 1e3 * (base_tol + cap)
            {
                base_tol
            } else {
                base_tol + self.rounding_floor(p).min(cap)
            };
            if r_max <= tol {
                self.clean = r_max <= base_tol;
                if self.tolerance.is_none()
                    && r_max > 8.0 * f64::EPSILON * (d_norm + row_norm_max * x_norm)
                {
                    self.polish(p, eps);
                }
                return KernelStatus::Converged;
            }
            // At the rounding floor (nearly dependent rows) Newton steps stop reducing the
            // residual: three steps without progress at a residual that is already tiny.
            if r_max < 0.5 * best_r {
                best_r = r_max;
                stagnant = 0;
            } else {
                stagnant += 1;
            }
            if stagnant >= 3 && r_max <= STAGNATION_TOL * (d_norm + x_norm) {
                self.polish(p, eps);
                return KernelStatus::Converged;
            }
            if self.iterations >= self.max_iterations.unwrap_or(MAX_ITERATIONS) {
                return KernelStatus::Stalled;
            }
            if self.stopped() {
                return KernelStatus::Stopped;
            }
            self.iterations += 1;
            self.factor_gram(p, eps);
            let tolerance = if self.truncated {
                CG_TRUNCATED_REL_TOL
            } else {
                let tight = self
                    .tolerance
                    .map_or(CG_REL_TOL, |t| (0.1 * t).max(CG_REL_TOL));
                if self.forcing {
                    forcing_term(r_max, d_norm + x_norm, base_tol).max(tight)
                } else {
                    tight
                }
            };
            self.newton_solve(p, eps, tolerance);
            let slope: f64 = self.r.iter().zip(&self.step).map(|(a, b)| a * b).sum();

            let mut t = 1.0;
            let mut accepted = false;
            let mut same_free_set = false;
            let mut r_new = f64::INFINITY;
            let mut exact_tried = false;
            for _ in 0..MAX_HALVINGS {
                if self.stopped() {
                    return KernelStatus::Stopped;
                }
                for ((tl, l), s) in self
                    .trial_lambda
                    .iter_mut()
                    .zip(&self.lambda)
                    .zip(&self.step)
                {
                    *tl = l + t * s;
                }
                let (g_trial, g_trial_mag) = evaluate(
                    p,
                    self.by_coil.then_some(&self.nz),
                    &self.h_inv,
                    &self.trial_lambda,
                    &mut self.trial_z,
                    &mut self.trial_x,
                    &mut self.trial_r,
                );
                // On an unchanged free set the dual is one quadratic, and a truncated step is a
                // contraction of its gradient: accept it on the residual, because near the
                // optimum the gain in g it buys falls below g's rounding.
                let contraction = self.truncated && t == 1.0 && {
                    same_free_set = (0..n).all(|i| {
                        (p.lo[i] < self.trial_z[i] && self.trial_z[i] < p.hi[i])
                            == self.gram_free[i]
                    });
                    r_new = max_abs(&self.trial_r);
                    same_free_set && r_new <= SPARSE_NEWTON_MIN_GAIN * r_max
                };
                if contraction
                    || g_trial >= g + ARMIJO * t * slope
                    || !self.truncated && t == 1.0 && self.lands_on_the_piece(p, r_max)
                {
                    g = g_trial;
                    self.g_magnitude = g_trial_mag;
                    accepted = true;
                    break;
                }
                // The full and the half step crossed kinks of the dual. Halving alone crawls
                // when the dual is far more curved inside a coil's box than outside (a tiny
                // power weight makes every coil free only in a thin slab of multipliers; a
                // swarm's crowded probes have hundreds of kinks), so the next try is the maximum
                // of the dual along the step, which lands inside such a slab. A half step that
                // works is kept: it is usually one kink away from the full step. Hard rows on a
                // few robots have few kinks and halving reaches them in a step or two, so there
                // the search stays plain halving (and their traces as they were).
                if !exact_tried && t < 1.0 && (p.sigma > 0.0 || m >= SPARSE_NEWTON_MIN_ROWS) {
                    exact_tried = true;
                    if let Some(t_max) = self.exact_step(p, slope)
                        && t_max < t
                    {
                        t = t_max;
                        continue;
                    }
                }
                t *= 0.5;
            }
            // There the exact step would have landed on the optimum: a poor gain is the dropped
            // entries' doing, and the exact matrix takes over.
            // So does a truncated step the line search cannot use.
            if self.truncated
                && (!accepted
                    || (same_free_set && r_new > SPARSE_NEWTON_MIN_GAIN * r_max)
                    || self.iterations
                        >= self.truncated_step_cap.unwrap_or(SPARSE_NEWTON_MAX_STEPS))
            {
                self.truncated = false;
                self.raw_valid = false;
                self.factor_valid = false;
                if !accepted {
                    continue;
                }
            }
            if !accepted {
                // Rounding stops progress at the optimum: accept a slightly looser stationarity.
                return if r_max <= 1e3 * tol {
                    self.polish(p, eps);
                    KernelStatus::Converged
                } else {
                    KernelStatus::Stalled
                };
            }
            std::mem::swap(&mut self.lambda, &mut self.trial_lambda);
            std::mem::swap(&mut self.x, &mut self.trial_x);
            std::mem::swap(&mut self.z, &mut self.trial_z);
            std::mem::swap(&mut self.r, &mut self.trial_r);
        }
    }

    /// Builds the nonzeros by coil of the `m x n` problems to come with `build` (given `nz` and
    /// the largest number of entries products by coil are worth), for problems whose `a` is
    /// then left empty: the caller writes no dense matrix, and the kernel reads none. False
    /// (and nothing given) where the problem is too small or too dense for products by coil,
    /// or `build` says so: the caller then passes the dense matrix.
    pub(crate) fn give_nonzeros(
        &mut self,
        m: usize,
        n: usize,
        build: impl FnOnce(&mut ByCoil, usize) -> bool,
    ) -> bool {
        self.nonzeros_given = self.takes_nonzeros(m) && build(&mut self.nz, by_coil_capacity(m, n));
        self.nonzeros_given
    }

    /// Whether a problem of `m` rows may be multiplied by coil (and so be given its nonzeros).
    pub(crate) fn takes_nonzeros(&self, m: usize) -> bool {
        m >= SPARSE_NEWTON_MIN_ROWS && !self.dense_products
    }

    /// `A^T y` of the `n` columns given by [`Self::give_nonzeros`]; `None` when none are.
    pub(crate) fn transposed_product(&self, y: &[f64], n: usize) -> Option<Vec<f64>> {
        self.nonzeros_given
            .then(|| (0..n).map(|i| self.nz.column_dot(i, y)).collect())
    }

    /// Whether [`Self::stop`] was raised.
    fn stopped(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
    }

    /// Whether the current multipliers separate `d` from the box's image (Farkas): every `x` in
    /// the box has `lambda . A x = (A^T lambda) . x <= sum_i max(lo_i w_i, hi_i w_i)` with
    /// `w = A^T lambda`, so a `lambda . d` above that support proves `A x = d` has no solution
    /// in the box.
    ///
    /// This fires as soon as the multipliers point along a separating direction, while the
    /// weak-duality test above waits for their size to push `g` past every primal value: on a
    /// swarm asked far too much that took the kernel's 100 steps of an m^3 factorisation each.
    /// The margin covers the rounding of both sums (`w` is recovered from `z = (c + w) / h`).
    fn separates(&mut self, p: &KernelProblem<'_>) -> bool {
        self.scratch.clear();
        self.scratch
            .extend((0..p.n).map(|i| self.z[i] * p.h[i] - p.c[i]));
        let support = box_support(&self.scratch, p.lo, p.hi);
        let magnitude: f64 = (0..p.n)
            .map(|i| (self.scratch[i].abs() + p.c[i].abs()) * p.lo[i].abs().max(p.hi[i].abs()))
            .sum();
        let (mut along, mut along_magnitude) = (0.0, 0.0);
        for (l, d) in self.lambda.iter().zip(p.d) {
            along += l * d;
            along_magnitude += (l * d).abs();
        }
        along - support > 1e-10 * (magnitude + along_magnitude) + 1e-300
    }

    /// Whether the full exact step in `trial_*` stayed on the current iterate's piece of the
    /// dual (no coil crossed a side of its box) and shrank the residual.
    ///
    /// There the dual is one concave quadratic and the exact step goes to its maximum, so it
    /// gains in exact arithmetic. Near the optimum that gain falls below the rounding of `g`
    /// and the Armijo test rejects the very step that lands on the optimum; the tiny steps it
    /// accepts instead never converge (a 1000-case proptest run drew such a swarm probe, which
    /// stalled 3 % below the largest scale).
    fn lands_on_the_piece(&self, p: &KernelProblem<'_>, r_max: f64) -> bool {
        let side = |z: f64, i: usize| (z > p.lo[i]) as u8 + (z >= p.hi[i]) as u8;
        let r_new = max_abs(&self.trial_r);
        r_new <= SPARSE_NEWTON_MIN_GAIN * r_max
            && (0..p.n).all(|i| side(self.z[i], i) == side(self.trial_z[i], i))
    }

    /// The step length that maximises the dual along `self.step` from the current iterate, with
    /// `slope` the directional derivative at zero; `None` when the dual grows without bound
    /// along it or the step is degenerate.
    ///
    /// Along `lambda + t s` the dual is concave and piecewise quadratic: its derivative
    /// `slope - t sigma |s|^2 - sum_i u_i (x_i(t) - x_i(0))` (with `u = A^T s`) falls with
    /// curvature `sigma |s|^2 + sum_{i free} u_i^2 / h_i`, which changes where a coil enters or
    /// leaves its box. One sort of those breakpoints finds the zero.
    fn exact_step(&mut self, p: &KernelProblem<'_>, slope: f64) -> Option<f64> {
        let n = p.n;
        if slope.is_nan() || slope <= 0.0 {
            return None;
        }
        self.transposed_product_of_step(p);
        let mut curvature = p.sigma * dot(&self.step, &self.step);
        self.breakpoints.clear();
        for i in 0..n {
            let u = self.scratch[i];
            let v = u * self.h_inv[i];
            if v == 0.0 || !v.is_finite() {
                continue;
            }
            let k = u * v;
            // z_i + t v is inside [lo, hi] for t in [enter, leave].
            let (a, b) = ((p.lo[i] - self.z[i]) / v, (p.hi[i] - self.z[i]) / v);
            let (enter, leave) = if v > 0.0 { (a, b) } else { (b, a) };
            if leave <= 0.0 {
                continue;
            }
            if enter <= 0.0 {
                curvature += k;
            } else {
                self.breakpoints.push((enter, k));
            }
            self.breakpoints.push((leave, -k));
        }
        self.breakpoints
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let (mut t, mut derivative) = (0.0, slope);
        let mut inside = false;
        for &(t_next, change) in &self.breakpoints {
            let at_next = derivative - curvature * (t_next - t);
            if at_next <= 0.0 && curvature > 0.0 {
                inside = true;
                break;
            }
            derivative = at_next;
            t = t_next;
            curvature += change;
        }
        if !inside {
            // Past the last breakpoint every coil is clipped: only the penalty curves the dual
            // (the running sum would carry the rounding of all the changes).
            curvature = p.sigma * dot(&self.step, &self.step);
        }
        if curvature <= 0.0 {
            return None;
        }
        let t_max = t + derivative / curvature;
        (t_max.is_finite() && t_max > 0.0).then_some(t_max)
    }

    /// The significant entries of `p.a` by coil (see [`DualNewton`]).
    fn build_significant(&mut self, p: &KernelProblem<'_>) {
        let (m, n) = (p.m, p.n);
        if self.by_coil {
            // From the nonzeros: a sixth of the dense matrix's entries on a swarm.
            let mut floors = self.nz.row_max_abs(m);
            floors.iter_mut().for_each(|f| *f *= SPARSE_NEWTON_DROP);
            self.sig.keep_above(&self.nz, &floors);
            return;
        }
        let floors: Vec<f64> = (0..m)
            .map(|r| SPARSE_NEWTON_DROP * max_abs(&p.a[r * n..(r + 1) * n]))
            .collect();
        self.sig.build(p.a, m, n, &floors);
    }

    /// `scratch = A^T step`.
    fn transposed_product_of_step(&mut self, p: &KernelProblem<'_>) {
        let n = p.n;
        self.scratch.clear();
        self.scratch.resize(n, 0.0);
        if self.by_coil {
            for (i, s) in self.scratch.iter_mut().enumerate() {
                *s = self.nz.column_dot(i, &self.step);
            }
            return;
        }
        for (r, s) in self.step.iter().enumerate() {
            if *s != 0.0 {
                axpy(&mut self.scratch, *s, &p.a[r * n..(r + 1) * n]);
            }
        }
    }
}

impl DualNewton {
    /// Factors the generalised Hessian `A D H^-1 A^T + (sigma + eps) I` of the current free set,
    /// reusing the previous factor when the free set is unchanged and updating the unfactored
    /// matrix by rank-1 terms when only a few coils changed.
    fn factor_gram(&mut self, p: &KernelProblem<'_>, eps: f64) {
        let (m, n) = (p.m, p.n);
        let mut changed = 0usize;
        for i in 0..n {
            let free = p.lo[i] < self.z[i] && self.z[i] < p.hi[i];
            changed += usize::from(free != self.gram_free[i]);
        }
        if self.raw_valid && changed == 0 {
            if self.factor_valid {
                return;
            }
        } else if self.raw_valid && 4 * changed <= n {
            self.terms.clear();
            for i in 0..n {
                let free = p.lo[i] < self.z[i] && self.z[i] < p.hi[i];
                if free == self.gram_free[i] {
                    continue;
                }
                self.gram_free[i] = free;
                let w = if free { self.h_inv[i] } else { -self.h_inv[i] };
                self.terms.push((i, w));
            }
            if let Some(by) = newton_entries(self.truncated, self.by_coil, &self.sig, &self.nz) {
                by.add_outers(&self.terms, &mut self.gram_raw, m);
            } else {
                for &(i, w) in &self.terms {
                    for a in 0..m {
                        let ca = p.a[a * n + i] * w;
                        for b in 0..=a {
                            self.gram_raw[a * m + b] += ca * p.a[b * n + i];
                        }
                    }
                }
            }
        } else if let Some(by) = newton_entries(self.truncated, self.by_coil, &self.sig, &self.nz) {
            for a in 0..m {
                self.gram_raw[a * m..=a * m + a].fill(0.0);
            }
            self.terms.clear();
            for i in 0..n {
                self.gram_free[i] = p.lo[i] < self.z[i] && self.z[i] < p.hi[i];
                if self.gram_free[i] {
                    self.terms.push((i, self.h_inv[i]));
                }
            }
            by.add_outers(&self.terms, &mut self.gram_raw, m);
            self.raw_valid = true;
        } else {
            // Full build: weighted rows B = A D H^-1, then m(m+1)/2 long dot products.
            self.scratch.clear();
            self.scratch.resize(m * n, 0.0);
            for i in 0..n {
                self.gram_free[i] = p.lo[i] < self.z[i] && self.z[i] < p.hi[i];
            }
            for a in 0..m {
                let row = &p.a[a * n..(a + 1) * n];
                let out = &mut self.scratch[a * n..(a + 1) * n];
                for i in 0..n {
                    out[i] = if self.gram_free[i] {
                        row[i] * self.h_inv[i]
                    } else {
                        0.0
                    };
                }
            }
            for a in 0..m {
                let wa = &self.scratch[a * n..(a + 1) * n];
                for b in 0..=a {
                    self.gram_raw[a * m + b] = dot(wa, &p.a[b * n..(b + 1) * n]);
                }
            }
            self.raw_valid = true;
        }
        self.gram_builds += 1;
        self.iterative_ready = m >= ITERATIVE_MIN_ROWS
            && !self.direct_steps
            && self
                .cg
                .prepare(&self.gram_raw, m, p.sigma + eps, eps, p.blocks);
        self.factor_current = !self.iterative_ready;
        if self.factor_current {
            self.factor.factor(&self.gram_raw, m, p.sigma + eps, eps);
        }
        self.factor_valid = true;
    }

    /// `step = G^-1 r` for the Newton matrix `G` of the last [`Self::factor_gram`]: by
    /// conjugate gradients where they are ready, else (or where they do not converge) by the
    /// Cholesky factor, made now if need be.
    fn newton_solve(&mut self, p: &KernelProblem<'_>, eps: f64, tolerance: f64) {
        self.step.copy_from_slice(&self.r);
        if self.iterative_ready {
            let solved = self.cg.solve(&mut self.step, tolerance, CG_MAX_ITERATIONS);
            self.cg_iterations += self.cg.iterations;
            if solved {
                return;
            }
            self.cg_fallbacks += 1;
        }
        if !self.factor_current {
            self.factor.factor(&self.gram_raw, p.m, p.sigma + eps, eps);
            self.factor_current = true;
        }
        self.factor.solve(&mut self.step);
    }

    /// Primal iterative refinement on the final free set.
    ///
    /// `x = clip(A^T lambda / h)` loses accuracy like eps * |lambda| when the rows are nearly
    /// dependent (the multipliers are large and cancel); correcting `x` by `H^-1 A^T dlambda`
    /// directly, with a small `dlambda`, restores a residual at the rounding level of `A x`.
    fn polish(&mut self, p: &KernelProblem<'_>, eps: f64) {
        let (m, n) = (p.m, p.n);
        if m == 0 {
            return;
        }
        self.factor_gram(p, eps);
        let mut current = max_abs(&self.r);
        if current == 0.0 {
            return;
        }
        for _ in 0..3 {
            // Each round of refinement needs a few digits of the step only.
            self.newton_solve(p, eps, CG_POLISH_REL_TOL);
            self.transposed_product_of_step(p);
            self.trial_x.copy_from_slice(&self.x);
            let mut inside = true;
            for i in 0..n {
                if self.gram_free[i] {
                    let xi = self.x[i] + self.scratch[i] * self.h_inv[i];
                    inside &= p.lo[i] <= xi && xi <= p.hi[i];
                    self.trial_x[i] = xi;
                }
            }
            if !inside {
                return;
            }
            for (tl, (l, s)) in self
                .trial_lambda
                .iter_mut()
                .zip(self.lambda.iter().zip(&self.step))
            {
                *tl = l + s;
            }
            residual(
                p,
                self.by_coil.then_some(&self.nz),
                &self.trial_x,
                &self.trial_lambda,
                &mut self.trial_r,
            );
            let trial = max_abs(&self.trial_r);
            if trial >= current {
                return;
            }
            current = trial;
            std::mem::swap(&mut self.x, &mut self.trial_x);
            std::mem::swap(&mut self.lambda, &mut self.trial_lambda);
            std::mem::swap(&mut self.r, &mut self.trial_r);
        }
    }

    /// The residual that rounding alone leaves at the current iterate.
    ///
    /// With nearly dependent rows the multipliers grow like cond(A) while cancelling in
    /// `A^T lambda`; the rounding error of that sum, mapped through the free coils, puts a floor
    /// under the attainable residual that no relative tolerance sees.
    fn rounding_floor(&mut self, p: &KernelProblem<'_>) -> f64 {
        let (m, n) = (p.m, p.n);
        // dx_i = (m + 2) eps (sum_r |a_ri lambda_r| + |c_i|) / h_i on free coils, then |A| dx.
        self.scratch.clear();
        self.scratch.extend(p.c.iter().map(|c| c.abs()));
        if self.by_coil {
            for (i, s) in self.scratch.iter_mut().enumerate() {
                let (rows, vals) = self.nz.column(i);
                *s += rows
                    .iter()
                    .zip(vals)
                    .map(|(r, a)| a.abs() * self.lambda[*r].abs())
                    .sum::<f64>();
            }
        } else {
            for r in 0..m {
                let l = self.lambda[r].abs();
                for (s, a) in self.scratch.iter_mut().zip(&p.a[r * n..(r + 1) * n]) {
                    *s += a.abs() * l;
                }
            }
        }
        let k = (m as f64 + 2.0) * f64::EPSILON;
        for i in 0..n {
            let free = p.lo[i] < self.z[i] && self.z[i] < p.hi[i];
            self.scratch[i] = if free {
                k * self.scratch[i] * self.h_inv[i]
            } else {
                0.0
            };
        }
        let mut floor = 0.0f64;
        if self.by_coil {
            let mut per_row = vec![0.0; m];
            for (i, dx) in self.scratch.iter().enumerate() {
                if *dx != 0.0 {
                    let (rows, vals) = self.nz.column(i);
                    for (r, a) in rows.iter().zip(vals) {
                        per_row[*r] += a.abs() * dx;
                    }
                }
            }
            floor = per_row.iter().copied().fold(0.0, f64::max);
        } else {
            for r in 0..m {
                let v: f64 = p.a[r * n..(r + 1) * n]
                    .iter()
                    .zip(&self.scratch)
                    .map(|(a, dx)| a.abs() * dx)
                    .sum();
                floor = floor.max(v);
            }
        }
        4.0 * floor
    }
}

/// The relative residual a forced Newton step's conjugate gradients stop at
/// ([`DualNewton::forcing`]), given the iterate's largest residual `r_max` (positive), the
/// problem's scale and the residual `base_tol` at which the solve converges: `min(FORCING_MAX,
/// r_max / scale)`, but never below a tenth of `base_tol / r_max`, which a step on the right
/// piece of the dual already brings under the tolerance.
fn forcing_term(r_max: f64, scale: f64, base_tol: f64) -> f64 {
    // A scale of zero (no target and x = 0, the start of a shortfall solve) is the largest term.
    let relative = if scale > 0.0 {
        r_max / scale
    } else {
        FORCING_MAX
    };
    FORCING_MAX.min(relative).max(0.1 * base_tol / r_max)
}

/// Dual value at `lambda`; fills the unclipped minimiser `z`, the clipped `x` and the dual gradient `r`.
/// The products with `A` go through `by_coil` when given (the same sums without the zeros).
fn evaluate(
    p: &KernelProblem<'_>,
    by_coil: Option<&ByCoil>,
    h_inv: &[f64],
    lambda: &[f64],
    z: &mut [f64],
    x: &mut [f64],
    r: &mut [f64],
) -> (f64, f64) {
    let n = p.n;
    // z holds c + A^T lambda first (m axpys over contiguous rows, or a dot per coil).
    z.copy_from_slice(p.c);
    if let Some(nz) = by_coil {
        nz.column_dots(lambda, z);
    } else {
        for (k, l) in lambda.iter().enumerate() {
            if *l != 0.0 {
                axpy(z, *l, &p.a[k * n..(k + 1) * n]);
            }
        }
    }
    let mut g = 0.0;
    let mut magnitude = 0.0;
    for i in 0..n {
        let lin = z[i];
        let zi = lin * h_inv[i];
        let xi = zi.clamp(p.lo[i], p.hi[i]);
        z[i] = zi;
        x[i] = xi;
        let quad = 0.5 * p.h[i] * xi * xi;
        g += quad - lin * xi;
        magnitude += quad + (lin * xi).abs();
    }
    residual(p, by_coil, x, lambda, r);
    let mut lam_sq = 0.0;
    for (l, d) in lambda.iter().zip(p.d) {
        g += l * d;
        magnitude += (l * d).abs();
        lam_sq += l * l;
    }
    (
        g - 0.5 * p.sigma * lam_sq,
        magnitude + 0.5 * p.sigma * lam_sq,
    )
}

/// The entries the Newton matrix is built from by coil: the significant ones `sig` when
/// truncated, else every nonzero `nz` when multiplying by coil; `None`: from the dense rows.
/// (Fields, not `&self`: the caller writes the matrix beside them.)
fn newton_entries<'a>(
    truncated: bool,
    by_coil: bool,
    sig: &'a ByCoil,
    nz: &'a ByCoil,
) -> Option<&'a ByCoil> {
    if truncated {
        Some(sig)
    } else {
        by_coil.then_some(nz)
    }
}

/// The dual gradient `r = d - A x - sigma lambda`, through `by_coil` when given.
fn residual(
    p: &KernelProblem<'_>,
    by_coil: Option<&ByCoil>,
    x: &[f64],
    lambda: &[f64],
    r: &mut [f64],
) {
    let (m, n) = (p.m, p.n);
    if let Some(nz) = by_coil {
        r.fill(0.0);
        for (i, xi) in x.iter().enumerate() {
            if *xi != 0.0 {
                nz.add_column(i, *xi, r);
            }
        }
        for k in 0..m {
            r[k] = p.d[k] - r[k] - p.sigma * lambda[k];
        }
        return;
    }
    for k in 0..m {
        r[k] = p.d[k] - dot(&p.a[k * n..(k + 1) * n], x) - p.sigma * lambda[k];
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn unconstrained_min_norm_matches_closed_form() {
        // min 1/2 |x|^2 s.t. [1 1] x = 2 -> x = (1, 1).
        let mut k = DualNewton::default();
        let p = KernelProblem {
            m: 1,
            n: 2,
            a: &[1.0, 1.0],
            d: &[2.0],
            h: &[1.0, 1.0],
            c: &[0.0, 0.0],
            lo: &[-10.0, -10.0],
            hi: &[10.0, 10.0],
            sigma: 0.0,
            blocks: &[],
        };
        assert_eq!(k.solve(&p), KernelStatus::Converged);
        assert!((k.x[0] - 1.0).abs() < 1e-14 && (k.x[1] - 1.0).abs() < 1e-14);
        assert_eq!(
            k.iterations, 1,
            "no bound active: one Newton step is the closed form"
        );
    }

    #[test]
    fn active_bound_moves_the_load_to_the_other_coil() {
        // Same, with x0 <= 0.5: optimum (0.5, 1.5).
        let mut k = DualNewton::default();
        let p = KernelProblem {
            m: 1,
            n: 2,
            a: &[1.0, 1.0],
            d: &[2.0],
            h: &[1.0, 1.0],
            c: &[0.0, 0.0],
            lo: &[-10.0, -10.0],
            hi: &[0.5, 10.0],
            sigma: 0.0,
            blocks: &[],
        };
        assert_eq!(k.solve(&p), KernelStatus::Converged);
        assert!((k.x[0] - 0.5).abs() < 1e-14 && (k.x[1] - 1.5).abs() < 1e-14);
    }

    #[test]
    fn unreachable_demand_is_certified_infeasible() {
        let mut k = DualNewton::default();
        let p = KernelProblem {
            m: 1,
            n: 2,
            a: &[1.0, 1.0],
            d: &[3.0],
            h: &[1.0, 1.0],
            c: &[0.0, 0.0],
            lo: &[-1.0, -1.0],
            hi: &[1.0, 1.0],
            sigma: 0.0,
            blocks: &[],
        };
        assert_eq!(k.solve(&p), KernelStatus::Infeasible);
    }

    /// `fewer` took fewer conjugate-gradient iterations than `more`.
    fn assert_fewer_cg_iterations(fewer: &DualNewton, more: &DualNewton, what: &str) {
        assert!(
            fewer.cg_iterations < more.cg_iterations,
            "{what}: {} conjugate-gradient iterations against {}",
            fewer.cg_iterations,
            more.cg_iterations
        );
    }

    /// `max_i |a_i - b_i|`.
    fn largest_difference(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .fold(0.0f64, |acc, (a, b)| acc.max((a - b).abs()))
    }

    /// 40 rows over 400 coils whose entries fall like the fourth power of the distance (as a
    /// swarm on an array): the truncated Newton matrix must stay in use and reach the same
    /// optimum as the exact one, bounds active.
    /// 40 banded rows over 400 coils with a box that binds (the unbounded optimum reaches
    /// 0.148; the box is 0.145): large enough for the truncated Newton matrix.
    struct Banded {
        m: usize,
        n: usize,
        /// Where each pair of rows (one "robot") starts.
        blocks: Vec<usize>,
        a: Vec<f64>,
        d: Vec<f64>,
        h: Vec<f64>,
        c: Vec<f64>,
        lo: Vec<f64>,
        hi: Vec<f64>,
    }

    impl Banded {
        const M: usize = 40;
        const N: usize = 400;

        fn new() -> Self {
            Self::sized(Self::M, Self::N)
        }

        /// `m` rows (in pairs with one centre) over `n` coils, with as dense a band.
        fn sized(m: usize, n: usize) -> Self {
            let a: Vec<f64> = (0..m * n)
                .map(|k| {
                    let (r, i) = (k / n, k % n);
                    let centre = 5.0 + 9.7 * (r / 2) as f64;
                    let d = (i as f64 - centre).abs();
                    let sign = if (i + r) % 3 == 0 { -1.0 } else { 1.0 };
                    sign * (1.0 + 0.3 * (r % 2) as f64 * d) / (1.0 + d).powi(4)
                })
                .collect();
            let x0: Vec<f64> = (0..n)
                .map(|i| 0.28 * ((i * 7) % 11) as f64 / 10.0 - 0.14)
                .collect();
            let d = (0..m)
                .map(|r| (0..n).map(|i| a[r * n + i] * x0[i]).sum())
                .collect();
            Self {
                m,
                n,
                blocks: (0..m).step_by(2).collect(),
                a,
                d,
                h: vec![1.0; n],
                c: vec![0.0; n],
                lo: vec![-0.145; n],
                hi: vec![0.145; n],
            }
        }

        /// [`Self::sized`] with every entry more than 30 coils from its row's centre zeroed, as
        /// a swarm's faint coils are.
        fn cut_off(m: usize, n: usize) -> Self {
            let mut b = Self::sized(m, n);
            for (k, v) in b.a.iter_mut().enumerate() {
                let (r, i) = (k / n, k % n);
                if (i as f64 - (5.0 + 9.7 * (r / 2) as f64)).abs() > 30.0 {
                    *v = 0.0;
                }
            }
            b
        }

        fn problem(&self) -> KernelProblem<'_> {
            KernelProblem {
                m: self.m,
                n: self.n,
                a: &self.a,
                d: &self.d,
                h: &self.h,
                c: &self.c,
                lo: &self.lo,
                hi: &self.hi,
                sigma: 0.0,
                blocks: &self.blocks,
            }
        }
    }

    /// 160 rows (past `ITERATIVE_MIN_ROWS`) over 800 coils, cut off like a swarm's: the Newton
    /// steps solved by block-Jacobi conjugate gradients reach the optimum of the steps solved
    /// by the Cholesky factor, with the truncated and with the exact Newton matrix, by each
    /// robot's pair of rows and by single rows (where conjugate gradients that do not converge
    /// leave the step to the factor).
    #[test]
    fn iterative_newton_steps_reach_the_direct_optimum() {
        let (m, n) = (160, 800);
        let b = Banded::cut_off(m, n);
        let singles = KernelProblem {
            blocks: &[],
            ..b.problem()
        };
        for exact_newton in [false, true] {
            let mut direct = DualNewton {
                exact_newton,
                direct_steps: true,
                ..DualNewton::default()
            };
            assert_eq!(direct.solve(&b.problem()), KernelStatus::Converged);
            assert_eq!(direct.cg_iterations, 0);
            assert!(
                direct.x.iter().any(|x| x.abs() >= 0.145),
                "no bound is active"
            );
            for p in [b.problem(), singles] {
                let mut iterative = DualNewton {
                    exact_newton,
                    ..DualNewton::default()
                };
                assert_eq!(iterative.solve(&p), KernelStatus::Converged);
                assert!(iterative.cg_iterations > 0, "no step was iterative");
                if !p.blocks.is_empty() {
                    // Each robot's own block is what the preconditioner needs: by single rows
                    // (whose pairs are nearly dependent) some steps fall back to the factor.
                    assert_eq!(iterative.cg_fallbacks, 0);
                }
                assert!(iterative.clean);
                let diff = largest_difference(&iterative.x, &direct.x);
                assert!(
                    diff < 1e-9,
                    "{exact_newton}, {} blocks: iterative and direct differ by {diff}",
                    p.blocks.len()
                );
            }
        }
    }

    /// The cut-off 160-row problem solved to a relative residual of 1e-6 instead of 1e-12: it
    /// stops at its own tolerance, sooner (its exact steps need 1e-7 of conjugate gradients,
    /// and it is not polished), near the tight optimum.
    #[test]
    fn a_looser_tolerance_stops_sooner_at_its_own_residual() {
        let (m, n) = (160, 800);
        let b = Banded::cut_off(m, n);
        let p = b.problem();
        let mut tight = DualNewton::default();
        assert_eq!(tight.solve(&p), KernelStatus::Converged);
        let tol = 1e-6;
        let mut loose = DualNewton {
            tolerance: Some(tol),
            ..DualNewton::default()
        };
        assert_eq!(loose.solve(&p), KernelStatus::Converged);
        let miss = (0..m)
            .map(|r| (b.d[r] - dot(&b.a[r * n..(r + 1) * n], &loose.x)).abs())
            .fold(0.0f64, f64::max);
        let x_norm = loose.x.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(
            miss <= tol * (max_abs(&b.d) + x_norm),
            "a row misses by {miss}, |x| = {x_norm}"
        );
        assert!(loose.x.iter().zip(&b.hi).all(|(x, hi)| x.abs() <= *hi));
        assert_fewer_cg_iterations(&loose, &tight, "loose against tight");
        let diff = largest_difference(&loose.x, &tight.x);
        assert!(diff < 1e-4, "loose and tight optima differ by {diff}");
    }

    /// The cut-off 160-row problem on the exact Newton matrix, at the kernel's own tolerance and
    /// at a swarm's 1e-9: forced steps reach the plain steps' optimum, clean, in fewer
    /// conjugate-gradient iterations.
    #[test]
    fn forced_newton_steps_reach_the_same_optimum_in_fewer_iterations() {
        let (m, n) = (160, 800);
        let b = Banded::cut_off(m, n);
        let p = b.problem();
        for tolerance in [None, Some(1e-9)] {
            let solve = |forcing| {
                let mut k = DualNewton {
                    exact_newton: true,
                    forcing,
                    tolerance,
                    ..DualNewton::default()
                };
                assert_eq!(k.solve(&p), KernelStatus::Converged, "forcing {forcing}");
                assert!(k.clean, "forcing {forcing}");
                k
            };
            let (plain, forced) = (solve(false), solve(true));
            assert_fewer_cg_iterations(&forced, &plain, &format!("{tolerance:?}, forced"));
            let diff = largest_difference(&forced.x, &plain.x);
            let x_norm = plain.x.iter().map(|v| v * v).sum::<f64>().sqrt();
            let allowed = 10.0 * tolerance.unwrap_or(REL_TOL) * (max_abs(&b.d) + x_norm);
            assert!(diff <= allowed, "{tolerance:?}: optima differ by {diff}");
            assert!(forced.x.iter().zip(&b.hi).all(|(x, hi)| x.abs() <= *hi));
        }
    }

    #[test]
    fn truncated_newton_matrix_reaches_the_exact_optimum() {
        let b = Banded::new();
        let p = b.problem();
        let mut truncated = DualNewton::default();
        assert_eq!(truncated.solve(&p), KernelStatus::Converged);
        assert!(truncated.truncated, "the truncated matrix was abandoned");
        let mut exact = DualNewton {
            exact_newton: true,
            ..DualNewton::default()
        };
        assert_eq!(exact.solve(&p), KernelStatus::Converged);
        assert!(
            exact.x.iter().any(|x| x.abs() >= 0.145),
            "no bound is active"
        );
        let diff = largest_difference(&truncated.x, &exact.x);
        assert!(diff < 1e-9, "truncated and exact optima differ by {diff}");
    }

    /// A swarm's rows are exactly zero beyond the field's cutoff: multiplied by coil, the
    /// truncated and the exact iteration reach the dense products' optimum.
    #[test]
    fn products_by_coil_reach_the_dense_optimum() {
        let mut b = Banded::new();
        let n = Banded::N;
        for (k, v) in b.a.iter_mut().enumerate() {
            let (r, i) = (k / n, k % n);
            let centre = 5.0 + 9.7 * (r / 2) as f64;
            if (i as f64 - centre).abs() > 30.0 {
                *v = 0.0;
            }
        }
        let p = b.problem();
        let mut dense = DualNewton {
            dense_products: true,
            exact_newton: true,
            ..DualNewton::default()
        };
        assert_eq!(dense.solve(&p), KernelStatus::Converged);
        assert!(!dense.by_coil);
        for exact_newton in [false, true] {
            let mut by = DualNewton {
                exact_newton,
                ..DualNewton::default()
            };
            assert_eq!(by.solve(&p), KernelStatus::Converged);
            assert!(by.by_coil, "the cut-off rows were not multiplied by coil");
            assert!(by.x.iter().any(|x| x.abs() >= 0.145), "no bound is active");
            let diff = largest_difference(&by.x, &dense.x);
            assert!(
                diff < 1e-9,
                "{exact_newton}: by coil and dense differ by {diff}"
            );
        }
    }

    /// The step cap's hand-over (`SPARSE_NEWTON_MAX_STEPS`; a swarm's shortfall problem cycled
    /// on the truncated matrix for 100 steps, warm and cold, on dozens of ticks from 3.03 s of
    /// the 100-robot scenario, which then fell back to the dear common scale): a truncated
    /// solve capped after one step finishes on the exact matrix at the exact optimum.
    #[test]
    fn regression_a_truncated_solve_past_its_step_cap_finishes_on_the_exact_matrix() {
        let b = Banded::new();
        let p = b.problem();
        let mut capped = DualNewton {
            truncated_step_cap: Some(1),
            ..DualNewton::default()
        };
        assert_eq!(capped.solve(&p), KernelStatus::Converged);
        assert!(!capped.truncated, "the cap did not hand over");
        let mut uncapped = DualNewton::default();
        assert_eq!(uncapped.solve(&p), KernelStatus::Converged);
        assert!(
            uncapped.truncated,
            "uncapped, the truncated matrix finishes this one"
        );
        let mut exact = DualNewton {
            exact_newton: true,
            ..DualNewton::default()
        };
        assert_eq!(exact.solve(&p), KernelStatus::Converged);
        let diff = largest_difference(&capped.x, &exact.x);
        assert!(diff < 1e-9, "capped and exact optima differ by {diff}");
    }

    proptest::proptest! {
        /// The exact line search stops where the dual stops rising along the step: the
        /// directional derivative `s . r(lambda + t s)` vanishes there (g is C^1 and concave
        /// along the line), and when it reports no maximum the dual still rises far out.
        #[test]
        fn exact_step_stops_where_the_dual_stops_rising(
            a in proptest::collection::vec(-1.0f64..1.0, 36),
            d in proptest::collection::vec(-3.0f64..3.0, 3),
            h in proptest::collection::vec(1e-4f64..1.0, 12),
            lambda in proptest::collection::vec(-2.0f64..2.0, 3),
            step in proptest::collection::vec(-2.0f64..2.0, 3),
            sigma in proptest::sample::select(vec![0.0, 1e-3, 1.0]),
        ) {
            let (m, n) = (3, 12);
            let (c, lo, hi) = (vec![0.0; n], vec![-1.0; n], vec![0.5; n]);
            let p = KernelProblem { m, n, a: &a, d: &d, h: &h, c: &c, lo: &lo, hi: &hi, sigma, blocks: &[] };
            let mut k = DualNewton { h_inv: h.iter().map(|v| 1.0 / v).collect(), ..DualNewton::default() };
            let (mut z, mut x, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; m]);
            evaluate(&p, None, &k.h_inv, &lambda, &mut z, &mut x, &mut r);
            let mut slope = dot(&r, &step);
            k.step.clone_from(&step);
            if slope < 0.0 {
                k.step.iter_mut().for_each(|v| *v = -*v);
                slope = -slope;
            }
            proptest::prop_assume!(slope > 1e-9);
            k.z = z;
            let (h_inv, dir) = (k.h_inv.clone(), k.step.clone());
            let along = |t: f64| {
                let moved: Vec<f64> = lambda.iter().zip(&dir).map(|(l, s)| l + t * s).collect();
                let (mut z, mut x, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; m]);
                evaluate(&p, None, &h_inv, &moved, &mut z, &mut x, &mut r);
                dot(&r, &dir)
            };
            match k.exact_step(&p, slope) {
                Some(t) => {
                    let scale = slope + dot(&dir, &dir) * (1.0 + sigma * t);
                    let derivative = along(t);
                    proptest::prop_assert!(t > 0.0);
                    proptest::prop_assert!(derivative.abs() <= 1e-9 * scale, "derivative {} at t = {}", derivative, t);
                }
                None => {
                    proptest::prop_assert_eq!(sigma, 0.0);
                    proptest::prop_assert!(along(1e6) > 0.0);
                }
            }
        }
    }

    proptest::proptest! {
        /// The infeasibility verdict is sound: a demand inside the box's image `A [lo, hi]` is
        /// never called infeasible, and one outside it is, with multipliers that separate it
        /// (Farkas: `lambda . d` above the support of `A^T lambda` over the box), checked here
        /// from the problem data alone.
        #[test]
        fn infeasible_only_with_a_separating_certificate(
            a in proptest::collection::vec(-1.0f64..1.0, 24),
            x0 in proptest::collection::vec(-1.0f64..1.0, 8),
            push in proptest::collection::vec(-1.0f64..1.0, 3),
            outside in proptest::bool::ANY,
        ) {
            let (m, n) = (3, 8);
            let (h, c, lo, hi) = (vec![1.0; n], vec![0.0; n], vec![-1.0; n], vec![1.0; n]);
            let row_l1: f64 = a.iter().map(|v| v.abs()).sum();
            let mut d: Vec<f64> = (0..m).map(|r| dot(&a[r * n..(r + 1) * n], &x0)).collect();
            if outside {
                // Beyond the l1 norm of every row in some direction: outside the image.
                let len = dot(&push, &push).sqrt();
                proptest::prop_assume!(len > 1e-3);
                for (v, p) in d.iter_mut().zip(&push) {
                    *v += 2.0 * row_l1 * p / len;
                }
            }
            let p = KernelProblem { m, n, a: &a, d: &d, h: &h, c: &c, lo: &lo, hi: &hi, sigma: 0.0, blocks: &[] };
            let mut k = DualNewton::default();
            let status = k.solve(&p);
            if outside {
                proptest::prop_assert_eq!(status, KernelStatus::Infeasible);
            } else {
                proptest::prop_assert_ne!(status, KernelStatus::Infeasible);
            }
            if status == KernelStatus::Infeasible {
                let mut w = vec![0.0; n];
                for (r, l) in k.lambda.iter().enumerate() {
                    axpy(&mut w, *l, &a[r * n..(r + 1) * n]);
                }
                let support: f64 = w.iter().map(|v| v.abs()).sum();
                let separates = dot(&k.lambda, &d) > support;
                // Or weak duality: the dual value above every primal value (n / 2 on the box).
                let g = w
                    .iter()
                    .map(|w| {
                        let x = w.clamp(-1.0, 1.0);
                        0.5 * x * x - w * x
                    })
                    .sum::<f64>()
                    + dot(&k.lambda, &d);
                let p_max = 0.5 * n as f64;
                proptest::prop_assert!(separates || g > p_max, "no certificate");
            }
        }
    }
}
