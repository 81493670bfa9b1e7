//! Conjugate gradients on the dual Newton matrix, preconditioned by each robot's own block: the
//! Newton step of a swarm's hundreds of rows without a dense factorisation.
//!
//! The Newton matrix `G = A D H^-1 A^T + shift I` of a 100-robot swarm has 300 rows, and the
//! free set changes at almost every step, so [`crate::cholesky::Cholesky`] refactored it each
//! time: `m^3 / 3` flops, 0.45-0.68 ms, 11 times on a crowded tick. A product `G v` costs the
//! nonzero 3 x 3 tiles of two coupled robots (about 1200 of 5050): 6 us.
//!
//! A robot's own rows (its force components) are strongly coupled to one another and weakly to
//! other robots' rows, since they share only the coils between them. Divided by its diagonal
//! blocks, `B^-1/2 G B^-1/2` is close to the identity: on the dumped Newton matrices of the
//! 100-robot run's first 3 s, conjugate gradients with this block-Jacobi preconditioner met a
//! relative residual of 1e-12 in 17 to 37 iterations, where the plain diagonal needed up to
//! 200 for 1e-3. Conjugate gradients minimise the `G`-norm of the error over a Krylov space
//! (Saad, *Iterative Methods for Sparse Linear Systems*, 2nd ed., §9.2), so the step is that
//! of the exact solve to the tolerance; a solve that does not meet it within its iterations
//! reports so, and the caller factors the matrix after all.
//!
//! From [`PARALLEL_TILES`] tiles (a crowded swarm's) a product runs on two threads, each over
//! half of the block rows, reading the lower triangle's tiles from below and, transposed, from
//! above the diagonal; every entry sums its terms in the one-thread order, so the steps are the
//! same bit for bit.

use crate::dense::{self, axpy, dot};

/// Largest block size with its own unrolled product (a robot's force and torque rows).
const MAX_UNIFORM: usize = 6;

/// Conjugate-gradient workspace and block-Jacobi preconditioner for one Newton matrix.
#[derive(Debug, Clone, Default)]
pub(crate) struct BlockCg {
    /// Block `k` is rows `starts[k]..starts[k + 1]`.
    starts: Vec<usize>,
    /// Row-major Cholesky factors (reciprocal pivots on the diagonal) of the diagonal blocks
    /// of `G`, one after the other.
    factors: Vec<f64>,
    /// Where block `k`'s factor starts in `factors`.
    offsets: Vec<usize>,
    /// The matrix by blocks, lower block triangle (the diagonal blocks whole, with the shift):
    /// block row `k` holds `(l, at)` for `tiles[tile_ptr[k]..tile_ptr[k + 1]]`, the row-major
    /// block `(k, l)` at `values[at..]`. A block without a nonzero entry (two robots that share
    /// no coil) is not stored, so a product costs the blocks that couple.
    tile_ptr: Vec<usize>,
    tiles: Vec<(usize, usize)>,
    values: Vec<f64>,
    /// The same tiles seen from above the diagonal, for products on two threads: block row `k`
    /// reads the transposes of `(l, at)` for `upper[upper_ptr[k]..upper_ptr[k + 1]]`, the
    /// stored blocks `(l, k)` with `l > k` in ascending `l`. Empty below [`PARALLEL_TILES`].
    upper_ptr: Vec<usize>,
    upper: Vec<(usize, usize)>,
    /// The block row where the second thread's part of a product starts (0: one thread).
    split: usize,
    /// Whether every block has the same size, at most [`MAX_UNIFORM`] (its tiles' loops are
    /// then unrolled).
    uniform: bool,
    residual: Vec<f64>,
    preconditioned: Vec<f64>,
    direction: Vec<f64>,
    product: Vec<f64>,
    solution: Vec<f64>,
    /// Iterations of the last solve.
    pub(crate) iterations: usize,
}

impl BlockCg {
    /// Prepares for `lower + shift I` (`lower` the row-major lower triangle of a symmetric
    /// `m x m` matrix) with the blocks that start at `starts` (ascending, the first 0; empty:
    /// one block per row). False when a diagonal block is not positive definite to working
    /// precision (a pivot at or below `floor`): the matrix needs the direct factor.
    pub(crate) fn prepare(
        &mut self,
        lower: &[f64],
        m: usize,
        shift: f64,
        floor: f64,
        starts: &[usize],
    ) -> bool {
        self.starts.clear();
        if starts.first() == Some(&0) && starts.windows(2).all(|w| w[0] < w[1]) {
            self.starts
                .extend(starts.iter().copied().take_while(|s| *s < m));
        } else {
            self.starts.extend(0..m);
        }
        self.starts.push(m);
        let first = self.starts.get(1).map_or(0, |end| *end);
        self.uniform = first <= MAX_UNIFORM && self.starts.windows(2).all(|w| w[1] - w[0] == first);
        self.tile_ptr.clear();
        self.tiles.clear();
        self.values.clear();
        self.tile_ptr.push(0);
        match self.block_size() {
            Some(1) => self.gather::<1>(lower, m, shift),
            Some(2) => self.gather::<2>(lower, m, shift),
            Some(3) => self.gather::<3>(lower, m, shift),
            Some(4) => self.gather::<4>(lower, m, shift),
            Some(5) => self.gather::<5>(lower, m, shift),
            Some(6) => self.gather::<6>(lower, m, shift),
            _ => self.gather_any(lower, m, shift),
        }
        self.index_upper();
        // Each block row's last tile is its diagonal one, factored in place of a copy.
        self.factors.clear();
        self.offsets.clear();
        for k in 0..self.starts.len() - 1 {
            let b = self.starts[k + 1] - self.starts[k];
            let (_, at) = self.tiles[self.tile_ptr[k + 1] - 1];
            let from = self.factors.len();
            self.offsets.push(from);
            self.factors.extend_from_slice(&self.values[at..at + b * b]);
            if !factor_block(&mut self.factors[from..], b, floor) {
                return false;
            }
        }
        for v in [
            &mut self.residual,
            &mut self.preconditioned,
            &mut self.direction,
            &mut self.product,
            &mut self.solution,
        ] {
            v.clear();
            v.resize(m, 0.0);
        }
        true
    }

    /// Solves `G x = b` for the matrix `G` of the last [`Self::prepare`], writing `x` over `b`,
    /// until `|b - G x| <= rel_tol |b|` (2-norm). False, with `b` untouched, when
    /// `max_iterations` do not get there.
    pub(crate) fn solve(&mut self, b: &mut [f64], rel_tol: f64, max_iterations: usize) -> bool {
        let target = rel_tol * dot(b, b).sqrt();
        self.iterations = 0;
        if target == 0.0 {
            return dot(b, b) == 0.0;
        }
        // From x = 0, whose residual is b.
        self.residual.copy_from_slice(b);
        self.solution.fill(0.0);
        self.precondition();
        self.direction.copy_from_slice(&self.preconditioned);
        let mut rz = dot(&self.residual, &self.preconditioned);
        while self.iterations < max_iterations {
            self.iterations += 1;
            self.tiled_product();
            let curvature = dot(&self.direction, &self.product);
            if !(curvature > 0.0 && rz.is_finite()) {
                return false;
            }
            let alpha = rz / curvature;
            axpy(&mut self.solution, alpha, &self.direction);
            axpy(&mut self.residual, -alpha, &self.product);
            if dot(&self.residual, &self.residual).sqrt() <= target {
                b.copy_from_slice(&self.solution);
                return true;
            }
            self.precondition();
            let rz_next = dot(&self.residual, &self.preconditioned);
            let beta = rz_next / rz;
            rz = rz_next;
            for (d, z) in self.direction.iter_mut().zip(&self.preconditioned) {
                *d = z + beta * *d;
            }
        }
        false
    }

    /// From [`PARALLEL_TILES`] tiles of one uniform size: the transposed index `upper` of the
    /// lower block triangle, and the block row that halves a product's tile reads.
    fn index_upper(&mut self) {
        self.upper_ptr.clear();
        self.upper.clear();
        self.split = 0;
        let nb = self.starts.len() - 1;
        if self.block_size().is_none() || self.tiles.len() < PARALLEL_TILES {
            return;
        }
        self.upper_ptr.resize(nb + 1, 0);
        for k in 0..nb {
            for &(l, _) in &self.tiles[self.tile_ptr[k]..self.tile_ptr[k + 1] - 1] {
                self.upper_ptr[l + 1] += 1;
            }
        }
        for k in 0..nb {
            self.upper_ptr[k + 1] += self.upper_ptr[k];
        }
        self.upper.resize(self.upper_ptr[nb], (0, 0));
        let mut next = self.upper_ptr.clone();
        for k in 0..nb {
            for &(l, at) in &self.tiles[self.tile_ptr[k]..self.tile_ptr[k + 1] - 1] {
                self.upper[next[l]] = (k, at);
                next[l] += 1;
            }
        }
        // Block row k reads its lower tiles and its upper ones.
        let total = self.tiles.len() + self.upper.len();
        let mut read = 0;
        self.split = (0..nb)
            .find(|&k| {
                read += self.tile_ptr[k + 1] - self.tile_ptr[k] + self.upper_ptr[k + 1]
                    - self.upper_ptr[k];
                2 * read >= total
            })
            .map_or(0, |k| k + 1)
            .min(nb - 1);
    }

    /// Every block's size, when all are the same and at most [`MAX_UNIFORM`].
    fn block_size(&self) -> Option<usize> {
        self.uniform.then(|| self.starts[1] - self.starts[0])
    }

    /// The tiles of `lower + shift I`, all `B x B`: each row of a tile is a contiguous run of
    /// `lower`'s row.
    fn gather<const B: usize>(&mut self, lower: &[f64], m: usize, shift: f64) {
        let nb = self.starts.len() - 1;
        for k in 0..nb {
            let from = k * B;
            // The block row's rows left of its diagonal tile.
            let rows: [&[f64]; B] =
                std::array::from_fn(|i| &lower[(from + i) * m..(from + i) * m + from]);
            for l in 0..k {
                let span = l * B..(l + 1) * B;
                if rows
                    .iter()
                    .any(|row| row[span.clone()].iter().any(|v| *v != 0.0))
                {
                    self.tiles.push((l, self.values.len()));
                    for row in &rows {
                        self.values.extend_from_slice(&row[span.clone()]);
                    }
                }
            }
            // The diagonal tile whole, read across the diagonal from the lower side.
            self.tiles.push((k, self.values.len()));
            for i in 0..B {
                for j in 0..B {
                    let v = lower[(from + i.max(j)) * m + from + i.min(j)];
                    self.values.push(if i == j { v + shift } else { v });
                }
            }
            self.tile_ptr.push(self.tiles.len());
        }
    }

    /// [`Self::gather`] for blocks of any sizes.
    fn gather_any(&mut self, lower: &[f64], m: usize, shift: f64) {
        let nb = self.starts.len() - 1;
        for k in 0..nb {
            let (row_from, row_to) = (self.starts[k], self.starts[k + 1]);
            for l in 0..=k {
                let (col_from, col_to) = (self.starts[l], self.starts[l + 1]);
                let at = self.values.len();
                for i in row_from..row_to {
                    for j in col_from..col_to {
                        let v = lower[i.max(j) * m + i.min(j)];
                        self.values.push(if i == j { v + shift } else { v });
                    }
                }
                // The diagonal tile is kept whatever it holds: it is the preconditioner's.
                if l == k || self.values[at..].iter().any(|v| *v != 0.0) {
                    self.tiles.push((l, at));
                } else {
                    self.values.truncate(at);
                }
            }
            self.tile_ptr.push(self.tiles.len());
        }
    }

    /// `product = G direction`, by the stored tiles of the lower block triangle.
    fn tiled_product(&mut self) {
        match self.block_size() {
            Some(1) => self.product_of::<1>(),
            Some(2) => self.product_of::<2>(),
            Some(3) => self.product_of::<3>(),
            Some(4) => self.product_of::<4>(),
            Some(5) => self.product_of::<5>(),
            Some(6) => self.product_of::<6>(),
            _ => self.product_any(),
        }
    }

    /// [`Self::tiled_product`] for tiles of `B x B`: sizes known, the loops unroll. Split in two
    /// block-row parts on two threads where [`Self::index_upper`] made the index.
    fn product_of<const B: usize>(&mut self) {
        if self.split > 0 {
            let tiles = Tiles {
                tile_ptr: &self.tile_ptr,
                tiles: &self.tiles,
                upper_ptr: &self.upper_ptr,
                upper: &self.upper,
                values: &self.values,
            };
            let v = &self.direction;
            let (first, second) = self.product.split_at_mut(self.split * B);
            rayon::join(
                || tiles.rows::<B>(0, v, first),
                || tiles.rows::<B>(self.split, v, second),
            );
            return;
        }
        uniform_product::<B>(
            &self.tile_ptr,
            &self.tiles,
            &self.values,
            &self.direction,
            &mut self.product,
        );
    }

    /// [`Self::tiled_product`] for tiles of any sizes.
    fn product_any(&mut self) {
        let (v, out) = (&self.direction, &mut self.product);
        out.fill(0.0);
        for k in 0..self.starts.len() - 1 {
            let (row_from, row_to) = (self.starts[k], self.starts[k + 1]);
            for &(l, at) in &self.tiles[self.tile_ptr[k]..self.tile_ptr[k + 1]] {
                let (col_from, col_to) = (self.starts[l], self.starts[l + 1]);
                let width = col_to - col_from;
                let block = &self.values[at..at + (row_to - row_from) * width];
                for (i, row) in (row_from..row_to).zip(block.chunks_exact(width)) {
                    out[i] += dot(row, &v[col_from..col_to]);
                    if l != k {
                        axpy(&mut out[col_from..col_to], v[i], row);
                    }
                }
            }
        }
    }

    /// `preconditioned = B^-1 residual`, block by block.
    fn precondition(&mut self) {
        self.preconditioned.copy_from_slice(&self.residual);
        if self.block_size() == Some(3) {
            let (factors, _) = self.factors.as_chunks::<9>();
            let (blocks, _) = self.preconditioned.as_chunks_mut::<3>();
            for (l, b) in factors.iter().zip(blocks) {
                solve_three(l, b);
            }
            return;
        }
        for k in 0..self.starts.len() - 1 {
            let (from, to) = (self.starts[k], self.starts[k + 1]);
            let b = to - from;
            let at = self.offsets[k];
            dense::cholesky_solve(
                &self.factors[at..at + b * b],
                b,
                &mut self.preconditioned[from..to],
            );
        }
    }
}

/// Tiles from which [`BlockCg`]'s products run on two threads (a crowded 100-robot swarm's
/// 1200 or more; a 16-robot swarm's few dozen stay on one).
const PARALLEL_TILES: usize = 512;

/// A uniform matrix's tiles, from below and from above the diagonal ([`BlockCg`]'s fields).
struct Tiles<'a> {
    tile_ptr: &'a [usize],
    tiles: &'a [(usize, usize)],
    upper_ptr: &'a [usize],
    upper: &'a [(usize, usize)],
    values: &'a [f64],
}

impl Tiles<'_> {
    /// `out = (G v)` on the block rows from `from` on, `out.len() / B` of them. Each entry sums
    /// its terms in the order [`uniform_product`] does (the row's own tiles, then the
    /// transposed ones below it by ascending block row, each of those summed on its own
    /// first), so the two are the same bit for bit.
    fn rows<const B: usize>(&self, from: usize, v: &[f64], out: &mut [f64]) {
        let (blocks, _) = out.as_chunks_mut::<B>();
        for (k, o) in (from..).zip(blocks) {
            let mut yk = [0.0; B];
            for &(l, at) in &self.tiles[self.tile_ptr[k]..self.tile_ptr[k + 1]] {
                let (tile, _) = self.values[at..at + B * B].as_chunks::<B>();
                let vl: [f64; B] = std::array::from_fn(|j| v[l * B + j]);
                for (i, row) in tile.iter().enumerate().take(B) {
                    for j in 0..B {
                        yk[i] += row[j] * vl[j];
                    }
                }
            }
            let mut sum = yk;
            for &(l, at) in &self.upper[self.upper_ptr[k]..self.upper_ptr[k + 1]] {
                let (tile, _) = self.values[at..at + B * B].as_chunks::<B>();
                let vl: [f64; B] = std::array::from_fn(|i| v[l * B + i]);
                let mut yl = [0.0; B];
                for (i, row) in tile.iter().enumerate().take(B) {
                    for j in 0..B {
                        yl[j] += row[j] * vl[i];
                    }
                }
                for (s, y) in sum.iter_mut().zip(yl) {
                    *s += y;
                }
            }
            *o = sum;
        }
    }
}

/// [`dense::cholesky_solve`] of a 3 x 3 factor, unrolled: the same operations in the same
/// order (its dot products of fewer than four terms are sums from zero), so the same bits, for
/// the block of every NdFeB robot of a swarm at every conjugate-gradient iteration.
#[inline]
fn solve_three(l: &[f64; 9], b: &mut [f64; 3]) {
    b[0] *= l[0];
    b[1] = (b[1] - (0.0 + l[3] * b[0])) * l[4];
    b[2] = (b[2] - (0.0 + l[6] * b[0] + l[7] * b[1])) * l[8];
    b[2] *= l[8];
    b[1] = (b[1] - l[7] * b[2]) * l[4];
    b[0] = (b[0] - l[3] * b[1] - l[6] * b[2]) * l[0];
}

/// Factors the row-major `b x b` symmetric `block` in place, as [`dense::cholesky_solve`] reads
/// it (reciprocal pivots on the diagonal); false where a pivot is at or below `floor` (or NaN):
/// the block is singular to working precision.
fn factor_block(block: &mut [f64], b: usize, floor: f64) -> bool {
    for i in 0..b {
        let diag = block[i * b + i] - dot(&block[i * b..i * b + i], &block[i * b..i * b + i]);
        if diag.partial_cmp(&floor) != Some(std::cmp::Ordering::Greater) {
            return false;
        }
        let inv = 1.0 / diag.sqrt();
        block[i * b + i] = inv;
        for r in i + 1..b {
            let (above, below) = block.split_at_mut(r * b);
            below[i] = (below[i] - dot(&below[..i], &above[i * b..i * b + i])) * inv;
        }
    }
    true
}

/// `out = G v` from the `B x B` tiles of `G`'s lower block triangle (see [`BlockCg`]'s
/// fields). Plain slices: through `&mut self` every store reloaded the vectors' pointers.
fn uniform_product<const B: usize>(
    tile_ptr: &[usize],
    tiles: &[(usize, usize)],
    values: &[f64],
    v: &[f64],
    out: &mut [f64],
) {
    out.fill(0.0);
    for k in 0..tile_ptr.len() - 1 {
        let row_from = k * B;
        let vk: [f64; B] = std::array::from_fn(|i| v[row_from + i]);
        let mut yk = [0.0; B];
        for &(l, at) in &tiles[tile_ptr[k]..tile_ptr[k + 1]] {
            let col_from = l * B;
            let (tile, _) = values[at..at + B * B].as_chunks::<B>();
            let vl: [f64; B] = std::array::from_fn(|j| v[col_from + j]);
            let mut yl = [0.0; B];
            for (i, row) in tile.iter().enumerate().take(B) {
                for j in 0..B {
                    yk[i] += row[j] * vl[j];
                    yl[j] += row[j] * vk[i];
                }
            }
            if l != k {
                for (o, y) in out[col_from..col_from + B].iter_mut().zip(yl) {
                    *o += y;
                }
            }
        }
        for (o, y) in out[row_from..row_from + B].iter_mut().zip(yk) {
            *o += y;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cholesky::Cholesky;
    use proptest::prelude::*;

    /// `out = (lower + shift I) v` for the row-major lower triangle `lower` of a symmetric `m x m`
    /// matrix: each row's part left of the diagonal is read once, as a dot product and an axpy.
    fn symmetric_product(lower: &[f64], m: usize, shift: f64, v: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        for a in 0..m {
            let row = &lower[a * m..a * m + a];
            out[a] += dot(row, &v[..a]) + (lower[a * m + a] + shift) * v[a];
            axpy(&mut out[..a], v[a], row);
        }
    }

    /// The lower triangle of a block-coupled SPD matrix: `blocks` robots of `b` rows each,
    /// strongly coupled within a block and weakly (`coupling`) to the next robots.
    fn coupled(seed: u64, blocks: usize, b: usize, coupling: f64) -> Vec<f64> {
        let m = blocks * b;
        let mut state = seed | 1;
        let mut next = || {
            // xorshift64*, enough for a test matrix.
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        // G = C C^T with C's columns "coils" that each touch one or two neighbouring blocks.
        let coils = 4 * m;
        let mut c = vec![0.0; m * coils];
        for i in 0..coils {
            let home = (i * blocks) / coils;
            for r in 0..b {
                c[(home * b + r) * coils + i] = next();
                if home + 1 < blocks {
                    c[((home + 1) * b + r) * coils + i] = coupling * next();
                }
            }
        }
        let mut lower = vec![0.0; m * m];
        for a in 0..m {
            for bb in 0..=a {
                lower[a * m + bb] = dot(
                    &c[a * coils..(a + 1) * coils],
                    &c[bb * coils..(bb + 1) * coils],
                );
            }
        }
        lower
    }

    proptest! {
        #[test]
        fn block_cg_gives_the_direct_solve(
            seed in any::<u64>(),
            blocks in 1usize..40,
            b in 1usize..5,
            coupling in 0.0f64..0.6,
        ) {
            let m = blocks * b;
            let lower = coupled(seed, blocks, b, coupling);
            let rhs: Vec<f64> = (0..m).map(|i| ((i * 7 + 3) % 11) as f64 - 5.0).collect();
            let shift = 1e-12;
            let mut direct = Cholesky::default();
            direct.factor(&lower, m, shift, 1e-300);
            let mut want = rhs.clone();
            direct.solve(&mut want);

            let starts: Vec<usize> = (0..blocks).map(|k| k * b).collect();
            let mut cg = BlockCg::default();
            prop_assert!(cg.prepare(&lower, m, shift, 1e-300, &starts));
            let mut got = rhs.clone();
            prop_assert!(cg.solve(&mut got, 1e-12, 10 * m));
            // The residual met the tolerance...
            let mut product = vec![0.0; m];
            symmetric_product(&lower, m, shift, &got, &mut product);
            let res: f64 = product.iter().zip(&rhs).map(|(p, r)| (p - r) * (p - r)).sum::<f64>().sqrt();
            prop_assert!(res <= 1e-12 * dot(&rhs, &rhs).sqrt() * (1.0 + 1e-9));
            // ...and the answer is the direct one.
            let scale = dense::max_abs(&want);
            for (g, w) in got.iter().zip(&want) {
                prop_assert!((g - w).abs() <= 1e-6 * scale, "{g} vs {w}");
            }
        }
    }

    /// The lower triangle of an SPD matrix of `blocks` 3 x 3 blocks, with each pair of blocks
    /// coupled with probability `density` (a swarm's Newton matrix in shape).
    fn scattered(seed: u64, blocks: usize, density: f64) -> Vec<f64> {
        let m = 3 * blocks;
        let mut state = seed | 1;
        let mut next = || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut lower = vec![0.0; m * m];
        for k in 0..blocks {
            for l in 0..k {
                if next() < density {
                    for i in 0..3 {
                        for j in 0..3 {
                            lower[(3 * k + i) * m + 3 * l + j] = next() - 0.5;
                        }
                    }
                }
            }
            // Diagonally dominant: every off-diagonal entry is below 1/2.
            for i in 0..3 {
                for j in 0..i {
                    lower[(3 * k + i) * m + 3 * k + j] = 0.1 * (next() - 0.5);
                }
                lower[(3 * k + i) * m + 3 * k + i] = 2.0 * m as f64;
            }
        }
        lower
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// The product on two threads sums every entry's terms as the one-thread product does.
        #[test]
        fn the_product_on_two_threads_is_the_serial_one(
            seed in any::<u64>(),
            blocks in 60usize..120,
            density in 0.1f64..0.5,
        ) {
            let m = 3 * blocks;
            let lower = scattered(seed, blocks, density);
            let starts: Vec<usize> = (0..blocks).map(|k| 3 * k).collect();
            let mut cg = BlockCg::default();
            prop_assert!(cg.prepare(&lower, m, 1e-9, 1e-300, &starts));
            prop_assert_eq!(cg.split > 0, cg.tiles.len() >= PARALLEL_TILES);
            prop_assume!(cg.split > 0);
            // Exact zeros and a negative zero among the entries.
            cg.direction = (0..m)
                .map(|i| match i % 17 {
                    0 => 0.0,
                    5 => -0.0,
                    _ => ((i * 7919) % 1000) as f64 / 300.0 - 1.5,
                })
                .collect();
            cg.tiled_product();
            let two = cg.product.clone();
            let mut one = vec![0.0; m];
            uniform_product::<3>(&cg.tile_ptr, &cg.tiles, &cg.values, &cg.direction, &mut one);
            prop_assert_eq!(
                two.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                one.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
            // And both are the matrix's product.
            let mut want = vec![0.0; m];
            symmetric_product(&lower, m, 1e-9, &cg.direction, &mut want);
            for (g, w) in two.iter().zip(&want) {
                prop_assert!((g - w).abs() <= 1e-12 * (1.0 + w.abs()) * m as f64);
            }
        }
    }

    proptest! {
        /// The unrolled 3 x 3 solve is the general one, bit for bit (signed zeros included).
        #[test]
        fn the_unrolled_block_solve_is_the_general_one(
            l in prop::array::uniform9(prop_oneof![Just(0.0), Just(-0.0), -10.0f64..10.0]),
            b in prop::array::uniform3(prop_oneof![Just(0.0), Just(-0.0), -10.0f64..10.0]),
        ) {
            let mut want = b;
            dense::cholesky_solve(&l, 3, &mut want);
            let mut got = b;
            solve_three(&l, &mut got);
            prop_assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits));
        }
    }

    #[test]
    fn a_singular_block_needs_the_direct_factor() {
        // Two rows that are one row twice: the block [[1, 1], [1, 1]] has a zero pivot.
        let lower = vec![1.0, 0.0, 1.0, 1.0];
        let mut cg = BlockCg::default();
        assert!(!cg.prepare(&lower, 2, 0.0, 1e-12, &[0]));
        assert!(cg.prepare(&lower, 2, 1e-3, 1e-12, &[0]));
    }

    #[test]
    fn too_few_iterations_leave_the_right_hand_side_alone() {
        let lower = coupled(7, 20, 3, 0.5);
        let m = 60;
        let mut cg = BlockCg::default();
        // One row per block: plain Jacobi, which takes more than two iterations here.
        assert!(cg.prepare(&lower, m, 0.0, 1e-300, &[]));
        let rhs: Vec<f64> = (0..m).map(|i| (i % 5) as f64 - 2.0).collect();
        let mut b = rhs.clone();
        assert!(!cg.solve(&mut b, 1e-12, 2));
        assert_eq!(b, rhs);
    }

    #[test]
    fn the_symmetric_product_reads_the_lower_triangle_as_the_whole_matrix() {
        // [[2, 1, 0], [1, 3, 4], [0, 4, 5]] in its lower triangle; junk above the diagonal.
        let lower = vec![2.0, 9.0, 9.0, 1.0, 3.0, 9.0, 0.0, 4.0, 5.0];
        let mut out = vec![0.0; 3];
        symmetric_product(&lower, 3, 0.5, &[1.0, 2.0, 3.0], &mut out);
        assert_eq!(out, vec![2.5 + 2.0, 1.0 + 7.0 + 12.0, 8.0 + 16.5]);
    }
}
