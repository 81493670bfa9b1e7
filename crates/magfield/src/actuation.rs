//! Forces, fields and torques on a magnet: per ampere of each coil (the actuation map) and for
//! given currents (the simulator's truth).

use magnav_core::{Actuation, FieldError, FieldModel, FieldSample, Mat3, RowKind, Vec3};
use serde::{Deserialize, Serialize};

use crate::adaptive::{
    Column, CutoffSplit, Parts, Reach, TabledSplit, columns, heading_free_columns, tabled_columns,
    turned_columns,
};
use crate::coil_set::CoilSet;
use crate::magnet::{Body, Magnet, MagnetPose, Material};
use crate::quadrature::MAX_ORDER;

/// The zero sample, spelled out: glam's `DMat3::default()` is the identity, so a derived
/// `FieldSample::default()` (magnav-core before its fix) carried a unit gradient.
pub(crate) const ZERO_SAMPLE: FieldSample = FieldSample {
    b: Vec3::ZERO,
    grad: Mat3::ZERO,
};

/// Force and torque on a body (torque about its centroid), world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Wrench {
    /// Force, N.
    pub force_world_n: Vec3,
    /// Torque about the centroid, N m.
    pub torque_world_nm: Vec3,
}

/// Force and torque density of magnetisation `m` (A/m) at a node `offset` from the centroid.
#[inline]
fn node_wrench(s: &FieldSample, m: Vec3, offset: Vec3) -> (Vec3, Vec3) {
    // (M.grad) B: F_i = sum_j M_j dB_i/dx_j, i.e. the gradient matrix (column j = dB/dx_j) times M.
    let f = s.grad * m;
    (f, m.cross(s.b) + offset.cross(f))
}

/// Packs per-coil force, field and torque columns into the nine [`RowKind::ALL`] rows.
fn pack(columns: impl ExactSizeIterator<Item = (Vec3, Vec3, Vec3)>) -> Actuation {
    let mut a = Actuation::zeros(RowKind::ALL.to_vec(), columns.len());
    for (c, (force, field, torque)) in columns.enumerate() {
        put(&mut a, c, [force, field, torque]);
    }
    a
}

fn put(a: &mut Actuation, c: usize, groups: [Vec3; 3]) {
    for (r, v) in groups.iter().enumerate() {
        for axis in 0..3 {
            a.row_mut(3 * r + axis)[c] = v[axis];
        }
    }
}

/// Writes one coil's column into the nine [`RowKind::ALL`] rows.
fn write_column(a: &mut Actuation, c: usize, col: &Column) {
    put(a, c, [col.force, col.field, col.torque]);
}

/// The linear map from coil currents to force, field and torque on one magnet, per ampere.
///
/// Nine rows in [`RowKind::ALL`] order (force N/A, field at the centroid T/A, torque about the
/// centroid N m/A), one column per coil; the magnetisation is
/// [`Magnet::actuation_magnetization_world`] (saturated along the heading for a soft magnet).
///
/// Error-controlled: every column's force is within [`Magnet::tolerance`] times the largest
/// column force of the exact volume integral (torque and field likewise against their largest
/// columns). A cuboid is integrated over its charged faces, each coil by the cheapest of its
/// dipole, its two-moment equivalent filament or all its turns that meets the tolerance, with a
/// rule order per coil and face from the distance (`docs/physics.md`, "Fast actuation").
///
/// Coils far from the magnet are cut off (`docs/physics.md`, "Coil cutoff"): only the coils
/// near it are integrated (found through a spatial index of the set, built on first use); a far
/// coil's column is its point dipole acting on the magnet's total moment where a rigorous bound
/// on that model's error is within the tolerance times the largest computed column, and exactly
/// zero where a bound on the column itself is, so the cost grows with the number of near coils,
/// not with the size of the array. [`actuation_every_coil`] integrates every coil (the
/// reference); [`actuation_volume`] is the brute-force reference at the magnet's fixed volume
/// order.
///
/// # Errors
/// [`FieldError::OnWire`] when a node or the centroid lies on a filament,
/// [`FieldError::NonFinite`] for a non-finite pose.
pub fn actuation(
    coils: &CoilSet,
    magnet: &Magnet,
    pose: &MagnetPose,
) -> Result<Actuation, FieldError> {
    let mut a = Actuation::zeros(Vec::new(), 0);
    actuation_reach(coils, magnet, pose, Reach::Cutoff, &mut a)?;
    Ok(a)
}

/// [`actuation`] written into `out`, whose allocation is reused ([`Actuation::reset`]): the
/// same map, for a loop that maps every robot every tick.
///
/// # Errors
/// As [`actuation`] (`out` is then unspecified).
pub fn actuation_into(
    coils: &CoilSet,
    magnet: &Magnet,
    pose: &MagnetPose,
    out: &mut Actuation,
) -> Result<(), FieldError> {
    actuation_reach(coils, magnet, pose, Reach::Cutoff, out)
}

/// [`actuation`] without the coil cutoff: every coil integrated by the error-controlled rule
/// (its cost grows with the number of coils). The reference the cutoff is tested against.
///
/// # Errors
/// As [`actuation`].
pub fn actuation_every_coil(
    coils: &CoilSet,
    magnet: &Magnet,
    pose: &MagnetPose,
) -> Result<Actuation, FieldError> {
    let mut a = Actuation::zeros(Vec::new(), 0);
    actuation_reach(coils, magnet, pose, Reach::Every, &mut a)?;
    Ok(a)
}

fn actuation_reach(
    coils: &CoilSet,
    magnet: &Magnet,
    pose: &MagnetPose,
    reach: Reach,
    a: &mut Actuation,
) -> Result<(), FieldError> {
    let m = magnet.actuation_magnetization_world(pose);
    a.reset(&RowKind::ALL, coils.len());
    columns(
        coils,
        magnet,
        pose,
        m,
        |_| true,
        reach,
        Parts::ALL,
        &mut |c, col| write_column(a, c, col),
    )
}

/// [`actuation_into`] for the rows `kinds` name only: the map gets every row of each group
/// (force, field, torque) one of `kinds` belongs to, in [`RowKind::ALL`] order, and the error
/// control and the coil cutoff serve those groups alone, each row within [`Magnet::tolerance`]
/// of its group's largest column as in [`actuation`].
///
/// A coil's field and torque fall like the cube of the distance and its force like the fourth
/// power, so a map of the force rows reaches far fewer coils: on the 32 x 32 microcoil array at
/// a tolerance of 1e-4 the full map has 1020 coils within reach of a robot over its middle
/// (the field and torque rows need them), the force rows a few hundred. For an allocation that
/// reads only its robots' force rows.
///
/// # Errors
/// As [`actuation`]; [`FieldError::InvalidGeometry`] when `kinds` is empty.
pub fn actuation_rows_into(
    coils: &CoilSet,
    magnet: &Magnet,
    pose: &MagnetPose,
    kinds: &[RowKind],
    out: &mut Actuation,
) -> Result<(), FieldError> {
    let has = |group: [RowKind; 3]| kinds.iter().any(|k| group.contains(k));
    let parts = Parts {
        force: has([RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ]),
        field: has([RowKind::FieldX, RowKind::FieldY, RowKind::FieldZ]),
        torque: has([RowKind::TorqueX, RowKind::TorqueY, RowKind::TorqueZ]),
        planar_torque: false,
    };
    if parts == Parts::ALL {
        return actuation_into(coils, magnet, pose, out);
    }
    if !(parts.force || parts.field || parts.torque) {
        return Err(FieldError::InvalidGeometry {
            what: "an actuation map needs at least one row".into(),
        });
    }
    // The groups in `RowKind::ALL` order (force, field, torque), each with its first row.
    let mut rows = Vec::with_capacity(9);
    let mut first = [None; 3];
    for (g, on) in [parts.force, parts.field, parts.torque]
        .into_iter()
        .enumerate()
    {
        if on {
            first[g] = Some(rows.len());
            rows.extend_from_slice(&RowKind::ALL[3 * g..3 * g + 3]);
        }
    }
    let m = magnet.actuation_magnetization_world(pose);
    out.reset(&rows, coils.len());
    columns(
        coils,
        magnet,
        pose,
        m,
        |_| true,
        Reach::Cutoff,
        parts,
        &mut |c, col| {
            for (r0, v) in first.iter().zip([col.force, col.field, col.torque]) {
                if let Some(r0) = r0 {
                    for axis in 0..3 {
                        out.row_mut(r0 + axis)[c] = v[axis];
                    }
                }
            }
        },
    )
}

/// The brute-force [`actuation`]: every coil evaluated exactly at every node of the magnet's
/// volume rule ([`Magnet::order`]; one node for a point dipole), for any [`FieldModel`].
///
/// # Errors
/// As [`actuation`].
pub fn actuation_volume<F: FieldModel + ?Sized>(
    coils: &F,
    magnet: &Magnet,
    pose: &MagnetPose,
) -> Result<Actuation, FieldError> {
    let n = coils.n_coils();
    let m = magnet.actuation_magnetization_world(pose);
    let mut force = vec![Vec3::ZERO; n];
    let mut torque = vec![Vec3::ZERO; n];
    let mut field = vec![Vec3::ZERO; n];
    let mut buf = Vec::with_capacity(n);
    let mut have_centroid = false;
    for (p_node, offset, w) in magnet.world_nodes(pose)? {
        coils.unit_fields(p_node, &mut buf)?;
        let mw = m * w;
        for ((s, f), t) in buf.iter().zip(&mut force).zip(&mut torque) {
            let (df, dt) = node_wrench(s, mw, offset);
            *f += df;
            *t += dt;
        }
        if offset == Vec3::ZERO {
            // Odd orders have a node at the centroid: its field is the field row.
            field.iter_mut().zip(&buf).for_each(|(b, s)| *b = s.b);
            have_centroid = true;
        }
    }
    if !have_centroid {
        coils.unit_fields(pose.p_world, &mut buf)?;
        field.iter_mut().zip(&buf).for_each(|(b, s)| *b = s.b);
    }
    Ok(pack(
        force
            .into_iter()
            .zip(field)
            .zip(torque)
            .map(|((f, b), t)| (f, b, t)),
    ))
}

/// The total field (all coils, given currents) at `p_world`, reusing `buf`.
fn total_field<F: FieldModel + ?Sized>(
    coils: &F,
    p_world: Vec3,
    currents_a: &[f64],
    buf: &mut Vec<FieldSample>,
) -> Result<FieldSample, FieldError> {
    coils.unit_fields(p_world, buf)?;
    Ok(buf
        .iter()
        .zip(currents_a)
        .fold(ZERO_SAMPLE, |acc, (s, i)| acc.add(&s.scaled(*i))))
}

fn check_currents(currents_a: &[f64]) -> Result<(), FieldError> {
    if currents_a.iter().any(|i| !i.is_finite()) {
        return Err(FieldError::NonFinite {
            what: "coil current".into(),
        });
    }
    Ok(())
}

/// The force and torque the currents `currents_a` exert on the magnet at `pose` (coil i carries
/// `currents_a[i]`; coils past the end of the slice carry none).
///
/// Unlike [`actuation`], a soft magnet's magnetisation follows the actual field at its centroid
/// ([`Magnet::magnetization_world`]), so this is the simulator's (nonlinear) truth. Error-controlled
/// like [`actuation`]: the force is within [`Magnet::tolerance`] times the largest column force
/// times the sum of |current| (torque likewise). A soft magnet below saturation adds the error of
/// its magnetisation, which follows a centroid field known to the same tolerance: `chi_eff / mu0`
/// times the tolerance times the largest field column times the sum of |current|, as a share of
/// the saturation, of the wrench at saturation. Far coils are cut off as in [`actuation`]; a
/// near coil without current costs nothing unless it is one of the few nearest (whose columns
/// set the cutoff's allowance). [`wrench_every_coil`] integrates every driven coil;
/// [`wrench_volume`] is the brute-force reference.
///
/// # Errors
/// As [`actuation`]; [`FieldError::NonFinite`] for a non-finite current.
pub fn wrench(
    coils: &CoilSet,
    currents_a: &[f64],
    magnet: &Magnet,
    pose: &MagnetPose,
) -> Result<Wrench, FieldError> {
    wrench_reach(coils, currents_a, magnet, pose, Reach::Cutoff)
}

/// [`wrench`] without the coil cutoff: every driven coil integrated (the reference).
///
/// # Errors
/// As [`wrench`].
pub fn wrench_every_coil(
    coils: &CoilSet,
    currents_a: &[f64],
    magnet: &Magnet,
    pose: &MagnetPose,
) -> Result<Wrench, FieldError> {
    wrench_reach(coils, currents_a, magnet, pose, Reach::Every)
}

fn wrench_reach(
    coils: &CoilSet,
    currents_a: &[f64],
    magnet: &Magnet,
    pose: &MagnetPose,
    reach: Reach,
) -> Result<Wrench, FieldError> {
    check_currents(currents_a)?;
    WrenchColumns::reach(coils, currents_a, magnet, pose, reach, false, Parts::ALL)?
        .wrench(currents_a, magnet)
}

/// The columns [`wrench`] contracts with the currents, kept: the wrench of other currents at
/// the same pose is then a contraction, not a new integral. A simulator's substep changes the
/// currents, not the pose it ended on, so its next load costs a few hundred multiply-adds.
///
/// It knows the columns of the coils driven by the currents it was built for (a far one cut
/// off as zero, as in [`wrench`]), plus any the evaluation produced for free (on a small set
/// every coil's comes from its column table); [`WrenchColumns::covers`] says whether other
/// currents drive only coils it knows. On a larger set with column tables it also knows the
/// coils its cutoff never reaches as zeros, driven or not: that cutoff does not depend on which
/// coils are driven, so a coil switched on beyond its reach leaves the columns what a fresh
/// evaluation would give (a swarm drives new coils somewhere on its array nearly every tick).
/// A wrench from it is within [`Magnet::tolerance`] times the largest column force it holds
/// times the sum of |current| (torque likewise), as [`wrench`]'s.
#[derive(Debug, Clone)]
pub struct WrenchColumns {
    pose: MagnetPose,
    /// The actuation magnetisation the columns are per ampere for, world, A/m.
    m_act_world: Vec3,
    /// Whether each coil's column is known: held in `columns`, or cut off (zero) for a driven
    /// coil the evaluation did not hand on. The others are not known, not zero.
    held: Vec<bool>,
    /// Held columns in the order the evaluation produced them (the contraction sums in it).
    columns: HeldColumns,
    /// When every column came from its column table: their split at the heading, for
    /// [`WrenchColumns::turn`].
    split: Option<TabledSplit>,
    /// Else, on a set with column tables: the cutoff's heading-free part, for
    /// [`WrenchColumns::turn`].
    cutoff_split: Option<CutoffSplit>,
}

impl WrenchColumns {
    /// The columns of every coil `currents_a` drives (and those that come free), with the
    /// cutoff of [`wrench`]. On a set with column tables beyond the all-tabled ones, the
    /// cutoff's allowances are set from floors that hold at every heading (at most
    /// [`wrench`]'s, so the same guarantee), so that [`WrenchColumns::turn`] can turn them.
    ///
    /// # Errors
    /// As [`wrench`].
    pub fn new(
        coils: &CoilSet,
        currents_a: &[f64],
        magnet: &Magnet,
        pose: &MagnetPose,
    ) -> Result<Self, FieldError> {
        check_currents(currents_a)?;
        Self::reach(
            coils,
            currents_a,
            magnet,
            pose,
            Reach::Cutoff,
            true,
            Parts::ALL,
        )
    }

    /// [`WrenchColumns::new`] for a body that moves in the plane: the force and the torque
    /// about the world's z axis are within the tolerance as there (the torque relative to the
    /// largest torque column, as before), the torque's x and y components are unspecified.
    ///
    /// A coil's torque on a magnet falls like the cube of the distance, so the whole torque
    /// keeps the columns of a thousand coils on a 32 x 32 array; about z, a vertical moment
    /// (M x B has no z component for M along z) feels only the lever arm of the force, which
    /// falls like the fourth power, and the columns within reach are those of the force (a few
    /// hundred). A soft magnet's centroid field (its magnetisation follows it) is kept.
    ///
    /// # Errors
    /// As [`wrench`].
    pub fn planar(
        coils: &CoilSet,
        currents_a: &[f64],
        magnet: &Magnet,
        pose: &MagnetPose,
    ) -> Result<Self, FieldError> {
        check_currents(currents_a)?;
        let parts = Parts {
            force: true,
            field: matches!(magnet.material(), Material::Soft { .. }),
            torque: true,
            planar_torque: true,
        };
        Self::reach(coils, currents_a, magnet, pose, Reach::Cutoff, true, parts)
    }

    /// With `turnable`, the columns of a small all-tabled set keep their split at the heading
    /// (for [`WrenchColumns::turn`]; it costs a fresh evaluation about a tenth more).
    fn reach(
        coils: &CoilSet,
        currents_a: &[f64],
        magnet: &Magnet,
        pose: &MagnetPose,
        reach: Reach,
        turnable: bool,
        parts: Parts,
    ) -> Result<Self, FieldError> {
        let driven = |i: usize| currents_a.get(i).is_some_and(|a| *a != 0.0);
        // Force and torque are linear in M and M's direction does not depend on the currents,
        // so the columns at the actuation magnetisation, rescaled once the centroid field is
        // known, suffice.
        let m_act_world = magnet.actuation_magnetization_world(pose);
        if turnable
            && reach == Reach::Cutoff
            && let Some((split, cols)) = tabled_columns(coils, magnet, pose, m_act_world)?
        {
            return Ok(Self {
                pose: *pose,
                m_act_world,
                held: vec![true; coils.len()],
                columns: HeldColumns::of(magnet, cols.into_iter().enumerate()),
                split: Some(split),
                cutoff_split: None,
            });
        }
        // Only driven coils are emitted: sized once, a swarm's few hundred columns are not
        // copied as the vector grows (a fifth of the evaluation on 1024 coils).
        let mut kept =
            HeldColumns::with_capacity(magnet, currents_a.iter().filter(|a| **a != 0.0).count());
        // On a larger set with column tables, a robot held in place still turns: the cutoff's
        // allowances are then set from floors over every heading, so that its decisions do
        // not depend on the heading and the columns turn. Nor do they depend on which coils
        // are driven, so the coils it never reaches are known zeros, driven or not: a coil
        // switched on beyond its reach leaves the columns what a fresh evaluation gives.
        let (held, cutoff_split) =
            if turnable && reach == Reach::Cutoff && coils.has_column_tables() {
                let mut held = vec![true; coils.len()];
                let split = heading_free_columns(
                    coils,
                    magnet,
                    pose,
                    m_act_world,
                    driven,
                    parts,
                    &mut |i, c| kept.push(i, c),
                    &mut held,
                )?;
                (held, Some(split))
            } else {
                // A driven coil the evaluation does not hand on is cut off: its column is
                // zero, known.
                let mut held: Vec<bool> = (0..coils.len()).map(driven).collect();
                columns(
                    coils,
                    magnet,
                    pose,
                    m_act_world,
                    driven,
                    reach,
                    parts,
                    &mut |i, c| {
                        held[i] = true;
                        kept.push(i, c);
                    },
                )?;
                (held, None)
            };
        Ok(Self {
            pose: *pose,
            m_act_world,
            held,
            columns: kept,
            split: None,
            cutoff_split,
        })
    }

    /// Moves these columns to `pose` when it differs from [`WrenchColumns::pose`] in the
    /// heading only, and says whether it did (else they are left as they were). The columns
    /// are then those the same constructor ([`WrenchColumns::new`] or
    /// [`WrenchColumns::planar`]) gives at `pose`, bit for bit, for a few multiply-adds per
    /// tabled coil. That needs column tables: on a small all-tabled set every column comes
    /// from its table where the tables' error fits the tolerance (over the array; well beyond
    /// its edge the largest column is small, some are integrated in full, and the turn
    /// refuses); on a larger set the cutoff's allowances are set from floors that hold
    /// at every heading, and the turn refuses when a column was integrated in full or the
    /// heading moves the magnetisation (a magnet not magnetised along z).
    ///
    /// # Errors
    /// As [`wrench`].
    pub fn turn(&mut self, magnet: &Magnet, pose: &MagnetPose) -> Result<bool, FieldError> {
        let m_act_world = magnet.actuation_magnetization_world(pose);
        if let Some(split) = &self.cutoff_split {
            pose.check()?;
            let columns = &mut self.columns;
            if !split.turn(pose, m_act_world, columns.len(), |k, c| columns.set(k, &c)) {
                return Ok(false);
            }
            self.pose = *pose;
            self.m_act_world = m_act_world;
            return Ok(true);
        }
        let Some(split) = &self.split else {
            return Ok(false);
        };
        let Some(cols) = turned_columns(split, magnet, pose, m_act_world)? else {
            return Ok(false);
        };
        self.pose = *pose;
        self.m_act_world = m_act_world;
        for (k, new) in cols.iter().enumerate().take(self.columns.len()) {
            self.columns.set(k, new);
        }
        Ok(true)
    }

    /// The pose the columns are for.
    #[must_use]
    pub fn pose(&self) -> &MagnetPose {
        &self.pose
    }

    /// Whether every coil `currents_a` drives has its column known here (then
    /// [`WrenchColumns::wrench`] of them is [`wrench`]'s to its tolerance).
    #[must_use]
    pub fn covers(&self, currents_a: &[f64]) -> bool {
        currents_a
            .iter()
            .enumerate()
            .all(|(i, a)| *a == 0.0 || self.held.get(i).copied().unwrap_or(false))
    }

    /// The force and torque `currents_a` exert on `magnet` (the magnet the columns were
    /// evaluated for) at [`WrenchColumns::pose`]; a soft magnet's magnetisation follows these
    /// currents' centroid field.
    ///
    /// # Errors
    /// [`FieldError::NonFinite`] for a non-finite current; [`FieldError::InvalidGeometry`]
    /// when a coil `currents_a` drives has no column here (see [`WrenchColumns::covers`]).
    pub fn wrench(&self, currents_a: &[f64], magnet: &Magnet) -> Result<Wrench, FieldError> {
        self.try_wrench(currents_a, magnet)?
            .ok_or_else(|| FieldError::InvalidGeometry {
                what: "a driven coil whose wrench column was not evaluated at this pose".into(),
            })
    }

    /// [`WrenchColumns::wrench`], or `None` when a coil `currents_a` drives has no column here
    /// (where [`WrenchColumns::covers`] is false): the currents are checked and covered in one
    /// pass, where a caller asking `covers` first read a swarm's thousand currents three times
    /// per wrench.
    ///
    /// # Errors
    /// [`FieldError::NonFinite`] for a non-finite current.
    pub fn try_wrench(
        &self,
        currents_a: &[f64],
        magnet: &Magnet,
    ) -> Result<Option<Wrench>, FieldError> {
        // One pass without branches over a swarm's thousand currents: every current finite,
        // and every driven coil held (a coil past `held` is not).
        let n = currents_a.len().min(self.held.len());
        let (mut finite, mut covered) = (true, true);
        for (a, held) in currents_a[..n].iter().zip(&self.held[..n]) {
            finite &= a.is_finite();
            covered &= *a == 0.0 || *held;
        }
        for a in &currents_a[n..] {
            finite &= a.is_finite();
            covered &= *a == 0.0;
        }
        if !finite {
            return Err(FieldError::NonFinite {
                what: "coil current".into(),
            });
        }
        if !covered {
            return Ok(None);
        }
        let amps = |i: &u32| currents_a.get(*i as usize).copied().unwrap_or(0.0);
        let mut w = Wrench::default();
        for (i, [force, torque]) in self.columns.coils.iter().zip(&self.columns.loads) {
            let a = amps(i);
            w.force_world_n += a * *force;
            w.torque_world_nm += a * *torque;
        }
        let mut b_center = Vec3::ZERO;
        for (i, field) in self.columns.coils.iter().zip(&self.columns.fields) {
            b_center += amps(i) * *field;
        }
        let m = magnet.magnetization_world(&self.pose, b_center);
        let scale = match self.m_act_world.length_squared() {
            0.0 => 0.0,
            norm2 => m.dot(self.m_act_world) / norm2,
        };
        w.force_world_n *= scale;
        w.torque_world_nm *= scale;
        Ok(Some(w))
    }
}

/// [`WrenchColumns`]' held columns, laid out for the contraction: each coil's index, its force
/// and torque per ampere, and its centroid field per ampere only for a magnet whose
/// magnetisation follows that field (a soft one). A swarm streams some hundred columns per
/// robot and load, so 52 bytes a column where the nine components of [`Column`] and an index
/// took 80.
#[derive(Debug, Clone)]
struct HeldColumns {
    coils: Vec<u32>,
    loads: Vec<[Vec3; 2]>,
    /// Whether the fields are kept: not for a hard magnet, whose magnetisation ignores them.
    keeps_fields: bool,
    fields: Vec<Vec3>,
}

impl HeldColumns {
    fn with_capacity(magnet: &Magnet, n: usize) -> Self {
        let keeps_fields = matches!(magnet.material(), Material::Soft { .. });
        Self {
            coils: Vec::with_capacity(n),
            loads: Vec::with_capacity(n),
            keeps_fields,
            fields: Vec::with_capacity(if keeps_fields { n } else { 0 }),
        }
    }

    fn of(magnet: &Magnet, columns: impl ExactSizeIterator<Item = (usize, Column)>) -> Self {
        let mut held = Self::with_capacity(magnet, columns.len());
        for (i, c) in columns {
            held.push(i, &c);
        }
        held
    }

    fn len(&self) -> usize {
        self.coils.len()
    }

    fn push(&mut self, i: usize, c: &Column) {
        // Coil sets index their coils in u32 (`CoilIndex`).
        self.coils.push(i as u32);
        self.loads.push([c.force, c.torque]);
        if self.keeps_fields {
            self.fields.push(c.field);
        }
    }

    /// Column `k`'s values (its coil stays).
    fn set(&mut self, k: usize, c: &Column) {
        self.loads[k] = [c.force, c.torque];
        if let Some(f) = self.fields.get_mut(k) {
            *f = c.field;
        }
    }
}

/// The brute-force [`wrench`]: the total field at every node of the magnet's volume rule, for
/// any [`FieldModel`].
///
/// # Errors
/// As [`wrench`].
pub fn wrench_volume<F: FieldModel + ?Sized>(
    coils: &F,
    currents_a: &[f64],
    magnet: &Magnet,
    pose: &MagnetPose,
) -> Result<Wrench, FieldError> {
    check_currents(currents_a)?;
    let mut buf = Vec::with_capacity(coils.n_coils());
    let b_center = total_field(coils, pose.p_world, currents_a, &mut buf)?.b;
    let m = magnet.magnetization_world(pose, b_center);
    let mut w = Wrench::default();
    for (p_node, offset, vol) in magnet.world_nodes(pose)? {
        let s = total_field(coils, p_node, currents_a, &mut buf)?;
        let (f, t) = node_wrench(&s, m * vol, offset);
        w.force_world_n += f;
        w.torque_world_nm += t;
    }
    Ok(w)
}

impl Magnet {
    /// Picks the cuboid's volume-rule order for `coils` at `pose` and keeps it (a point dipole
    /// stays at order 1), and makes `tol` the magnet's [`Magnet::tolerance`]: the order rises
    /// from 1 until no coil's force per ampere ([`actuation_volume`]) changes by more than `tol`
    /// times the largest one. Calibrate at the closest approach to the coils the scenario allows
    /// (the lowest height): farther poses converge faster. The volume order serves the
    /// brute-force paths and [`crate::magnet_interaction`]; [`actuation`] and [`wrench`] choose
    /// their rules per coil and pose from the tolerance.
    ///
    /// Returns the chosen order ([`MAX_ORDER`] if `tol` was never met).
    ///
    /// # Errors
    /// As [`actuation`]; [`FieldError::InvalidGeometry`] for a non-positive `tol`.
    pub fn calibrate_order<F: FieldModel + ?Sized>(
        &mut self,
        coils: &F,
        pose: &MagnetPose,
        tol: f64,
    ) -> Result<usize, FieldError> {
        if !tol.is_finite() || tol <= 0.0 {
            return Err(FieldError::InvalidGeometry {
                what: format!("quadrature tolerance {tol}"),
            });
        }
        if tol < 1.0 {
            self.set_tolerance(tol)?;
        }
        if matches!(self.body(), Body::PointDipole { .. }) {
            return Ok(1);
        }
        let forces = |m: &Magnet| -> Result<Vec<Vec3>, FieldError> {
            let a = actuation_volume(coils, m, pose)?;
            Ok((0..a.n_coils()).map(|c| a.force_per_ampere(c)).collect())
        };
        let mut trial = self.clone().with_order(1)?;
        let mut previous = forces(&trial)?;
        let mut chosen = MAX_ORDER;
        for order in 2..=MAX_ORDER {
            trial.set_order(order)?;
            let current = forces(&trial)?;
            let scale = current.iter().map(|f| f.length()).fold(0.0, f64::max);
            let change = current
                .iter()
                .zip(&previous)
                .map(|(a, b)| (*a - *b).length())
                .fold(0.0, f64::max);
            previous = current;
            if change <= tol * scale {
                chosen = order;
                break;
            }
        }
        self.set_order(chosen)?;
        Ok(chosen)
    }
}
