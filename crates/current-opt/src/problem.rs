//! The one matrix builder every allocator shares: all robots' targeted rows stacked over one coil set.

use magnav_core::{AllocError, AllocationRequest, CoilLimits, RowKind};
use serde::{Deserialize, Serialize};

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
        self.a.clear();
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

        for (k, robot) in request.robots.iter().enumerate() {
            let act = &robot.actuation;
            if act.n_coils() != n {
                return Err(shape(format!(
                    "robot {k}: actuation has {} coils, limits {n}",
                    act.n_coils()
                )));
            }
            for (t, &(kind, value)) in robot.targets.iter().enumerate() {
                if !value.is_finite() {
                    return Err(non_finite(format!("robot {k}: target {kind:?}")));
                }
                if robot.targets[..t].iter().any(|(other, _)| *other == kind) {
                    return Err(shape(format!("robot {k}: target {kind:?} given twice")));
                }
                let r = act
                    .row_index(kind)
                    .ok_or_else(|| shape(format!("robot {k}: target {kind:?} not in actuation")))?;
                // Only the rows the problem uses are checked: a swarm's actuations carry rows
                // (torques, the field's other components) no target asks for.
                if !act.row_is_finite(r) {
                    return Err(non_finite(format!("robot {k}: actuation row {kind:?}")));
                }
                let row = act.row(r);
                self.a.extend_from_slice(row);
                self.d.push(value);
                self.kinds.push(kind);
                self.robot_of_row.push(k);
            }
        }
        Ok(())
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
        let mut out = vec![Vec::new(); self.n_robots];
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
