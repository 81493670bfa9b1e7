//! The field of one circular filament in its own cylinder coordinates, as four smooth scalars.
//!
//! With Q = B_r / r, the loop-frame field is B = (x Q, y Q, B_z) and its gradient needs only
//! Q, dQ/dr and S = dQ/dz = (1/r) dB_z/dr (curl B = 0), with dB_z/dz = -(2 Q + r dQ/dr)
//! (div B = 0). All four are even in r and finite on the axis, so no 1/r is ever formed.

use magnav_core::{Mat3, Vec3, units::MU0};

use crate::elliptic::EllipticParts;

/// Points closer than this many loop radii to the filament are on the wire.
///
/// The closed form's input R - r carries a relative error of about eps R / distance, so below
/// 1e-9 R even the position of the point is not known well enough for a meaningful field.
pub const ON_WIRE_RELATIVE_DISTANCE: f64 = 1e-9;

/// Constants of one filament, computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Filament {
    radius: f64,
    turns: f64,
    // 8 mu0 N R^2 / pi and mu0 N / (2 pi): the prefactors of Q and B_z per ampere.
    kappa: f64,
    bz_scale: f64,
    wire_dist2: f64,
}

/// Q, dQ/dr, S = dQ/dz and B_z, per ampere, at one point (linear in the current, so they add).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct AxialParts {
    pub q: f64,
    pub q_r: f64,
    pub s: f64,
    pub bz: f64,
}

impl AxialParts {
    #[inline]
    pub(crate) fn accumulate(&mut self, other: &Self) {
        self.q += other.q;
        self.q_r += other.q_r;
        self.s += other.s;
        self.bz += other.bz;
    }

    /// B and its gradient in the loop frame at loop-frame point (x, y, .) with r = hypot(x, y).
    #[inline]
    pub(crate) fn cartesian(self, x: f64, y: f64, r: f64) -> (Vec3, Mat3) {
        // On the axis any azimuth works: x = y = 0 zeroes every term that uses it.
        let (c, s) = if r > 0.0 { (x / r, y / r) } else { (1.0, 0.0) };
        let b = Vec3::new(x * self.q, y * self.q, self.bz);
        let gxx = self.q + x * c * self.q_r;
        let gxy = x * s * self.q_r;
        let gyy = self.q + y * s * self.q_r;
        let gxz = x * self.s;
        let gyz = y * self.s;
        let gzz = -(2.0 * self.q + r * self.q_r);
        let grad = Mat3::from_cols(
            Vec3::new(gxx, gxy, gxz),
            Vec3::new(gxy, gyy, gyz),
            Vec3::new(gxz, gyz, gzz),
        );
        (b, grad)
    }
}

impl Filament {
    /// A filament of `radius` (m, > 0) with `turns` co-located turns.
    pub(crate) fn new(radius: f64, turns: f64) -> Self {
        let pi = std::f64::consts::PI;
        let d = ON_WIRE_RELATIVE_DISTANCE * radius;
        Self {
            radius,
            turns,
            kappa: 8.0 * MU0 * turns * radius * radius / pi,
            bz_scale: MU0 * turns / (2.0 * pi),
            wire_dist2: d * d,
        }
    }

    /// The parts at cylinder coordinates (r >= 0, z), or `None` on the wire.
    #[inline]
    pub(crate) fn parts(&self, r: f64, z: f64) -> Option<AxialParts> {
        let big_r = self.radius;
        let d_r = big_r - r;
        let s_r = big_r + r;
        let z2 = z * z;
        let alpha2 = d_r * d_r + z2;
        if alpha2 <= self.wire_dist2 {
            return None;
        }
        let beta2 = s_r * s_r + z2;
        let inv_beta2 = 1.0 / beta2;
        let m = 4.0 * big_r * r * inv_beta2;
        // 1 - m as alpha^2 / beta^2: exact near the wire, where 1.0 - m would lose every digit.
        let m1 = alpha2 * inv_beta2;
        let ell = EllipticParts::new(m, m1);
        let beta = beta2.sqrt();
        let inv_beta5 = inv_beta2 * inv_beta2 / beta;
        let k5 = self.kappa * inv_beta5;
        let q = k5 * z * ell.f1;
        let s = k5 * (ell.f1 - z2 * inv_beta2 * (5.0 * ell.f1 + 2.0 * m * ell.df1));
        let dm_dr_scaled = 4.0 * big_r * (big_r * big_r - r * r + z2) * inv_beta2;
        let q_r = k5 * z * inv_beta2 * (dm_dr_scaled * ell.df1 - 5.0 * s_r * ell.f1);
        // B_z = mu0 N I / (2 pi beta) [K + (R^2 - r^2 - z^2)/alpha^2 E], rewritten as
        // m D + 2 R (R - r) E / alpha^2 so that the axis (m -> 0) has no cancellation.
        let bz = self.bz_scale / beta * (m * ell.d + 2.0 * big_r * d_r * ell.e / alpha2);
        Some(AxialParts { q, q_r, s, bz })
    }

    /// Q = B_r / r and B_z only (no gradient), or `None` on the wire: the face quadrature of a
    /// magnet needs B alone, and skipping the derivative terms saves about a fifth of the work.
    #[inline]
    pub(crate) fn field_parts(&self, r: f64, z: f64) -> Option<(f64, f64)> {
        let big_r = self.radius;
        let d_r = big_r - r;
        let s_r = big_r + r;
        let alpha2 = d_r * d_r + z * z;
        if alpha2 <= self.wire_dist2 {
            return None;
        }
        let beta2 = s_r * s_r + z * z;
        let inv_beta2 = 1.0 / beta2;
        let m = 4.0 * big_r * r * inv_beta2;
        let (e, d, f1) = EllipticParts::field_only(m, alpha2 * inv_beta2);
        let beta = beta2.sqrt();
        let q = self.kappa * inv_beta2 * inv_beta2 / beta * z * f1;
        let bz = self.bz_scale / beta * (m * d + 2.0 * big_r * d_r * e / alpha2);
        Some((q, bz))
    }

    /// Radius, m.
    pub(crate) fn radius(&self) -> f64 {
        self.radius
    }

    /// Turns (signed).
    pub(crate) fn turns(&self) -> f64 {
        self.turns
    }
}
