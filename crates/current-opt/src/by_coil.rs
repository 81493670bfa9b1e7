//! A linking matrix's entries by coil (compressed columns), for the swarm-sized kernel.
//!
//! A coil's pull on a robot falls like the fourth power of the distance and the field's cutoff
//! makes a far coil's column exactly zero, so on a large array each robot's rows are nonzero
//! over a hundred or so of a thousand coils. By coil, the products the dual Newton method needs
//! (`A^T lambda`, `A x`, the Newton matrix `sum_i w_i a_i a_i^T`) cost the nonzeros instead of
//! `m n`: the same sums over the same terms, only without the zeros.

use crate::row_nonzeros::RowNonzeros;

/// The entries of a row-major `m x n` matrix above per-row floors, by column: column i's rows
/// are `row[ptr[i]..ptr[i + 1]]` (ascending) with values `val[..]` alike.
#[derive(Debug, Clone, Default)]
pub(crate) struct ByCoil {
    ptr: Vec<usize>,
    row: Vec<usize>,
    val: Vec<f64>,
    /// Scratch of `build`: where each coil's next entry goes.
    next: Vec<usize>,
}

impl ByCoil {
    /// Rebuilds from the row-major `a` (`m x n`), keeping the entries with `|a_ri| > floors[r]`
    /// (every nonzero for floors of zero). Two passes over `a`: one counts each coil's entries
    /// (a branch-free sum over each row, in SIMD lanes), one writes them where the counts put
    /// them, row by row, so that each coil's rows come out ascending. No entry is staged: on a
    /// swarm's 300 x 1124 matrix the staged sort cost a millisecond.
    pub(crate) fn build(&mut self, a: &[f64], m: usize, n: usize, floors: &[f64]) {
        self.build_within(a, m, n, floors, usize::MAX);
    }

    /// [`Self::build`] if at most `max_entries` entries are kept; else `false` after the
    /// counting pass alone (the rows are then left unwritten and the structure must not be
    /// used).
    pub(crate) fn build_within(
        &mut self,
        a: &[f64],
        m: usize,
        n: usize,
        floors: &[f64],
        max_entries: usize,
    ) -> bool {
        self.ptr.clear();
        self.ptr.resize(n + 1, 0);
        for (r, floor) in floors.iter().enumerate().take(m) {
            for (count, v) in self.ptr[1..].iter_mut().zip(&a[r * n..(r + 1) * n]) {
                *count += usize::from(v.abs() > *floor);
            }
        }
        if !self.reserve_counted(n, max_entries) {
            return false;
        }
        let mut out = self.placing();
        for (r, floor) in floors.iter().enumerate().take(m) {
            for (i, v) in a[r * n..(r + 1) * n].iter().enumerate() {
                if v.abs() > *floor {
                    out.place(i, r, *v);
                }
            }
        }
        true
    }

    /// Rebuilds from the nonzeros of a matrix read by row (`rows`, `m x n`) and of the columns
    /// past it, each entry divided by its row's `scale`: `width - n` more columns whose entries
    /// `extra` lists as `(column, row, value)`, sorted by column, then row. The matrix
    /// [`Self::build`] would get from the `m x width` matrix of those entries, row-normalised,
    /// without that matrix being written or the dense one read again. False after the
    /// counting pass when more than `max_entries` entries would be kept (the structure must not
    /// be used then).
    pub(crate) fn build_scaled_from_rows(
        &mut self,
        rows: &RowNonzeros,
        width: usize,
        extra: &[(usize, usize, f64)],
        scale: &[f64],
        max_entries: usize,
    ) -> bool {
        self.ptr.clear();
        self.ptr.resize(width + 1, 0);
        for r in 0..rows.rows() {
            for c in rows.row(r).0 {
                self.ptr[c + 1] += 1;
            }
        }
        for &(c, _, v) in extra {
            self.ptr[c + 1] += usize::from(v.abs() > 0.0);
        }
        if !self.reserve_counted(width, max_entries) {
            return false;
        }
        let mut out = self.placing();
        for (r, s) in scale.iter().enumerate().take(rows.rows()) {
            let (cols, vals) = rows.row(r);
            for (c, v) in cols.iter().zip(vals) {
                out.place(*c, r, v / s);
            }
        }
        for &(c, r, v) in extra {
            if v.abs() > 0.0 {
                out.place(c, r, v / scale[r]);
            }
        }
        true
    }

    /// Turns the entry counts of the `width` columns in `ptr[1..]` into their offsets and sizes
    /// the entries; false (nothing sized) when more than `max_entries`.
    fn reserve_counted(&mut self, width: usize, max_entries: usize) -> bool {
        for i in 0..width {
            self.ptr[i + 1] += self.ptr[i];
        }
        let nnz = self.ptr[width];
        if nnz > max_entries {
            return false;
        }
        self.row.clear();
        self.row.resize(nnz, 0);
        self.val.clear();
        self.val.resize(nnz, 0.0);
        self.next.clear();
        self.next.extend_from_slice(&self.ptr[..width]);
        true
    }

    /// The sized entries and each column's next place, as slices: written through `self`,
    /// every entry reloaded the vectors' pointers.
    fn placing(&mut self) -> Placing<'_> {
        Placing {
            next: &mut self.next,
            row: &mut self.row,
            val: &mut self.val,
        }
    }

    /// Rebuilds from `from`'s entries with `|a_ri| > floors[r]`: the same as [`Self::build`]
    /// from the dense matrix `from` was built from, at the cost of `from`'s entries.
    ///
    /// Every entry is written and the end moves on only past a kept one, through local slices:
    /// pushed through `self`, every entry reloaded the vectors' pointers. On a swarm's 51 000
    /// nonzeros that took the warm copy 225 us, against 117 us now; a solve's first copy, from
    /// a cold cache, takes 0.25-0.3 ms either way.
    pub(crate) fn keep_above(&mut self, from: &ByCoil, floors: &[f64]) {
        let n = from.ptr.len().saturating_sub(1);
        let total = from.row.len();
        self.ptr.clear();
        self.row.clear();
        self.row.resize(total, 0);
        self.val.clear();
        self.val.resize(total, 0.0);
        self.ptr.push(0);
        let (row, val) = (&mut self.row[..], &mut self.val[..]);
        let mut end = 0;
        for i in 0..n {
            let (rows, vals) = from.column(i);
            for (r, v) in rows.iter().zip(vals) {
                // `end` never passes the entries read so far: within `total`.
                row[end] = *r;
                val[end] = *v;
                end += usize::from(v.abs() > floors[*r]);
            }
            self.ptr.push(end);
        }
        self.row.truncate(end);
        self.val.truncate(end);
    }

    /// `max_i |a_ri|` of every row `r < m` (0 for a row without entries).
    pub(crate) fn row_max_abs(&self, m: usize) -> Vec<f64> {
        let mut out = vec![0.0f64; m];
        for (r, v) in self.row.iter().zip(&self.val) {
            out[*r] = out[*r].max(v.abs());
        }
        out
    }

    /// Entries kept.
    pub(crate) fn nnz(&self) -> usize {
        self.ptr.last().copied().unwrap_or(0)
    }

    /// Column `i`'s rows and values.
    #[inline]
    pub(crate) fn column(&self, i: usize) -> (&[usize], &[f64]) {
        let span = self.ptr[i]..self.ptr[i + 1];
        (&self.row[span.clone()], &self.val[span])
    }

    /// `a_i . v` for column `i`.
    #[inline]
    pub(crate) fn column_dot(&self, i: usize, v: &[f64]) -> f64 {
        let (rows, vals) = self.column(i);
        rows.iter().zip(vals).map(|(r, a)| a * v[*r]).sum()
    }

    /// `out[i] += a_i . v` for every column `i` ([`Self::column_dot`]).
    ///
    /// From [`PARALLEL_DOT_NONZEROS`] entries the columns are split in two where the entries
    /// are (about half on either side) and each part is summed on its own rayon worker. Each
    /// column's dot is the serial one, so the result does not depend on the split.
    pub(crate) fn column_dots(&self, v: &[f64], out: &mut [f64]) {
        let n = self.ptr.len().saturating_sub(1).min(out.len());
        let nnz = self.nnz();
        let parallel = nnz >= PARALLEL_DOT_NONZEROS;
        let split = self.ptr[..=n].partition_point(|p| *p < nnz / 2).min(n);
        let (left, right) = out[..n].split_at_mut(split);
        both(
            parallel,
            || self.column_dots_from(0, v, left),
            || self.column_dots_from(split, v, right),
        );
    }

    /// `out[j] += a_(from + j) . v` for the columns from `from` on.
    fn column_dots_from(&self, from: usize, v: &[f64], out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate() {
            *o += self.column_dot(from + j, v);
        }
    }

    /// `out += s a_i` for column `i`.
    #[inline]
    pub(crate) fn add_column(&self, i: usize, s: f64, out: &mut [f64]) {
        let (rows, vals) = self.column(i);
        for (r, a) in rows.iter().zip(vals) {
            out[*r] += s * a;
        }
    }

    /// Adds `w a_i a_i^T` to the lower triangle of the row-major `m x m` matrix `gram`.
    #[cfg(test)]
    pub(crate) fn add_outer(&self, i: usize, w: f64, gram: &mut [f64], m: usize) {
        self.add_outer_rows(i, w, gram, m, 0..m);
    }

    /// Adds `sum_(i, w) w a_i a_i^T` over `terms`, in their order, to the lower triangle of the
    /// row-major `m x m` matrix `gram`.
    ///
    /// From [`PARALLEL_GRAM_ROWS`] rows the matrix's rows are split in two at `m / sqrt 2`,
    /// rounded down to a whole triple (about half of a lower triangle's entries on either
    /// side), and each part is written on its own rayon worker. Every entry still gets its terms
    /// in the order of `terms`, so the sum is the serial one bit for bit.
    pub(crate) fn add_outers(&self, terms: &[(usize, f64)], gram: &mut [f64], m: usize) {
        if m < PARALLEL_GRAM_ROWS {
            for &(i, w) in terms {
                self.add_outer_rows(i, w, gram, m, 0..m);
            }
            return;
        }
        // Cut between triples, so that both parts can go tile by tile.
        let split = (m as f64 * std::f64::consts::FRAC_1_SQRT_2) as usize / 3 * 3;
        let (upper, lower) = gram.split_at_mut(split * m);
        rayon::join(
            || {
                for &(i, w) in terms {
                    self.add_outer_rows(i, w, upper, m, 0..split);
                }
            },
            || {
                for &(i, w) in terms {
                    self.add_outer_rows(i, w, lower, m, split..m);
                }
            },
        );
    }

    /// The rows `a` in `span` of `w a_i a_i^T`'s lower triangle, added to `part`, the rows
    /// `span` of a row-major `m x m` matrix.
    ///
    /// A column whose rows are whole robots' force triples (`3t, 3t + 1, 3t + 2`, as every
    /// column of a swarm's pruned force rows is) goes 3 x 3 tile by tile
    /// ([`add_outer_triples`]); any other column, or a span that cuts a triple, entry by
    /// entry. Each entry gets the same product either way.
    #[inline]
    fn add_outer_rows(
        &self,
        i: usize,
        w: f64,
        part: &mut [f64],
        m: usize,
        span: std::ops::Range<usize>,
    ) {
        let (rows, vals) = self.column(i);
        let cut_between_triples =
            span.start.is_multiple_of(3) && (span.end.is_multiple_of(3) || span.end == m);
        if cut_between_triples && in_triples(rows) {
            add_outer_triples(rows, vals, w, part, m, span);
        } else {
            add_outer_entries(rows, vals, w, part, m, span);
        }
    }
}

/// [`ByCoil::add_outer_rows`] entry by entry, for any column and span.
#[inline]
fn add_outer_entries(
    rows: &[usize],
    vals: &[f64],
    w: f64,
    part: &mut [f64],
    m: usize,
    span: std::ops::Range<usize>,
) {
    // Each coil's rows ascend: those in the span are one run of them.
    let first = rows.partition_point(|a| *a < span.start);
    let last = rows.partition_point(|a| *a < span.end);
    for k in first..last {
        let (a, ca) = (rows[k], vals[k] * w);
        let out = &mut part[(a - span.start) * m..(a - span.start) * m + a + 1];
        for (&b, &vb) in rows[..=k].iter().zip(&vals[..=k]) {
            out[b] += ca * vb;
        }
    }
}

/// Whether `rows` (ascending) are whole aligned triples `3t, 3t + 1, 3t + 2`.
#[inline]
fn in_triples(rows: &[usize]) -> bool {
    let (triples, rest) = rows.as_chunks::<3>();
    rest.is_empty()
        && triples
            .iter()
            .all(|t| t[0].is_multiple_of(3) && t[1] == t[0] + 1 && t[2] == t[0] + 2)
}

/// [`ByCoil::add_outer_rows`] for a column of whole triples ([`in_triples`]) and a span that
/// starts and ends between triples (or at the last row): the tile of triples `p >= q` gets
/// `(w u_p) u_q^T` (its lower triangle on the diagonal), nine entries of three rows from two
/// loads of three values, where the entry by entry loop loads a row index and a value per
/// product. The products are the same, `(a_ri w) a_si`, and each entry is added its one product
/// of this column, so the matrix is the same bit for bit. A swarm's full Newton matrix (56 rows
/// per coil, 2.1 million products) took 1.5 ms entry by entry on two threads.
#[inline]
fn add_outer_triples(
    rows: &[usize],
    vals: &[f64],
    w: f64,
    part: &mut [f64],
    m: usize,
    span: std::ops::Range<usize>,
) {
    let (triples, _) = rows.as_chunks::<3>();
    let (values, _) = vals.as_chunks::<3>();
    // A triple lies in the span exactly when its first row does (the span is cut between them).
    let first = triples.partition_point(|t| t[0] < span.start);
    let last = triples.partition_point(|t| t[0] < span.end);
    for p in first..last {
        let a = triples[p][0];
        let u = values[p];
        let ca = [u[0] * w, u[1] * w, u[2] * w];
        let base = (a - span.start) * m;
        let (r0, rest) = part[base..].split_at_mut(m);
        let (r1, r2) = rest.split_at_mut(m);
        for (t, v) in triples[..p].iter().zip(&values[..p]) {
            let b = t[0];
            for (row, c) in [&mut *r0, &mut *r1, &mut *r2].into_iter().zip(ca) {
                let out = &mut row[b..b + 3];
                out[0] += c * v[0];
                out[1] += c * v[1];
                out[2] += c * v[2];
            }
        }
        r0[a] += ca[0] * u[0];
        r1[a] += ca[1] * u[0];
        r1[a + 1] += ca[1] * u[1];
        r2[a] += ca[2] * u[0];
        r2[a + 1] += ca[2] * u[1];
        r2[a + 2] += ca[2] * u[2];
    }
}

/// Where [`ByCoil::reserve_counted`]'s entries go ([`ByCoil::placing`]).
struct Placing<'a> {
    next: &'a mut [usize],
    row: &'a mut [usize],
    val: &'a mut [f64],
}

impl Placing<'_> {
    /// Writes the entry `v` of row `r` at column `i`'s next place (rows come in ascending order).
    #[inline]
    fn place(&mut self, i: usize, r: usize, v: f64) {
        let next = &mut self.next[i];
        let at = *next;
        self.row[at] = r;
        self.val[at] = v;
        *next += 1;
    }
}

/// `a()` and `b()`, side by side on rayon's workers when `parallel`.
fn both(parallel: bool, a: impl FnOnce() + Send, b: impl FnOnce() + Send) {
    if parallel {
        rayon::join(a, b);
    } else {
        a();
        b();
    }
}

/// Entries from which [`ByCoil::column_dots`] sums on two threads (a 100-robot swarm's
/// 50 000 or so on 32 x 32 coils; a 16-robot swarm's few thousand stay on one).
pub(crate) const PARALLEL_DOT_NONZEROS: usize = 16_384;

/// Rows of the Newton matrix from which [`ByCoil::add_outers`] writes on two threads (a
/// 100-robot swarm's 300; a 16-robot one's 48 stay on one).
pub(crate) const PARALLEL_GRAM_ROWS: usize = 128;

#[cfg(test)]
mod tests {
    use super::*;

    /// A seeded `m x n` matrix, zero where a coil is far from a row (every fourth entry kept).
    fn sparse_matrix(m: usize, n: usize, seed: u64) -> Vec<f64> {
        let mut state = seed | 1;
        (0..m * n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                if state.is_multiple_of(4) {
                    (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Split in two parts on two threads, the Newton matrix's terms sum to the serial sum bit
    /// for bit, either side of the size where the split starts.
    #[test]
    fn the_split_gram_build_is_the_serial_one() {
        for m in [PARALLEL_GRAM_ROWS - 1, PARALLEL_GRAM_ROWS, 300] {
            let n = 200;
            let a = sparse_matrix(m, n, m as u64);
            let mut by = ByCoil::default();
            by.build(&a, m, n, &vec![0.0; m]);
            let terms: Vec<(usize, f64)> = (0..n)
                .filter(|i| i % 3 != 1)
                .map(|i| (i, if i % 5 == 0 { -0.5 } else { 1.0 + i as f64 }))
                .collect();
            let mut serial = vec![0.0; m * m];
            for &(i, w) in &terms {
                by.add_outer(i, w, &mut serial, m);
            }
            let mut split = vec![0.0; m * m];
            by.add_outers(&terms, &mut split, m);
            assert!(serial.iter().any(|v| *v != 0.0));
            assert_eq!(
                serial.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                split.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                "{m} rows"
            );
        }
    }

    /// An `m x n` matrix whose columns hold whole force triples (rows `3t..3t + 3`, every
    /// third triple kept), but for the columns `i % 5 == 0`: one entry of a kept triple zeroed.
    fn triples_matrix(m: usize, n: usize) -> Vec<f64> {
        (0..m * n)
            .map(|k| {
                let (r, i) = (k / n, k % n);
                let t = r / 3;
                let kept = (t + i) % 3 == 0 && 3 * t + 3 <= m;
                let broken = i % 5 == 0 && r == 3 * t + 1;
                if kept && !broken {
                    0.25 + k as f64 * 1e-3 * if (r + i) % 2 == 0 { 1.0 } else { -1.0 }
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Tile by tile, a column of whole triples adds to every entry the product the entry by entry
    /// loop adds, bit for bit; a column with a partial triple, or a span that starts inside a
    /// triple, goes entry by entry; and split on two threads, the sum is the serial one.
    #[test]
    fn a_column_of_whole_triples_adds_the_products_of_the_entry_by_entry_loop() {
        for (m, n) in [(30, 40), (31, 40), (300, 120)] {
            let a = triples_matrix(m, n);
            let mut by = ByCoil::default();
            by.build(&a, m, n, &vec![0.0; m]);
            let whole = (0..n).filter(|i| in_triples(by.column(*i).0)).count();
            assert!(
                whole > n / 2 && whole < n,
                "{whole} of {n} columns in whole triples"
            );
            let terms: Vec<(usize, f64)> = (0..n)
                .map(|i| (i, if i % 4 == 0 { -0.75 } else { 0.5 + i as f64 }))
                .collect();
            let middle = m / 6 * 3;
            // Spans cut between triples, and cut inside one at either end.
            for span in [0..m, 1..m, 3..m, 0..middle + 1, 3..middle] {
                let mut entries = vec![0.0; m * m];
                let mut tiles = vec![0.0; m * m];
                for &(i, w) in &terms {
                    let (rows, vals) = by.column(i);
                    let part = &mut entries[span.start * m..span.end * m];
                    add_outer_entries(rows, vals, w, part, m, span.clone());
                    let part = &mut tiles[span.start * m..span.end * m];
                    by.add_outer_rows(i, w, part, m, span.clone());
                }
                assert!(entries.iter().any(|v| *v != 0.0));
                assert_eq!(
                    entries.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    tiles.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    "{m} rows, span {span:?}"
                );
                if span == (0..m) {
                    let mut split = vec![0.0; m * m];
                    by.add_outers(&terms, &mut split, m);
                    assert_eq!(
                        entries.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        split.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                        "{m} rows on two threads"
                    );
                }
            }
        }
    }

    /// The columns built from `a`, extra columns and row scales are those of the assembled
    /// matrix with each row divided by its scale, entry for entry.
    #[test]
    fn scaled_columns_are_those_of_the_assembled_matrix() {
        // Rows read on one thread, and on two (from `row_nonzeros::PARALLEL_BUILD_ENTRIES`).
        for (m, n, width) in [(30, 50, 55), (64, 1100, 1110)] {
            scaled_columns_match(m, n, width);
        }
    }

    fn scaled_columns_match(m: usize, n: usize, width: usize) {
        let a = sparse_matrix(m, n, 11);
        // Column n + k holds rows 6k..6k+5 of "robot" k, one of them zero.
        let extra: Vec<(usize, usize, f64)> = (0..width - n)
            .flat_map(|k| {
                (6 * k..6 * k + 6)
                    .map(move |r| (n + k, r, if r % 6 == 2 { 0.0 } else { 0.1 + r as f64 }))
            })
            .collect();
        let scale: Vec<f64> = (0..m).map(|r| 0.5 + r as f64).collect();
        let mut assembled = vec![0.0; m * width];
        for r in 0..m {
            for i in 0..n {
                assembled[r * width + i] = a[r * n + i] / scale[r];
            }
        }
        for &(c, r, v) in &extra {
            assembled[r * width + c] = v / scale[r];
        }
        let mut want = ByCoil::default();
        want.build(&assembled, m, width, &vec![0.0; m]);
        let mut rows = RowNonzeros::default();
        rows.build(&a, m, n);
        let mut got = ByCoil::default();
        assert!(got.build_scaled_from_rows(&rows, width, &extra, &scale, usize::MAX));
        assert_eq!(
            (&got.ptr, &got.row, &got.val),
            (&want.ptr, &want.row, &want.val)
        );
        assert!(!got.build_scaled_from_rows(&rows, width, &extra, &scale, want.nnz() - 1));
    }

    /// Split in two (from `PARALLEL_DOT_NONZEROS` entries) or not, every column's dot is
    /// added once to its own entry.
    #[test]
    fn column_dots_on_two_threads_are_the_serial_ones() {
        for (m, n, seed) in [(30, 50, 3), (300, 1024, 5), (300, 1023, 7)] {
            let a = sparse_matrix(m, n, seed);
            let mut by = ByCoil::default();
            by.build(&a, m, n, &vec![0.0; m]);
            assert_eq!(by.nnz() >= PARALLEL_DOT_NONZEROS, m == 300);
            let v: Vec<f64> = (0..m).map(|r| ((r * 37) % 19) as f64 - 9.0).collect();
            let start: Vec<f64> = (0..n).map(|i| i as f64).collect();
            let mut got = start.clone();
            by.column_dots(&v, &mut got);
            let want: Vec<f64> = (0..n).map(|i| start[i] + by.column_dot(i, &v)).collect();
            assert_eq!(
                got.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                want.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                "{m} x {n}"
            );
        }
    }

    /// Against the dense products, on a matrix with zeros and entries under a floor.
    #[test]
    fn products_by_coil_are_the_dense_ones() {
        let (m, n) = (3, 4);
        #[rustfmt::skip]
        let a = [
            1.0, 0.0, -2.0, 0.5,
            0.0, 3.0, 0.0, 1e-9,
            4.0, -1.0, 0.0, 0.0,
        ];
        let mut by = ByCoil::default();
        by.build(&a, m, n, &[0.0; 3]);
        assert_eq!(by.nnz(), 7);
        let lambda = [0.5, -1.5, 2.0];
        for i in 0..n {
            let dense: f64 = (0..m).map(|r| a[r * n + i] * lambda[r]).sum();
            assert_eq!(by.column_dot(i, &lambda), dense);
        }
        let x = [1.0, 2.0, -1.0, 4.0];
        let mut ax = [0.0; 3];
        for (i, xi) in x.iter().enumerate() {
            by.add_column(i, *xi, &mut ax);
        }
        for r in 0..m {
            let dense: f64 = (0..n).map(|i| a[r * n + i] * x[i]).sum();
            assert!((ax[r] - dense).abs() <= 1e-15 * dense.abs().max(1.0));
        }
        let mut gram = [0.0; 9];
        for i in 0..n {
            by.add_outer(i, 2.0, &mut gram, m);
        }
        for r in 0..m {
            for c in 0..=r {
                let dense: f64 = (0..n).map(|i| 2.0 * a[r * n + i] * a[c * n + i]).sum();
                assert!((gram[r * m + c] - dense).abs() <= 1e-15 * dense.abs().max(1.0));
            }
        }
        assert_eq!(by.row_max_abs(m), vec![2.0, 3.0, 4.0]);
        // A floor drops the tiny entry, from the dense matrix or from its nonzeros.
        let floors = [0.0, 1e-6, 0.0];
        let mut kept = ByCoil::default();
        kept.keep_above(&by, &floors);
        by.build(&a, m, n, &floors);
        assert_eq!(by.nnz(), 6);
        assert_eq!(by.column(3), (&[0usize][..], &[0.5][..]));
        for i in 0..n {
            assert_eq!(kept.column(i), by.column(i));
        }
        // Too many entries: the build stops after counting.
        assert!(!by.build_within(&a, m, n, &[0.0; 3], 6));
        assert!(by.build_within(&a, m, n, &[0.0; 3], 7));
        assert_eq!(by.nnz(), 7);
    }
}
