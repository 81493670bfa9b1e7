//! The field of one circular filament in its own cylinder coordinates, as four smooth scalars.
//!
//! With Q = B_r / r, the loop-frame field is B = (x Q, y Q, B_z) and its gradient needs only
//! Q, dQ/dr and S = dQ/dz = (1/r) dB_z/dr (curl B = 0), with dB_z/dz = -(2 Q + r dQ/dr)
//! (div B = 0). All four are even in r and finite on the axis, so no 1/r is ever formed.

use magnav_core::{Mat3, Vec3, units::MU0};

use crate::elliptic::{EllipticParts, Lanes, field_only_lanes, parts_lanes};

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

/// Distance from a filament's centre, in its radii (the larger of the cylinder radius and
/// |z|), from which its parts are those of its dipole.
///
/// Far away the closed form cancels: B_z is the difference of two terms of order R / d whose
/// result is of order (R / d)^3, so it loses digits like 5e-16 d / R (6e-10 relative at 1e6
/// radii, 6e-4 at 1e12, every digit at 1e16; from about 1e154 m its squares overflow and it gave
/// NaN). The dipole is off by the octupole's 1.5 (R / d)^2 instead. The two errors meet near
/// 1.4e5 radii, at about 7e-11 relative: 21 m from a microcoil, 1.4 km from a 4-coil coil, so no
/// field a scenario evaluates changes.
pub(crate) const FAR_DIPOLE_RADII: f64 = 1.4e5;

/// The cylinder radius sqrt(x^2 + y^2), m, without overflow: the plain form wherever it is
/// finite (bit for bit what the callers computed), else `hypot`.
#[inline]
pub(crate) fn cylinder_radius(x: f64, y: f64) -> f64 {
    let r = (x * x + y * y).sqrt();
    if r.is_finite() { r } else { x.hypot(y) }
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
        if self.is_far(r, z) {
            return Some(self.dipole_parts(r, z));
        }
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
        if self.is_far(r, z) {
            let p = self.dipole_parts(r, z);
            return Some((p.q, p.bz));
        }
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

    /// Q and B_z per ampere of `filaments` at (r, z), summed in their order, or `None` when the
    /// point is on one of their wires: the bits of adding [`Filament::field_parts`] one filament
    /// at a time, with four filaments computed side by side (a spiral's ten turns at one node
    /// are most of a column table's build).
    #[inline]
    pub(crate) fn sum_field_parts(filaments: &[Self], r: f64, z: f64) -> Option<(f64, f64)> {
        let (mut q, mut bz) = (0.0, 0.0);
        if Self::any_far(filaments, r, z) {
            for f in filaments {
                let (fq, fbz) = f.field_parts(r, z)?;
                q += fq;
                bz += fbz;
            }
            return Some((q, bz));
        }
        let mut groups = filaments.chunks_exact(4);
        for group in &mut groups {
            let at = LanePoint::new(group, r, z)?;
            let (e, d, f1) = field_only_lanes(at.m, at.m1);
            let (gq, gbz) = (at.q_of_field_parts(f1), at.bz(e, d));
            for (fq, fbz) in gq.to_array().into_iter().zip(gbz.to_array()) {
                q += fq;
                bz += fbz;
            }
        }
        for f in groups.remainder() {
            let (fq, fbz) = f.field_parts(r, z)?;
            q += fq;
            bz += fbz;
        }
        Some((q, bz))
    }

    /// The four parts per ampere of `filaments` at (r, z), summed in their order, or `None` on
    /// a wire: the bits of accumulating [`Filament::parts`] one filament at a time, four
    /// filaments side by side as in [`Filament::sum_field_parts`].
    #[inline]
    pub(crate) fn sum_parts(filaments: &[Self], r: f64, z: f64) -> Option<AxialParts> {
        let mut sum = AxialParts::default();
        if Self::any_far(filaments, r, z) {
            for f in filaments {
                sum.accumulate(&f.parts(r, z)?);
            }
            return Some(sum);
        }
        let mut groups = filaments.chunks_exact(4);
        for group in &mut groups {
            let at = LanePoint::new(group, r, z)?;
            let [e, d, f1, df1] = parts_lanes(at.m, at.m1);
            let q = at.q_of_parts(f1).to_array();
            let (q_r, s) = at.derivatives(f1, df1);
            let (q_r, s, bz) = (q_r.to_array(), s.to_array(), at.bz(e, d).to_array());
            for l in 0..4 {
                sum.accumulate(&AxialParts {
                    q: q[l],
                    q_r: q_r[l],
                    s: s[l],
                    bz: bz[l],
                });
            }
        }
        for f in groups.remainder() {
            sum.accumulate(&f.parts(r, z)?);
        }
        Some(sum)
    }

    /// Whether (r, z) is [`FAR_DIPOLE_RADII`] radii away or more.
    #[inline]
    fn is_far(&self, r: f64, z: f64) -> bool {
        r.max(z.abs()) >= FAR_DIPOLE_RADII * self.radius
    }

    /// Whether (r, z) is far from any of `filaments`: then they are summed one at a time, each
    /// by its closed form or its dipole, instead of four side by side.
    #[inline]
    fn any_far(filaments: &[Self], r: f64, z: f64) -> bool {
        let d = r.max(z.abs());
        filaments.iter().any(|f| d >= FAR_DIPOLE_RADII * f.radius)
    }

    /// The parts of the filament's dipole, N pi R^2 along z: with k = mu0 N R^2 / 4, d the
    /// distance, (rho, zeta) = (r, z) / d and u = 1 / d,
    /// Q = 3 k zeta u^4, dQ/dr = -15 k zeta rho u^5, dQ/dz = 3 k (1 - 5 zeta^2) u^5 and
    /// B_z = k (3 zeta^2 - 1) u^3. In ratios and powers of u nothing overflows: where u^3
    /// underflows the field is zero.
    fn dipole_parts(&self, r: f64, z: f64) -> AxialParts {
        let k = 0.25 * MU0 * self.turns * self.radius * self.radius;
        let d = r.hypot(z);
        let u = 1.0 / d;
        if u == 0.0 {
            // An infinite r (a caller's unguarded sqrt of an overflowed square) would make
            // rho NaN; the field there is zero.
            return AxialParts::default();
        }
        let (rho, zeta) = (r * u, z * u);
        let u3 = u * u * u;
        let (u4, u5) = (u3 * u, u3 * u * u);
        AxialParts {
            q: 3.0 * k * zeta * u4,
            q_r: -15.0 * k * zeta * rho * u5,
            s: 3.0 * k * (1.0 - 5.0 * zeta * zeta) * u5,
            bz: k * (3.0 * zeta * zeta - 1.0) * u3,
        }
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

/// Four filaments seen from one point (r, z), lane by lane the scalar closed form's terms:
/// [`Filament::parts`] and [`Filament::field_parts`] in SIMD lanes.
struct LanePoint {
    big_r: Lanes,
    r: Lanes,
    z: Lanes,
    d_r: Lanes,
    s_r: Lanes,
    alpha2: Lanes,
    inv_beta2: Lanes,
    beta: Lanes,
    m: Lanes,
    m1: Lanes,
    kappa: Lanes,
    bz_scale: Lanes,
}

impl LanePoint {
    /// The terms of `group` (four filaments) at (r, z), or `None` when the point is on a wire.
    #[inline]
    fn new(group: &[Filament], r: f64, z: f64) -> Option<Self> {
        let lanes = |f: fn(&Filament) -> f64| Lanes::new(std::array::from_fn(|l| f(&group[l])));
        let big_r = lanes(|f| f.radius);
        let (r, z) = (Lanes::splat(r), Lanes::splat(z));
        let d_r = big_r - r;
        let s_r = big_r + r;
        let alpha2 = d_r * d_r + z * z;
        if alpha2.simd_le(lanes(|f| f.wire_dist2)).any() {
            return None;
        }
        let beta2 = s_r * s_r + z * z;
        let inv_beta2 = Lanes::splat(1.0) / beta2;
        Some(Self {
            big_r,
            r,
            z,
            d_r,
            s_r,
            alpha2,
            inv_beta2,
            beta: beta2.sqrt(),
            m: Lanes::splat(4.0) * big_r * r * inv_beta2,
            m1: alpha2 * inv_beta2,
            kappa: lanes(|f| f.kappa),
            bz_scale: lanes(|f| f.bz_scale),
        })
    }

    /// kappa / beta^5, as `parts` forms it.
    #[inline]
    fn k5(&self) -> Lanes {
        self.kappa * (self.inv_beta2 * self.inv_beta2 / self.beta)
    }

    /// Q = B_r / r as `field_parts` forms it (its products grouped otherwise than `parts`').
    #[inline]
    fn q_of_field_parts(&self, f1: Lanes) -> Lanes {
        self.kappa * self.inv_beta2 * self.inv_beta2 / self.beta * self.z * f1
    }

    /// Q = B_r / r as `parts` forms it: kappa / beta^5 times z F1.
    #[inline]
    fn q_of_parts(&self, f1: Lanes) -> Lanes {
        self.k5() * self.z * f1
    }

    /// dQ/dr and S = dQ/dz.
    #[inline]
    fn derivatives(&self, f1: Lanes, df1: Lanes) -> (Lanes, Lanes) {
        let (k5, z, ib2) = (self.k5(), self.z, self.inv_beta2);
        let (four, five, two) = (Lanes::splat(4.0), Lanes::splat(5.0), Lanes::splat(2.0));
        let z2 = z * z;
        let s = k5 * (f1 - z2 * ib2 * (five * f1 + two * self.m * df1));
        let dm_dr_scaled =
            four * self.big_r * (self.big_r * self.big_r - self.r * self.r + z2) * ib2;
        let q_r = k5 * z * ib2 * (dm_dr_scaled * df1 - five * self.s_r * f1);
        (q_r, s)
    }

    /// B_z.
    #[inline]
    fn bz(&self, e: Lanes, d: Lanes) -> Lanes {
        self.bz_scale / self.beta
            * (self.m * d + Lanes::splat(2.0) * self.big_r * self.d_r * e / self.alpha2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The bits of Q and B_z from adding each filament's in turn, as the exact field did before
    /// it went in lanes.
    fn one_at_a_time(filaments: &[Filament], r: f64, z: f64) -> Option<[u64; 2]> {
        let (mut q, mut bz) = (0.0_f64, 0.0_f64);
        for f in filaments {
            let (fq, fbz) = f.field_parts(r, z)?;
            q += fq;
            bz += fbz;
        }
        Some([q.to_bits(), bz.to_bits()])
    }

    /// Filaments of radii `inner + pitch k` (k < count), every third of -2 turns, the others of 1.
    fn spiral(inner: f64, pitch: f64, count: usize) -> Vec<Filament> {
        (0..count)
            .map(|k| {
                Filament::new(
                    inner + pitch * k as f64,
                    if k % 3 == 2 { -2.0 } else { 1.0 },
                )
            })
            .collect()
    }

    /// Accumulating each filament's four parts in turn, as the gradient path did before.
    fn all_parts_one_at_a_time(filaments: &[Filament], r: f64, z: f64) -> Option<[u64; 4]> {
        let mut sum = AxialParts::default();
        for f in filaments {
            sum.accumulate(&f.parts(r, z)?);
        }
        Some([sum.q, sum.q_r, sum.s, sum.bz].map(f64::to_bits))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// The lanes give the bits of one filament at a time, for the field and for all four
        /// parts (the gradient's too): on the axis and far out (the
        /// series branch), near the turns (long arithmetic-geometric means beside short ones in
        /// the same group), for one to eleven filaments (whole groups and remainders).
        #[test]
        fn the_filaments_in_lanes_are_the_filaments_one_at_a_time(
            count in 1usize..12,
            inner in 5e-6..200e-6f64,
            pitch in 1e-6..30e-6f64,
            place in 0usize..3,
            (x, y) in (0.0..1.0f64, -1.0..1.0f64),
        ) {
            let filaments = spiral(inner, pitch, count);
            let (r, z) = match place {
                // Anywhere from the axis to far out (mixed branches in one group), any height.
                0 => (5e-3 * x, 2e-3 * y),
                // On the axis.
                1 => (0.0, 1e-3 * y),
                // A hair from a turn, in or out of the plane: long means beside short ones.
                _ => {
                    let turn = filaments[((x * 12.0) as usize) % count].radius();
                    (turn * (1.0 + 1e-6 * y), 1e-7 * turn * (x - 0.5))
                }
            };
            let lanes = Filament::sum_field_parts(&filaments, r, z)
                .map(|(q, bz)| [q.to_bits(), bz.to_bits()]);
            let serial = one_at_a_time(&filaments, r, z);
            prop_assert_eq!(lanes, serial, "the field at r {:e}, z {:e}", r, z);
            let all = Filament::sum_parts(&filaments, r, z)
                .map(|p| [p.q, p.q_r, p.s, p.bz].map(f64::to_bits));
            let all_serial = all_parts_one_at_a_time(&filaments, r, z);
            prop_assert_eq!(all, all_serial, "all four parts at r {:e}, z {:e}", r, z);
        }
    }

    #[test]
    fn a_point_on_any_wire_of_a_group_has_no_field() {
        let filaments = spiral(24e-6, 14e-6, 10);
        for f in &filaments {
            assert_eq!(Filament::sum_field_parts(&filaments, f.radius(), 0.0), None);
            assert_eq!(one_at_a_time(&filaments, f.radius(), 0.0), None);
            assert_eq!(Filament::sum_parts(&filaments, f.radius(), 0.0), None);
        }
        let (q, bz) = Filament::sum_field_parts(&filaments, 0.0, 50e-6).expect("off the wires");
        assert!(q.is_finite() && bz.is_finite() && bz != 0.0);
    }
}
