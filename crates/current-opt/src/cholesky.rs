//! The Cholesky factor of the dual Newton matrix, kept between the solves of a Newton step.
//!
//! Small systems (fig8's nine rows, a 16-robot swarm's fifty) use the unblocked row loop of
//! [`crate::dense::cholesky_in_place`], whose dispatch costs nothing. From [`BLOCKED_ROWS`] rows
//! on (a 100-robot swarm's three hundred) the factor is faer's blocked, SIMD `L L^T`, 3.2x
//! faster at 300 rows on this project's machine; it is stored column-major, so that both
//! triangular solves run down contiguous columns.

use faer::MatMut;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{
    LltRegularization, cholesky_in_place, cholesky_in_place_scratch,
};
use faer::{Par, Spec};

use crate::dense::{self, dot};

/// From this many rows the factor is faer's blocked one (at 100 rows it is 1.3-1.5x faster
/// than the row loop, at 64 about even).
pub(crate) const BLOCKED_ROWS: usize = 96;

/// A Cholesky factor `G = L L^T` of an `m x m` symmetric positive definite matrix, with the
/// reciprocal pivots on the diagonal (the solves multiply instead of divide).
#[derive(Default)]
pub(crate) struct Cholesky {
    m: usize,
    /// Row-major lower triangle below [`BLOCKED_ROWS`], column-major lower triangle from it.
    l: Vec<f64>,
    /// faer's workspace, sized for `m`.
    scratch: Option<(usize, MemBuffer)>,
}

impl Clone for Cholesky {
    /// The factor; the workspace is made again on the next factorisation.
    fn clone(&self) -> Self {
        Self {
            m: self.m,
            l: self.l.clone(),
            scratch: None,
        }
    }
}

impl std::fmt::Debug for Cholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Cholesky")
            .field("m", &self.m)
            .finish_non_exhaustive()
    }
}

impl Cholesky {
    /// Factors `lower + shift I`, with `lower` the row-major lower triangle of an `m x m`
    /// symmetric matrix (its strict upper triangle is not read). A pivot that rounding pushed
    /// to or below `floor` is replaced by `floor` (callers regularise so that this is never
    /// reached on healthy input); a NaN in the matrix gives a NaN factor.
    pub(crate) fn factor(&mut self, lower: &[f64], m: usize, shift: f64, floor: f64) {
        self.m = m;
        self.l.clear();
        self.l.resize(m * m, 0.0);
        if m < BLOCKED_ROWS || !self.blocked(lower, shift, floor) {
            self.unblocked(lower, shift, floor);
        }
    }

    /// The row loop, row-major; from [`BLOCKED_ROWS`] on its factor is then transposed into
    /// the column-major layout the solves expect there.
    fn unblocked(&mut self, lower: &[f64], shift: f64, floor: f64) {
        let m = self.m;
        let mut transposed = Vec::new();
        let row_major = if m < BLOCKED_ROWS {
            &mut self.l
        } else {
            transposed.resize(m * m, 0.0);
            &mut transposed
        };
        for a in 0..m {
            row_major[a * m..=a * m + a].copy_from_slice(&lower[a * m..=a * m + a]);
            row_major[a * m + a] += shift;
        }
        dense::cholesky_in_place(row_major, m, floor);
        if m >= BLOCKED_ROWS {
            // faer may have left a failed attempt anywhere in the buffer.
            self.l.fill(0.0);
            for i in 0..m {
                for j in 0..=i {
                    self.l[j * m + i] = transposed[i * m + j];
                }
            }
        }
    }

    /// faer's factor, column-major; false where faer gives up on a pivot (a matrix that is not
    /// positive definite, or NaN), its content then unspecified.
    fn blocked(&mut self, lower: &[f64], shift: f64, floor: f64) -> bool {
        let m = self.m;
        // Column j of the column-major lower triangle is row j of the row-major one, read
        // across the rows below it.
        for j in 0..m {
            for i in j..m {
                self.l[j * m + i] = lower[i * m + j];
            }
            self.l[j * m + j] += shift;
        }
        let buffer = match &mut self.scratch {
            Some((size, buffer)) if *size == m => buffer,
            slot => {
                let req = cholesky_in_place_scratch::<f64>(m, Par::Seq, Spec::default());
                &mut slot.insert((m, MemBuffer::new(req))).1
            }
        };
        let regularisation = LltRegularization {
            dynamic_regularization_delta: floor,
            dynamic_regularization_epsilon: floor,
        };
        let factored = cholesky_in_place(
            MatMut::from_column_major_slice_mut(&mut self.l, m, m),
            regularisation,
            Par::Seq,
            MemStack::new(buffer),
            Spec::default(),
        )
        .is_ok();
        if factored {
            for j in 0..m {
                self.l[j * m + j] = 1.0 / self.l[j * m + j];
            }
        }
        factored
    }

    /// Solves `L L^T x = b` in place (`b` becomes `x`).
    pub(crate) fn solve(&self, b: &mut [f64]) {
        let m = self.m;
        if m < BLOCKED_ROWS {
            dense::cholesky_solve(&self.l, m, b);
            return;
        }
        // L y = b, by columns: y_j is final once the columns before it are subtracted.
        for j in 0..m {
            let column = &self.l[j * m..(j + 1) * m];
            let yj = b[j] * column[j];
            b[j] = yj;
            for (bi, lij) in b[j + 1..].iter_mut().zip(&column[j + 1..]) {
                *bi -= lij * yj;
            }
        }
        // L^T x = y: row i of L^T is column i of L.
        for i in (0..m).rev() {
            let column = &self.l[i * m..(i + 1) * m];
            b[i] = (b[i] - dot(&column[i + 1..], &b[i + 1..])) * column[i];
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use proptest::prelude::*;

    /// The row-major lower triangle of `B B^T + ridge I` for a seeded `m x 3m` B.
    fn spd(m: usize, seed: u64, ridge: f64) -> Vec<f64> {
        let n = 3 * m;
        let mut state = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let b: Vec<f64> = (0..m * n).map(|_| next()).collect();
        let mut g = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..=i {
                g[i * m + j] = dot(&b[i * n..(i + 1) * n], &b[j * n..(j + 1) * n]);
            }
            g[i * m + i] += ridge;
        }
        g
    }

    /// The row loop's factor in the layout of `m` rows, whatever faer would do.
    fn row_loop(lower: &[f64], m: usize, shift: f64, floor: f64) -> Cholesky {
        let mut chol = Cholesky {
            m,
            l: vec![0.0; m * m],
            scratch: None,
        };
        chol.unblocked(lower, shift, floor);
        chol
    }

    fn times(lower: &[f64], m: usize, shift: f64, x: &[f64]) -> Vec<f64> {
        (0..m)
            .map(|i| {
                (0..m)
                    .map(|j| {
                        let g = if j <= i {
                            lower[i * m + j]
                        } else {
                            lower[j * m + i]
                        };
                        g * x[j]
                    })
                    .sum::<f64>()
                    + shift * x[i]
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]
        /// Either side of the size where the layout changes, the factor solves the system it
        /// was given (shift included) to rounding, and the blocked factor's solution is the row
        /// loop's to rounding.
        #[test]
        fn both_factors_solve_the_system(m in prop_oneof![Just(BLOCKED_ROWS - 1), Just(BLOCKED_ROWS), 97usize..160], seed in any::<u64>(), shift in 0.0..1.0f64) {
            let g = spd(m, seed, 1e-3);
            let x: Vec<f64> = (0..m).map(|i| ((i * 37 % 11) as f64) - 5.0).collect();
            let b = times(&g, m, shift, &x);
            let mut chol = Cholesky::default();
            chol.factor(&g, m, shift, 1e-300);
            let mut got = b.clone();
            chol.solve(&mut got);
            let mut want = b.clone();
            row_loop(&g, m, shift, 1e-300).solve(&mut want);
            let scale = x.iter().map(|v| v.abs()).fold(0.0, f64::max);
            for i in 0..m {
                prop_assert!((got[i] - x[i]).abs() <= 1e-11 * scale, "{i}: {} vs {}", got[i], x[i]);
                prop_assert!((got[i] - want[i]).abs() <= 1e-11 * scale);
            }
        }
    }

    /// A matrix that is not positive definite: faer gives up on it, and the factor is then the
    /// row loop's, its pivots floored, in the blocked layout.
    #[test]
    fn an_indefinite_matrix_falls_back_to_the_floored_row_loop() {
        let m = BLOCKED_ROWS + 8;
        let mut g = spd(m, 7, 1e-3);
        for v in &mut g {
            *v = -*v;
        }
        let mut chol = Cholesky::default();
        chol.factor(&g, m, 0.0, 1e-6);
        assert_eq!(chol.l, row_loop(&g, m, 0.0, 1e-6).l);
    }

    /// A NaN in the matrix gives a NaN solution, never a silent number.
    #[test]
    fn a_nan_in_the_matrix_gives_a_nan_solution() {
        for m in [BLOCKED_ROWS - 10, BLOCKED_ROWS + 10] {
            let mut g = spd(m, 5, 1e-3);
            g[3 * m + 1] = f64::NAN;
            let mut chol = Cholesky::default();
            chol.factor(&g, m, 0.0, 1e-300);
            let mut b = vec![1.0; m];
            chol.solve(&mut b);
            assert!(b.iter().any(|v| v.is_nan()), "{m}");
        }
    }

    /// The strict upper triangle of the input is never read.
    #[test]
    fn the_upper_triangle_is_not_read() {
        for m in [BLOCKED_ROWS - 10, BLOCKED_ROWS + 10] {
            let g = spd(m, 3, 1e-3);
            let mut noisy = g.clone();
            for i in 0..m {
                for j in i + 1..m {
                    noisy[i * m + j] = f64::NAN;
                }
            }
            let (mut a, mut b) = (Cholesky::default(), Cholesky::default());
            a.factor(&g, m, 0.5, 1e-300);
            b.factor(&noisy, m, 0.5, 1e-300);
            assert_eq!(
                a.l.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                b.l.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
    }
}
