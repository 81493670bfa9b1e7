//! A row-major matrix's nonzeros row by row, read from the dense matrix in one pass.
//!
//! A swarm's stacked problem is dense by contract (300 x 1024 entries, 18 % of them nonzero).
//! Preparing it by coil read it four times: each row's largest entry (the shortfall units),
//! each row's norm, and the two passes of the columns' build (count, then place). Each pass is
//! 2.4 MB; on the 100-robot run's crowded ticks they took 0.7 ms of a 6 ms allocation. One
//! pass now keeps the nonzeros with both row figures, and the columns are built from them. The
//! one read is bound by memory and the placing from it by its scattered writes, so most of
//! that time remains: on the run's own problems a crowded allocation gained about 2 %.

/// Dense entries (rows times coils) from which [`RowNonzeros::build`] reads on two threads (a
/// 100-robot swarm's 300 x 1024; a 16-robot swarm's 48 x 256 stay on one).
pub(crate) const PARALLEL_BUILD_ENTRIES: usize = 65_536;

/// The entries `|a_ri| > 0` of a row-major `m x n` matrix, by row (ascending columns), with
/// each row's largest magnitude and squared norm.
#[derive(Debug, Clone, Default)]
pub(crate) struct RowNonzeros {
    /// Row r's entries are `col[ptr[r]..ptr[r + 1]]`, values in `val` alike.
    ptr: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    /// `max_i |a_ri|` ([`crate::dense::max_abs`] of the row).
    max_abs: Vec<f64>,
    /// `a_r . a_r` as [`crate::dense::dot`] sums it (bit for bit).
    sq_norm: Vec<f64>,
    /// The second half's entries while it is read on another thread.
    half: Box<Option<RowNonzeros>>,
}

impl RowNonzeros {
    /// Reads the row-major `a` (`m x n`). From [`PARALLEL_BUILD_ENTRIES`] entries the rows are
    /// read in two halves, one on another rayon worker; the result does not depend on it.
    pub(crate) fn build(&mut self, a: &[f64], m: usize, n: usize) {
        self.clear();
        if m * n < PARALLEL_BUILD_ENTRIES || m < 2 {
            self.read_rows(a, n, 0..m);
            return;
        }
        let split = m / 2;
        let mut half = self.half.take().unwrap_or_default();
        half.clear();
        rayon::join(
            || self.read_rows(a, n, 0..split),
            || half.read_rows(a, n, split..m),
        );
        let base = self.col.len();
        self.ptr.extend(half.ptr[1..].iter().map(|p| p + base));
        self.col.extend_from_slice(&half.col);
        self.val.extend_from_slice(&half.val);
        self.max_abs.extend_from_slice(&half.max_abs);
        self.sq_norm.extend_from_slice(&half.sq_norm);
        *self.half = Some(half);
    }

    fn clear(&mut self) {
        self.ptr.clear();
        self.ptr.push(0);
        self.col.clear();
        self.val.clear();
        self.max_abs.clear();
        self.sq_norm.clear();
    }

    /// Appends the rows `rows` of `a`.
    fn read_rows(&mut self, a: &[f64], n: usize, rows: std::ops::Range<usize>) {
        for r in rows {
            let row = &a[r * n..(r + 1) * n];
            // `dense::dot`'s lanes: column c of the whole fours goes to lane c % 4, the rest to
            // the tail. A four of zeros adds nothing to a lane (a sum of squares is never -0),
            // so it is skipped.
            let (fours, rest) = row.as_chunks::<4>();
            let mut acc = [0.0f64; 4];
            let mut largest = 0.0f64;
            self.col.reserve(n);
            self.val.reserve(n);
            for (k, four) in fours.iter().enumerate() {
                // Zero or negative zero in all four: no bit but the signs set.
                let bits = four.iter().fold(0u64, |b, v| b | v.to_bits());
                if bits << 1 == 0 {
                    continue;
                }
                for (j, v) in four.iter().enumerate() {
                    acc[j] += v * v;
                    if v.abs() > 0.0 {
                        largest = largest.max(v.abs());
                        self.col.push(4 * k + j);
                        self.val.push(*v);
                    }
                }
            }
            let mut tail = 0.0;
            for (j, v) in rest.iter().enumerate() {
                tail += v * v;
                if v.abs() > 0.0 {
                    largest = largest.max(v.abs());
                    self.col.push(4 * fours.len() + j);
                    self.val.push(*v);
                }
            }
            self.sq_norm
                .push((acc[0] + acc[2]) + (acc[1] + acc[3]) + tail);
            self.max_abs.push(largest);
            self.ptr.push(self.col.len());
        }
    }

    /// Rows read.
    pub(crate) fn rows(&self) -> usize {
        self.ptr.len() - 1
    }

    /// Entries kept.
    #[cfg(test)]
    pub(crate) fn nnz(&self) -> usize {
        self.col.len()
    }

    /// Row `r`'s columns (ascending) and values.
    #[inline]
    pub(crate) fn row(&self, r: usize) -> (&[usize], &[f64]) {
        let span = self.ptr[r]..self.ptr[r + 1];
        (&self.col[span.clone()], &self.val[span])
    }

    /// Each row's largest magnitude.
    pub(crate) fn max_abs(&self) -> &[f64] {
        &self.max_abs
    }

    /// Each row's squared norm, as [`crate::dense::dot`] sums it.
    pub(crate) fn sq_norm(&self) -> &[f64] {
        &self.sq_norm
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dense::{dot, max_abs};

    /// Read in one pass, on one thread or two, a matrix gives its nonzeros in order, each row's
    /// largest entry and each row's norm as the dense passes compute them, bit for bit (rows
    /// of zeros, a ragged tail and a signed zero included).
    #[test]
    fn one_pass_gives_what_the_dense_passes_give() {
        for (m, n) in [(5, 11), (7, 8), (80, 1027)] {
            let mut state = 0x9e37_79b9_7f4a_7c15u64 ^ (m * n) as u64;
            let a: Vec<f64> = (0..m * n)
                .map(|k| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    match state % 7 {
                        0 | 1 => (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5,
                        2 if k % 3 == 0 => -0.0,
                        2 => 1e-300,
                        _ => 0.0,
                    }
                })
                .collect();
            let mut rows = RowNonzeros::default();
            rows.build(&a, m, n);
            assert_eq!(rows.rows(), m);
            let mut count = 0;
            for r in 0..m {
                let dense = &a[r * n..(r + 1) * n];
                let kept: Vec<(usize, f64)> = dense
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| v.abs() > 0.0)
                    .map(|(c, v)| (c, *v))
                    .collect();
                let (cols, vals) = rows.row(r);
                assert_eq!(cols.len(), kept.len(), "row {r} of {m} x {n}");
                for ((c, v), (kc, kv)) in cols.iter().zip(vals).zip(&kept) {
                    assert_eq!((*c, v.to_bits()), (*kc, kv.to_bits()));
                }
                assert_eq!(rows.max_abs()[r].to_bits(), max_abs(dense).to_bits());
                assert_eq!(rows.sq_norm()[r].to_bits(), dot(dense, dense).to_bits());
                count += kept.len();
            }
            assert_eq!(rows.nnz(), count);
            assert!(count > 0 && count < m * n);
            // Rebuilt over the last build (buffers reused), the same again.
            let first = (rows.ptr.clone(), rows.col.clone(), rows.sq_norm.clone());
            rows.build(&a, m, n);
            assert_eq!(
                first,
                (rows.ptr.clone(), rows.col.clone(), rows.sq_norm.clone())
            );
        }
    }
}
