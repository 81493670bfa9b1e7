//! Forces, fields and torques on a magnet: per ampere of each coil (the actuation map) and for
//! given currents (the simulator's truth).

use magnav_core::{Actuation, FieldError, FieldModel, FieldSample, Mat3, RowKind, Vec3};
use serde::{Deserialize, Serialize};

use crate::magnet::{Body, Magnet, MagnetPose};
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

/// The linear map from coil currents to force, field and torque on one magnet, per ampere.
///
/// Nine rows in [`RowKind::ALL`] order (force N/A, field at the centroid T/A, torque about the
/// centroid N m/A), one column per coil. The force and torque are integrated over the magnet's
/// quadrature nodes (one node for a point dipole); the magnetisation is
/// [`Magnet::actuation_magnetization_world`] (saturated along the heading for a soft magnet).
///
/// # Errors
/// [`FieldError::OnWire`] when a node or the centroid lies on a filament,
/// [`FieldError::NonFinite`] for a non-finite pose.
pub fn actuation<F: FieldModel + ?Sized>(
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
    let mut a = Actuation::zeros(RowKind::ALL.to_vec(), n);
    for (r, values) in [force, field, torque].iter().enumerate() {
        for axis in 0..3 {
            let row = a.row_mut(3 * r + axis);
            row.iter_mut().zip(values).for_each(|(x, v)| *x = v[axis]);
        }
    }
    Ok(a)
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

/// The force and torque the currents `currents_a` exert on the magnet at `pose`.
///
/// Unlike [`actuation`], a soft magnet's magnetisation follows the actual field at its centroid
/// ([`Magnet::magnetization_world`]), so this is the simulator's (nonlinear) truth.
///
/// # Errors
/// As [`actuation`]; [`FieldError::NonFinite`] for a non-finite current.
pub fn wrench<F: FieldModel + ?Sized>(
    coils: &F,
    currents_a: &[f64],
    magnet: &Magnet,
    pose: &MagnetPose,
) -> Result<Wrench, FieldError> {
    if currents_a.iter().any(|i| !i.is_finite()) {
        return Err(FieldError::NonFinite {
            what: "coil current".into(),
        });
    }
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
    /// Picks the cuboid's quadrature order for `coils` at `pose` and keeps it (a point dipole
    /// stays at order 1): the order rises from 1 until no coil's force per ampere changes by more
    /// than `tol` times the largest one. Calibrate at the closest approach to the coils the
    /// scenario allows (the lowest height): farther poses converge faster.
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
        if matches!(self.body(), Body::PointDipole { .. }) {
            return Ok(1);
        }
        let forces = |m: &Magnet| -> Result<Vec<Vec3>, FieldError> {
            let a = actuation(coils, m, pose)?;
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
