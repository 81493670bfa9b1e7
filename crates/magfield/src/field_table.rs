//! A tabulated field for one axisymmetric coil geometry: piecewise Chebyshev fits of Q = B_r / r
//! and B_z over (w = r^2, z) in the coil's frame, built once and shared by every identical coil.
//!
//! Both scalars are even in r, so they are smooth functions of w and no square root is needed at
//! lookup. The w cells are graded geometrically (the field varies on the scale of the distance to
//! the turns, which grows with r) and located from the bits of w: for w >= w_min (a power of two)
//! the exponent and the top mantissa bits of the f64 are the cell index, 2^CELL_BITS cells per
//! octave. The z cells are uniform. Each cell holds an NW x NZ tensor Chebyshev interpolant; its
//! error is measured at build time against the exact closed form on a grid that includes the
//! cell's edges, cells that miss the target (near a turn) are left to the exact field, and the
//! largest error of the others times [`TABLE_ERROR_SAFETY`] is the table's bound on |B_table - B|.

use std::time::Instant;

use magnav_core::{FieldError, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::axisymmetric::Filament;
use crate::coil_set::CoilSet;
use crate::magnet::{Body, Magnet};

/// Chebyshev coefficients per cell along w (the lookup cost is linear in this).
const NW: usize = 6;
const _: () = assert!(
    NW == 6,
    "Slice::eval's Estrin scheme is written out for six coefficients"
);
/// Chebyshev coefficients per cell along z (only the per-slice collapse pays for these).
const NZ: usize = 8;
/// log2 of the number of w cells per octave of w.
const CELL_BITS: u32 = 3;
/// Largest number of cells a table may have (a memory and build-time cap).
const MAX_CELLS: usize = 20_000;

/// Cells whose measured error exceeds this times the largest |B| per ampere of the table are
/// *loose*: used only when the looser bound [`TableReport::loose_error_bound_t_per_a`] fits the
/// call's allowance, left to the exact field otherwise.
pub const TABLE_RELATIVE_ERROR: f64 = 2e-10;

/// Cells whose measured error exceeds this times the largest |B| per ampere of the table are
/// always left to the exact field.
pub const TABLE_LOOSE_RELATIVE_ERROR: f64 = 1e-9;

/// The table's error bound is its largest measured error (on a grid of (NW+1) x (NZ+1) points per
/// cell, edges included, where a Chebyshev interpolant's error peaks) times this.
pub const TABLE_ERROR_SAFETY: f64 = 4.0;

/// The region of one coil's own frame (axis = +z, centre at the origin) a field table covers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TableDomain {
    /// Lowest axial coordinate, m.
    pub z_min_m: f64,
    /// Highest axial coordinate, m (> `z_min_m`).
    pub z_max_m: f64,
    /// Largest distance from the axis, m.
    pub rho_max_m: f64,
}

impl TableDomain {
    /// A domain from its bounds.
    ///
    /// # Errors
    /// [`FieldError::NonFinite`] for non-finite bounds, [`FieldError::InvalidGeometry`] unless
    /// `z_min_m < z_max_m` and `rho_max_m > 0`.
    pub fn new(z_min_m: f64, z_max_m: f64, rho_max_m: f64) -> Result<Self, FieldError> {
        let d = Self {
            z_min_m,
            z_max_m,
            rho_max_m,
        };
        d.check()?;
        Ok(d)
    }

    /// The domain a planar robot (`magnet`, centroid heights `z_centroid_min_m ..=
    /// z_centroid_max_m` in the world, heading free) reaches over `coils`, for their +-z-facing
    /// coils: every node of the magnet's faces, with the robot anywhere within `margin_m` of the
    /// coils' footprint (nodes beyond fall back to the exact field).
    ///
    /// # Errors
    /// As [`TableDomain::new`]; [`FieldError::InvalidGeometry`] when no coil faces +-z.
    pub fn for_planar_robot(
        coils: &CoilSet,
        magnet: &Magnet,
        z_centroid_min_m: f64,
        z_centroid_max_m: f64,
        margin_m: f64,
    ) -> Result<Self, FieldError> {
        let (half_z, half_xy) = match *magnet.body() {
            Body::Cuboid { size_body_m } => {
                (0.5 * size_body_m.z, 0.5 * size_body_m.truncate().length())
            }
            Body::PointDipole { .. } => (0.0, 0.0),
        };
        let facing: Vec<(Vec3, f64)> = coils
            .coils()
            .iter()
            .filter_map(|c| {
                let (frame, _, _) = c.axial();
                let a = frame.axis_world();
                (a.x == 0.0 && a.y == 0.0).then_some((frame.center_world(), a.z.signum()))
            })
            .collect();
        if facing.is_empty() {
            return Err(FieldError::InvalidGeometry {
                what: "no coil faces +-z for a planar robot's field table".into(),
            });
        }
        let (mut z_lo, mut z_hi, mut span) = (f64::INFINITY, f64::NEG_INFINITY, 0.0_f64);
        for (c, sign) in &facing {
            for z in [z_centroid_min_m - half_z, z_centroid_max_m + half_z] {
                let z_coil = sign * (z - c.z);
                z_lo = z_lo.min(z_coil);
                z_hi = z_hi.max(z_coil);
            }
            for (d, _) in &facing {
                span = span.max((c.truncate() - d.truncate()).length());
            }
        }
        // A single height still needs a z interval: pad it by a micron either side.
        if z_hi - z_lo < 2e-6 {
            z_lo -= 1e-6;
            z_hi += 1e-6;
        }
        Self::new(z_lo, z_hi, span + half_xy + margin_m.max(0.0))
    }

    pub(crate) fn check(&self) -> Result<(), FieldError> {
        if !(self.z_min_m.is_finite() && self.z_max_m.is_finite() && self.rho_max_m.is_finite()) {
            return Err(FieldError::NonFinite {
                what: "field table domain".into(),
            });
        }
        if self.z_min_m >= self.z_max_m || self.rho_max_m <= 0.0 {
            return Err(FieldError::InvalidGeometry {
                what: format!("field table domain {self:?}"),
            });
        }
        Ok(())
    }
}

/// What building one table cost and achieved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TableReport {
    /// Coils of the set that share this table.
    pub coils: usize,
    /// Cells (w x z).
    pub cells: usize,
    /// Cells left to the exact field because their fit missed the target.
    pub exact_cells: usize,
    /// Bound on |B_table - B| per ampere over the tabulated cells but the loose ones, T/A.
    pub error_bound_t_per_a: f64,
    /// Cells between [`TABLE_RELATIVE_ERROR`] and [`TABLE_LOOSE_RELATIVE_ERROR`] of the
    /// reference field (a few, where the degree-5 fit in w is marginal).
    #[serde(default)]
    pub loose_cells: usize,
    /// Bound on |B_table - B| per ampere over every tabulated cell, loose ones included, T/A.
    #[serde(default)]
    pub loose_error_bound_t_per_a: f64,
    /// Largest |B| per ampere seen in the domain, T/A (the target is relative to it).
    pub reference_field_t_per_a: f64,
    /// Wall-clock build time, s.
    pub build_seconds: f64,
}

/// One coil geometry's tabulated (Q, B_z) per ampere.
#[derive(Debug, Clone)]
pub(crate) struct FieldTable {
    filaments: Vec<Filament>,
    w_min: f64,
    w_min_bits: u64,
    n_w: usize,
    /// (w0, 2 / (w1 - w0)) of each w cell: t = (w - w0) * scale - 1.
    w_cells: Vec<(f64, f64)>,
    z_lo: f64,
    inv_hz: f64,
    n_z: usize,
    /// Coefficients [Q, B_z][k (z)][j (w)] of cell iz * n_w + iw.
    coeffs: Vec<CellCoeffs>,
    /// The same per cell in the monomial basis of the local t along w, [k (z)][p (t^p)][Q, B_z]:
    /// a slice collapses a cell with NZ x NW x 2 contiguous multiply-adds.
    mono: Vec<[[[f64; 2]; NW]; NZ]>,
    exact: Vec<bool>,
    /// Cells that missed [`TABLE_RELATIVE_ERROR`] but met [`TABLE_LOOSE_RELATIVE_ERROR`].
    loose: Vec<bool>,
    error_bound: f64,
    loose_error_bound: f64,
    report: TableReport,
}

/// Chebyshev nodes of the first kind on [-1, 1].
fn cheb_nodes<const N: usize>() -> [f64; N] {
    std::array::from_fn(|i| (std::f64::consts::PI * (i as f64 + 0.5) / N as f64).cos())
}

/// T_0(t) .. T_{N-1}(t).
#[inline]
fn cheb_basis<const N: usize>(t: f64) -> [f64; N] {
    let mut out = [0.0; N];
    out[0] = 1.0;
    if N > 1 {
        out[1] = t;
    }
    for k in 2..N {
        out[k] = 2.0 * t * out[k - 1] - out[k - 2];
    }
    out
}

/// sum c_k T_k(t) (Clenshaw).
#[inline]
fn clenshaw<const N: usize>(c: &[f64; N], t: f64) -> f64 {
    let (mut b1, mut b2) = (0.0, 0.0);
    let t2 = 2.0 * t;
    for k in (1..N).rev() {
        let b0 = c[k] + t2 * b1 - b2;
        b2 = b1;
        b1 = b0;
    }
    c[0] + t * b1 - b2
}

/// One cell's Chebyshev coefficients: per scalar (Q, B_z), NZ rows of NW.
type CellCoeffs = [[[f64; NW]; NZ]; 2];

/// The interpolant with coefficients `c` at local coordinates (tw, tz).
fn eval_coeffs(c: &CellCoeffs, tw: f64, tz: f64) -> (f64, f64) {
    let bz: [f64; NZ] = cheb_basis(tz);
    let mut out = [0.0; 2];
    for (f, o) in out.iter_mut().enumerate() {
        let mut row = [0.0; NW];
        for (k, tk) in bz.iter().enumerate() {
            for j in 0..NW {
                row[j] += c[f][k][j] * tk;
            }
        }
        *o = clenshaw(&row, tw);
    }
    (out[0], out[1])
}

/// The largest power of two not above `x` (> 0, normal).
fn pow2_floor(x: f64) -> f64 {
    f64::from_bits(x.to_bits() & 0xfff0_0000_0000_0000)
}

impl FieldTable {
    /// Tabulates `filaments` (concentric, coplanar, at least one) over `domain`.
    pub(crate) fn build(filaments: &[Filament], domain: &TableDomain) -> Result<Self, FieldError> {
        domain.check()?;
        let start = Instant::now();
        let r_min = filaments
            .iter()
            .map(Filament::radius)
            .fold(f64::INFINITY, f64::min);
        if filaments.is_empty() || r_min.is_nan() || r_min <= 0.0 {
            return Err(FieldError::InvalidGeometry {
                what: "field table of a coil without turns".into(),
            });
        }
        let z_abs_min = if domain.z_min_m <= 0.0 && domain.z_max_m >= 0.0 {
            0.0
        } else {
            domain.z_min_m.abs().min(domain.z_max_m.abs())
        };
        // The first cell, [0, w_min], is as wide as the nearest singularity (a turn seen from
        // the axis, at least max(|z|, r_min) away) allows; z cells are a sixth of the height
        // above the turns, so each z interpolant's Bernstein ellipse clears the wires by far.
        let scale = z_abs_min.max(0.1 * r_min);
        let w_min = pow2_floor((0.25 * scale).powi(2));
        let w_max = domain.rho_max_m * domain.rho_max_m;
        let octaves = (w_max / w_min).log2().ceil().max(0.0) as usize;
        let n_w = 1 + (octaves << CELL_BITS);
        let height = domain.z_max_m - domain.z_min_m;
        let hz_target = (z_abs_min.max(0.1 * r_min)) / 5.0;
        let n_z = ((height / hz_target).ceil() as usize).max(1);
        if n_w * n_z > MAX_CELLS {
            return Err(FieldError::InvalidGeometry {
                what: format!(
                    "field table of {n_w} x {n_z} cells over {domain:?} (too close to the turns)"
                ),
            });
        }
        let sub = (1u64 << CELL_BITS) as f64;
        let w_cells: Vec<(f64, f64)> = (0..n_w)
            .map(|iw| {
                let (w0, w1) = if iw == 0 {
                    (0.0, w_min)
                } else {
                    let j = iw - 1;
                    let base = w_min * f64::from(2u32).powi((j >> CELL_BITS) as i32);
                    let s = (j & ((1 << CELL_BITS) - 1)) as f64;
                    (base * (1.0 + s / sub), base * (1.0 + (s + 1.0) / sub))
                };
                (w0, 2.0 / (w1 - w0))
            })
            .collect();
        let hz = height / n_z as f64;
        let mut table = Self {
            filaments: filaments.to_vec(),
            w_min,
            w_min_bits: w_min.to_bits(),
            n_w,
            w_cells,
            z_lo: domain.z_min_m,
            inv_hz: 1.0 / hz,
            n_z,
            coeffs: vec![[[[0.0; NW]; NZ]; 2]; n_w * n_z],
            mono: Vec::new(),
            exact: vec![false; n_w * n_z],
            loose: vec![false; n_w * n_z],
            error_bound: 0.0,
            loose_error_bound: 0.0,
            report: TableReport {
                coils: 0,
                cells: n_w * n_z,
                exact_cells: 0,
                error_bound_t_per_a: 0.0,
                loose_cells: 0,
                loose_error_bound_t_per_a: 0.0,
                reference_field_t_per_a: 0.0,
                build_seconds: 0.0,
            },
        };
        // Each cell is fitted alone, so the cells go on every core and the table does not depend
        // on the threads.
        let table_ref = &table;
        let fits: Vec<(CellCoeffs, Option<(f64, f64)>)> = (0..n_w * n_z)
            .into_par_iter()
            .map(|cell| table_ref.fit_cell(cell % n_w, cell / n_w))
            .collect();
        let mut errors = vec![0.0_f64; n_w * n_z];
        let mut b_ref = 0.0_f64;
        for (cell, (coeffs, fit)) in fits.into_iter().enumerate() {
            table.coeffs[cell] = coeffs;
            match fit {
                Some((err, b)) => {
                    errors[cell] = err;
                    b_ref = b_ref.max(b);
                }
                None => table.exact[cell] = true,
            }
        }
        let to_monomial = monomial_from_chebyshev();
        table.mono = table
            .coeffs
            .iter()
            .map(|c| {
                let mut m = [[[0.0; 2]; NW]; NZ];
                for (f, cf) in c.iter().enumerate() {
                    for (k, ck) in cf.iter().enumerate() {
                        for (j, cj) in ck.iter().enumerate() {
                            for (p, o) in m[k].iter_mut().enumerate() {
                                o[f] += cj * to_monomial[j][p];
                            }
                        }
                    }
                }
                m
            })
            .collect();
        let target = TABLE_RELATIVE_ERROR * b_ref;
        let loose_target = TABLE_LOOSE_RELATIVE_ERROR * b_ref;
        let (mut worst, mut worst_loose) = (0.0_f64, 0.0_f64);
        for (cell, &err) in errors.iter().enumerate() {
            if table.exact[cell] || err.is_nan() || err > loose_target {
                table.exact[cell] = true;
                continue;
            }
            worst_loose = worst_loose.max(err);
            if err > target {
                table.loose[cell] = true;
            } else {
                worst = worst.max(err);
            }
        }
        table.error_bound = TABLE_ERROR_SAFETY * worst;
        table.loose_error_bound = TABLE_ERROR_SAFETY * worst_loose;
        table.report.exact_cells = table.exact.iter().filter(|e| **e).count();
        table.report.loose_cells = table.loose.iter().filter(|e| **e).count();
        table.report.error_bound_t_per_a = table.error_bound;
        table.report.loose_error_bound_t_per_a = table.loose_error_bound;
        table.report.reference_field_t_per_a = b_ref;
        table.report.build_seconds = start.elapsed().as_secs_f64();
        Ok(table)
    }

    /// (w, z) of local coordinates (tw, tz) in cell (iw, iz).
    fn point(&self, iw: usize, iz: usize, tw: f64, tz: f64) -> (f64, f64) {
        let (w0, scale) = self.w_cells[iw];
        let w = w0 + (tw + 1.0) / scale;
        let z = self.z_lo + (iz as f64 + 0.5 * (tz + 1.0)) / self.inv_hz;
        (w, z)
    }

    /// Fits cell (iw, iz): its coefficients (zero if a node lies on a turn) and its measured
    /// error and largest |B|, or `None` if a node or check point lies on a turn.
    fn fit_cell(&self, iw: usize, iz: usize) -> (CellCoeffs, Option<(f64, f64)>) {
        let mut c = [[[0.0; NW]; NZ]; 2];
        let fit = self.fit_cell_into(iw, iz, &mut c);
        (c, fit)
    }

    /// [`FieldTable::fit_cell`] into `c`, which keeps what was written when a point fails.
    fn fit_cell_into(&self, iw: usize, iz: usize, c: &mut CellCoeffs) -> Option<(f64, f64)> {
        let tw: [f64; NW] = cheb_nodes();
        let tz: [f64; NZ] = cheb_nodes();
        let mut values = [[[0.0; NW]; NZ]; 2];
        for (a, &z_t) in tz.iter().enumerate() {
            for (b, &w_t) in tw.iter().enumerate() {
                let (w, z) = self.point(iw, iz, w_t, z_t);
                let (q, bz) = Filament::sum_field_parts(&self.filaments, w.sqrt(), z)?;
                values[0][a][b] = q;
                values[1][a][b] = bz;
            }
        }
        let basis_w: [[f64; NW]; NW] = std::array::from_fn(|b| cheb_basis(tw[b]));
        let basis_z: [[f64; NZ]; NZ] = std::array::from_fn(|a| cheb_basis(tz[a]));
        for f in 0..2 {
            for k in 0..NZ {
                for j in 0..NW {
                    let mut s = 0.0;
                    for a in 0..NZ {
                        for b in 0..NW {
                            s += values[f][a][b] * basis_z[a][k] * basis_w[b][j];
                        }
                    }
                    let norm = (if k == 0 { 1.0 } else { 2.0 }) * (if j == 0 { 1.0 } else { 2.0 });
                    c[f][k][j] = s * norm / (NZ * NW) as f64;
                }
            }
        }
        // Check on the extrema of T_N (edges included), where the interpolation error peaks.
        let mut err = 0.0_f64;
        let mut b_max = 0.0_f64;
        for m in 0..=NZ {
            let z_t = (std::f64::consts::PI * m as f64 / NZ as f64).cos();
            for n in 0..=NW {
                let w_t = (std::f64::consts::PI * n as f64 / NW as f64).cos();
                let (w, z) = self.point(iw, iz, w_t, z_t);
                let r = w.sqrt();
                let (q, bz) = Filament::sum_field_parts(&self.filaments, r, z)?;
                let (tq, tbz) = eval_coeffs(c, w_t, z_t);
                err = err.max((r * (tq - q)).hypot(tbz - bz));
                b_max = b_max.max((r * q).hypot(bz));
            }
        }
        Some((err, b_max))
    }

    /// The interpolant of cell (iw, iz) at local coordinates (tw, tz).
    fn eval_cell(&self, iw: usize, iz: usize, tw: f64, tz: f64) -> (f64, f64) {
        eval_coeffs(&self.coeffs[iz * self.n_w + iw], tw, tz)
    }

    /// The w cell of `w` (>= 0), or `None` outside the table.
    #[inline]
    fn w_cell(&self, w: f64) -> Option<usize> {
        if w < self.w_min {
            return (w >= 0.0).then_some(0);
        }
        // w >= w_min, a power of two: the difference of the bit patterns counts sub-octaves.
        let j = ((w.to_bits() - self.w_min_bits) >> (52 - CELL_BITS)) as usize + 1;
        (j < self.n_w).then_some(j)
    }

    /// The z cell of `z` and its local coordinate, or `None` outside the table.
    #[inline]
    fn z_cell(&self, z: f64) -> Option<(usize, f64)> {
        let s = (z - self.z_lo) * self.inv_hz;
        if !(s >= 0.0 && s <= self.n_z as f64) {
            return None;
        }
        let iz = (s as usize).min(self.n_z - 1);
        Some((iz, 2.0 * (s - iz as f64) - 1.0))
    }

    /// Whether cell `cell` is left to the exact field (loose cells too unless `loose`).
    #[inline]
    fn declines(&self, cell: usize, loose: bool) -> bool {
        self.exact[cell] || (!loose && self.loose[cell])
    }

    /// (Q, B_z) per ampere at (w = r^2, z) from the table, or `None` where it does not apply
    /// (outside the domain, or a cell left to the exact field; loose cells serve only if `loose`).
    pub(crate) fn lookup(&self, w: f64, z: f64, loose: bool) -> Option<(f64, f64)> {
        let (iz, tz) = self.z_cell(z)?;
        let iw = self.w_cell(w)?;
        if self.declines(iz * self.n_w + iw, loose) {
            return None;
        }
        let (w0, scale) = self.w_cells[iw];
        Some(self.eval_cell(iw, iz, (w - w0) * scale - 1.0, tz))
    }

    /// Bound on |B_table - B| per ampere wherever the table applies, T/A (with its loose cells
    /// if `loose`).
    pub(crate) fn error_bound(&self, loose: bool) -> f64 {
        if loose {
            self.loose_error_bound
        } else {
            self.error_bound
        }
    }

    pub(crate) fn filaments(&self) -> &[Filament] {
        &self.filaments
    }

    pub(crate) fn report(&self) -> TableReport {
        self.report
    }

    /// A slice of the table at height `z`, collapsed lazily cell by cell (loose cells serve only
    /// if `loose`).
    pub(crate) fn slice(&self, z: f64, loose: bool) -> Slice<'_> {
        let (iz, tzk) = match self.z_cell(z) {
            Some((iz, tz)) => (Some(iz), cheb_basis(tz)),
            None => (None, [0.0; NZ]),
        };
        Slice {
            table: self,
            z_bits: z.to_bits(),
            loose,
            iz,
            tzk,
            cells: if iz.is_some() {
                self.w_cells
                    .iter()
                    .map(|&(w0, scale)| SliceCell {
                        state: CellState::Pending,
                        w0,
                        scale,
                        coeffs: [[0.0; 2]; NW],
                    })
                    .collect()
            } else {
                Vec::new()
            },
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum CellState {
    Pending,
    Ready,
    Exact,
}

/// The table at one height: each w cell's z interpolant evaluated once, leaving a 1D Chebyshev
/// series in w per cell (every node of a horizontal face, for every coil of an array, shares it).
#[derive(Debug)]
pub(crate) struct Slice<'a> {
    table: &'a FieldTable,
    z_bits: u64,
    loose: bool,
    iz: Option<usize>,
    tzk: [f64; NZ],
    /// One per w cell: what a lookup reads, side by side.
    cells: Vec<SliceCell>,
}

/// One w cell of a [`Slice`].
#[derive(Debug, Clone, Copy)]
struct SliceCell {
    state: CellState,
    /// The cell's lower w and 2 / width: t = (w - w0) * scale - 1.
    w0: f64,
    scale: f64,
    /// Monomial coefficients in the cell's local t, (Q, B_z) pairs.
    coeffs: [[f64; 2]; NW],
}

/// m[j][p]: the coefficient of t^p in T_j(t) (small integers, exact; degree 5 coefficients stay
/// below 2^5, so the change of basis costs at most a few bits).
fn monomial_from_chebyshev() -> [[f64; NW]; NW] {
    let mut m = [[0.0; NW]; NW];
    m[0][0] = 1.0;
    if NW > 1 {
        m[1][1] = 1.0;
    }
    for j in 2..NW {
        for p in 0..NW {
            let shifted = if p > 0 { 2.0 * m[j - 1][p - 1] } else { 0.0 };
            m[j][p] = shifted - m[j - 2][p];
        }
    }
    m
}

impl Slice<'_> {
    /// (Q, B_z) per ampere at w = r^2 on this slice, or `None` where the table does not apply.
    #[inline]
    pub(crate) fn eval(&mut self, w: f64) -> Option<(f64, f64)> {
        let iz = self.iz?;
        let iw = self.table.w_cell(w)?;
        let cell = self.cells.get(iw)?;
        let cell = match cell.state {
            CellState::Ready => cell,
            CellState::Exact => return None,
            CellState::Pending => {
                if !self.collapse(iz, iw) {
                    return None;
                }
                &self.cells[iw]
            }
        };
        let t = (w - cell.w0) * cell.scale - 1.0;
        // Estrin on the (Q, B_z) pairs: three dependent steps instead of Clenshaw's five.
        let c = &cell.coeffs;
        let t2 = t * t;
        let pair = |a: [f64; 2], b: [f64; 2]| [a[0] + t * b[0], a[1] + t * b[1]];
        let (p0, p1, p2) = (pair(c[0], c[1]), pair(c[2], c[3]), pair(c[4], c[5]));
        let hi = [p1[0] + t2 * p2[0], p1[1] + t2 * p2[1]];
        Some((p0[0] + t2 * hi[0], p0[1] + t2 * hi[1]))
    }
}

impl Slice<'_> {
    /// Collapses w cell `iw` at this height (first use only, so kept out of `eval`'s hot path);
    /// false if the cell is left to the exact field.
    #[cold]
    #[inline(never)]
    fn collapse(&mut self, iz: usize, iw: usize) -> bool {
        let cell = iz * self.table.n_w + iw;
        let (table, tzk) = (self.table, self.tzk);
        let slot = &mut self.cells[iw];
        if table.declines(cell, self.loose) {
            slot.state = CellState::Exact;
            return false;
        }
        let out = &mut slot.coeffs;
        *out = [[0.0; 2]; NW];
        for (mk, tk) in table.mono[cell].iter().zip(&tzk) {
            for (o, m) in out.iter_mut().zip(mk) {
                o[0] += m[0] * tk;
                o[1] += m[1] * tk;
            }
        }
        slot.state = CellState::Ready;
        true
    }
}

/// The slices of one [`columns`](crate::adaptive) call, found by table and exact height.
#[derive(Debug, Default)]
pub(crate) struct SliceCache<'a> {
    slices: Vec<(usize, Slice<'a>)>,
    last: usize,
}

impl<'a> SliceCache<'a> {
    /// The slice of table `id` (`table`) at height `z`, made on first use (loose cells serve
    /// only if `loose`).
    #[inline]
    pub(crate) fn get(
        &mut self,
        id: usize,
        table: &'a FieldTable,
        z: f64,
        loose: bool,
    ) -> &mut Slice<'a> {
        let bits = z.to_bits();
        let hit = |(i, s): &(usize, Slice<'a>)| *i == id && s.z_bits == bits && s.loose == loose;
        if !self.slices.get(self.last).is_some_and(hit) {
            self.last = match self.slices.iter().position(hit) {
                Some(k) => k,
                None => {
                    self.slices.push((id, table.slice(z, loose)));
                    self.slices.len() - 1
                }
            };
        }
        &mut self.slices[self.last].1
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn chebyshev_helpers_reproduce_polynomials() {
        // 3 T_0 - 2 T_1 + 0.5 T_3 at t: T_3 = 4 t^3 - 3 t.
        let c = [3.0, -2.0, 0.0, 0.5];
        for t in [-1.0, -0.3, 0.0, 0.7, 1.0] {
            let direct = 3.0 - 2.0 * t + 0.5 * (4.0 * t * t * t - 3.0 * t);
            assert!((clenshaw(&c, t) - direct).abs() < 1e-14);
            let b: [f64; 4] = cheb_basis(t);
            assert!((b[3] - (4.0 * t * t * t - 3.0 * t)).abs() < 1e-14);
        }
        assert_eq!(pow2_floor(3.0), 2.0);
        assert_eq!(pow2_floor(0.3), 0.25);
    }

    fn seed() -> Vec<Filament> {
        (0..10)
            .map(|i| Filament::new((24.0 + 14.0 * f64::from(i)) * 1e-6, 1.0))
            .collect()
    }

    fn seed_table() -> &'static FieldTable {
        static T: std::sync::OnceLock<FieldTable> = std::sync::OnceLock::new();
        T.get_or_init(|| {
            FieldTable::build(&seed(), &TableDomain::new(150e-6, 400e-6, 3e-3).unwrap()).unwrap()
        })
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// The build-time bound holds at random points (not the check grid), for the 2D lookup
        /// and for the collapsed slices the face integrals use.
        #[test]
        fn table_is_within_its_bound_of_the_closed_form(
            rho in 0.0f64..3e-3, z in 150e-6f64..400e-6, loose in proptest::bool::ANY
        ) {
            let t = seed_table();
            let w = rho * rho;
            let (q, bz) = Filament::sum_field_parts(&seed(), rho, z).unwrap();
            let bound = t.error_bound(loose);
            // Cells left to the exact field decline; everywhere else the bound must hold.
            let Some((tq, tbz)) = t.lookup(w, z, loose) else {
                proptest::prop_assert!(t.slice(z, loose).eval(w).is_none());
                return Ok(());
            };
            let err = (rho * (tq - q)).hypot(tbz - bz);
            proptest::prop_assert!(err <= bound, "{err:e} > {bound:e}");
            let (sq, sbz) = t.slice(z, loose).eval(w).unwrap();
            let err = (rho * (sq - q)).hypot(sbz - bz);
            proptest::prop_assert!(err <= bound, "slice {err:e} > {bound:e}");
            // And the bound is meaningful: far below the field itself near the coil.
            proptest::prop_assert!(bound < 1e-8 * t.report().reference_field_t_per_a);
        }
    }

    #[test]
    fn outside_the_domain_the_table_declines() {
        let t = seed_table();
        for loose in [false, true] {
            assert!(t.lookup(1e-8, 100e-6, loose).is_none());
            assert!(t.lookup(1e-8, 401e-6, loose).is_none());
            assert!(t.lookup(9.1e-6 * 2.0, 200e-6, loose).is_none());
            assert!(t.lookup(f64::NAN, 200e-6, loose).is_none());
            assert!(t.slice(100e-6, loose).eval(1e-8).is_none());
        }
        let r = t.report();
        assert!(r.exact_cells * 100 < r.cells, "{r:?}");
        assert!(r.build_seconds < 1.0, "{r:?}");
    }

    #[test]
    fn bit_located_cells_contain_their_points() {
        let f: Vec<Filament> = (0..10)
            .map(|i| Filament::new((24.0 + 14.0 * f64::from(i)) * 1e-6, 1.0))
            .collect();
        let t = FieldTable::build(&f, &TableDomain::new(125e-6, 400e-6, 2e-3).unwrap()).unwrap();
        for k in 0..2000 {
            let w = (k as f64 * 1.37e-6).powi(2);
            if let Some(iw) = t.w_cell(w) {
                let (w0, scale) = t.w_cells[iw];
                let tw = (w - w0) * scale - 1.0;
                assert!((-1.0..=1.0 + 1e-12).contains(&tw), "w {w} cell {iw} t {tw}");
            } else {
                assert!(w >= 4e-6 * 0.99, "{w}");
            }
        }
    }
}
