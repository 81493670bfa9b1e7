//! `DirectionPreserving`: scale the demand down rather than bend it.

use magnav_core::{AllocError, Allocation, AllocationOutcome, AllocationRequest, CurrentAllocator};

use crate::config::ConfigError;
use crate::dual_newton::KernelStatus;
use crate::min_power::{MinPowerCore, least_squares_allocation};
use crate::oracle::{OracleAccuracy, OracleStatus, max_scale_clarabel};
use crate::problem::StackedProblem;
use crate::report::{AllocationReport, allocation_of, report_of};

/// Relative width at which the bisection on alpha stops (the default).
const BISECTION_REL: f64 = 1e-9;
/// From this many rows on, alpha is bracketed by the exact solver alone: clarabel's LP over a
/// thousand coils and a hundred robots takes seconds.
const KERNEL_ONLY_MIN_ROWS: usize = 32;
/// From this relative tolerance on, alpha is first searched by the exact solver alone whatever
/// the number of rows (clarabel's bracket only if that certifies no scale): clarabel's LP and
/// the bisection (0.5-0.6 ms for one robot's three rows over 64 coils) buy digits a coarse
/// answer does not need, where the kernel's bound from its multipliers and a probe or two
/// under it are a few exact solves.
const KERNEL_ONLY_TOLERANCE: f64 = 1e-3;
/// Probes of the kernel-only search before it settles for its certified lower end.
const KERNEL_ONLY_MAX_PROBES: usize = 40;

/// `max alpha in [0, 1]  s.t.  A I = alpha d`, box; then min power at that alpha.
///
/// A saturated robot slows down along its demanded direction instead of drifting sideways into an
/// obstacle. With several robots all demands share one alpha (each keeps its direction). Outcome
/// `Exact` when alpha = 1 is reachable, `Scaled { alpha }` otherwise, and the least-squares
/// fallback (`LeastSquares`) when not even alpha = 0 is (slew bounds can exclude `A I = 0`).
#[derive(Debug, Clone, Default)]
pub struct DirectionPreserving {
    problem: StackedProblem,
    core: MinPowerCore,
    iterations: usize,
    /// Relative width of the final bracket on alpha; 0 means the default [`BISECTION_REL`].
    tolerance: f64,
}

impl DirectionPreserving {
    /// A new allocator.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether problems with many rows may solve their Newton steps by block-Jacobi conjugate
    /// gradients (the default; see [`crate::MinPower::set_iterative_steps`]), or always by the
    /// Cholesky factor (the baseline).
    #[must_use]
    pub fn with_iterative_steps(mut self, iterative: bool) -> Self {
        self.core.kernel.direct_steps = !iterative;
        self
    }

    /// With the returned alpha within `rel` (relative) below the largest reachable one, instead
    /// of 1e-9. Each factor of ten costs about three exact solves: a joint problem of a hundred
    /// robots on a thousand coils takes milliseconds per solve, and a robot slowed by 0.1 % more
    /// than it had to be is slowed by nothing a controller notices.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] unless `1e-12 <= rel <= 0.5`.
    pub fn with_tolerance(mut self, rel: f64) -> Result<Self, ConfigError> {
        if !(1e-12..=0.5).contains(&rel) {
            return Err(ConfigError::Invalid {
                name: "rel",
                value: rel,
            });
        }
        self.tolerance = rel;
        Ok(self)
    }

    fn tolerance(&self) -> f64 {
        if self.tolerance > 0.0 {
            self.tolerance
        } else {
            BISECTION_REL
        }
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
        if let Some(exact) = self.core.exact(problem) {
            self.iterations = self.core.kernel.iterations;
            return exact;
        }
        if problem.n_rows() >= KERNEL_ONLY_MIN_ROWS {
            return self.search_with_the_kernel(problem);
        }
        if self.tolerance() >= KERNEL_ONLY_TOLERANCE {
            // Where the kernel alone certifies no scale (slew bounds and a demand far beyond
            // the coils, where a probe at zero can stall), clarabel's bracket still may.
            let out = self.search_with_the_kernel(problem);
            if matches!(out.outcome, AllocationOutcome::Scaled { .. }) {
                return out;
            }
        }
        let lp = match max_scale_clarabel(problem, OracleAccuracy::Tight)
            .or_else(|_| max_scale_clarabel(problem, OracleAccuracy::Default))
        {
            Ok(lp) if lp.status != OracleStatus::Infeasible => lp,
            _ => {
                self.iterations = 0;
                return least_squares_allocation(&mut self.core, problem);
            }
        };
        self.iterations = lp.iterations as usize;
        let alpha_lp = lp.extra.first().copied().unwrap_or(0.0).clamp(0.0, 1.0);
        // clarabel's alpha is accurate to its tolerance only and may sit just outside the
        // reachable set: find a certified alpha below it, then bisect between the two with the
        // exact solver (convergence certifies reachability).
        // The bracket's last probe may have been the unreachable end.
        let Some((mut lo, mut hi, mut lo_is_last)) = self.bracket(problem, alpha_lp) else {
            return least_squares_allocation(&mut self.core, problem);
        };
        for _ in 0..40 {
            if hi - lo <= self.tolerance() * hi {
                break;
            }
            let mid = 0.5 * (lo + hi);
            if certified(&mut self.core, problem, mid) {
                lo = mid;
                lo_is_last = true;
            } else {
                hi = mid;
                lo_is_last = false;
            }
        }
        if !lo_is_last && !certified(&mut self.core, problem, lo) {
            return least_squares_allocation(&mut self.core, problem);
        }
        allocation_of(
            problem,
            self.core.kernel.x.clone(),
            AllocationOutcome::Scaled { alpha: lo },
        )
    }
}

/// True when the exact solver meets `A I = alpha d` at `alpha` to a tight residual (near the
/// edge of the reachable set its stagnation exit can be looser than the direction needs).
fn certified(core: &mut MinPowerCore, problem: &StackedProblem, alpha: f64) -> bool {
    // Cold: probes near the edge of the reachable set have large multipliers, and a start from
    // a neighbouring probe can stop at a looser residual than the certificate needs.
    certified_from(core, problem, alpha, false).0
}

/// [`certified`] from the last clean optimum's multipliers (`warm`) or from zero, with how the
/// solve ended.
fn certified_from(
    core: &mut MinPowerCore,
    problem: &StackedProblem,
    alpha: f64,
    warm: bool,
) -> (bool, KernelStatus) {
    let status = core.solve_scaled(problem, alpha, warm);
    if status != KernelStatus::Converged {
        return (false, status);
    }
    let x = &core.kernel.x;
    let (mut err, mut scale) = (0.0f64, 0.0f64);
    for r in 0..problem.n_rows() {
        let row = problem.row(r);
        let f: f64 = row.iter().zip(x).map(|(a, i)| a * i).sum();
        err += (f - alpha * problem.d[r]).powi(2);
        scale += (alpha * problem.d[r]).abs()
            + row.iter().zip(x).map(|(a, i)| (a * i).abs()).sum::<f64>();
    }
    (err.sqrt() <= 1e-10 * scale, status)
}

impl DirectionPreserving {
    /// A certified reachable alpha and an unreachable one (or 1, known unreachable) around
    /// clarabel's estimate, by probing multiplicatively away from it, and whether the last probe
    /// was the reachable end (its currents are then the kernel's).
    fn bracket(&mut self, problem: &StackedProblem, alpha_lp: f64) -> Option<(f64, f64, bool)> {
        let reachable = |core: &mut MinPowerCore, alpha: f64| certified(core, problem, alpha);
        let tol = self.tolerance();
        // Within the tolerance below clarabel's estimate (whose error is absolute, ~1e-9 in
        // alpha, so it may sit on either side): with a coarse tolerance, this probe and the
        // first one above make the final bracket.
        let start = alpha_lp * (1.0 - tol.clamp(1e-9, 1e-3));
        if reachable(&mut self.core, start) {
            let mut lo = start;
            let mut lo_is_last = true;
            for up in [1e-6, 1e-3, 1e-1] {
                let alpha = (alpha_lp * (1.0 + up)).min(1.0);
                if alpha >= 1.0 {
                    return Some((lo, 1.0, lo_is_last));
                }
                if !reachable(&mut self.core, alpha) {
                    return Some((lo, alpha, false));
                }
                lo = alpha;
                lo_is_last = true;
            }
            Some((lo, 1.0, lo_is_last))
        } else {
            let mut hi = start;
            for down in [1e-6, 1e-3, 1e-1, 1.0] {
                let alpha = alpha_lp * (1.0 - down);
                if reachable(&mut self.core, alpha) {
                    return Some((alpha, hi, true));
                }
                hi = alpha;
            }
            None
        }
    }
}

impl DirectionPreserving {
    /// The largest scale by the exact solver alone (many rows, or a coarse tolerance), after
    /// alpha = 1 failed.
    ///
    /// The bracket starts at [0, bound], where the bound comes from the failed solve's
    /// multipliers (see `MinPowerCore::scale_bound`); every probe that fails tightens the upper
    /// end by its own multipliers' bound as well. The lower end is always certified (the
    /// returned currents meet `A I = alpha d` in the box), so a probe that stalls without a
    /// certificate (near the edge the multipliers grow without bound) costs only optimality:
    /// the answer is then a little below the largest scale, never above it.
    fn search_with_the_kernel(&mut self, problem: &StackedProblem) -> Allocation {
        let mut hi = self.core.scale_bound(problem).unwrap_or(1.0).min(1.0);
        if !certified(&mut self.core, problem, 0.0) {
            return least_squares_allocation(&mut self.core, problem);
        }
        let mut lo = 0.0;
        let mut x_lo = self.core.kernel.x.clone();
        let mut probes = 0;
        // Newton steps of every probe: the report's iterations.
        let mut steps = 0;
        while hi - lo > self.tolerance() * hi && probes < KERNEL_ONLY_MAX_PROBES {
            probes += 1;
            // The bound is usually tight: try just under it before halving.
            let mid = if probes == 1 {
                hi * (1.0 - self.tolerance())
            } else {
                0.5 * (lo + hi)
            };
            // Warm from the last certified probe first: near the edge a cold start can take the
            // kernel's 100 steps to stall where the neighbouring optimum's multipliers need a
            // few. A warm start that is not certified (and not proved infeasible) gets a cold
            // retry, since its stagnation exit can be looser than the certificate needs.
            let (mut ok, status) = certified_from(&mut self.core, problem, mid, true);
            steps += self.core.kernel.iterations;
            if !ok && status != KernelStatus::Infeasible {
                ok = certified(&mut self.core, problem, mid);
                steps += self.core.kernel.iterations;
            }
            if ok {
                lo = mid;
                x_lo.clone_from(&self.core.kernel.x);
            } else {
                hi = self.core.scale_bound(problem).map_or(mid, |b| b.min(mid));
            }
        }
        self.iterations = steps;
        allocation_of(problem, x_lo, AllocationOutcome::Scaled { alpha: lo })
    }
}

impl CurrentAllocator for DirectionPreserving {
    fn allocate(&mut self, request: &AllocationRequest<'_>) -> Result<Allocation, AllocError> {
        self.problem.fill_from_request(request)?;
        let problem = std::mem::take(&mut self.problem);
        let out = self.allocate_problem(&problem);
        self.problem = problem;
        Ok(out)
    }
}
