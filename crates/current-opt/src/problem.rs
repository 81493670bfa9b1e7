//! The one matrix builder every allocator shares: all robots' targeted rows stacked over one coil set.

use magnav_core::{AllocError, AllocationRequest, CoilLimits, RowKind};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Matrix entries (rows times coils) from which a request's rows are checked and copied on
/// two threads (a 100-robot swarm's 300 x 1024; fig8's 9 x 64 stay on one).
const PARALLEL_ENTRIES: usize = 65_536;

/// All robots' constrained rows stacked into one dense problem, with the per-tick current box.
///
/// Row `r` of `a` (row-major, `n_rows x n_coils`, raw units: N/A, T/A, N m/A) must produce
/// `d[r]`. Rows are the `targets` of every robot in request order; free rows are left out.
/// `lower_a[l] <= I_l <= upper_a[l]` is the intersection of the magnitude and slew bounds.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StackedProblem {
    /// Number of coils (columns).
    pub n_coils: usize,
    /// Row-major `n_rows x n_coils` actuation, raw units per ampere.
    pub a: Vec<f64>,
    /// The wanted value of each row (N, T or N m).
    pub d: Vec<f64>,
    /// What each row measures.
    pub kinds: Vec<RowKind>,
    /// Which robot each row belongs to.
    pub robot_of_row: Vec<usize>,
    /// Number of robots (rows of robot `k` are those with `robot_of_row == k`).
    pub n_robots: usize,
    /// Lowest admissible current of each coil this tick, A.
    pub lower_a: Vec<f64>,
    /// Highest admissible current of each coil this tick, A.
    pub upper_a: Vec<f64>,
    /// Resistance of each coil, ohm (weights the power).
    pub resistance_ohm: Vec<f64>,
    /// Currents of the previous tick, A.
    pub previous_a: Vec<f64>,
}

fn non_finite(what: impl Into<String>) -> AllocError {
    AllocError::NonFinite { what: what.into() }
}

fn shape(what: impl Into<String>) -> AllocError {
    AllocError::Shape { what: what.into() }
}

impl StackedProblem {
    /// Builds the stacked problem of a request, checking every number and every shape.
    ///
    /// # Errors
    /// [`AllocError::NonFinite`] for a NaN or infinite entry (a slew rate must be finite: use
    /// `None` for unlimited), [`AllocError::Shape`] for disagreeing coil counts, a target row the
    /// actuation lacks, a repeated target, a negative current limit or a non-positive resistance.
    pub fn from_request(request: &AllocationRequest<'_>) -> Result<Self, AllocError> {
        let mut problem = Self::default();
        problem.fill_from_request(request)?;
        Ok(problem)
    }

    /// Like [`StackedProblem::from_request`], reusing this problem's buffers (no allocation once warm).
    ///
    /// # Errors
    /// As [`StackedProblem::from_request`]; on error the contents are unspecified.
    pub fn fill_from_request(&mut self, request: &AllocationRequest<'_>) -> Result<(), AllocError> {
        let n = request.limits.len();
        if request.previous_a.len() != n {
            return Err(shape(format!(
                "{} previous currents for {n} coil limits",
                request.previous_a.len()
            )));
        }
        if !request.dt_s.is_finite() {
            return Err(non_finite("dt_s"));
        }
        if request.dt_s < 0.0 {
            return Err(shape("negative dt_s"));
        }
        self.n_coils = n;
        self.n_robots = request.robots.len();
        self.d.clear();
        self.kinds.clear();
        self.robot_of_row.clear();
        self.lower_a.clear();
        self.upper_a.clear();
        self.resistance_ohm.clear();
        self.previous_a.clear();

        for (l, (limits, &previous)) in request.limits.iter().zip(request.previous_a).enumerate() {
            check_limits(l, limits, previous)?;
            let (lo, hi) = limits.interval(previous, request.dt_s);
            self.lower_a.push(lo);
            self.upper_a.push(hi);
            self.resistance_ohm.push(limits.resistance_ohm);
            self.previous_a.push(previous);
        }

        // Shapes and targets first, in request order, up to the first error; the rows' values
        // (a swarm's 300 x 1024) are then checked and copied, on two threads when large. A
        // non-finite row before that first error is still the error reported.
        let mut rows: Vec<(usize, usize)> = Vec::new();
        let mut first_error = None;
        'robots: for (k, robot) in request.robots.iter().enumerate() {
            let act = &robot.actuation;
            if act.n_coils() != n {
                first_error = Some(shape(format!(
                    "robot {k}: actuation has {} coils, limits {n}",
                    act.n_coils()
                )));
                break;
            }
            for (t, &(kind, value)) in robot.targets.iter().enumerate() {
                if !value.is_finite() {
                    first_error = Some(non_finite(format!("robot {k}: target {kind:?}")));
                    break 'robots;
                }
                if robot.targets[..t].iter().any(|(other, _)| *other == kind) {
                    first_error = Some(shape(format!("robot {k}: target {kind:?} given twice")));
                    break 'robots;
                }
                let Some(r) = act.row_index(kind) else {
                    first_error = Some(shape(format!(
                        "robot {k}: target {kind:?} not in actuation"
                    )));
                    break 'robots;
                };
                rows.push((k, r));
                self.d.push(value);
                self.kinds.push(kind);
                self.robot_of_row.push(k);
            }
        }
        // Only the rows the problem uses are checked: a swarm's actuations carry rows
        // (torques, the field's other components) no target asks for.
        let copy = |(dst, &(k, r)): (&mut [f64], &(usize, usize))| {
            let act = &request.robots[k].actuation;
            let finite = act.row_is_finite(r);
            if finite {
                dst.copy_from_slice(act.row(r));
            }
            finite
        };
        if self.a.len() != rows.len() * n {
            self.a.clear();
            self.a.resize(rows.len() * n, 0.0);
        }
        let first_bad = if n > 0 && rows.len() * n >= PARALLEL_ENTRIES {
            self.a
                .par_chunks_mut(n)
                .zip(rows.par_iter())
                .map(copy)
                .position_first(|finite| !finite)
        } else {
            self.a
                .chunks_mut(n.max(1))
                .zip(&rows)
                .map(copy)
                .position(|finite| !finite)
        };
        if let Some(i) = first_bad {
            let (k, kind) = (self.robot_of_row[i], self.kinds[i]);
            return Err(non_finite(format!("robot {k}: actuation row {kind:?}")));
        }
        first_error.map_or(Ok(()), Err)
    }

    /// A problem from a dense matrix (one robot, force rows named by `kinds`), for benches and tests.
    ///
    /// # Errors
    /// As [`StackedProblem::from_request`], plus a shape error if `a` is not `kinds.len() x limits.len()`.
    pub fn from_dense(
        kinds: &[RowKind],
        a: &[f64],
        d: &[f64],
        limits: &[CoilLimits],
        previous_a: &[f64],
        dt_s: f64,
    ) -> Result<Self, AllocError> {
        let n = limits.len();
        if a.len() != kinds.len() * n || d.len() != kinds.len() {
            return Err(shape("dense matrix does not match kinds and limits"));
        }
        let mut actuation = magnav_core::Actuation::zeros(kinds.to_vec(), n);
        for r in 0..kinds.len() {
            actuation.row_mut(r).copy_from_slice(&a[r * n..(r + 1) * n]);
        }
        let robot = magnav_core::RobotDemand {
            actuation,
            targets: kinds.iter().copied().zip(d.iter().copied()).collect(),
        };
        Self::from_request(&AllocationRequest {
            robots: std::slice::from_ref(&robot),
            limits,
            previous_a,
            dt_s,
        })
    }

    /// Number of stacked rows.
    #[must_use]
    pub fn n_rows(&self) -> usize {
        self.d.len()
    }

    /// Row `r` of the stacked matrix.
    #[must_use]
    pub fn row(&self, r: usize) -> &[f64] {
        &self.a[r * self.n_coils..(r + 1) * self.n_coils]
    }

    /// `A I` over the stacked rows.
    #[must_use]
    pub fn apply(&self, currents_a: &[f64]) -> Vec<f64> {
        (0..self.n_rows())
            .map(|r| dot(self.row(r), currents_a))
            .collect()
    }

    /// Euclidean norm of `A I - d` over the stacked rows, raw units.
    #[must_use]
    pub fn residual_norm(&self, currents_a: &[f64]) -> f64 {
        (0..self.n_rows())
            .map(|r| {
                let e = dot(self.row(r), currents_a) - self.d[r];
                e * e
            })
            .sum::<f64>()
            .sqrt()
    }

    /// The size against which a residual at `currents_a` is judged: `sum_r |d_r| + sum_l |A_rl I_l|`,
    /// raw units (a residual that is a tiny fraction of it is round-off, not a miss).
    #[must_use]
    pub fn residual_scale(&self, currents_a: &[f64]) -> f64 {
        (0..self.n_rows())
            .map(|r| {
                self.d[r].abs()
                    + self
                        .row(r)
                        .iter()
                        .zip(currents_a)
                        .map(|(a, i)| (a * i).abs())
                        .sum::<f64>()
            })
            .sum()
    }

    /// Dissipated power `sum R I^2`, W.
    #[must_use]
    pub fn power_w(&self, currents_a: &[f64]) -> f64 {
        self.resistance_ohm
            .iter()
            .zip(currents_a)
            .map(|(r, i)| r * i * i)
            .sum()
    }

    /// True when every current lies in its box (exactly: allocators clip, so no tolerance).
    #[must_use]
    pub fn within_bounds(&self, currents_a: &[f64]) -> bool {
        currents_a.len() == self.n_coils
            && currents_a
                .iter()
                .zip(self.lower_a.iter().zip(&self.upper_a))
                .all(|(i, (lo, hi))| *lo <= *i && *i <= *hi)
    }

    /// The previous currents brought into the box: the safe fallback of an infeasible tick.
    #[must_use]
    pub fn hold_currents(&self) -> Vec<f64> {
        self.previous_a
            .iter()
            .zip(self.lower_a.iter().zip(&self.upper_a))
            .map(|(p, (lo, hi))| p.clamp(*lo, *hi))
            .collect()
    }

    /// Scale of each row: its Euclidean norm, or 1 for an all-zero row.
    ///
    /// Solvers work on rows divided by this so that force, field and torque rows (which differ by
    /// orders of magnitude) are equally well conditioned.
    #[must_use]
    pub fn row_norms(&self) -> Vec<f64> {
        (0..self.n_rows())
            .map(|r| {
                let s = dot(self.row(r), self.row(r)).sqrt();
                if s > 0.0 { s } else { 1.0 }
            })
            .collect()
    }

    /// Writes the row-normalised matrix and demand into `a_out`, `d_out` and the row scales into
    /// `scale_out` (no allocation once the buffers are warm).
    pub fn normalised_into(
        &self,
        scale_out: &mut Vec<f64>,
        a_out: &mut Vec<f64>,
        d_out: &mut Vec<f64>,
    ) {
        let n = self.n_coils;
        scale_out.clear();
        a_out.clear();
        d_out.clear();
        for r in 0..self.n_rows() {
            push_normalised_row(self.row(r), self.d[r], scale_out, a_out, d_out);
        }
        debug_assert_eq!(a_out.len(), self.n_rows() * n);
    }

    /// Per robot, the achieved value of each targeted row (the layout of core's `Allocation::achieved`).
    #[must_use]
    pub fn achieved_per_robot(&self, currents_a: &[f64]) -> Vec<Vec<f64>> {
        let mut rows = vec![0; self.n_robots];
        for &k in &self.robot_of_row {
            rows[k] += 1;
        }
        let mut out: Vec<Vec<f64>> = rows.into_iter().map(Vec::with_capacity).collect();
        for r in 0..self.n_rows() {
            out[self.robot_of_row[r]].push(dot(self.row(r), currents_a));
        }
        out
    }
}

/// Appends `row / s`, `d / s` and `s` to the outputs of [`StackedProblem::normalised_into`],
/// with `s` the row's norm (1 for a zero row).
pub(crate) fn push_normalised_row(
    row: &[f64],
    d: f64,
    scale_out: &mut Vec<f64>,
    a_out: &mut Vec<f64>,
    d_out: &mut Vec<f64>,
) {
    let s = dot(row, row).sqrt();
    let s = if s > 0.0 { s } else { 1.0 };
    scale_out.push(s);
    // In place after a copy: the division loop vectorises, where a mapped `extend` did not.
    let start = a_out.len();
    a_out.extend_from_slice(row);
    for v in &mut a_out[start..] {
        *v /= s;
    }
    d_out.push(d / s);
}

fn check_limits(l: usize, limits: &CoilLimits, previous: f64) -> Result<(), AllocError> {
    if !limits.max_current_a.is_finite() {
        return Err(non_finite(format!("coil {l}: max_current_a")));
    }
    if !limits.resistance_ohm.is_finite() {
        return Err(non_finite(format!("coil {l}: resistance_ohm")));
    }
    if !previous.is_finite() {
        return Err(non_finite(format!("coil {l}: previous current")));
    }
    if let Some(rate) = limits.max_slew_a_per_s {
        if !rate.is_finite() {
            return Err(non_finite(format!("coil {l}: max_slew_a_per_s")));
        }
        if rate < 0.0 {
            return Err(shape(format!("coil {l}: negative slew rate")));
        }
    }
    if limits.max_current_a < 0.0 {
        return Err(shape(format!("coil {l}: negative max_current_a")));
    }
    // Zero resistance would make the power objective only semidefinite: min power is then not unique.
    if limits.resistance_ohm <= 0.0 {
        return Err(shape(format!("coil {l}: resistance must be positive")));
    }
    Ok(())
}

pub(crate) use crate::dense::dot;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use magnav_core::{Actuation, RobotDemand};

    /// `robots` robots on `coils` coils, each asking Fx, Fy, Fz of rows with distinct entries.
    fn robots(robots: usize, coils: usize) -> Vec<RobotDemand> {
        let kinds = vec![RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ];
        (0..robots)
            .map(|k| {
                let mut a = Actuation::zeros(kinds.clone(), coils);
                for (r, kind) in kinds.iter().enumerate() {
                    for i in 0..coils {
                        a.set(*kind, i, ((k * 7 + r * 3 + i) % 11) as f64 * 1e-7);
                    }
                }
                RobotDemand {
                    actuation: a,
                    targets: kinds.iter().map(|kind| (*kind, 1e-6)).collect(),
                }
            })
            .collect()
    }

    fn fill(problem: &mut StackedProblem, robots: &[RobotDemand]) -> Result<(), AllocError> {
        let n = robots[0].actuation.n_coils();
        let limits = vec![CoilLimits::new(1.0, 2.0); n];
        problem.fill_from_request(&AllocationRequest {
            robots,
            limits: &limits,
            previous_a: &vec![0.0; n],
            dt_s: 0.01,
        })
    }

    fn message(e: AllocError) -> String {
        let (AllocError::NonFinite { what } | AllocError::Shape { what }) = e;
        what
    }

    /// On one thread (fig8's size) and on two (a swarm's), the rows are the robots' own, and
    /// of several errors the one met first in request order is reported.
    #[test]
    fn a_request_s_rows_and_first_error_do_not_depend_on_its_size() {
        for (count, coils) in [(3, 64), (100, 1024)] {
            let good = robots(count, coils);
            // A problem filled before, then refilled: its buffers are reused.
            let mut problem = StackedProblem::default();
            fill(&mut problem, &robots(count, coils)[..1]).unwrap();
            fill(&mut problem, &good).unwrap();
            for (row, (k, kind)) in problem.robot_of_row.iter().zip(&problem.kinds).enumerate() {
                let want = good[*k]
                    .actuation
                    .row(good[*k].actuation.row_index(*kind).unwrap());
                assert_eq!(&problem.a[row * coils..(row + 1) * coils], want);
            }
            assert_eq!(problem.a.len(), 3 * count * coils);

            // A NaN row of robot 1 before a repeated target of robot 2, and the other way round.
            let mut nan_first = good.clone();
            nan_first[1]
                .actuation
                .set(RowKind::ForceY, coils - 1, f64::NAN);
            nan_first[2].targets[2].0 = RowKind::ForceX;
            let e = message(fill(&mut problem, &nan_first).unwrap_err());
            assert_eq!(e, "robot 1: actuation row ForceY", "{count} robots");
            let mut twice_first = good.clone();
            twice_first[1].targets[1].0 = RowKind::ForceX;
            twice_first[2]
                .actuation
                .set(RowKind::ForceX, 0, f64::INFINITY);
            let e = message(fill(&mut problem, &twice_first).unwrap_err());
            assert_eq!(e, "robot 1: target ForceX given twice", "{count} robots");
            // Only the last robot's row: every earlier one is checked and passes.
            let mut last = good.clone();
            last[count - 1].actuation.set(RowKind::ForceZ, 5, f64::NAN);
            let e = message(fill(&mut problem, &last).unwrap_err());
            assert_eq!(e, format!("robot {}: actuation row ForceZ", count - 1));
        }
    }
}
