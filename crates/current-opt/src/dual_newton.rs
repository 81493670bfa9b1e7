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

use crate::dense::{cholesky_in_place, cholesky_solve};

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

/// One box QP for the kernel. `a` is row-major `m x n`.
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
}

/// Reusable workspace of the dual Newton method (no allocation once warm).
#[derive(Debug, Clone, Default)]
pub(crate) struct DualNewton {
    /// Column-major copy of `A` (`n x m`): column `i` is contiguous.
    at: Vec<f64>,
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
    gram: Vec<f64>,
    /// Newton steps taken by the last solve.
    pub iterations: usize,
    /// Sum of the magnitudes of the terms of the last accepted dual value.
    g_magnitude: f64,
}

impl DualNewton {
    /// Solves `p`; the optimum (or the last iterate) is left in `self.x` and `self.lambda`.
    pub(crate) fn solve(&mut self, p: &KernelProblem<'_>) -> KernelStatus {
        let (m, n) = (p.m, p.n);
        self.at.clear();
        self.at.resize(n * m, 0.0);
        for r in 0..m {
            for i in 0..n {
                self.at[i * m + r] = p.a[r * n + i];
            }
        }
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
        for v in [
            &mut self.x,
            &mut self.trial_x,
            &mut self.z,
            &mut self.trial_z,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        self.gram.clear();
        self.gram.resize(m * m, 0.0);
        self.iterations = 0;

        // Regularisation of the generalised Hessian, relative to its largest possible diagonal:
        // keeps the step defined when fewer than m coils are free.
        let mut diag_max = 0.0f64;
        for r in 0..m {
            let s: f64 = (0..n).map(|i| self.at[i * m + r].powi(2) / p.h[i]).sum();
            diag_max = diag_max.max(s);
        }
        let eps = (1e-14 * diag_max).max(1e-300);
        let d_norm = p.d.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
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
            &self.at,
            &self.lambda,
            &mut self.z,
            &mut self.x,
            &mut self.r,
        );
        self.g_magnitude = g_mag;
        loop {
            let x_norm = self.x.iter().map(|v| v * v).sum::<f64>().sqrt();
            let tol = REL_TOL * (d_norm + x_norm) + self.rounding_floor(p) + 1e-300;
            let r_max = self.r.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
            if r_max <= tol {
                self.polish(p, eps);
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
            // The margin covers rounding of g, whose terms cancel when the multipliers are large.
            if p.sigma == 0.0 && g > p_max + p_max_margin + 1e-10 * self.g_magnitude {
                return KernelStatus::Infeasible;
            }
            if self.iterations >= MAX_ITERATIONS {
                return KernelStatus::Stalled;
            }
            self.iterations += 1;

            self.factor_gram(p, eps);
            self.step.copy_from_slice(&self.r);
            cholesky_solve(&self.gram, m, &mut self.step);
            let slope: f64 = self.r.iter().zip(&self.step).map(|(a, b)| a * b).sum();

            let mut t = 1.0;
            let mut accepted = false;
            for _ in 0..MAX_HALVINGS {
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
                    &self.at,
                    &self.trial_lambda,
                    &mut self.trial_z,
                    &mut self.trial_x,
                    &mut self.trial_r,
                );
                if g_trial >= g + ARMIJO * t * slope {
                    g = g_trial;
                    self.g_magnitude = g_trial_mag;
                    accepted = true;
                    break;
                }
                t *= 0.5;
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
}

impl DualNewton {
    /// Factors the generalised Hessian `A D H^-1 A^T + (sigma + eps) I` of the current free set.
    fn factor_gram(&mut self, p: &KernelProblem<'_>, eps: f64) {
        let m = p.m;
        self.gram.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..p.n {
            if p.lo[i] < self.z[i] && self.z[i] < p.hi[i] {
                let col = &self.at[i * m..(i + 1) * m];
                let w = 1.0 / p.h[i];
                for a in 0..m {
                    let ca = col[a] * w;
                    let row = &mut self.gram[a * m..a * m + a + 1];
                    for (gv, cb) in row.iter_mut().zip(col) {
                        *gv += ca * cb;
                    }
                }
            }
        }
        for a in 0..m {
            self.gram[a * m + a] += p.sigma + eps;
        }
        cholesky_in_place(&mut self.gram, m, eps);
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
        let r_max = |r: &[f64]| r.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
        let mut current = r_max(&self.r);
        for _ in 0..3 {
            self.step.copy_from_slice(&self.r);
            cholesky_solve(&self.gram, m, &mut self.step);
            self.trial_x.copy_from_slice(&self.x);
            let mut inside = true;
            for i in 0..n {
                if p.lo[i] < self.z[i] && self.z[i] < p.hi[i] {
                    let col = &self.at[i * m..(i + 1) * m];
                    let dx: f64 =
                        col.iter().zip(&self.step).map(|(a, s)| a * s).sum::<f64>() / p.h[i];
                    let xi = self.x[i] + dx;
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
            self.trial_r.copy_from_slice(p.d);
            for i in 0..n {
                let col = &self.at[i * m..(i + 1) * m];
                for (rv, a) in self.trial_r.iter_mut().zip(col) {
                    *rv -= a * self.trial_x[i];
                }
            }
            for (rv, l) in self.trial_r.iter_mut().zip(&self.trial_lambda) {
                *rv -= p.sigma * l;
            }
            let trial = r_max(&self.trial_r);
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
    fn rounding_floor(&self, p: &KernelProblem<'_>) -> f64 {
        let m = p.m;
        let mut floor = 0.0f64;
        let mut per_row = [0.0f64; 64];
        let rows = m.min(per_row.len());
        for i in 0..p.n {
            if !(p.lo[i] < self.z[i] && self.z[i] < p.hi[i]) {
                continue;
            }
            let col = &self.at[i * m..(i + 1) * m];
            let spread: f64 = col
                .iter()
                .zip(&self.lambda)
                .map(|(a, l)| (a * l).abs())
                .sum::<f64>()
                + p.c[i].abs();
            let dx = (m as f64 + 2.0) * f64::EPSILON * spread / p.h[i];
            for (acc, a) in per_row[..rows].iter_mut().zip(col) {
                *acc += a.abs() * dx;
            }
        }
        for v in &per_row[..rows] {
            floor = floor.max(*v);
        }
        4.0 * floor
    }
}

/// Dual value at `lambda`; fills the unclipped minimiser `z`, the clipped `x` and the dual gradient `r`.
fn evaluate(
    p: &KernelProblem<'_>,
    at: &[f64],
    lambda: &[f64],
    z: &mut [f64],
    x: &mut [f64],
    r: &mut [f64],
) -> (f64, f64) {
    let m = p.m;
    r.copy_from_slice(p.d);
    let mut g = 0.0;
    let mut magnitude = 0.0;
    for i in 0..p.n {
        let col = &at[i * m..(i + 1) * m];
        let atl: f64 = col.iter().zip(lambda).map(|(a, l)| a * l).sum();
        let lin = p.c[i] + atl;
        let zi = lin / p.h[i];
        let xi = zi.clamp(p.lo[i], p.hi[i]);
        z[i] = zi;
        x[i] = xi;
        g += 0.5 * p.h[i] * xi * xi - lin * xi;
        magnitude += 0.5 * p.h[i] * xi * xi + (lin * xi).abs();
        for (rv, a) in r.iter_mut().zip(col) {
            *rv -= a * xi;
        }
    }
    let mut lam_sq = 0.0;
    for ((rv, l), dv) in r.iter_mut().zip(lambda).zip(p.d) {
        *rv -= p.sigma * l;
        g += l * dv;
        magnitude += (l * dv).abs();
        lam_sq += l * l;
    }
    (
        g - 0.5 * p.sigma * lam_sq,
        magnitude + 0.5 * p.sigma * lam_sq,
    )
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
        };
        assert_eq!(k.solve(&p), KernelStatus::Infeasible);
    }
}
