//! `RobotScales`: every robot's demand scaled by its own factor, so that one robot's shortage
//! does not slow the others.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use magnav_core::{AllocError, Allocation, AllocationOutcome, AllocationRequest, CurrentAllocator};

use crate::config::ConfigError;
use crate::direction::DirectionPreserving;
use crate::dual_newton::KernelStatus;
use crate::min_power::MinPowerCore;
use crate::problem::StackedProblem;
use crate::report::{AllocationReport, allocation_of, report_of};

/// `A I = diag(s) d` with one scale `0 <= s_k <= 1` per robot (every robot keeps its direction),
/// at the least power plus a cost for every robot's shortfall.
///
/// [`DirectionPreserving`](crate::DirectionPreserving) gives all robots one common scale, so in
/// a swarm the robot with the least reach (over a coil line, or beside a hot coil) slows every
/// other robot down to its pace. Here each robot gets its own scale. With the shortfall `t_k =
/// 1 - s_k` of robot k,
///
/// ```text
/// min  sum_l R_l I_l^2 + w sum_k t_k^2   s.t.  A I + D t = d,  lo <= I <= hi,  0 <= t <= 1
/// ```
///
/// where column k of `D` is robot k's demand on its own rows. That is the min-power problem of
/// [`MinPower`](crate::MinPower) with one virtual coil per robot whose "current" is its
/// shortfall and whose "resistance" is `w`, so the same exact kernel solves it in one go, and it
/// is always feasible (`t = 1`, `I = 0`) when zero current is admissible. `w` (W) is what
/// dropping a robot's demand entirely is worth in coil power: a robot whose demand costs the
/// marginal power `p` (W per unit of scale) gives up about `p / (2 w)` of it, so with the default
/// [`DEFAULT_SHORTFALL_COST_W`] a robot whose coils are not shared loses a few percent at most,
/// and robots that compete for saturated coils share the shortfall, the most expensive losing
/// the most.
///
/// The kernel solves it in the scales themselves (`A I - D s = 0`, with a linear term for
/// `w (1 - s_k)^2`): a robot asked a million times its reach has a scale near 1e-6, which as
/// `1 - t_k` would lose its digits. [`RobotScales::shortfall_problem`] is the shortfall form,
/// the oracle's.
///
/// The demand as asked is tried first (outcome `Exact`, the min-power currents). Otherwise the
/// outcome is `Scaled { alpha }` with the smallest robot scale, and [`RobotScales::scales`] gives
/// all of them. Right after an allocation whose smallest scale was below
/// [`CROWDED_STREAK_SCALE`] (for as many robots), the attempt as asked is skipped: a crowded
/// swarm stays crowded from one tick to the next, and certifying again that the demand is out
/// of reach cost as much as the scaled solve itself (12 of 30 ms at the median on the 100-robot
/// run). Should the demand have become reachable, the scaled solve gives every robot a scale
/// just below 1 for that one allocation, and the next one tries the demand as asked again.
/// Both solves start from zero. On a large problem ([`SPECULATIVE_ENTRIES`]) the shortfall
/// solve does not wait for the attempt: it runs beside it on a second rayon worker and is
/// stopped when the attempt succeeds, so that an attempt that fails costs the longer of the
/// two solves instead of their sum, with the same answer bit for bit
/// ([`RobotScales::with_speculative_shortfall`]). Should the shortfall solve stall (from zero,
/// then warm from the last clean optimum), one certified common scale for all as
/// [`DirectionPreserving`] finds it; when not even zero force is reachable (slew bounds), its
/// least-squares fallback. [`RobotScales::with_attempt_steps`] bounds the attempt's Newton
/// steps, for a real-time loop: a demand the attempt has not met within them is scaled.
/// The shortfall solve's conjugate-gradient steps are inexact Newton steps, each solved only as
/// far as its iterate's residual warrants. The attempt's are not: they are mostly on the
/// truncated matrix, whose conjugate gradients stop early anyway (forced, the swarm's attempts
/// took 0.994 of the time), and more steps would spend its budget.
#[derive(Debug, Clone)]
pub struct RobotScales {
    problem: StackedProblem,
    augmented: StackedProblem,
    core: MinPowerCore,
    shortfall: MinPowerCore,
    shortfall_cost_w: f64,
    /// Per-robot factors on `shortfall_cost_w` (empty: all 1).
    priorities: Vec<f64>,
    /// `w_k` of the last problem.
    costs: Vec<f64>,
    common: DirectionPreserving,
    scales: Vec<f64>,
    fell_back: bool,
    iterations: usize,
    /// The robots of the last allocation when its smallest scale was below
    /// [`CROWDED_STREAK_SCALE`].
    crowded: Option<usize>,
    /// Whether a large problem's shortfall solve runs beside the attempt as asked.
    speculative: bool,
}

/// An allocation whose smallest robot scale is below this makes the next one skip the attempt
/// as asked (see [`RobotScales`]).
pub const CROWDED_STREAK_SCALE: f64 = 0.9;

/// Entries of the stacked matrix from which the shortfall solve runs beside the attempt as
/// asked, on a second rayon worker (22 robots' 66 rows over 1024 coils; a 100-robot swarm has
/// 300 rows).
pub const SPECULATIVE_ENTRIES: usize = 65_536;

/// The tightest [`RobotScales::with_residual_tolerance`]: the kernel's own, some thousands of
/// roundings (`f64::EPSILON`).
pub const MIN_RESIDUAL_TOLERANCE: f64 = 1e-12;

/// The loosest [`RobotScales::with_residual_tolerance`]: the error of the runner's world
/// columns (1e-4 of the largest; a hundred times `magfield`'s default). Looser, an `Exact` or
/// `Scaled` outcome would misstate the forces by more than such a model does.
pub const MAX_RESIDUAL_TOLERANCE: f64 = 1e-4;

/// Relative tolerance of the common scale of the fallback ([`DirectionPreserving::with_tolerance`]).
pub const FALLBACK_SCALE_TOLERANCE: f64 = 0.1;

/// What a robot's full shortfall costs by default, W: a hundred times the coil power a robot
/// needs between two coils of a microcoil array.
pub const DEFAULT_SHORTFALL_COST_W: f64 = 100.0;

impl Default for RobotScales {
    fn default() -> Self {
        Self {
            problem: StackedProblem::default(),
            augmented: StackedProblem::default(),
            core: MinPowerCore::default(),
            shortfall: MinPowerCore::forced(),
            shortfall_cost_w: DEFAULT_SHORTFALL_COST_W,
            priorities: Vec::new(),
            costs: Vec::new(),
            common: DirectionPreserving::new()
                .with_tolerance(FALLBACK_SCALE_TOLERANCE)
                .unwrap_or_default(),
            scales: Vec::new(),
            fell_back: false,
            iterations: 0,
            crowded: None,
            speculative: true,
        }
    }
}

impl RobotScales {
    /// A new allocator with [`DEFAULT_SHORTFALL_COST_W`].
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// With the cost `w` (W) of a robot's full shortfall.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] unless `w` is finite and positive.
    pub fn with_shortfall_cost(mut self, w: f64) -> Result<Self, ConfigError> {
        if !(w.is_finite() && w > 0.0) {
            return Err(ConfigError::Invalid {
                name: "shortfall_cost_w",
                value: w,
            });
        }
        self.shortfall_cost_w = w;
        Ok(self)
    }

    /// Whether, from [`SPECULATIVE_ENTRIES`] entries, the shortfall solve starts on a second
    /// rayon worker beside the attempt as asked (the default), or only after the attempt
    /// failed, on the calling thread. The answers are the same either way, bit for bit; off,
    /// an allocation the attempt cannot meet costs both solves one after the other (over the
    /// 100-robot run's first 10 s, ten of its twelve dearest ticks were such ticks), but no
    /// second core is used.
    #[must_use]
    pub fn with_speculative_shortfall(mut self, on: bool) -> Self {
        self.speculative = on;
        self
    }

    /// With the relative residual `tol` at which its solves stop, in place of the kernel's
    /// 1e-12 and the polish to the rounding of `A x` after it. Each row of a solve is
    /// normalised to unit length, and the solve stops once no row misses its target by more
    /// than `tol` times the norm of the currents (and robot shortfalls) plus the targets'
    /// largest: `tol` of the most a row's value could be. The bounds hold exactly either way.
    ///
    /// A closed loop does not need more than its model knows: actuation columns are computed
    /// to a tolerance relative to the largest (`magfield`'s default 1e-6; the runner's world
    /// 1e-4, its loop's maps 3e-4), so stopping at 1e-9 changes the forces far below their own
    /// error, and it saves the dear last steps of a crowded swarm's solves (docs/allocation.md,
    /// "Residual tolerance").
    ///
    /// # Errors
    /// [`ConfigError::OutOfRange`] unless `tol` is in [[`MIN_RESIDUAL_TOLERANCE`],
    /// [`MAX_RESIDUAL_TOLERANCE`]].
    pub fn with_residual_tolerance(mut self, tol: f64) -> Result<Self, ConfigError> {
        if !(MIN_RESIDUAL_TOLERANCE..=MAX_RESIDUAL_TOLERANCE).contains(&tol) {
            return Err(ConfigError::OutOfRange {
                name: "residual_tolerance",
                value: tol,
                min: MIN_RESIDUAL_TOLERANCE,
                max: MAX_RESIDUAL_TOLERANCE,
            });
        }
        for core in [&mut self.core, &mut self.shortfall] {
            core.kernel.tolerance = Some(tol);
        }
        Ok(self)
    }

    /// With at most `steps` Newton steps for the attempt as asked (by default the kernel's cap
    /// of 100). A demand the attempt has not met within them gets the shortfall solve's answer,
    /// as an unreachable one does: where it was reachable after all, every robot keeps its
    /// direction and a scale just below 1 for that allocation, as after a crowded streak.
    ///
    /// The bound is on steps, not time, so every answer is the same for the same problem. It is
    /// for a loop with a deadline: certifying that a barely unreachable demand is out of reach
    /// is the dearest thing this allocator does (on the 100-robot run, attempts of 13-35 steps
    /// took 5-26 ms, where the shortfall solve beside them took 2-4 ms; docs/allocation.md,
    /// "A budget for the attempt").
    #[must_use]
    pub fn with_attempt_steps(mut self, steps: std::num::NonZeroUsize) -> Self {
        self.core.kernel.max_iterations = Some(steps.get());
        self
    }

    /// Whether problems with many rows may solve their Newton steps by block-Jacobi conjugate
    /// gradients (the default; see [`crate::MinPower::set_iterative_steps`]), or always by the
    /// Cholesky factor (the baseline).
    #[must_use]
    pub fn with_iterative_steps(mut self, iterative: bool) -> Self {
        for core in [&mut self.core, &mut self.shortfall] {
            core.kernel.direct_steps = !iterative;
        }
        self.common = self.common.with_iterative_steps(iterative);
        self
    }

    /// Whether the shortfall solve may build its Newton matrix from the significant entries only
    /// (the default; see [`crate::MinPower::set_sparse_newton`]), or always from every entry.
    /// Both reach the same optimum. Every entry took fewer and cheaper steps on the 100-robot
    /// run's crowded ticks, whose rows the runner prunes, but nearly twice as long on a swarm asked
    /// too much all at once (docs/allocation.md, "A budget for the attempt").
    #[must_use]
    pub fn with_truncated_shortfall(mut self, truncated: bool) -> Self {
        self.shortfall.kernel.exact_newton = !truncated;
        self
    }

    /// Per-robot factors on the shortfall cost for the following allocations: robot k's
    /// shortfall costs `priorities[k] w`. A robot that has been starved for a while (a
    /// controller's call) can be given a larger share of contested coils this way. Applied
    /// only to requests with exactly `priorities.len()` robots; an empty slice restores equal
    /// costs.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for a factor that is not finite and positive (the previous
    /// factors stay).
    pub fn set_priorities(&mut self, priorities: &[f64]) -> Result<(), ConfigError> {
        if let Some(bad) = priorities.iter().find(|p| !(p.is_finite() && **p > 0.0)) {
            return Err(ConfigError::Invalid {
                name: "priority",
                value: *bad,
            });
        }
        self.priorities.clear();
        self.priorities.extend_from_slice(priorities);
        Ok(())
    }

    /// The scale each robot's demand got in the last allocation (all 1 when it was exact), in
    /// request order; empty after a least-squares answer.
    #[must_use]
    pub fn scales(&self) -> &[f64] {
        &self.scales
    }

    /// Whether the last allocation fell back to one common scale for every robot (the shortfall
    /// solve stalled or was infeasible).
    #[must_use]
    pub fn last_fell_back(&self) -> bool {
        self.fell_back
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

    /// The min-power problem with one shortfall column per robot (see the type's docs): its
    /// first `n_coils` variables are the coils, then robot k's shortfall `t_k` times `c_k`
    /// amperes, its upper bound (see `augment_into`).
    #[must_use]
    pub fn shortfall_problem(&self, problem: &StackedProblem) -> StackedProblem {
        let mut out = StackedProblem::default();
        augment_into(problem, &self.robot_costs(problem.n_robots), &mut out);
        out
    }

    /// Allocates for an already stacked problem.
    #[must_use]
    pub fn allocate_problem(&mut self, problem: &StackedProblem) -> Allocation {
        self.scales.clear();
        self.scales.resize(problem.n_robots, 1.0);
        self.fell_back = false;
        self.iterations = 0;
        self.costs = self.robot_costs(problem.n_robots);
        let attempt = self.crowded.take() != Some(problem.n_robots);
        let mut augmented = std::mem::take(&mut self.augmented);
        let mut status = if attempt
            && self.speculative
            && problem.n_rows() * problem.n_coils >= SPECULATIVE_ENTRIES
        {
            // The shortfall solve does not depend on the attempt, so it starts beside it and
            // is stopped when the attempt succeeds. A discarded solve leaves no trace: the
            // last clean optimum it may have replaced is put back.
            let last_clean = self.shortfall.warm_lambda.clone();
            // The flag is this call's alone: a clone of this allocator must not share it.
            let stop = Arc::new(AtomicBool::new(false));
            self.shortfall.kernel.stop = Some(Arc::clone(&stop));
            let (core, shortfall, costs) = (&mut self.core, &mut self.shortfall, &self.costs);
            let (exact, status) = rayon::join(
                || {
                    let exact = core.exact(problem);
                    if exact.is_some() {
                        stop.store(true, Ordering::Relaxed);
                    }
                    exact
                },
                || shortfall_solve(problem, costs, &mut augmented, shortfall),
            );
            // Gone with the call: the retry below, and every later solve, must run.
            self.shortfall.kernel.stop = None;
            self.iterations = self.core.kernel.iterations;
            if let Some(exact) = exact {
                self.shortfall.warm_lambda = last_clean;
                self.augmented = augmented;
                return exact;
            }
            status
        } else {
            if attempt {
                let exact = self.core.exact(problem);
                self.iterations = self.core.kernel.iterations;
                if let Some(exact) = exact {
                    self.augmented = augmented;
                    return exact;
                }
            }
            shortfall_solve(problem, &self.costs, &mut augmented, &mut self.shortfall)
        };
        self.iterations += self.shortfall.kernel.iterations;
        if status != KernelStatus::Converged {
            // Where the start from zero stalls, the last clean optimum is a different start.
            status = self.shortfall.solve_scaled(&augmented, 1.0, true);
            self.iterations += self.shortfall.kernel.iterations;
        }
        self.augmented = augmented;
        if status != KernelStatus::Converged {
            return self.common_scale(problem);
        }
        let n = problem.n_coils;
        let x = &self.shortfall.kernel.x;
        let amperes = &self.augmented.upper_a[n..];
        for ((s, u), c) in self.scales.iter_mut().zip(&x[n..]).zip(amperes) {
            *s = (u / c).clamp(0.0, 1.0);
        }
        let smallest = self.scales.iter().copied().fold(1.0, f64::min);
        self.crowded = (smallest < CROWDED_STREAK_SCALE).then_some(problem.n_robots);
        allocation_of(
            problem,
            x[..n].to_vec(),
            AllocationOutcome::Scaled { alpha: smallest },
        )
    }
}

impl RobotScales {
    /// `w_k` of every robot: the shortfall cost times its priority.
    fn robot_costs(&self, robots: usize) -> Vec<f64> {
        if self.priorities.len() == robots {
            self.priorities
                .iter()
                .map(|p| p * self.shortfall_cost_w)
                .collect()
        } else {
            vec![self.shortfall_cost_w; robots]
        }
    }

    /// The fallback when the shortfall problem stalls or is infeasible: one certified common
    /// scale for every robot ([`DirectionPreserving`], to [`FALLBACK_SCALE_TOLERANCE`]), and its
    /// least-squares answer only when not even zero force is reachable.
    fn common_scale(&mut self, problem: &StackedProblem) -> Allocation {
        self.fell_back = true;
        let out = self.common.allocate_problem(problem);
        let alpha = match out.outcome {
            AllocationOutcome::Exact => 1.0,
            AllocationOutcome::Scaled { alpha } => alpha,
            AllocationOutcome::LeastSquares { .. } | AllocationOutcome::Infeasible => {
                self.scales.clear();
                return out;
            }
        };
        self.scales.iter_mut().for_each(|s| *s = alpha);
        out
    }
}

/// Writes into `out` the problem of `problem` with one shortfall column per robot (its demand on
/// its own rows, see [`RobotScales`]), in amperes: column k is `d_k / c_k` with bounds `[0, c_k]`
/// and resistance `w_k / c_k^2`, where `c_k` is the current robot k's strongest coil would need
/// for its largest row. The problem is the same (`t_k = u_k / c_k`), but its columns are all of
/// one size, so a demand a million times beyond the coils does not swamp the coils' entries of
/// the row-normalised rows the kernel works on.
fn augment_into(problem: &StackedProblem, w: &[f64], out: &mut StackedProblem) {
    let amperes = augment_all_but_a(problem, w, &row_max_abs(problem), out);
    let width = out.n_coils;
    out.a.clear();
    out.a.resize(problem.n_rows() * width, 0.0);
    for r in 0..problem.n_rows() {
        augmented_row(problem, &amperes, r, &mut out.a[r * width..(r + 1) * width]);
    }
}

/// Row `r` of [`augment_into`]'s matrix into `row` (`n_coils + n_robots` long): `A`'s row,
/// then `d_r / c_k` in robot k's column, zero in the others.
fn augmented_row(problem: &StackedProblem, amperes: &[f64], r: usize, row: &mut [f64]) {
    let n = problem.n_coils;
    row[..n].copy_from_slice(problem.row(r));
    row[n..].fill(0.0);
    let k = problem.robot_of_row[r];
    row[n + k] = problem.d[r] / amperes[k];
}

/// Every field of [`augment_into`]'s problem but its matrix (left empty), given each row's
/// largest entry; returns the shortfall units `c_k`.
fn augment_all_but_a(
    problem: &StackedProblem,
    w: &[f64],
    row_max_abs: &[f64],
    out: &mut StackedProblem,
) -> Vec<f64> {
    let (n, robots) = (problem.n_coils, problem.n_robots);
    let amperes = shortfall_units(problem, row_max_abs);
    // Every field but `a` (cloning it copied a swarm's 300 x 1024 entries once more a tick).
    let StackedProblem {
        n_coils: _,
        a: _,
        d,
        kinds,
        robot_of_row,
        n_robots,
        lower_a,
        upper_a,
        resistance_ohm,
        previous_a,
    } = problem;
    out.d.clone_from(d);
    out.kinds.clone_from(kinds);
    out.robot_of_row.clone_from(robot_of_row);
    out.n_robots = *n_robots;
    out.lower_a.clone_from(lower_a);
    out.upper_a.clone_from(upper_a);
    out.resistance_ohm.clone_from(resistance_ohm);
    out.previous_a.clone_from(previous_a);
    out.n_coils = n + robots;
    out.a.clear();
    out.lower_a.resize(n + robots, 0.0);
    out.upper_a.extend_from_slice(&amperes);
    out.resistance_ohm
        .extend(amperes.iter().zip(w).map(|(c, w)| w / (c * c)));
    out.previous_a.resize(n + robots, 0.0);
    amperes
}

/// Prepares `core` for the form the kernel solves: the same problem in the scales `s_k = 1 -
/// t_k` instead of the shortfalls, `A I - D s = 0` with `u_k = c_k s_k` in `[0, c_k]` and the
/// objective `sum R I^2 + w sum (1 - u_k / c_k)^2`, whose linear part the caller sets. A robot
/// asked a million times its reach gets a scale near 1e-6: as `1 - t_k` it would be the
/// difference of two numbers near 1 and lose its digits, as `u_k / c_k` it keeps them.
///
/// `out` gets the form's bounds, resistances and (zero) targets but no matrix: the kernel
/// reads `core`'s row-normalised copy only, which is written row by row. (Writing a swarm's
/// 300 x 1124 matrix, then reading it back to normalise, took 1.4 ms at the median.)
fn prepare_scale_form(
    problem: &StackedProblem,
    w: &[f64],
    out: &mut StackedProblem,
    core: &mut MinPowerCore,
) {
    // A swarm's matrix is read once, for the units' largest entries and for its columns.
    let read = core.read_nonzeros(problem);
    let dense;
    let largest = if read {
        core.rows.max_abs()
    } else {
        dense = row_max_abs(problem);
        &dense
    };
    let amperes = augment_all_but_a(problem, w, largest, out);
    out.d.iter_mut().for_each(|v| *v = 0.0);
    let n = problem.n_coils;
    // Robot k's shortfall column, negated: its demand over c_k on its rows, sorted by column,
    // then row, as `build_scaled_from_rows` reads them (a stacked problem's rows already go
    // robot by robot; the sort keeps a hand-made one right).
    let mut shortfalls: Vec<(usize, usize, f64)> = (0..problem.n_rows())
        .map(|r| {
            let k = problem.robot_of_row[r];
            (n + k, r, -(problem.d[r] / amperes[k]))
        })
        .collect();
    shortfalls.sort_by_key(|&(c, r, _)| (c, r));
    let m = problem.n_rows();
    if read && core.prepare_by_coil(m, out.n_coils, &shortfalls, &out.d) {
        return;
    }
    // Row r of the scale form: the augmented row with its shortfall column negated; target 0.
    core.prepare_rows(problem.n_rows(), out.n_coils, |r, row| {
        augmented_row(problem, &amperes, r, row);
        let k = problem.robot_of_row[r];
        row[n + k] = -row[n + k];
        0.0
    });
}

/// The scale form of `problem` prepared into `augmented` and `core` ([`prepare_scale_form`],
/// with its linear term) and solved from zero: warm from the last tick's optimum took 11
/// Newton steps at the median on the 100-robot run, against 8 from zero (see
/// `MinPowerCore::warm_start`).
fn shortfall_solve(
    problem: &StackedProblem,
    costs: &[f64],
    augmented: &mut StackedProblem,
    core: &mut MinPowerCore,
) -> KernelStatus {
    prepare_scale_form(problem, costs, augmented, core);
    let n = problem.n_coils;
    core.linear.clear();
    core.linear.resize(n, 0.0);
    core.linear
        .extend(augmented.upper_a[n..].iter().zip(costs).map(|(c, w)| w / c));
    core.solve_scaled(augmented, 1.0, false)
}

/// Each row's largest entry, from the dense matrix.
fn row_max_abs(problem: &StackedProblem) -> Vec<f64> {
    (0..problem.n_rows())
        .map(|r| crate::dense::max_abs(problem.row(r)))
        .collect()
}

/// Per robot, `c_k` of [`augment_into`]: its largest demand over its largest actuation entry
/// (`row_max_abs`, per row; 1 for a robot asked nothing or with no actuation).
fn shortfall_units(problem: &StackedProblem, row_max_abs: &[f64]) -> Vec<f64> {
    let mut demand = vec![0.0f64; problem.n_robots];
    let mut reach = vec![0.0f64; problem.n_robots];
    for (r, largest) in row_max_abs.iter().enumerate().take(problem.n_rows()) {
        let k = problem.robot_of_row[r];
        demand[k] = demand[k].max(problem.d[r].abs());
        reach[k] = reach[k].max(*largest);
    }
    demand
        .iter()
        .zip(&reach)
        .map(|(d, a)| {
            let c = d / a;
            if c.is_finite() && c > 0.0 { c } else { 1.0 }
        })
        .collect()
}

impl CurrentAllocator for RobotScales {
    fn allocate(&mut self, request: &AllocationRequest<'_>) -> Result<Allocation, AllocError> {
        self.problem.fill_from_request(request)?;
        let problem = std::mem::take(&mut self.problem);
        let out = self.allocate_problem(&problem);
        self.problem = problem;
        Ok(out)
    }
}
