//! A tabulated actuation column: the force, torque and centroid field per ampere that one
//! axisymmetric coil geometry exerts on one rigidly magnetised body at one height above it, over
//! the body's offset from the coil axis and its heading. Built once per (coil geometry, magnet,
//! height) and shared by every identical coil, it replaces a face integral of a few hundred
//! field evaluations by a few dozen multiply-adds.
//!
//! Symmetry: turning the body and its offset together about the coil's axis turns the column
//! with them. With the centroid at distance rho from the axis in direction phi and the heading
//! theta, the column is `R(phi) c(rho, psi)` with `psi = theta - phi`, so the table holds c over
//! (rho, psi) only. c is periodic in psi with the period of the body's own symmetry about z (pi/2
//! for a square cuboid magnetised along z, pi for any cuboid magnetised along z, 2 pi else), and a
//! few Fourier harmonics over that period represent it to spectral accuracy. Each harmonic's
//! coefficient is a piecewise Chebyshev interpolant in rho on cells of uniform width near the
//! axis and geometrically graded beyond (the column varies on the scale of the distance to the
//! turns, which grows with rho); the cell is found from the bits of rho, as in the field tables.
//!
//! The samples are the error-controlled face integral ([`crate::actuation_every_coil`]'s) at a
//! tolerance of [`REFERENCE_TOLERANCE`]. The table's error is measured at build time against the
//! same integral at points between the samples (cell edges and centres, headings halfway between
//! the sampled ones, offsets in every direction), and the largest error times
//! [`COLUMN_TABLE_SAFETY`], plus the samples' own tolerance, is its bound; the actuation uses a
//! table only where that bound fits the call's allowance.

use std::f64::consts::TAU;
use std::time::Instant;

use magnav_core::{FieldError, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::adaptive::{Column, Parts, Reach, columns};
use crate::coil_set::CoilSet;
use crate::magnet::{Body, Magnet, MagnetPose};

/// Chebyshev coefficients per cell along rho.
const NR: usize = 8;
const _: () = assert!(
    NR == 8,
    "lookup's pairwise sum is written out for eight coefficients"
);
/// log2 of the number of rho cells per octave beyond the uniform cells (and of the number of
/// uniform cells).
const CELL_BITS: u32 = 4;
/// Headings sampled over one symmetry period (harmonics up to half this are represented).
const N_PSI: usize = 8;
/// Components of the column in the rotated frame (centroid on the +x axis): force x y z, torque x
/// y z, field x z (the field's y component is zero there: the coil is axisymmetric).
const N_COMP: usize = 8;
/// Largest number of rho cells (a memory and build-time cap).
const MAX_CELLS: usize = 400;

/// Tolerance of the face integrals the table is sampled from (relative to the column's own
/// size at each sample).
pub const REFERENCE_TOLERANCE: f64 = 1e-9;

/// The table's error bound is its largest measured error times this (plus the samples' own
/// tolerance).
pub const COLUMN_TABLE_SAFETY: f64 = 4.0;

/// A series whose coefficients in a cell are all below this times its group's largest sample is
/// dropped from that cell (its share is part of the measured error; on the seed robot the
/// bound is the same at 1e-8 as at 1e-11, with 13 instead of 17 series per cell).
const DROP_RELATIVE: f64 = 1e-9;

/// What building one column table cost and achieved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ColumnTableReport {
    /// Coils of the set that share this table.
    pub coils: usize,
    /// Cells along rho.
    pub cells: usize,
    /// Fourier-Chebyshev series kept in some cell (of 8 components times the harmonics).
    pub series: usize,
    /// Series per cell on average (a lookup's cost is linear in its cell's).
    pub mean_series_per_cell: f64,
    /// Order of the body's rotational symmetry about z the table exploits (psi period 2 pi / n).
    pub symmetry: u32,
    /// Largest distance from the coil axis the table covers, m.
    pub rho_max_m: f64,
    /// Bound on |force_table - force| per ampere, N/A.
    pub force_error_n_per_a: f64,
    /// Bound on |torque_table - torque| per ampere, N m/A.
    pub torque_error_nm_per_a: f64,
    /// Bound on |field_table - field| at the centroid per ampere, T/A.
    pub field_error_t_per_a: f64,
    /// Largest force column seen, N/A (the bounds are small against it).
    pub reference_force_n_per_a: f64,
    /// Face integrals evaluated to build and check the table.
    pub integrals: usize,
    /// Wall-clock build time, s.
    pub build_seconds: f64,
}

/// Bounds on a table's absolute error per ampere.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct ColumnError {
    pub force: f64,
    pub torque: f64,
    pub field: f64,
}

/// One series: which component, which harmonic (in units of the symmetry order), cos or sin.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Series {
    comp: usize,
    harmonic: usize,
    sine: bool,
}

/// Most series a cell can keep: every component's harmonics, cos and sin.
const MAX_SERIES: usize = N_COMP * N_PSI;

/// A cell's coefficient rows are padded to a multiple of this many series, so that the sum
/// over the series runs in whole SIMD lanes.
const LANES: usize = 4;

/// One rho cell's kept series (see [`ColumnTable::cell_values`] for the layout's reason).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Cell {
    /// Where the cell's Chebyshev coefficients start in [`ColumnTable::coefs`]: `NR` rows of
    /// `stride` values, row j holding every series' coefficient j (zeros past the last).
    coef_start: usize,
    /// Where the cell's series start in [`ColumnTable::trig`].
    series_start: usize,
    /// The cell's series count rounded up to [`LANES`].
    stride: usize,
    /// The series add to the components in order: series `comp_end[c - 1]..comp_end[c]`
    /// (from 0 for c = 0) to component c.
    comp_end: [u8; N_COMP],
}

/// One coil geometry's column on one magnet at one height (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct ColumnTable {
    /// The body and its magnetisation in the body frame the table was built for.
    body: Body,
    m_body: Vec3,
    /// Centroid height above the coil centre along its +z axis, m.
    height_m: f64,
    /// Below rho0: uniform cells of width rho0 / 2^CELL_BITS; beyond: 2^CELL_BITS per octave.
    /// Held as 1 / rho0 and 2^CELL_BITS / rho0, 1/m: a lookup multiplies where [`cell_of`]
    /// divides.
    inv_rho0: f64,
    inv_w0: f64,
    rho_max_m: f64,
    symmetry: u32,
    /// Every cell's coefficient rows, cell after cell ([`Cell::coef_start`]).
    coefs: Vec<f64>,
    /// Per series, cell after cell: where its harmonic's cos or sin sits in
    /// [`harmonics`]'s flat array (no branch on the kind in the lookup's loop).
    trig: Vec<u8>,
    /// The cells along rho.
    cell_list: Vec<Cell>,
    cells: usize,
    error: ColumnError,
    report: ColumnTableReport,
}

/// The rho cell of `rho` (its index, left edge and width).
#[inline]
fn cell_of(rho: f64, rho0: f64) -> (usize, f64, f64) {
    let per = 1usize << CELL_BITS;
    let w0 = rho0 / per as f64;
    if rho < rho0 {
        let i = ((rho / w0) as usize).min(per - 1);
        return (i, i as f64 * w0, w0);
    }
    let x = rho / rho0;
    let bits = x.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let m = ((bits >> (52 - CELL_BITS)) & (per as u64 - 1)) as usize;
    let scale = rho0 * f64::from_bits(((e + 1023) as u64) << 52);
    let width = scale / per as f64;
    (per + e as usize * per + m, scale + m as f64 * width, width)
}

/// [`cell_of`]'s cell of `rho` and rho's place in it on [-1, 1] (`inv_rho0 = 1 / rho0`,
/// `inv_w0 = 2^CELL_BITS / rho0`), by one product: the divisions were a third of a lookup's
/// critical path. In units of the cell width the offset into a uniform cell is `rho / w0 - i`;
/// beyond rho0, `x = rho / rho0 = 2^e (1 + f)` puts it in cell `m` (the top CELL_BITS bits of
/// f) of octave e, at `2^CELL_BITS (x 2^-e - 1) - m`, where the scaling by 2^-e and the
/// subtraction are exact.
#[inline]
fn cell_and_t(rho: f64, inv_rho0: f64, inv_w0: f64) -> (usize, f64) {
    let per = 1usize << CELL_BITS;
    let x = rho * inv_rho0;
    if x < 1.0 {
        let u = rho * inv_w0;
        let i = (u as usize).min(per - 1);
        return (i, 2.0 * (u - i as f64) - 1.0);
    }
    let bits = x.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let m = ((bits >> (52 - CELL_BITS)) & (per as u64 - 1)) as usize;
    // x 2^-e in [1, 2): the exponent field set to zero's.
    let mantissa = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
    let within = (mantissa - 1.0) * per as f64 - m as f64;
    (per + e as usize * per + m, 2.0 * within - 1.0)
}

/// The left edge and width of cell `i` (the inverse of [`cell_of`]).
fn cell_bounds(i: usize, rho0: f64) -> (f64, f64) {
    let per = 1usize << CELL_BITS;
    let w0 = rho0 / per as f64;
    if i < per {
        return (i as f64 * w0, w0);
    }
    let (e, m) = ((i - per) / per, (i - per) % per);
    let scale = rho0 * (1u64 << e) as f64;
    let width = scale / per as f64;
    (scale + m as f64 * width, width)
}

/// Chebyshev nodes of the first kind on [-1, 1].
fn cheb_nodes() -> [f64; NR] {
    std::array::from_fn(|j| (std::f64::consts::PI * (j as f64 + 0.5) / NR as f64).cos())
}

/// T_0 .. T_{NR-1} at t, by `T_{m+n} = 2 T_m T_n - T_{m-n}` from T_2 and T_3: three products
/// deep instead of the three-term recurrence's six (a lookup is latency-bound).
#[inline]
fn cheb_basis(t: f64) -> [f64; NR] {
    let t2 = 2.0 * t * t - 1.0;
    let t3 = 2.0 * t * t2 - t;
    [
        1.0,
        t,
        t2,
        t3,
        2.0 * t2 * t2 - 1.0,
        2.0 * t2 * t3 - t,
        2.0 * t3 * t3 - 1.0,
        2.0 * t3 * (2.0 * t2 * t2 - 1.0) - t,
    ]
}

/// The rotated-frame column at heading -psi from the one at psi, for a body magnetised along z
/// (`docs/physics.md`, "Column tables"). Reflecting the whole set-up across the x-z plane
/// (the centroid on +x) takes the body at psi to the body at -psi (a cuboid is its own mirror
/// image) and reverses both circulations, the coil's current and the magnet's along-z moment;
/// force and torque are bilinear in the two, so they are the reflected set-up's: the force a
/// polar vector (F_y changes sign), the torque an axial one (tau_x and tau_z do). The field
/// is linear in the current alone and axial, so its x and z components keep their signs.
fn mirror(c: &[f64; N_COMP]) -> [f64; N_COMP] {
    [c[0], -c[1], c[2], -c[3], c[4], -c[5], c[6], c[7]]
}

/// The body's rotational symmetry order about z that also keeps its magnetisation: 4 for a
/// square cuboid magnetised along z, 2 for any cuboid magnetised along z, 1 otherwise (a point
/// dipole magnetised along z has every order; 4 serves).
fn symmetry_order(body: &Body, m_body: Vec3) -> u32 {
    if m_body.x != 0.0 || m_body.y != 0.0 {
        return 1;
    }
    match *body {
        Body::PointDipole { .. } => 4,
        Body::Cuboid { size_body_m } if size_body_m.x == size_body_m.y => 4,
        Body::Cuboid { .. } => 2,
    }
}

impl ColumnTable {
    /// Builds the table of coil `coil` of `coils` (its axis must be +z) for `magnet` (its
    /// actuation magnetisation fixed in the body) with the centroid `height_m` above the coil
    /// centre, for offsets up to `rho_max_m` from the axis.
    pub(crate) fn build(
        coils: &CoilSet,
        coil: usize,
        magnet: &Magnet,
        height_m: f64,
        rho_max_m: f64,
    ) -> Result<Self, FieldError> {
        let start = Instant::now();
        if !(height_m.is_finite() && rho_max_m.is_finite() && rho_max_m > 0.0) {
            return Err(FieldError::InvalidGeometry {
                what: format!("column table at height {height_m} m out to {rho_max_m} m"),
            });
        }
        let single = coils.single(coil);
        let (frame, _, mp) = single.coils()[0].axial();
        if frame.axis_world() != Vec3::Z {
            return Err(FieldError::InvalidGeometry {
                what: format!("column table for coil {coil}, whose axis is not +z"),
            });
        }
        let center = frame.center_world();
        let body = *magnet.body();
        // The body magnetisation the actuation map assumes, read at heading zero.
        let m_body = magnet.actuation_magnetization_world(&MagnetPose::new(center, 0.0));
        let reference = magnet.clone().with_tolerance(REFERENCE_TOLERANCE)?;
        let symmetry = symmetry_order(&body, m_body);
        let period = TAU / f64::from(symmetry);
        let exact = |rho: f64, phi: f64, psi: f64| -> Result<Column, FieldError> {
            let heading = psi + phi;
            let offset = Vec3::new(rho * phi.cos(), rho * phi.sin(), height_m);
            let pose = MagnetPose::new(center + offset, heading);
            let m = pose.world_from_body() * m_body;
            let mut out = Column::default();
            columns(
                &single,
                &reference,
                &pose,
                m,
                |_| true,
                Reach::Every,
                Parts::ALL,
                &mut |_, c| {
                    out = *c;
                },
            )?;
            Ok(out)
        };
        // Near the axis the column varies on the scale of the gap between the body and the
        // turns; the uniform cells are a quarter of that wide (at least a micron).
        let half_z = match body {
            Body::Cuboid { size_body_m } => 0.5 * size_body_m.z,
            Body::PointDipole { .. } => 0.0,
        };
        let gap = (height_m.abs() - half_z).max(1e-6);
        let rho0 = (0.25 * gap * f64::from(1u32 << CELL_BITS)).max(mp.r_max.min(rho_max_m));
        let cells = cell_of(rho_max_m, rho0).0 + 1;
        if cells > MAX_CELLS {
            return Err(FieldError::InvalidGeometry {
                what: format!("column table of {cells} cells (over {MAX_CELLS})"),
            });
        }
        // Samples: per cell, NR Chebyshev nodes in rho times N_PSI headings over a period; the
        // cells on every core (each sample is computed alone: the table does not depend on the
        // threads).
        let nodes = cheb_nodes();
        // A body magnetised along z is its own mirror image across the plane through the coil's
        // axis and its centroid: the headings past half the period are mirror images of those
        // before it ([`mirror`]), and only N_PSI / 2 + 1 of the N_PSI need an integral.
        let mirrored = symmetry > 1;
        let per_cell: Vec<Vec<[f64; N_COMP]>> = (0..cells)
            .into_par_iter()
            .map(|cell| {
                let (lo, width) = cell_bounds(cell, rho0);
                let mut out = Vec::with_capacity(NR * N_PSI);
                for t in &nodes {
                    let rho = lo + 0.5 * width * (t + 1.0);
                    let first = out.len();
                    for m in 0..N_PSI {
                        if mirrored && m > N_PSI / 2 {
                            out.push(mirror(&out[first + N_PSI - m]));
                            continue;
                        }
                        let psi = period * m as f64 / N_PSI as f64;
                        let c = exact(rho, 0.0, psi)?;
                        out.push([
                            c.force.x, c.force.y, c.force.z, c.torque.x, c.torque.y, c.torque.z,
                            c.field.x, c.field.z,
                        ]);
                    }
                }
                Ok(out)
            })
            .collect::<Result<_, FieldError>>()?;
        let samples: Vec<[f64; N_COMP]> = per_cell.into_iter().flatten().collect();
        let mut integrals = if mirrored {
            cells * NR * (N_PSI / 2 + 1)
        } else {
            samples.len()
        };
        let group = |comp: usize| comp / 3;
        let mut scale = [0.0_f64; 3];
        for s in &samples {
            for comp in 0..N_COMP {
                scale[group(comp)] = scale[group(comp)].max(s[comp].abs());
            }
        }
        // Fourier in psi (DFT over the period), then Chebyshev in rho (DCT over the nodes).
        let harmonics = N_PSI / 2 + 1;
        let mut all = Vec::new();
        for comp in 0..N_COMP {
            for k in 0..harmonics {
                all.push(Series {
                    comp,
                    harmonic: k,
                    sine: false,
                });
                if k != 0 && k != N_PSI / 2 {
                    all.push(Series {
                        comp,
                        harmonic: k,
                        sine: true,
                    });
                }
            }
        }
        // The transforms' weights, computed once: [harmonic * m] as (cos, sin), and [k][j].
        let dft: Vec<(f64, f64)> = (0..harmonics * N_PSI)
            .map(|hm| {
                let angle = TAU * hm as f64 / N_PSI as f64;
                (angle.cos(), angle.sin())
            })
            .collect();
        let dct: [[f64; NR]; NR] = std::array::from_fn(|k| {
            std::array::from_fn(|j| {
                (std::f64::consts::PI * (k as f64) * (j as f64 + 0.5) / NR as f64).cos()
            })
        });
        let fourier = |cell: usize, j: usize, s: &Series| -> f64 {
            let mut acc = 0.0;
            for m in 0..N_PSI {
                let (cos, sin) = dft[s.harmonic * m];
                let w = if s.sine { sin } else { cos };
                acc += w * samples[(cell * NR + j) * N_PSI + m][s.comp];
            }
            let norm = if s.harmonic == 0 || s.harmonic == N_PSI / 2 {
                1.0
            } else {
                2.0
            };
            acc * norm / N_PSI as f64
        };
        let mut coefs_all = vec![0.0; cells * all.len() * NR];
        for cell in 0..cells {
            for (si, s) in all.iter().enumerate() {
                let values: [f64; NR] = std::array::from_fn(|j| fourier(cell, j, s));
                for k in 0..NR {
                    let mut acc = 0.0;
                    for (v, w) in values.iter().zip(&dct[k]) {
                        acc += v * w;
                    }
                    let norm = if k == 0 { 1.0 } else { 2.0 };
                    coefs_all[(cell * all.len() + si) * NR + k] = acc * norm / NR as f64;
                }
            }
        }
        // Keep, per cell, the series that matter there (near the axis every harmonic does; far
        // out only the lowest few), all below DROP_RELATIVE of their group's scale dropped.
        // `all` goes component by component, so each cell's kept series do too.
        let mut coefs = Vec::new();
        let mut trig = Vec::new();
        let mut cell_list = Vec::with_capacity(cells);
        let mut kept = vec![false; all.len()];
        for cell in 0..cells {
            let mut chosen = Vec::with_capacity(all.len());
            let mut comp_end = [0u8; N_COMP];
            for (si, s) in all.iter().enumerate() {
                let c = &coefs_all[(cell * all.len() + si) * NR..][..NR];
                let limit = DROP_RELATIVE * scale[group(s.comp)];
                if c.iter().any(|c| c.abs() > limit) {
                    kept[si] = true;
                    chosen.push(c);
                    // Below 2 (N_PSI / 2 + 1): it fits a byte.
                    trig.push((2 * s.harmonic + usize::from(s.sine)) as u8);
                }
                // At most MAX_SERIES (64) series: the counts fit a byte.
                comp_end[s.comp] = chosen.len() as u8;
            }
            let stride = chosen.len().div_ceil(LANES) * LANES;
            cell_list.push(Cell {
                coef_start: coefs.len(),
                series_start: trig.len() - chosen.len(),
                stride,
                comp_end,
            });
            for k in 0..NR {
                coefs.extend(chosen.iter().map(|c| c[k]));
                coefs.resize(coefs.len() + stride - chosen.len(), 0.0);
            }
        }
        let entries = trig.len();
        let series = kept.iter().filter(|&&k| k).count();
        let mut table = Self {
            body,
            m_body,
            height_m,
            inv_rho0: 1.0 / rho0,
            inv_w0: f64::from(1u32 << CELL_BITS) / rho0,
            rho_max_m,
            symmetry,
            coefs,
            trig,
            cell_list,
            cells,
            error: ColumnError::default(),
            report: ColumnTableReport {
                coils: 0,
                cells,
                series,
                mean_series_per_cell: 0.0,
                symmetry,
                rho_max_m,
                force_error_n_per_a: 0.0,
                torque_error_nm_per_a: 0.0,
                field_error_t_per_a: 0.0,
                reference_force_n_per_a: scale[0],
                integrals: 0,
                build_seconds: 0.0,
            },
        };
        // Check between the samples: each cell's edges and centre, headings halfway between the
        // sampled ones, the offset turned to a different direction each time.
        const CHECKS: [(f64, usize); 6] = [
            (0.0, 0),
            (0.0, N_PSI / 2 - 1),
            (0.5, 0),
            (0.5, N_PSI / 2 - 1),
            (1.0, 0),
            (1.0, N_PSI / 2 - 1),
        ];
        let table_ref = &table;
        let worst = (0..cells)
            .into_par_iter()
            .map(|cell| {
                let (lo, width) = cell_bounds(cell, rho0);
                let mut worst = [0.0_f64; 3];
                for (k, &(frac, m)) in CHECKS.iter().enumerate() {
                    let rho = (lo + frac * width).min(rho_max_m);
                    // The golden angle: the offset's directions never repeat.
                    let phi = ((cell * CHECKS.len() + k + 1) as f64 * 2.399_963_229_728_653) % TAU;
                    let psi = period * (m as f64 + 0.5) / N_PSI as f64;
                    let truth = exact(rho, phi, psi)?;
                    let (dx, dy) = (rho * phi.cos(), rho * phi.sin());
                    let (s, c) = (psi + phi).sin_cos();
                    let got = table_ref.lookup_unchecked(dx, dy, (c, s));
                    worst[0] = worst[0].max((got.force - truth.force).length());
                    worst[1] = worst[1].max((got.torque - truth.torque).length());
                    worst[2] = worst[2].max((got.field - truth.field).length());
                }
                Ok(worst)
            })
            .try_reduce(
                || [0.0; 3],
                |a, b| Ok([a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])]),
            )?;
        integrals += cells * CHECKS.len();
        table.error = ColumnError {
            force: COLUMN_TABLE_SAFETY * worst[0] + REFERENCE_TOLERANCE * scale[0],
            torque: COLUMN_TABLE_SAFETY * worst[1] + REFERENCE_TOLERANCE * scale[1],
            field: COLUMN_TABLE_SAFETY * worst[2] + REFERENCE_TOLERANCE * scale[2],
        };
        table.report.force_error_n_per_a = table.error.force;
        table.report.torque_error_nm_per_a = table.error.torque;
        table.report.field_error_t_per_a = table.error.field;
        table.report.integrals = integrals;
        table.report.mean_series_per_cell = entries as f64 / cells as f64;
        table.report.build_seconds = start.elapsed().as_secs_f64();
        Ok(table)
    }

    /// Whether this table serves `magnet` (same body, magnetisation along the table's) with its
    /// centroid `height_m` above the coil; the factor its columns scale by.
    pub(crate) fn serves(&self, body: &Body, m_body: Vec3, height_m: f64) -> Option<f64> {
        if *body != self.body || (height_m - self.height_m).abs() > 1e-12 {
            return None;
        }
        let n2 = self.m_body.length_squared();
        if n2 == 0.0 {
            return None;
        }
        let s = m_body.dot(self.m_body) / n2;
        ((m_body - s * self.m_body).length() <= 1e-12 * m_body.length()).then_some(s)
    }

    /// The table's error bounds per ampere (for a magnetisation `scale` times the table's).
    pub(crate) fn error(&self) -> ColumnError {
        self.error
    }

    /// Largest offset from the axis covered, m.
    pub(crate) fn rho_max_m(&self) -> f64 {
        self.rho_max_m
    }

    /// The build report.
    pub(crate) fn report(&self) -> ColumnTableReport {
        self.report
    }

    /// The column at offset (dx, dy) from the coil axis (coil frame = world axes), heading
    /// given as its (cos, sin); `None` beyond the table's reach.
    #[inline]
    pub(crate) fn lookup(&self, dx: f64, dy: f64, heading: (f64, f64)) -> Option<Column> {
        // No hypot: offsets are micrometres to centimetres, far from overflow.
        let rho = (dx * dx + dy * dy).sqrt();
        (rho <= self.rho_max_m).then(|| self.lookup_unchecked(dx, dy, heading))
    }

    /// [`ColumnTable::lookup`] without the reach check (the caller made it).
    pub(crate) fn lookup_unchecked(&self, dx: f64, dy: f64, heading: (f64, f64)) -> Column {
        let (rho, direction) = polar(dx, dy);
        let (cell, basis) = self.cell_basis(rho);
        let mut values = [0.0; MAX_SERIES];
        let n = self.cell_values(cell, &basis, &mut values);
        self.at_heading(&Radial { cell, direction }, &values[..n], heading)
    }

    /// The heading-free part of [`ColumnTable::lookup`] at offset (dx, dy): the cell, the
    /// offset's direction, and each of the cell's series summed at rho (appended to `values`).
    /// [`ColumnTable::at_heading`] finishes it for any heading, at a few multiply-adds per
    /// series instead of a Chebyshev sum.
    pub(crate) fn radial_into(&self, dx: f64, dy: f64, values: &mut Vec<f64>) -> Radial {
        let (rho, direction) = polar(dx, dy);
        let (cell, basis) = self.cell_basis(rho);
        let mut sums = [0.0; MAX_SERIES];
        let n = self.cell_values(cell, &basis, &mut sums);
        values.extend_from_slice(&sums[..n]);
        Radial { cell, direction }
    }

    /// The column of [`ColumnTable::radial_into`]'s offset at heading (cos, sin), from its
    /// `values`.
    pub(crate) fn at_heading(&self, r: &Radial, values: &[f64], heading: (f64, f64)) -> Column {
        let harmonics = harmonics(self.symmetry, r.direction, heading);
        let cell = &self.cell_list[r.cell];
        let trig = &self.trig[cell.series_start..][..values.len()];
        // Each component summed in a register, in the series' order (a running sum per
        // component through memory was a fifth of the lookup).
        let mut comp = [0.0; N_COMP];
        let mut start = 0;
        for (c, &end) in comp.iter_mut().zip(&cell.comp_end) {
            let end = usize::from(end);
            let mut acc = 0.0;
            for (v, t) in values[start..end].iter().zip(&trig[start..end]) {
                acc += v * harmonics[usize::from(*t)];
            }
            *c = acc;
            start = end;
        }
        rotate_out(&comp, r.direction)
    }

    /// Lower bounds on the lengths of the force, torque and field of
    /// [`ColumnTable::radial_into`]'s offset (from its `values`) that hold at every heading.
    /// Each rotated-frame component is its mean over the heading (the zeroth harmonic's
    /// series) plus its harmonics, each of which is at most the magnitude of its series'
    /// value; so a part is at least as long as its means' vector less the length of those
    /// magnitudes' sums. Turning the offset's frame to the world keeps lengths.
    pub(crate) fn heading_floor(&self, r: &Radial, values: &[f64]) -> [f64; 3] {
        let cell = &self.cell_list[r.cell];
        let trig = &self.trig[cell.series_start..][..values.len()];
        let (mut mean, mut spread) = ([0.0; N_COMP], [0.0; N_COMP]);
        let mut start = 0;
        for (c, &end) in cell.comp_end.iter().enumerate() {
            let end = usize::from(end);
            for (v, t) in values[start..end].iter().zip(&trig[start..end]) {
                // Index 0 of `harmonics` is the zeroth harmonic's 1.
                if *t == 0 {
                    mean[c] += v;
                } else {
                    spread[c] += v.abs();
                }
            }
            start = end;
        }
        let length = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        // Less a part in 10^12: the lookup's own rounding (a few ulps of its sums).
        let floor = |range: std::ops::Range<usize>| {
            ((length(&mean[range.clone()]) - length(&spread[range])) * (1.0 - 1e-12)).max(0.0)
        };
        [floor(0..3), floor(3..6), floor(6..N_COMP)]
    }

    /// Every series of cell `cell` summed at the Chebyshev `basis`, into `out`; returns their
    /// number. The coefficients are stored row by row (coefficient j of every series, then
    /// j + 1), so the sums run across the series in SIMD lanes; each series is summed pairwise
    /// in the same order as a series alone would be.
    #[inline]
    fn cell_values(&self, cell: usize, basis: &[f64; NR], out: &mut [f64; MAX_SERIES]) -> usize {
        let c = &self.cell_list[cell];
        let n = c.stride;
        let rows = &self.coefs[c.coef_start..][..NR * n];
        let row = |j: usize| &rows[j * n..][..n];
        let (r0, r1, r2, r3) = (row(0), row(1), row(2), row(3));
        let (r4, r5, r6, r7) = (row(4), row(5), row(6), row(7));
        let b = basis;
        for (e, o) in out[..n].iter_mut().enumerate() {
            *o = ((r0[e] * b[0] + r1[e] * b[1]) + (r2[e] * b[2] + r3[e] * b[3]))
                + ((r4[e] * b[4] + r5[e] * b[5]) + (r6[e] * b[6] + r7[e] * b[7]));
        }
        usize::from(c.comp_end[N_COMP - 1])
    }

    /// The cell of `rho` (clamped to the table) and the Chebyshev basis at rho in it.
    #[inline]
    fn cell_basis(&self, rho: f64) -> (usize, [f64; NR]) {
        let (cell, t) = cell_and_t(rho, self.inv_rho0, self.inv_w0);
        (cell.min(self.cells - 1), cheb_basis(t.clamp(-1.0, 1.0)))
    }
}

/// A lookup's heading-free part ([`ColumnTable::radial_into`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Radial {
    cell: usize,
    /// (cos, sin) of the offset's direction phi.
    direction: (f64, f64),
}

/// cos and sin of every represented harmonic k of psi = theta - phi (in units of the
/// `symmetry` order), by complex powers, from the offset's direction (cos, sin phi) and the
/// heading (cos, sin theta): cos k psi at 2 k, sin k psi at 2 k + 1.
#[inline]
fn harmonics(symmetry: u32, (cp, sp): (f64, f64), (ct, st): (f64, f64)) -> [f64; N_PSI + 2] {
    let (mut c1, mut s1) = (ct * cp + st * sp, st * cp - ct * sp);
    let mut n = symmetry;
    while n > 1 {
        (c1, s1) = (c1 * c1 - s1 * s1, 2.0 * c1 * s1);
        n /= 2;
    }
    // The third and fourth powers both from the square: two products deep, not three.
    let (c2, s2) = (c1 * c1 - s1 * s1, 2.0 * c1 * s1);
    let (c3, s3) = (c2 * c1 - s2 * s1, s2 * c1 + c2 * s1);
    let (c4, s4) = (c2 * c2 - s2 * s2, 2.0 * c2 * s2);
    const _: () = assert!(N_PSI == 8, "harmonics are written out up to the fourth");
    [1.0, 0.0, c1, s1, c2, s2, c3, s3, c4, s4]
}

/// rho and the direction (cos, sin phi) of the offset (dx, dy); +x on the axis.
#[inline]
fn polar(dx: f64, dy: f64) -> (f64, (f64, f64)) {
    // No hypot: offsets are micrometres to centimetres, far from overflow.
    let rho = (dx * dx + dy * dy).sqrt();
    let direction = if rho > 0.0 {
        let inv = 1.0 / rho;
        (dx * inv, dy * inv)
    } else {
        (1.0, 0.0)
    };
    (rho, direction)
}

/// The column from its rotated-frame components (centroid on +x), turned to the offset's
/// direction.
#[inline]
fn rotate_out(comp: &[f64; N_COMP], (cp, sp): (f64, f64)) -> Column {
    let turn = |x: f64, y: f64| (cp * x - sp * y, sp * x + cp * y);
    let (fx, fy) = turn(comp[0], comp[1]);
    let (tx, ty) = turn(comp[3], comp[4]);
    Column {
        force: Vec3::new(fx, fy, comp[2]),
        torque: Vec3::new(tx, ty, comp[5]),
        field: Vec3::new(cp * comp[6], sp * comp[6], comp[7]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The seed NdFeB robot's table over one seed microcoil at 275 um, out to 3 mm (built once).
    fn seed_table() -> &'static ColumnTable {
        static TABLE: std::sync::OnceLock<ColumnTable> = std::sync::OnceLock::new();
        TABLE.get_or_init(|| {
            let radii: Vec<f64> = (0..10)
                .map(|i| (150.0 - 14.0 * f64::from(i)) * 1e-6)
                .collect();
            let coil = CoilSet::spiral_array(1, 1, 500e-6, Vec3::ZERO, &radii).expect("coil");
            let robot = Magnet::cuboid(
                Vec3::new(300e-6, 300e-6, 250e-6),
                crate::magnet::Material::Hard {
                    magnetization_body_a_per_m: Vec3::new(0.0, 0.0, -5.1e4),
                },
            )
            .and_then(|m| m.with_tolerance(1e-4))
            .expect("robot");
            ColumnTable::build(&coil, 0, &robot, 275e-6, 3e-3).expect("table")
        })
    }

    /// The heading floors hold at every heading, and are close to the column itself (the
    /// square magnet's column varies with its heading by the fourth harmonic alone): for the
    /// force and the field within a few per cent over the turns and beyond them.
    #[test]
    fn heading_floors_hold_at_every_heading() {
        let t = seed_table();
        let mut unit = crate::test_rng::uniform(0x9e37_79b9_7f4a_7c15u64);
        let mut loosest = [1.0f64; 3];
        for _ in 0..400 {
            let (rho, phi) = (3e-3 * unit() * unit(), TAU * unit());
            let (dx, dy) = (rho * phi.cos(), rho * phi.sin());
            let mut values = Vec::new();
            let radial = t.radial_into(dx, dy, &mut values);
            let floor = t.heading_floor(&radial, &values);
            for k in 0..64 {
                let theta = TAU * f64::from(k) / 64.0 + 0.01 * unit();
                let col = t.at_heading(&radial, &values, (theta.cos(), theta.sin()));
                let lengths = [col.force.length(), col.torque.length(), col.field.length()];
                for g in 0..3 {
                    assert!(
                        floor[g] <= lengths[g],
                        "part {g} at rho {rho:e}, heading {theta}: floor {:e} above {:e}",
                        floor[g],
                        lengths[g]
                    );
                    if lengths[g] > 0.0 {
                        loosest[g] = loosest[g].min(floor[g] / lengths[g]);
                    }
                }
            }
        }
        println!("floor over length, least: {loosest:?}");
        assert!(loosest[0] > 0.9 && loosest[2] > 0.9, "{loosest:?}");
    }

    proptest! {
        /// The product formulas give the Chebyshev polynomials: T_k(cos a) = cos(k a).
        #[test]
        fn the_basis_is_the_chebyshev_polynomials(a in 0.0..std::f64::consts::PI) {
            let b = cheb_basis(a.cos());
            for (k, v) in b.iter().enumerate() {
                prop_assert!((v - (k as f64 * a).cos()).abs() <= 1e-14, "T_{k}: {v}");
            }
        }

        /// The harmonics are cos and sin of k n psi, psi = theta - phi, n the symmetry order.
        #[test]
        fn the_harmonics_are_those_of_the_relative_heading(
            phi in -10.0..10.0f64,
            theta in -10.0..10.0f64,
            n in prop::sample::select(vec![1u32, 2, 4]),
        ) {
            let trig = harmonics(n, (phi.cos(), phi.sin()), (theta.cos(), theta.sin()));
            for k in 0..=N_PSI / 2 {
                let angle = (k as f64) * f64::from(n) * (theta - phi);
                prop_assert!((trig[2 * k] - angle.cos()).abs() <= 1e-13, "cos {k}");
                prop_assert!((trig[2 * k + 1] - angle.sin()).abs() <= 1e-13, "sin {k}");
            }
        }
    }

    proptest! {
        /// The lookup's cell and place in it are [`cell_of`]'s, by products instead of
        /// quotients.
        #[test]
        fn a_lookup_finds_the_cell_of_its_offset(octave in -6.0..5.0f64, rho0 in 1e-4..1e-3f64) {
            let rho = rho0 * octave.exp2();
            let (cell, lo, width) = cell_of(rho, rho0);
            let (got, t) = cell_and_t(rho, 1.0 / rho0, f64::from(1u32 << CELL_BITS) / rho0);
            let want = 2.0 * (rho - lo) / width - 1.0;
            // A product may round across a cell edge: then both places are on that edge.
            if got == cell {
                prop_assert!((t - want).abs() <= 1e-12, "{t} against {want}");
            } else {
                prop_assert!(got + 1 == cell && want <= -1.0 + 1e-12 && t >= 1.0 - 1e-12
                    || cell + 1 == got && want >= 1.0 - 1e-12 && t <= -1.0 + 1e-12,
                    "cell {got} against {cell}: {t} against {want}");
            }
        }
    }

    #[test]
    fn cells_tile_the_axis_without_gaps() {
        let rho0 = 600e-6;
        let mut edge = 0.0;
        for i in 0..80 {
            let (lo, width) = cell_bounds(i, rho0);
            assert!(
                (lo - edge).abs() <= 1e-15,
                "cell {i} starts at {lo}, not {edge}"
            );
            for frac in [0.0, 0.3, 0.999] {
                let rho = lo + frac * width;
                let (j, lo2, w2) = cell_of(rho, rho0);
                assert_eq!(j, i, "rho {rho}");
                assert!((lo2 - lo).abs() <= 1e-15 && (w2 - width).abs() <= 1e-15);
            }
            edge = lo + width;
        }
    }
}
