//! Error-controlled actuation columns: for every coil, the cheapest source model and surface rule
//! that keep its force, torque and field within the magnet's tolerance.
//!
//! A uniformly magnetised body needs B only on its surface: F = sum over faces of (M.n) times the
//! integral of B, and the torque about the centroid is the same with r x B (divergence theorem on
//! (M.grad) B and on (M.grad)(r x B) = M x B + r x (M.grad) B). Faces with M.n = 0 drop out, so a
//! magnet magnetised along one body axis needs two faces, each a 2D Gauss-Legendre rule.
//!
//! Each coil is represented, cheapest first, by its point dipole, by one filament with its dipole
//! and l = 3 moments, or exactly (every turn), the first whose multipole remainder bound
//! ([`Multipole::remainder`]) meets half the error allowance. Each face rule's order per axis
//! comes from the Gauss-Legendre estimate K rho^(-2n): the source's singularities (its wires, or
//! the dipole's centre) lie at least delta from the face, so along a face edge of half-length a
//! the integrand is analytic inside the Bernstein ellipse of rho = t + sqrt(1 + t^2), t = delta / a
//! (its points are all within a sinh(eta) = delta of the edge), and K = |M.n| A B_max bounds the
//! face's share with |B| <= mu0 sum |N_i| R_i / (2 delta^2) (Biot-Savart).
//!
//! The allowance is the tolerance times the largest column's force, torque and field, estimated
//! from the exact field at the centroid for coils near the magnet and the dipole's elsewhere,
//! divided by [`SCALE_SAFETY`].

use magnav_core::{FieldError, FieldSample, Vec3, units::MU0};

use crate::axisymmetric::Filament;
use crate::circular_loop::on_wire;
use crate::coil_set::CoilSet;
use std::cell::Cell;
use std::sync::Arc;

use crate::column_table::{ColumnTable, Radial};
use crate::cutoff::{Extent, Triple, threshold};
use crate::dipole::dipole_field;
use crate::dipole::point_model;
use crate::field_table::{FieldTable, SliceCache};
use crate::frame::CoilFrame;
use crate::magnet::{Body, Magnet, MagnetPose};
use crate::multipole::{FarParams, dipole_b};
use crate::quadrature::{MAX_ORDER, cached_rule};

/// The largest-column scales are divided by this before they set the allowance: they come from a
/// point-dipole estimate, which can over-state the near field's force by a factor of two or so.
pub const SCALE_SAFETY: f64 = 4.0;

/// One coil's column: force (N/A), torque about the centroid (N m/A) and centroid field (T/A).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Column {
    pub force: Vec3,
    pub torque: Vec3,
    pub field: Vec3,
}

/// How a coil's field is evaluated.
#[derive(Debug, Clone, Copy)]
enum Source<'a> {
    /// Sum over these filaments (all the coil's, or its one equivalent filament).
    Filaments(&'a [Filament]),
    /// A point dipole of this world moment per ampere at the coil centre.
    Dipole(Vec3),
    /// The coil's field table (id, table, whether its loose cells serve), exact where the table
    /// does not apply.
    Table(usize, &'a FieldTable, bool),
}

/// One face of the cuboid that carries magnetic charge (M.n != 0).
#[derive(Debug, Clone, Copy)]
struct Face {
    center_world: Vec3,
    axes_world: [Vec3; 2],
    half_m: [f64; 2],
    /// (M.n) times the face area, A m.
    charge: f64,
}

fn cuboid_faces(half_body_m: Vec3, pose: &MagnetPose, m_world: Vec3) -> Vec<Face> {
    let rot = pose.world_from_body();
    let m_body = rot.transpose() * m_world;
    let axes = [rot.x_axis, rot.y_axis, rot.z_axis];
    let mut faces = Vec::with_capacity(6);
    for k in 0..3 {
        if m_body[k] == 0.0 {
            continue;
        }
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        let area = 4.0 * half_body_m[i] * half_body_m[j];
        for sign in [1.0, -1.0] {
            faces.push(Face {
                center_world: pose.p_world + sign * half_body_m[k] * axes[k],
                axes_world: [axes[i], axes[j]],
                half_m: [half_body_m[i], half_body_m[j]],
                charge: sign * m_body[k] * area,
            });
        }
    }
    faces
}

/// A lower bound on the distance from `face` to the circles of radii in [r_lo, r_hi] about the
/// axis of `frame` in its plane: the face's axial gap and radial gap, whichever is larger in
/// quadrature. Zero when they may touch.
fn face_distance(face: &Face, frame: &CoilFrame, r_lo: f64, r_hi: f64) -> f64 {
    let axis = frame.axis_world();
    let d = face.center_world - frame.center_world();
    let along = d.dot(axis);
    let perp = (d - along * axis).length();
    let (mut ext_along, mut ext_perp) = (0.0, 0.0);
    for (e, h) in face.axes_world.iter().zip(face.half_m) {
        let c = e.dot(axis);
        ext_along += h * c.abs();
        ext_perp += h * (1.0 - c * c).max(0.0).sqrt();
    }
    let z_gap = (along.abs() - ext_along).max(0.0);
    let radial_gap = ((perp - ext_perp).max(0.0) - r_hi)
        .max(r_lo - (perp + ext_perp))
        .max(0.0);
    z_gap.hypot(radial_gap)
}

/// The estimate K rho^(-2n) misses the constant of the Bernstein bound, which matters for the
/// lowest orders (the midpoint rule on a 1/r^3 integrand errs by about 8 (a / 2 delta)^2 K); the
/// estimate is multiplied by `QUAD_SAFETY / n`.
const QUAD_SAFETY: f64 = 16.0;

/// The smallest Gauss-Legendre order n with `k` (QUAD_SAFETY / n) rho^(-2n) <= `allow` along an
/// edge of half-length `half_m` whose integrand's singularities are at least `delta_m` away.
fn rule_order(k: f64, allow: f64, delta_m: f64, half_m: f64) -> usize {
    // NaN inputs fall through to the safe ends: order 1 only for a zero (or NaN) weight.
    if k.is_nan() || k <= 0.0 || allow == f64::INFINITY {
        return 1;
    }
    if delta_m.is_nan() || delta_m <= 0.0 || allow.is_nan() || allow <= 0.0 {
        return MAX_ORDER;
    }
    let t = delta_m / half_m;
    let rho = t + (1.0 + t * t).sqrt();
    // k (QUAD_SAFETY / n) rho^(-2n) falls monotonically in n: step n up from 1 with products
    // (no ln / exp, which cost as much as the table lookups of a far coil's face).
    let inv_rho2 = 1.0 / (rho * rho);
    let mut decay = 1.0;
    for n in 1..MAX_ORDER {
        decay *= inv_rho2;
        if k * QUAD_SAFETY / n as f64 * decay <= allow {
            return n;
        }
    }
    MAX_ORDER
}

/// B per ampere of `source` at `p_world`.
#[inline]
fn source_b(
    source: Source<'_>,
    frame: &CoilFrame,
    p_world: Vec3,
    coil: usize,
) -> Result<Vec3, FieldError> {
    match source {
        Source::Dipole(moment) => Ok(dipole_b(moment, p_world - frame.center_world())),
        Source::Filaments(filaments) => {
            // The filaments share one frame: transform the point once, sum the two scalars.
            let p = frame.coil_from_world(p_world);
            let r = crate::axisymmetric::cylinder_radius(p.x, p.y);
            let (q, bz) = Filament::sum_field_parts(filaments, r, p.z)
                .ok_or_else(|| on_wire(coil, p_world))?;
            Ok(frame.vector_to_world(Vec3::new(p.x * q, p.y * q, bz)))
        }
        Source::Table(_, table, loose) => {
            let p = frame.coil_from_world(p_world);
            let w = p.x * p.x + p.y * p.y;
            let (q, bz) = match table.lookup(w, p.z, loose) {
                Some(parts) => parts,
                None => Filament::sum_field_parts(table.filaments(), w.sqrt(), p.z)
                    .ok_or_else(|| on_wire(coil, p_world))?,
            };
            Ok(frame.vector_to_world(Vec3::new(p.x * q, p.y * q, bz)))
        }
    }
}

/// B and gradient per ampere of `source` at `p_world`.
fn source_sample(
    source: Source<'_>,
    frame: &CoilFrame,
    p_world: Vec3,
    coil: usize,
) -> Result<FieldSample, FieldError> {
    match source {
        Source::Dipole(moment) => dipole_field(moment, p_world - frame.center_world()),
        Source::Table(_, table, _) => {
            source_sample(Source::Filaments(table.filaments()), frame, p_world, coil)
        }
        Source::Filaments(filaments) => {
            let p = frame.coil_from_world(p_world);
            let r = crate::axisymmetric::cylinder_radius(p.x, p.y);
            let sum =
                Filament::sum_parts(filaments, r, p.z).ok_or_else(|| on_wire(coil, p_world))?;
            let (b, grad) = sum.cartesian(p.x, p.y, r);
            let (b, grad) = frame.field_to_world(b, grad);
            Ok(FieldSample { b, grad })
        }
    }
}

/// The error allowances (absolute) for every column's force, torque and field.
#[derive(Debug, Clone, Copy)]
struct Allowance {
    force: f64,
    torque: f64,
    field: f64,
}

impl Allowance {
    /// Whether errors of at most `bound` (force, torque, field) fit this allowance.
    fn covers(&self, bound: &Self) -> bool {
        bound.force <= self.force && bound.torque <= self.torque && bound.field <= self.field
    }

    fn from_scales(scales: Scales, tol: f64) -> Self {
        Self {
            force: allowance(scales.force, tol),
            torque: allowance(scales.torque, tol),
            field: allowance(scales.field, tol),
        }
    }
}

fn allowance(scale: f64, tol: f64) -> f64 {
    if scale > 0.0 {
        tol * scale / SCALE_SAFETY
    } else {
        // Every column is zero (no magnetisation): there is nothing to be relative to.
        f64::INFINITY
    }
}

/// Which coils [`columns`] integrates in full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Reach {
    /// Every wanted coil (the scales from every coil too): the reference.
    Every,
    /// Only coils the point model cannot certify; the rest from the point model, or zero
    /// ([`crate::cutoff`]), found through the set's spatial index.
    Cutoff,
}

/// The parts of a column a caller reads. The error control and the cutoff serve these alone:
/// an unread part gets an infinite allowance, so it neither sets the distance out to which
/// coils are integrated in full nor keeps a far coil from being zero. A coil's field and torque
/// fall like the cube of the distance and its force like the fourth power, so a map of the force
/// alone reaches far fewer coils (on the 32 x 32 array at 1e-4: 88 near coils and 1020 within
/// reach for all three parts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Parts {
    /// Force (N/A).
    pub force: bool,
    /// Centroid field (T/A).
    pub field: bool,
    /// Torque about the centroid (N m/A).
    pub torque: bool,
    /// Of the torque, its component about the world's z axis alone (a robot in the plane
    /// turns about z only): its far-field bounds drop the part of M x B that a vertical moment
    /// does not have ([`Extent::planar_torque`]). The allowance stays the whole torque's (the
    /// tolerance times the largest torque column), so that component is as accurate as before;
    /// the torque's x and y components are unspecified.
    pub planar_torque: bool,
}

impl Parts {
    /// Every part.
    pub(crate) const ALL: Self = Self {
        force: true,
        field: true,
        torque: true,
        planar_torque: false,
    };

    /// `allow` with every unread part unlimited.
    fn relax_allowance(self, allow: Allowance) -> Allowance {
        let t = self.relax(Triple {
            force: allow.force,
            field: allow.field,
            torque: allow.torque,
        });
        Allowance {
            force: t.force,
            torque: t.torque,
            field: t.field,
        }
    }

    /// `t` with every unread part unlimited.
    fn relax(self, t: Triple) -> Triple {
        let keep = |on: bool, v: f64| if on { v } else { f64::INFINITY };
        Triple {
            force: keep(self.force, t.force),
            field: keep(self.field, t.field),
            torque: keep(self.torque, t.torque),
        }
    }
}

/// A finite pose and magnetisation, as every column evaluation needs.
fn check_input(pose: &MagnetPose, m_world: Vec3) -> Result<(), FieldError> {
    pose.check()?;
    if !m_world.is_finite() {
        return Err(FieldError::NonFinite {
            what: "magnetisation".into(),
        });
    }
    Ok(())
}

/// Every coil's column at `pose` for magnetisation `m_world` from the column tables, as
/// [`columns`] takes them on a small all-tabled set, with their split at the heading
/// ([`TabledSplit`]); `None` where [`columns`] would not take every column from a table.
///
/// # Errors
/// As [`columns`].
pub(crate) fn tabled_columns(
    coils: &CoilSet,
    magnet: &Magnet,
    pose: &MagnetPose,
    m_world: Vec3,
) -> Result<Option<(TabledSplit, Vec<Column>)>, FieldError> {
    check_input(pose, m_world)?;
    if !coils.has_column_tables() {
        return Ok(None);
    }
    let q = TableQuery::of(magnet, pose, m_world);
    let Some(split) = TabledSplit::new(coils, pose.p_world, &q) else {
        return Ok(None);
    };
    Ok(split
        .columns(q.m_body, q.heading, magnet.tolerance())
        .map(|cols| (split, cols)))
}

/// The columns of `split` at `pose`, which differs from the split's only in the heading
/// (`None` when the centroid differs, or as [`tabled_columns`]).
///
/// # Errors
/// As [`columns`].
pub(crate) fn turned_columns(
    split: &TabledSplit,
    magnet: &Magnet,
    pose: &MagnetPose,
    m_world: Vec3,
) -> Result<Option<Vec<Column>>, FieldError> {
    check_input(pose, m_world)?;
    if pose.p_world != split.served.p_world || *magnet.body() != split.served.body {
        return Ok(None);
    }
    let q = TableQuery::of(magnet, pose, m_world);
    Ok(split.columns(q.m_body, q.heading, magnet.tolerance()))
}

/// What a column table needs to know of the magnet (`crate::column_table`).
#[derive(Debug, Clone, Copy)]
struct TableQuery {
    body: Body,
    m_body: Vec3,
    /// (cos, sin) of the heading.
    heading: (f64, f64),
}

impl TableQuery {
    fn of(magnet: &Magnet, pose: &MagnetPose, m_world: Vec3) -> Self {
        Self {
            body: *magnet.body(),
            m_body: pose.world_from_body().transpose() * m_world,
            heading: (pose.heading_rad.cos(), pose.heading_rad.sin()),
        }
    }
}

/// What every coil's full column shares: the pose, the charged faces, the allowances.
struct Setup<'a> {
    /// Set when the coils have column tables.
    tabled: Option<TableQuery>,
    coils: &'a CoilSet,
    p: Vec3,
    moment: Vec3,
    faces: Vec<Face>,
    rho_mag: f64,
    allow: Allowance,
    total_charge: f64,
    /// [`serving_table`]'s last answer for this magnet.
    served: ServedCache,
}

/// Running maxima of the column scales (force, torque, field).
#[derive(Debug, Clone, Copy, Default)]
struct Scales {
    force: f64,
    torque: f64,
    field: f64,
}

impl Scales {
    fn add(&mut self, s: &FieldSample, moment: Vec3) {
        self.force = self.force.max((s.grad * moment).length());
        self.torque = self.torque.max(moment.cross(s.b).length());
        self.field = self.field.max(s.b.length());
    }
}

/// The columns of the coils `wanted` for magnetisation `m_world` (A/m), each within the
/// magnet's tolerance times the largest column (force, torque and field separately), handed to
/// `emit` as (coil, column); coils never emitted are zero (no buffer of every column: a far
/// coil's is written once, where the caller wants it). Coils not wanted may be emitted too,
/// where their columns came at no cost (every column of an all-tabled set). Only the `parts`
/// are held to the tolerance (the others of an emitted column are unspecified).
#[allow(clippy::too_many_arguments)]
pub(crate) fn columns(
    coils: &CoilSet,
    magnet: &Magnet,
    pose: &MagnetPose,
    m_world: Vec3,
    wanted: impl Fn(usize) -> bool,
    reach: Reach,
    parts: Parts,
    emit: &mut impl FnMut(usize, &Column),
) -> Result<(), FieldError> {
    columns_recording(
        coils, magnet, pose, m_world, wanted, reach, parts, emit, None, None,
    )
}

/// [`columns`] with [`Reach::Cutoff`] on a set with column tables, its allowances set from
/// bounds that hold at every heading ([`ColumnTable::heading_floor`]), and the emitted
/// columns' heading-free parts recorded in the returned split: every decision of the cutoff
/// then depends on the centroid and the magnetisation alone, so the columns at another
/// heading are those of the split turned ([`CutoffSplit::turn`]), bit for bit what this
/// evaluation gives there. The allowances are at most [`columns`]'s (each scale is a floor of
/// the column it stands for), so the columns meet the same guarantee.
///
/// The cutoff's reach does not depend on which coils are `wanted` either: every coil it
/// reaches gets in `known_coils` whether it is wanted (its column is then emitted, or zero), and
/// the caller's entries for the coils it never reaches, zero whatever drives them, are left.
///
/// # Errors
/// As [`columns`].
#[allow(clippy::too_many_arguments)]
pub(crate) fn heading_free_columns(
    coils: &CoilSet,
    magnet: &Magnet,
    pose: &MagnetPose,
    m_world: Vec3,
    wanted: impl Fn(usize) -> bool,
    parts: Parts,
    emit: &mut impl FnMut(usize, &Column),
    known_coils: &mut [bool],
) -> Result<CutoffSplit, FieldError> {
    let mut split = CutoffSplit {
        p_world: pose.p_world,
        m_world,
        tables: Vec::new(),
        emitted: 0,
        // A swarm robot's near coils: some hundred, a dozen series each.
        tabled: Vec::with_capacity(128),
        values: Vec::with_capacity(2048),
        turnable: coils.has_column_tables(),
    };
    columns_recording(
        coils,
        magnet,
        pose,
        m_world,
        wanted,
        Reach::Cutoff,
        parts,
        emit,
        Some(&mut split),
        Some(known_coils),
    )?;
    Ok(split)
}

/// [`columns`], recording the cutoff's columns into `split` and the coils it reaches into
/// `known_coils` ([`heading_free_columns`]).
#[allow(clippy::too_many_arguments)]
fn columns_recording(
    coils: &CoilSet,
    magnet: &Magnet,
    pose: &MagnetPose,
    m_world: Vec3,
    wanted: impl Fn(usize) -> bool,
    reach: Reach,
    parts: Parts,
    emit: &mut impl FnMut(usize, &Column),
    mut split: Option<&mut CutoffSplit>,
    known_coils: Option<&mut [bool]>,
) -> Result<(), FieldError> {
    check_input(pose, m_world)?;
    let p = pose.p_world;
    let moment = m_world * magnet.volume_m3();
    let (faces, rho_mag) = match *magnet.body() {
        Body::Cuboid { size_body_m } => (
            cuboid_faces(0.5 * size_body_m, pose, m_world),
            (0.5 * size_body_m).length(),
        ),
        Body::PointDipole { .. } => (Vec::new(), 0.0),
    };
    let total_charge: f64 = faces.iter().map(|f| f.charge.abs()).sum();
    let tol = magnet.tolerance();
    let tabled = coils
        .has_column_tables()
        .then(|| TableQuery::of(magnet, pose, m_world));
    let mut setup = Setup {
        tabled,
        coils,
        p,
        moment,
        faces,
        rho_mag,
        allow: parts.relax_allowance(Allowance::from_scales(Scales::default(), tol)),
        total_charge,
        served: ServedCache::default(),
    };
    let mut slices = SliceCache::default();
    match reach {
        Reach::Every => {
            // Scales: the exact centroid field of coils that may be in the near field, the
            // dipole's else.
            let mut near = vec![None; coils.len()];
            let mut scales = Scales::default();
            for (i, coil) in coils.coils().iter().enumerate() {
                let (frame, _, mp) = coil.axial();
                let r = p - frame.center_world();
                let s = if r.length() < 2.0 * (mp.r_max + rho_mag) {
                    let s = coil.field_indexed(p, i)?;
                    near[i] = Some(s);
                    s
                } else {
                    dipole_field(coil.moment_per_ampere(), r)?
                };
                scales.add(&s, moment);
            }
            setup.allow = parts.relax_allowance(Allowance::from_scales(scales, tol));
            for (i, known) in near.into_iter().enumerate() {
                if wanted(i) {
                    emit(i, &setup.full_column(i, known, &mut slices)?);
                }
            }
            // Every coil is reached: known exactly where wanted.
            if let Some(known_coils) = known_coils {
                for (i, slot) in known_coils.iter_mut().enumerate() {
                    *slot = wanted(i);
                }
            }
            Ok(())
        }
        Reach::Cutoff => {
            if let Some(q) = tabled.filter(|_| coils.len() <= ALL_TABLED_MAX_COILS)
                && let Some(cols) = all_tabled(coils, p, &q, tol)
            {
                // Every column came from its table whether wanted or not: all are handed on.
                for (i, col) in cols.iter().enumerate() {
                    emit(i, col);
                }
                if let Some(split) = split.as_deref_mut() {
                    // Not recorded: `TabledSplit` turns these.
                    split.turnable = false;
                }
                if let Some(known_coils) = known_coils {
                    known_coils.fill(true);
                }
                return Ok(());
            }
            cutoff_columns(
                &mut setup,
                magnet,
                (m_world, tol, parts),
                wanted,
                &mut slices,
                emit,
                (split, known_coils),
            )
        }
    }
}

/// [`Reach::Cutoff`]: the coils near the magnet in full, the rest from the point model where
/// its bound fits, zero where the column's own bound does, and never visited beyond that.
fn cutoff_columns<'a>(
    setup: &mut Setup<'a>,
    magnet: &Magnet,
    (m_world, tol, parts): (Vec3, f64, Parts),
    wanted: impl Fn(usize) -> bool,
    slices: &mut SliceCache<'a>,
    emit: &mut impl FnMut(usize, &Column),
    (mut split, mut known_coils): (Option<&mut CutoffSplit>, Option<&mut [bool]>),
) -> Result<(), FieldError> {
    let (coils, p, rho_mag, moment) = (setup.coils, setup.p, setup.rho_mag, setup.moment);
    let index = coils.index();
    let worst = index.worst();
    let extent = if parts.planar_torque {
        Extent::of(magnet, m_world).planar_torque(magnet, m_world)
    } else {
        Extent::of(magnet, m_world)
    }
    .above_coil_plane(index.plane_z().map(|z0| p.z - z0));
    // The scale set: coils that may be in the near field (as for `Reach::Every`), or at least
    // the nearest. The largest columns are theirs; a scale from fewer coils is only smaller, so
    // the allowances only tighter.
    let mut scale_set = Vec::new();
    index.within(p, 2.0 * (worst.r_max + rho_mag), &mut scale_set);
    if scale_set.is_empty() {
        scale_set.extend(index.nearest(p));
    }
    // A coil the cutoff reaches is known where it is wanted (its column is emitted, or zero);
    // the others are left as the caller set them.
    let mut reach_coil = |i: usize| {
        if let Some(slot) = known_coils.as_deref_mut().and_then(|k| k.get_mut(i)) {
            *slot = wanted(i);
        }
    };
    for &(i, _) in &scale_set {
        reach_coil(i);
    }
    let mut known = Vec::with_capacity(scale_set.len());
    // Tabled scale-set columns, with their bounds (and with a split their entries): used
    // again below where the bound fits.
    let mut known_tabled: Vec<(usize, Column, Allowance, Option<TabledEntry>)> =
        Vec::with_capacity(scale_set.len());
    let mut scales = Scales::default();
    for &(i, _) in &scale_set {
        // A tabled column is the column itself (to its bound), a better scale than the
        // centroid estimate and a fraction of its cost.
        if let (Some(q), Some(sp)) = (setup.tabled, split.as_deref_mut())
            && let Some((col, bound, entry)) =
                split_lookup(coils, i, p, &q, None, &setup.served, sp)
        {
            // Heading-free: the scale is the largest floor over every heading.
            sp.raise_to_floor(&mut scales, &col, &entry);
            known_tabled.push((i, col, bound, Some(entry)));
            continue;
        }
        if split.is_none()
            && let Some(q) = setup.tabled
            && let Some((_, t, factor)) = serving_table(coils, i, p, &q, &setup.served)
            && let Some(col) = scaled_lookup(coils, i, t, factor, p, &q)
        {
            scales.force = scales.force.max(col.force.length());
            scales.torque = scales.torque.max(col.torque.length());
            scales.field = scales.field.max(col.field.length());
            known_tabled.push((i, col, table_bound(t, factor), None));
            continue;
        }
        let s = coils.coils()[i].field_indexed(p, i)?;
        scales.add(&s, moment);
        known.push((i, s));
    }
    // A zero scale would make its allowance infinite (as if every column were zero): a lone
    // coil right under the magnet, M along its axis, has no torque while coils elsewhere do.
    // Then the dipole estimates of every coil (as `Reach::Every`) set the scales.
    let magnetised = moment != Vec3::ZERO;
    let unset = |on: bool, scale: f64| on && scale == 0.0;
    if unset(parts.field, scales.field)
        || (magnetised && (unset(parts.force, scales.force) || unset(parts.torque, scales.torque)))
    {
        for (i, coil) in coils.coils().iter().enumerate() {
            if !scale_set.iter().any(|(k, _)| *k == i) {
                scales.add(
                    &dipole_field(coil.moment_per_ampere(), p - index.center(i))?,
                    moment,
                );
            }
        }
    }
    setup.allow = parts.relax_allowance(Allowance::from_scales(scales, tol));
    let setup = &*setup;
    let estimate = Triple {
        force: setup.allow.force,
        field: setup.allow.field,
        torque: setup.allow.torque,
    };
    // Inside d_near not even the set's worst coil is certified at the estimated allowance
    // without its safety factor (the computed columns usually bear that out; a coil beyond
    // d_near that the rigorous allowance does not certify is integrated in full after all).
    let optimistic = Triple {
        force: estimate.force * SCALE_SAFETY,
        field: estimate.field * SCALE_SAFETY,
        torque: estimate.torque * SCALE_SAFETY,
    };
    let d_near = threshold(&optimistic, rho_mag, &worst, |d| {
        extent.model_error(&worst, d)
    });
    let near = index
        .around(p, d_near)
        .chain(scale_set.iter().copied().filter(|(_, d)| *d >= d_near));
    let mut largest = Scales::default();
    for (i, _) in near {
        reach_coil(i);
        let s = known.iter().find(|(k, _)| *k == i).map(|(_, s)| *s);
        let tabled = known_tabled.iter().find(|(k, ..)| *k == i);
        // The scale set's columns bound the largest column from below, wanted or not.
        if !(wanted(i) || s.is_some() || tabled.is_some()) {
            continue;
        }
        // The column, and with a split its entry when it came from a table.
        let (col, entry) = match tabled {
            Some((_, col, bound, entry)) if setup.allow.covers(bound) => (*col, *entry),
            _ => setup.split_or_full_column(i, s, slices, split.as_deref_mut())?,
        };
        match (split.as_deref(), entry) {
            // Heading-free: the largest floor over every heading.
            (Some(sp), Some(e)) => sp.raise_to_floor(&mut largest, &col, &e),
            _ => {
                largest.force = largest.force.max(col.force.length());
                largest.field = largest.field.max(col.field.length());
                largest.torque = largest.torque.max(col.torque.length());
            }
        }
        if wanted(i) {
            emit(i, &col);
            if let Some(sp) = split.as_deref_mut() {
                sp.record(entry);
            }
        }
    }
    // Each computed column is within its allowance of the truth, so the true largest column is
    // at least the computed one less that: the cutoff's allowance is rigorous relative to it.
    let cut = parts.relax(Triple {
        force: tol * (largest.force - setup.allow.force).max(0.0),
        field: tol * (largest.field - setup.allow.field).max(0.0),
        torque: tol * (largest.torque - setup.allow.torque).max(0.0),
    });
    let d_model = threshold(&cut, rho_mag, &worst, |d| extent.model_error(&worst, d));
    let d_zero = threshold(&cut, rho_mag, &worst, |d| extent.column_size(&worst, d));
    // Every scale-set coil is within this distance (all were integrated above).
    let scale_reach = scale_set.iter().map(|(_, d)| *d).fold(0.0, f64::max);
    for (i, d) in index.around(p, d_zero) {
        reach_coil(i);
        let in_scale_set = d <= scale_reach && scale_set.iter().any(|(k, _)| *k == i);
        if d < d_near || !wanted(i) || in_scale_set {
            continue;
        }
        // Past d_model the worst coil's bound fits; before it, this coil's own may.
        let certified = d >= d_model
            || extent
                .model_error(&FarParams::of(coils.coils()[i].axial().2), d)
                .is_some_and(|e| e.fits(&cut));
        let (col, entry) = if certified {
            let (force, field, torque) = point_model(index.moment(i), moment, p - index.center(i));
            let col = Column {
                force,
                torque,
                field,
            };
            (col, None)
        } else {
            setup.split_or_full_column(i, None, slices, split.as_deref_mut())?
        };
        emit(i, &col);
        if let Some(sp) = split.as_deref_mut() {
            sp.record(entry);
        }
    }
    Ok(())
}

/// Coil `i`'s column from a column table that serves the magnet (its bound within `allow`,
/// when given) and reaches `p`, by its split at the heading (the heading-free part appended to
/// `split`'s values): the column (bit for bit [`scaled_lookup`]'s), the table's bound and its
/// entry.
fn split_lookup(
    coils: &CoilSet,
    i: usize,
    p: Vec3,
    q: &TableQuery,
    allow: Option<Allowance>,
    served: &ServedCache,
    split: &mut CutoffSplit,
) -> Option<(Column, Allowance, TabledEntry)> {
    let (id, t, factor) = serving_table(coils, i, p, q, served)?;
    let bound = table_bound(t, factor);
    if allow.is_some_and(|a| !a.covers(&bound)) {
        return None;
    }
    let center = coils.coils()[i].center_world();
    let (dx, dy) = (p.x - center.x, p.y - center.y);
    // As `ColumnTable::lookup`'s reach check.
    if (dx * dx + dy * dy).sqrt() > t.rho_max_m() {
        return None;
    }
    let start = split.values.len();
    let radial = t.radial_into(dx, dy, &mut split.values);
    let end = split.values.len();
    let table = match split.tables.iter().position(|(known, _)| *known == id) {
        Some(k) => k,
        None => {
            split.tables.push((id, Arc::clone(t)));
            split.tables.len() - 1
        }
    };
    let entry = TabledEntry {
        table,
        factor,
        radial,
        start,
        end,
    };
    let col = t.at_heading(&radial, &split.values[start..end], q.heading);
    let col = Column {
        force: factor * col.force,
        torque: factor * col.torque,
        field: col.field,
    };
    Some((col, bound, entry))
}

/// A tabled column of a [`CutoffSplit`]: from table `table` of the split (times `factor`), its
/// series values at `values[start..end]`.
#[derive(Debug, Clone, Copy)]
struct TabledEntry {
    table: usize,
    factor: f64,
    radial: Radial,
    start: usize,
    end: usize,
}

/// The heading-free part of a cutoff evaluation ([`heading_free_columns`]): of the emitted
/// columns, in order, those from a table as their radial sums. The others are the same at
/// every heading (point models of a magnetisation the heading does not move), unless one was
/// integrated in full; then the split does not turn.
#[derive(Debug, Clone)]
pub(crate) struct CutoffSplit {
    p_world: Vec3,
    m_world: Vec3,
    tables: Vec<(usize, Arc<ColumnTable>)>,
    /// Columns emitted so far.
    emitted: usize,
    /// The tabled ones: their place among the emitted columns, and their entry.
    tabled: Vec<(usize, TabledEntry)>,
    values: Vec<f64>,
    /// False when some column was integrated in full (it depends on the heading through the
    /// magnet's faces) or the set took every column from its tables.
    turnable: bool,
}

impl CutoffSplit {
    /// Raises `scales` to the floors over every heading ([`ColumnTable::heading_floor`]) of
    /// the tabled column `col` (`entry`'s at this heading). A floor is at most its column, so
    /// where `col` is no larger than `scales` it cannot raise them and is not computed; the
    /// result is the largest floor whatever the order, and so as heading-free as the floors.
    fn raise_to_floor(&self, scales: &mut Scales, col: &Column, e: &TabledEntry) {
        let above = |v: Vec3, s: f64| v.length_squared() > s * s;
        if !(above(col.force, scales.force)
            || above(col.torque, scales.torque)
            || above(col.field, scales.field))
        {
            return;
        }
        let [force, torque, field] = self.tables[e.table]
            .1
            .heading_floor(&e.radial, &self.values[e.start..e.end]);
        scales.force = scales.force.max(e.factor.abs() * force);
        scales.torque = scales.torque.max(e.factor.abs() * torque);
        scales.field = scales.field.max(field);
    }

    /// Notes the next emitted column, with its entry if it came from a table.
    fn record(&mut self, entry: Option<TabledEntry>) {
        if let Some(entry) = entry {
            self.tabled.push((self.emitted, entry));
        }
        self.emitted += 1;
    }

    /// Turns this evaluation's `emitted` columns to `pose` for magnetisation `m_world`,
    /// handing each changed one to `set` with its place among them; false (and nothing
    /// handed on) unless the split turns and `pose` differs from its own in the heading only
    /// (same centroid and magnetisation).
    pub(crate) fn turn(
        &self,
        pose: &MagnetPose,
        m_world: Vec3,
        emitted: usize,
        mut set: impl FnMut(usize, Column),
    ) -> bool {
        if !(self.turnable
            && pose.p_world == self.p_world
            && m_world == self.m_world
            && emitted == self.emitted)
        {
            return false;
        }
        let heading = (pose.heading_rad.cos(), pose.heading_rad.sin());
        for &(k, e) in &self.tabled {
            let col =
                self.tables[e.table]
                    .1
                    .at_heading(&e.radial, &self.values[e.start..e.end], heading);
            set(
                k,
                Column {
                    force: e.factor * col.force,
                    torque: e.factor * col.torque,
                    field: col.field,
                },
            );
        }
        true
    }
}

impl<'a> Setup<'a> {
    /// [`Setup::full_column`], by its split at the heading where a split is recorded and the
    /// column comes from its table (with its entry); a column integrated in full stops the
    /// split from turning.
    fn split_or_full_column(
        &self,
        i: usize,
        known: Option<FieldSample>,
        slices: &mut SliceCache<'a>,
        split: Option<&mut CutoffSplit>,
    ) -> Result<(Column, Option<TabledEntry>), FieldError> {
        let Some(split) = split else {
            return Ok((self.full_column(i, known, slices)?, None));
        };
        if let Some(q) = self.tabled
            && let Some((col, _, entry)) = split_lookup(
                self.coils,
                i,
                self.p,
                &q,
                Some(self.allow),
                &self.served,
                split,
            )
        {
            return Ok((col, Some(entry)));
        }
        split.turnable = false;
        Ok((self.full_column(i, known, slices)?, None))
    }

    /// Coil `i`'s column by the cheapest source model and face rules that meet the allowance;
    /// `known` is its exact sample at the centroid, if already computed.
    fn full_column(
        &self,
        i: usize,
        known: Option<FieldSample>,
        slices: &mut SliceCache<'a>,
    ) -> Result<Column, FieldError> {
        let (coils, p, moment, faces) = (self.coils, self.p, self.moment, &self.faces);
        let (rho_mag, allow, total_charge) = (self.rho_mag, self.allow, self.total_charge);
        let coil = &coils.coils()[i];
        if let Some(col) = self
            .tabled
            .and_then(|q| tabled_column(coils, i, p, &q, allow, &self.served))
        {
            return Ok(col);
        }
        // The table's error enters every node with weight |charge| dA (and lever arm <= rho_mag):
        // it takes the model's half of the allowance.
        let table_fits = |t: &FieldTable, loose: bool| {
            let e = t.error_bound(loose);
            !faces.is_empty()
                && total_charge * e <= 0.5 * allow.force
                && total_charge * e * rho_mag <= 0.5 * allow.torque
                && e <= 0.5 * allow.field
        };
        let (frame, filaments, mp) = coil.axial();
        let d = (p - frame.center_world()).length();
        // Half the allowance for the source model, half for the surface rule. The model's force
        // error is the volume integral of (M.grad) of its field error (the divergence theorem
        // holds for both fields), so the gradient bound applies and the faces' near-cancellation
        // costs nothing.
        let model_fits = |k0: u32| {
            let (Some((eb, eg)), Some((eb_c, _))) =
                (mp.remainder(d - rho_mag, k0), mp.remainder(d, k0))
            else {
                return false;
            };
            let e_f = moment.length() * eg;
            let e_t = moment.length() * (eb + rho_mag * eg);
            e_f <= 0.5 * allow.force && e_t <= 0.5 * allow.torque && eb_c <= 0.5 * allow.field
        };
        let coil_moment = coil.moment_per_ampere();
        // The loose cells (a few where the fit is marginal) serve when their bound fits too:
        // otherwise every node there costs the closed form over all turns.
        let tabled = coils.table(i).and_then(|(id, t)| {
            [true, false]
                .into_iter()
                .find(|&loose| table_fits(t, loose))
                .map(|loose| (id, t, loose))
        });
        let (source, r_lo, r_hi, s1, exact) = if let Some((id, table, loose)) = tabled {
            (
                Source::Table(id, table, loose),
                mp.r_min,
                mp.r_max,
                mp.s1,
                true,
            )
        } else if model_fits(1) {
            (Source::Dipole(coil_moment), 0.0, 0.0, 0.0, false)
        } else if let Some(eq) = mp.equivalent.as_ref().filter(|_| model_fits(2)) {
            let a = eq.radius();
            let s1 = eq.turns().abs() * a;
            (Source::Filaments(std::slice::from_ref(eq)), a, a, s1, false)
        } else {
            (
                Source::Filaments(filaments),
                mp.r_min,
                mp.r_max,
                mp.s1,
                true,
            )
        };
        // |B| near a face: Biot-Savart at the wire distance, or, farther out, the dipole's plus
        // the multipole remainder at the distance from the centre.
        let b_max = |face: &Face, delta: f64| {
            let dipole =
                |r: f64| MU0 * coil_moment.length() / (2.0 * std::f64::consts::PI * r.powi(3));
            match source {
                Source::Dipole(_) => dipole(delta),
                Source::Filaments(_) | Source::Table(..) => {
                    let near = MU0 * s1 / (2.0 * delta * delta);
                    let r = (face.center_world - frame.center_world()).length()
                        - face.half_m[0].hypot(face.half_m[1]);
                    mp.remainder(r, 1)
                        .map_or(near, |(eb, _)| near.min(dipole(r) + eb))
                }
            }
        };
        let known = if exact { known } else { None };
        let mut out = Column::default();
        let col = &mut out;
        if faces.is_empty() {
            let s = match known {
                Some(s) => s,
                None => source_sample(source, frame, p, i)?,
            };
            col.field = s.b;
            col.force = s.grad * moment;
            col.torque = moment.cross(s.b);
            return Ok(out);
        }
        col.field = match known {
            Some(s) => s.b,
            None => source_b(source, frame, p, i)?,
        };
        let per_axis = 0.25 * allow.force.min(allow.torque / rho_mag) / faces.len() as f64;
        for face in faces {
            let delta = face_distance(face, frame, r_lo, r_hi);
            let k = face.charge.abs() * b_max(face, delta);
            let n0 = rule_order(k, per_axis, delta, face.half_m[0]);
            let n1 = rule_order(k, per_axis, delta, face.half_m[1]);
            let [e0, e1] = face.axes_world;
            let [h0, h1] = face.half_m;
            if let Source::Table(id, table, loose) = source {
                let (force, torque) =
                    table_face(face, [n0, n1], frame, (id, table, loose), slices, p, i)?;
                col.force += force;
                col.torque += torque;
                continue;
            }
            for &(u, wu) in cached_rule(n0) {
                let row = face.center_world + (u * h0) * e0;
                for &(v, wv) in cached_rule(n1) {
                    let node = row + (v * h1) * e1;
                    let b = source_b(source, frame, node, i)? * (0.25 * wu * wv * face.charge);
                    col.force += b;
                    col.torque += (node - p).cross(b);
                }
            }
        }
        Ok(out)
    }
}

/// Up to this many coils, a set whose every coil has a column table serving the magnet takes
/// every column from its table ([`all_tabled`]): on a small array every coil is near the
/// magnet anyway, and the cutoff's bookkeeping (scale set, thresholds, index queries) costs as
/// much as the lookups. Beyond, the cutoff's point models and zeros are cheaper than lookups.
const ALL_TABLED_MAX_COILS: usize = 256;

/// Every coil's column from its column table, if every coil has one that serves the magnet
/// within its reach and the tables' bounds fit the allowance `tol` sets from the largest of
/// these columns (less the bounds, so that the allowance is rigorous).
fn all_tabled(coils: &CoilSet, p: Vec3, q: &TableQuery, tol: f64) -> Option<Vec<Column>> {
    let served = Served::new(coils, p, q)?;
    served.gather(q.m_body, tol, |c, t| {
        let (_, _, dx, dy) = served.coils[c];
        t.lookup_unchecked(dx, dy, q.heading)
    })
}

/// Every coil of a small set with the column table that serves the magnet at one centroid.
#[derive(Debug, Clone)]
struct Served {
    body: Body,
    p_world: Vec3,
    /// The distinct tables the coils use, with their ids in the set.
    tables: Vec<(usize, Arc<ColumnTable>)>,
    /// Per coil: its table in `tables`, the centroid's height over the coil and its offset
    /// from the coil's axis (x, y).
    coils: Vec<(usize, f64, f64, f64)>,
}

impl Served {
    /// When the set is small enough ([`ALL_TABLED_MAX_COILS`]) and every coil has a table that
    /// serves the query's magnet with `p` in its reach.
    fn new(coils: &CoilSet, p: Vec3, q: &TableQuery) -> Option<Self> {
        if coils.len() > ALL_TABLED_MAX_COILS {
            return None;
        }
        let mut out = Self {
            body: q.body,
            p_world: p,
            tables: Vec::new(),
            coils: Vec::with_capacity(coils.len()),
        };
        // Whether table `id` serves at height z: the same for every coil of an array.
        let mut last: Option<(usize, u64)> = None;
        for i in 0..coils.len() {
            let center = coils.coils()[i].center_world();
            let z = p.z - center.z;
            let (id, t) = coils.column_table_ids(i).find(|(id, t)| {
                last == Some((*id, z.to_bits())) || t.serves(&q.body, q.m_body, z).is_some()
            })?;
            last = Some((id, z.to_bits()));
            let (dx, dy) = (p.x - center.x, p.y - center.y);
            if (dx * dx + dy * dy).sqrt() > t.rho_max_m() {
                return None;
            }
            let k = match out.tables.iter().position(|(known, _)| *known == id) {
                Some(k) => k,
                None => {
                    out.tables.push((id, Arc::clone(t)));
                    out.tables.len() - 1
                }
            };
            out.coils.push((k, z, dx, dy));
        }
        Some(out)
    }

    /// Every coil's column for the body magnetisation `m_body` (A/m), from `unscaled(coil,
    /// table)` (the table's own column there), if the tables serve it and their bounds fit the
    /// allowance `tol` sets (as [`all_tabled`]).
    fn gather(
        &self,
        m_body: Vec3,
        tol: f64,
        mut unscaled: impl FnMut(usize, &ColumnTable) -> Column,
    ) -> Option<Vec<Column>> {
        let mut cols = Vec::with_capacity(self.coils.len());
        let mut bound = Allowance {
            force: 0.0,
            torque: 0.0,
            field: 0.0,
        };
        // The factor and bound of table k at height z: the same for every coil of an array.
        let mut last: Option<(usize, u64, f64)> = None;
        // Squared lengths: one square root per group, not per coil.
        let mut largest_sq = [0.0f64; 3];
        for (c, &(k, z, _, _)) in self.coils.iter().enumerate() {
            let t = &self.tables[k].1;
            let factor = match last {
                Some((lk, lz, f)) if lk == k && lz == z.to_bits() => f,
                _ => {
                    let f = t.serves(&self.body, m_body, z)?;
                    last = Some((k, z.to_bits(), f));
                    let e = table_bound(t, f);
                    bound.force = bound.force.max(e.force);
                    bound.torque = bound.torque.max(e.torque);
                    bound.field = bound.field.max(e.field);
                    f
                }
            };
            let col = unscaled(c, t);
            let col = Column {
                force: factor * col.force,
                torque: factor * col.torque,
                field: col.field,
            };
            largest_sq[0] = largest_sq[0].max(col.force.length_squared());
            largest_sq[1] = largest_sq[1].max(col.torque.length_squared());
            largest_sq[2] = largest_sq[2].max(col.field.length_squared());
            cols.push(col);
        }
        let largest = Scales {
            force: largest_sq[0].sqrt(),
            torque: largest_sq[1].sqrt(),
            field: largest_sq[2].sqrt(),
        };
        let allow = Allowance::from_scales(
            Scales {
                force: (largest.force - bound.force).max(0.0),
                torque: (largest.torque - bound.torque).max(0.0),
                field: (largest.field - bound.field).max(0.0),
            },
            tol,
        );
        allow.covers(&bound).then_some(cols)
    }
}

/// Every coil's column of a small all-tabled set ([`all_tabled`]) at one centroid, split at
/// the heading ([`ColumnTable::radial_into`]): the columns at another heading of the same
/// centroid cost a few multiply-adds per series, not a Chebyshev sum each. A robot that
/// friction holds in place still turns under its torque, so most of a quiet robot's loads
/// differ only in the heading.
#[derive(Debug, Clone)]
pub(crate) struct TabledSplit {
    served: Served,
    /// Per coil: the radial part and where its series values start in `values`.
    radials: Vec<(Radial, usize)>,
    values: Vec<f64>,
}

impl TabledSplit {
    /// The split of every coil's column at `p` (as [`Served::new`]).
    fn new(coils: &CoilSet, p: Vec3, q: &TableQuery) -> Option<Self> {
        let served = Served::new(coils, p, q)?;
        let mut values = Vec::with_capacity(16 * served.coils.len());
        let radials = served
            .coils
            .iter()
            .map(|&(k, _, dx, dy)| {
                let start = values.len();
                (served.tables[k].1.radial_into(dx, dy, &mut values), start)
            })
            .collect();
        Some(Self {
            served,
            radials,
            values,
        })
    }

    /// Every coil's column for the body magnetisation `m_body` (A/m) at heading (cos, sin), as
    /// [`Served::gather`].
    fn columns(&self, m_body: Vec3, heading: (f64, f64), tol: f64) -> Option<Vec<Column>> {
        self.served.gather(m_body, tol, |c, t| {
            let (radial, start) = self.radials[c];
            let end = self
                .radials
                .get(c + 1)
                .map_or(self.values.len(), |next| next.1);
            t.at_heading(&radial, &self.values[start..end], heading)
        })
    }
}

/// The last table id and centroid height [`serving_table`] was asked about for one magnet, and
/// whether (with what factor) that table serves it: the same for every coil of an array.
type ServedCache = Cell<Option<(usize, u64, Option<f64>)>>;

/// Coil `i`'s column table that serves the magnet (same body, parallel magnetisation, same
/// height), and the factor its columns scale by. `served` remembers the last table's answer for
/// this magnet (a swarm robot's evaluation asked every near coil's table again, a twentieth of
/// its time).
#[inline]
fn serving_table<'a>(
    coils: &'a CoilSet,
    i: usize,
    p: Vec3,
    q: &TableQuery,
    served: &ServedCache,
) -> Option<(usize, &'a Arc<ColumnTable>, f64)> {
    let z = p.z - coils.coils()[i].center_world().z;
    coils.column_table_ids(i).find_map(|(id, t)| {
        let factor = match served.get() {
            Some((known, height, factor)) if known == id && height == z.to_bits() => factor,
            _ => {
                let factor = t.serves(&q.body, q.m_body, z);
                served.set(Some((id, z.to_bits(), factor)));
                factor
            }
        };
        Some((id, t, factor?))
    })
}

/// The bounds on `t`'s force, torque and field at magnetisation `factor` times its own.
fn table_bound(t: &ColumnTable, factor: f64) -> Allowance {
    let e = t.error();
    Allowance {
        force: factor.abs() * e.force,
        torque: factor.abs() * e.torque,
        field: e.field,
    }
}

/// Coil `i`'s column at `p` from `t`, scaled by `factor`; `None` beyond the table's reach.
#[inline]
fn scaled_lookup(
    coils: &CoilSet,
    i: usize,
    t: &ColumnTable,
    factor: f64,
    p: Vec3,
    q: &TableQuery,
) -> Option<Column> {
    let center = coils.coils()[i].center_world();
    let col = t.lookup(p.x - center.x, p.y - center.y, q.heading)?;
    Some(Column {
        force: factor * col.force,
        torque: factor * col.torque,
        field: col.field,
    })
}

/// Coil `i`'s column from a column table that serves the magnet and whose error bound fits
/// `allow`, if it has one and the magnet is within its reach.
#[inline]
fn tabled_column(
    coils: &CoilSet,
    i: usize,
    p: Vec3,
    q: &TableQuery,
    allow: Allowance,
    served: &ServedCache,
) -> Option<Column> {
    let (_, t, factor) = serving_table(coils, i, p, q, served)?;
    allow.covers(&table_bound(t, factor)).then_some(())?;
    scaled_lookup(coils, i, t, factor, p, q)
}

/// Force and torque (about `p_world`) per ampere of one face, its field from `table` (exact at
/// nodes the table does not cover). Torque is assembled from the face's first moments:
/// sum (c + u h0 e0 + v h1 e1 - p) x b = (c - p) x sum b + h0 e0 x sum u b + h1 e1 x sum v b.
fn table_face<'a>(
    face: &Face,
    orders: [usize; 2],
    frame: &CoilFrame,
    (id, table, loose): (usize, &'a FieldTable, bool),
    slices: &mut SliceCache<'a>,
    p_world: Vec3,
    coil: usize,
) -> Result<(Vec3, Vec3), FieldError> {
    let [e0, e1] = face.axes_world;
    let [h0, h1] = face.half_m;
    let c_coil = frame.coil_from_world(face.center_world);
    let (e0_coil, e1_coil) = (frame.vector_from_world(e0), frame.vector_from_world(e1));
    let (mut sum, mut sum_u, mut sum_v) = (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO);
    let exact = |n: Vec3, w: f64| {
        Filament::sum_field_parts(table.filaments(), w.sqrt(), n.z)
            .ok_or_else(|| on_wire(coil, frame.center_world() + frame.vector_to_world(n)))
    };
    // A row along e1 at constant coil-frame height (a horizontal face over a z-facing coil) has
    // one slice: found once per row, and the row's nodes summed in scalars.
    let flat_rows = e1_coil.z == 0.0;
    for &(u, wu) in cached_rule(orders[0]) {
        let row = c_coil + (u * h0) * e0_coil;
        let (mut row_sum, mut row_v) = (Vec3::ZERO, Vec3::ZERO);
        if flat_rows {
            let slice = slices.get(id, table, row.z, loose);
            let (dx, dy) = (h1 * e1_coil.x, h1 * e1_coil.y);
            let (mut sx, mut sy, mut sz, mut vx, mut vy, mut vz) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            for &(v, wv) in cached_rule(orders[1]) {
                let (x, y) = (row.x + v * dx, row.y + v * dy);
                let w = x * x + y * y;
                let (q, bz) = match slice.eval(w) {
                    Some(parts) => parts,
                    None => exact(Vec3::new(x, y, row.z), w)?,
                };
                let (bx, by, bz) = (wv * x * q, wv * y * q, wv * bz);
                sx += bx;
                sy += by;
                sz += bz;
                vx += v * bx;
                vy += v * by;
                vz += v * bz;
            }
            row_sum = Vec3::new(sx, sy, sz);
            row_v = Vec3::new(vx, vy, vz);
        } else {
            for &(v, wv) in cached_rule(orders[1]) {
                let n = row + (v * h1) * e1_coil;
                let w = n.x * n.x + n.y * n.y;
                let (q, bz) = match slices.get(id, table, n.z, loose).eval(w) {
                    Some(parts) => parts,
                    None => exact(n, w)?,
                };
                let b = Vec3::new(n.x * q, n.y * q, bz) * wv;
                row_sum += b;
                row_v += v * b;
            }
        }
        sum += wu * row_sum;
        sum_u += (wu * u) * row_sum;
        sum_v += wu * row_v;
    }
    let k = 0.25 * face.charge;
    let (sum, sum_u, sum_v) = (
        frame.vector_to_world(sum * k),
        frame.vector_to_world(sum_u * k),
        frame.vector_to_world(sum_v * k),
    );
    let torque =
        (face.center_world - p_world).cross(sum) + (h0 * e0).cross(sum_u) + (h1 * e1).cross(sum_v);
    Ok((sum, torque))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orders_rise_as_the_source_nears_and_the_tolerance_tightens() {
        let far = rule_order(1.0, 1e-6, 1e-3, 150e-6);
        let near = rule_order(1.0, 1e-6, 150e-6, 150e-6);
        let loose = rule_order(1.0, 1e-3, 150e-6, 150e-6);
        assert!(far < near && loose < near, "{far} {near} {loose}");
        // delta = a: rho = 1 + sqrt 2, so 1e-6 needs 16 / n 2.414^(-2n) <= 1e-6: n = 9.
        assert_eq!(near, 9);
        assert_eq!(rule_order(1.0, 1e-6, 0.0, 1.0), MAX_ORDER);
        assert_eq!(rule_order(0.0, 1e-6, 1e-6, 1.0), 1);
    }
}
