//! Tiny dense kernels for the m x m systems (m = 3 .. 30) of the dual Newton method.
//!
//! Hand-written because the systems are so small that a general library's dispatch costs more
//! than the arithmetic. A swarm's systems of hundreds of rows are factored by faer instead
//! ([`crate::cholesky`]).

/// Dot product with four independent accumulators, so that the compiler can keep the reduction in
/// SIMD registers (a single running sum is a serial dependency chain it may not reorder).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, ra) = a.as_chunks::<4>();
    let (cb, rb) = b.as_chunks::<4>();
    let mut acc = [0.0f64; 4];
    for (x, y) in ca.iter().zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// `y += alpha x`.
#[inline]
pub(crate) fn axpy(y: &mut [f64], alpha: f64, x: &[f64]) {
    for (yv, xv) in y.iter_mut().zip(x) {
        *yv += alpha * xv;
    }
}

/// `max_i |v_i|` (0 for an empty slice).
#[inline]
pub(crate) fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |acc, x| acc.max(x.abs()))
}

/// `max (w . x)` over the box `lo <= x <= hi`: `sum_i max(lo_i w_i, hi_i w_i)`. With
/// `w = A^T lambda` it bounds `lambda . A x` for every `x` in the box (Farkas).
#[inline]
pub(crate) fn box_support(w: &[f64], lo: &[f64], hi: &[f64]) -> f64 {
    w.iter()
        .zip(lo.iter().zip(hi))
        .map(|(w, (lo, hi))| (w * lo).max(w * hi))
        .sum()
}

/// `sum_i a_i^2 w_i` with four accumulators (see [`dot`]).
#[inline]
pub(crate) fn weighted_sq_norm(a: &[f64], w: &[f64]) -> f64 {
    let n = a.len().min(w.len());
    let (a, w) = (&a[..n], &w[..n]);
    let (ca, ra) = a.as_chunks::<4>();
    let (cw, rw) = w.as_chunks::<4>();
    let mut acc = [0.0f64; 4];
    for (x, y) in ca.iter().zip(cw) {
        for k in 0..4 {
            acc[k] += x[k] * x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rw) {
        tail += x * x * y;
    }
    (acc[0] + acc[2]) + (acc[1] + acc[3]) + tail
}

/// Cholesky factorisation in place of a symmetric positive definite `m x m` row-major matrix.
///
/// Only the lower triangle is read and overwritten with `L` (`G = L L^T`), except that the
/// diagonal holds `1 / L_jj` (the solves multiply instead of divide: divisions are the slowest
/// step of a 3 x 3 solve). A pivot that rounding pushed to or below zero is replaced by `floor`,
/// which keeps the solve finite; the callers regularise `G` so that this is never reached on
/// healthy input.
pub(crate) fn cholesky_in_place(g: &mut [f64], m: usize, floor: f64) {
    for j in 0..m {
        let (above, from_j) = g.split_at_mut((j + 1) * m);
        let row_j = &mut above[j * m..];
        let diag = row_j[j] - dot(&row_j[..j], &row_j[..j]);
        let diag = if diag > floor { diag } else { floor };
        let inv = 1.0 / diag.sqrt();
        row_j[j] = inv;
        let row_j = &row_j[..j];
        for row_i in from_j.chunks_exact_mut(m) {
            row_i[j] = (row_i[j] - dot(&row_i[..j], row_j)) * inv;
        }
    }
}

/// Solves `L L^T x = b` in place (`b` becomes `x`) with the factor from [`cholesky_in_place`].
pub(crate) fn cholesky_solve(l: &[f64], m: usize, b: &mut [f64]) {
    for i in 0..m {
        let v = b[i] - dot(&l[i * m..i * m + i], &b[..i]);
        b[i] = v * l[i * m + i];
    }
    for i in (0..m).rev() {
        let mut v = b[i];
        for k in i + 1..m {
            v -= l[k * m + i] * b[k];
        }
        b[i] = v * l[i * m + i];
    }
}

/// Eigenvalues of a symmetric `m x m` row-major matrix by cyclic Jacobi rotations (sorted ascending).
///
/// Jacobi is slow for large m but exact to rounding and unconditionally convergent, which is what
/// a diagnostic (the condition number) wants.
pub(crate) fn symmetric_eigenvalues(matrix: &[f64], m: usize) -> Vec<f64> {
    let mut a = matrix.to_vec();
    for _sweep in 0..100 {
        let mut off = 0.0;
        let mut total = 0.0;
        for i in 0..m {
            for j in 0..m {
                let v = a[i * m + j] * a[i * m + j];
                total += v;
                if i != j {
                    off += v;
                }
            }
        }
        if off <= 1e-30 * total || off == 0.0 {
            break;
        }
        for p in 0..m {
            for q in p + 1..m {
                let apq = a[p * m + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * m + q] - a[p * m + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..m {
                    let akp = a[k * m + p];
                    let akq = a[k * m + q];
                    a[k * m + p] = c * akp - s * akq;
                    a[k * m + q] = s * akp + c * akq;
                }
                for k in 0..m {
                    let apk = a[p * m + k];
                    let aqk = a[q * m + k];
                    a[p * m + k] = c * apk - s * aqk;
                    a[q * m + k] = s * apk + c * aqk;
                }
            }
        }
    }
    let mut eig: Vec<f64> = (0..m).map(|i| a[i * m + i]).collect();
    eig.sort_by(f64::total_cmp);
    eig
}

/// Condition number (ratio of extreme singular values) of a row-major `m x n` matrix with `m <= n`.
///
/// `f64::INFINITY` when the rows are linearly dependent; 1 for an empty matrix.
pub(crate) fn condition_number(a: &[f64], m: usize, n: usize) -> f64 {
    if m == 0 {
        return 1.0;
    }
    let mut gram = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..=i {
            let v: f64 = (0..n).map(|l| a[i * n + l] * a[j * n + l]).sum();
            gram[i * m + j] = v;
            gram[j * m + i] = v;
        }
    }
    let eig = symmetric_eigenvalues(&gram, m);
    let (lo, hi) = (eig[0], eig[m - 1]);
    if hi <= 0.0 || lo <= hi * 1e-30 {
        return f64::INFINITY;
    }
    (hi / lo).sqrt()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn cholesky_solves_a_known_system() {
        // G = [[4, 2], [2, 3]], x = [1, -2] -> b = [0, -4].
        let mut g = vec![4.0, 2.0, 2.0, 3.0];
        cholesky_in_place(&mut g, 2, 1e-300);
        let mut b = vec![0.0, -4.0];
        cholesky_solve(&g, 2, &mut b);
        assert!((b[0] - 1.0).abs() < 1e-14);
        assert!((b[1] + 2.0).abs() < 1e-14);
    }

    #[test]
    fn jacobi_finds_eigenvalues_of_a_rotated_diagonal() {
        // R diag(1, 9) R^T with a 30 degree rotation.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let m = [
            c * c + 9.0 * s * s,
            c * s - 9.0 * c * s,
            c * s - 9.0 * c * s,
            s * s + 9.0 * c * c,
        ];
        let eig = symmetric_eigenvalues(&m, 2);
        assert!((eig[0] - 1.0).abs() < 1e-13);
        assert!((eig[1] - 9.0).abs() < 1e-13);
    }

    #[test]
    fn condition_number_of_scaled_identity_rows() {
        let a = [2.0, 0.0, 0.0, 0.0, 0.5, 0.0];
        assert!((condition_number(&a, 2, 3) - 4.0).abs() < 1e-13);
        let dependent = [1.0, 1.0, 2.0, 2.0];
        assert!(condition_number(&dependent, 2, 2).is_infinite());
    }
}
