//! The point dipole: its field and gradient, and the dipole-dipole force and torque.

use magnav_core::{FieldError, FieldSample, Mat3, Vec3, units::MU0};

use crate::Wrench;

/// mu0 / (4 pi), exactly as the dipole formulas use it.
pub(crate) const MU0_4PI: f64 = MU0 / (4.0 * std::f64::consts::PI);

/// B (T) and its gradient (T/m) at offset `r_from_dipole` (m) from a point dipole of moment
/// `moment_world` (A m^2): B = mu0/(4 pi) (3 r (m.r)/r^5 - m/r^3).
///
/// # Errors
/// [`FieldError::InvalidGeometry`] at the dipole itself, [`FieldError::NonFinite`] for non-finite input.
pub fn dipole_field(moment_world: Vec3, r_from_dipole: Vec3) -> Result<FieldSample, FieldError> {
    if !moment_world.is_finite() || !r_from_dipole.is_finite() {
        return Err(FieldError::NonFinite {
            what: "dipole moment or offset".into(),
        });
    }
    let r2 = r_from_dipole.length_squared();
    let at_the_dipole = || FieldError::InvalidGeometry {
        what: "field point at the dipole (or so near that the field overflows)".into(),
    };
    if r2 == 0.0 {
        return Err(at_the_dipole());
    }
    let m = moment_world;
    let k = MU0 / (4.0 * std::f64::consts::PI);
    let outer = |a: Vec3, b: Vec3| Mat3::from_cols(a * b.x, a * b.y, a * b.z);
    if r2 == f64::INFINITY {
        // Past 1e154 m the squares overflow (the form below gave NaN): the same formulas in
        // the unit direction n and u = 1 / r, where the field underflows instead.
        let (n, u) = far_direction(r_from_dipole);
        let mn = m.dot(n);
        let u3 = u * u * u;
        let b = k * u3 * (3.0 * mn * n - m);
        let grad = (3.0 * k * u3 * u)
            * (outer(n, m) + outer(m, n) + Mat3::from_diagonal(Vec3::splat(mn))
                - (5.0 * mn) * outer(n, n));
        return Ok(FieldSample { b, grad });
    }
    let r = r_from_dipole;
    let inv_r2 = 1.0 / r2;
    let inv_r3 = inv_r2 / r2.sqrt();
    let mr = m.dot(r);
    let b = k * inv_r3 * (3.0 * mr * inv_r2 * r - m);
    // dB_i/dx_j = 3k/r^5 (m_j r_i + m_i r_j + (m.r) delta_ij - 5 (m.r) r_i r_j / r^2).
    let c = 3.0 * k * inv_r3 * inv_r2;
    let grad = c
        * (outer(r, m) + outer(m, r) + Mat3::from_diagonal(Vec3::splat(mr))
            - (5.0 * mr * inv_r2) * outer(r, r));
    if !(b.is_finite() && grad.is_finite()) {
        return Err(at_the_dipole());
    }
    Ok(FieldSample { b, grad })
}

/// The unit direction of an offset whose squared length overflows, and 1 / its length: scaled
/// to its largest entry first, so that neither overflows (0 where the length itself does).
fn far_direction(r: Vec3) -> (Vec3, f64) {
    let scale = r.abs().max_element();
    let unit = r / scale;
    (unit.normalize(), 1.0 / (scale * unit.length()))
}

/// Force (N) on dipole `m_target` at offset `r_source_to_target` from dipole `m_source` (A m^2).
///
/// F = 3 mu0 / (4 pi r^5) [(m1.r) m2 + (m2.r) m1 + (m1.m2) r - 5 (m1.r)(m2.r) r / r^2].
/// Returns zero for coincident dipoles (the force is undefined there; see [`dipole_field`]).
#[must_use]
pub fn dipole_dipole_force(m_source: Vec3, m_target: Vec3, r_source_to_target: Vec3) -> Vec3 {
    dipole_dipole_wrench(m_source, m_target, r_source_to_target).force_world_n
}

/// Torque (N m) on dipole `m_target` from dipole `m_source`: m_target x B_source.
#[must_use]
pub fn dipole_dipole_torque(m_source: Vec3, m_target: Vec3, r_source_to_target: Vec3) -> Vec3 {
    dipole_dipole_wrench(m_source, m_target, r_source_to_target).torque_world_nm
}

/// Force (N) and torque (N m, about its centre) on dipole `m_target` at offset
/// `r_source_to_target` from dipole `m_source` (A m^2): [`dipole_dipole_force`] and
/// [`dipole_dipole_torque`] in one pass, with one square root and one division. Zero for
/// coincident dipoles; a non-finite input gives a non-finite wrench.
#[must_use]
pub fn dipole_dipole_wrench(m_source: Vec3, m_target: Vec3, r_source_to_target: Vec3) -> Wrench {
    if r_source_to_target.length_squared() == 0.0 {
        return Wrench::default();
    }
    let (force_world_n, _, torque_world_nm) = point_model(m_source, m_target, r_source_to_target);
    Wrench {
        force_world_n,
        torque_world_nm,
    }
}

/// The point model's (force, field, torque) per ampere for a coil of moment `coil_moment` (per
/// ampere) at offset `r` from it, on a magnet of moment `mu_world`.
///
/// One square root and one division for all three (this runs for every far coil):
/// B = k (3 (m.r) r / r^2 - m) / r^3 and
/// F = 3 k / r^5 [(m.r) mu + (mu.r) m + (m.mu) r - 5 (m.r)(mu.r) r / r^2], k = mu0 / (4 pi).
#[inline]
pub(crate) fn point_model(coil_moment: Vec3, mu_world: Vec3, r: Vec3) -> (Vec3, Vec3, Vec3) {
    let (m, mu) = (coil_moment, mu_world);
    let r2 = r.length_squared();
    if r2 == f64::INFINITY {
        // Past 1e154 m the squares overflow and `a b inv_r2` became `inf * 0`: the same
        // formulas in the unit direction, scaled by u = 1 / r, where they underflow instead.
        let (n, u) = far_direction(r);
        let k_u3 = MU0_4PI * u * u * u;
        let (a, b) = (m.dot(n), mu.dot(n));
        let field = k_u3 * (3.0 * a * n - m);
        let force = (3.0 * k_u3 * u) * (a * mu + b * m + m.dot(mu) * n - (5.0 * a * b) * n);
        return (force, field, mu.cross(field));
    }
    let inv_r2 = 1.0 / r2;
    let k_r3 = MU0_4PI * inv_r2 * inv_r2.sqrt();
    let (a, b) = (m.dot(r), mu.dot(r));
    let field = k_r3 * ((3.0 * a * inv_r2) * r - m);
    let force =
        (3.0 * k_r3 * inv_r2) * (a * mu + b * m + m.dot(mu) * r - (5.0 * a * b * inv_r2) * r);
    (force, field, mu.cross(field))
}
