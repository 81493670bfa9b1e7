//! The far field of an axisymmetric coil as a multipole series, and what truncating it costs.
//!
//! Outside the sphere through its outermost turn, a coil of concentric filaments (radius R_i,
//! N_i turns, coplanar) has the scalar potential psi = sum over odd l of c_l P_l(cos t) / r^(l+1),
//! c_l = (mu0 / 4) g_l sum N_i R_i^(l+1) per ampere, with g_1 = 1, g_3 = -3/4, g_5 = 5/8,
//! g_7 = -35/64 (from the on-axis field's binomial series; |g_l| <= 1). Because
//! |grad(P_l / r^(l+1))| <= (l + 1) / r^(l+2) (Legendre: (1 - x^2) P_l'^2 <= l (l + 1) (1 - P_l^2)),
//! dropping the terms from l = L on changes B by at most (mu0 / 4) sum_{l >= L} (l + 1) S_(l+1) / r^(l+2)
//! with S_j = sum |N_i| R_i^j <= S_2 R_max^(j-2): a geometric tail in q = (R_max / r)^2.

use magnav_core::{Vec3, units::MU0};

use crate::axisymmetric::Filament;

/// Far fields are only used where the tail ratio q = (R_max / r)^2 is at most this.
const MAX_TAIL_RATIO: f64 = 0.64;

/// Moments and bounds of one coil, computed once from its filaments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Multipole {
    /// sum |N_i| R_i, m: |B| <= mu0 s1 / (2 delta^2) at distance delta from every turn (Biot-Savart).
    pub s1: f64,
    /// sum |N_i| R_i^2, m^2.
    pub s2: f64,
    /// sum |N_i| R_i^4, m^4: bounds the l = 3 term exactly (|g_3| = 3/4), not by s2 R_max^2.
    pub s4: f64,
    /// sum N_i R_i^2 (signed), m^2: the moment per ampere is pi k1 along the axis.
    pub k1: f64,
    /// Innermost and outermost turn radius, m.
    pub r_min: f64,
    /// Outermost turn radius, m.
    pub r_max: f64,
    /// One filament with the coil's dipole and l = 3 moments (all turns of one sign, more than one
    /// radius); its field differs from the coil's from l = 5 on.
    pub equivalent: Option<Filament>,
    /// |sum N_i R_i^6 - N_eq a_eq^6|, m^6: the l = 5 mismatch of the equivalent filament.
    pub delta5: f64,
}

impl Multipole {
    /// The moments of `filaments` (at least one).
    pub(crate) fn new(filaments: &[Filament]) -> Self {
        let sum = |f: &dyn Fn(&Filament) -> f64| filaments.iter().map(f).sum::<f64>();
        let k1 = sum(&|f| f.turns() * f.radius().powi(2));
        let k3 = sum(&|f| f.turns() * f.radius().powi(4));
        let k5 = sum(&|f| f.turns() * f.radius().powi(6));
        let same_sign =
            filaments.iter().all(|f| f.turns() > 0.0) || filaments.iter().all(|f| f.turns() < 0.0);
        let (equivalent, delta5) = if filaments.len() > 1 && same_sign && k1 != 0.0 {
            // N a^2 = k1 and N a^4 = k3.
            let a2 = k3 / k1;
            (
                Some(Filament::new(a2.sqrt(), k1 / a2)),
                (k5 - k3 * a2).abs(),
            )
        } else {
            (None, 0.0)
        };
        Self {
            s1: sum(&|f| f.turns().abs() * f.radius()),
            s2: sum(&|f| f.turns().abs() * f.radius().powi(2)),
            s4: sum(&|f| f.turns().abs() * f.radius().powi(4)),
            k1,
            r_min: filaments
                .iter()
                .map(Filament::radius)
                .fold(f64::INFINITY, f64::min),
            r_max: filaments.iter().map(Filament::radius).fold(0.0, f64::max),
            equivalent,
            delta5,
        }
    }

    /// Bounds on |B - B_model| and |grad B - grad B_model| per ampere at distance `r` from the
    /// centre, for the model that keeps the terms below l = 2 k0 + 1 (k0 = 1: the dipole; k0 = 2:
    /// the equivalent filament, whose l = 5 term is off by `delta5`). `None` if r is too close.
    pub(crate) fn remainder(&self, r: f64, k0: u32) -> Option<(f64, f64)> {
        let far = FarParams::of(self);
        match k0 {
            1 => far.dipole_remainder(r),
            _ => {
                let (q, c, b_sum, g_sum) = far.tail_sums(r)?;
                // From k = 3 on: the k = 2 terms (6 q^2 and 42 q^2) are the l = 5 mismatch's.
                let (r3, q2) = (r * r * r, q * q);
                let l5 = 0.25 * MU0 * self.delta5 / (r3 * r3 * r);
                Some((
                    6.0 * l5 + c / r3 * (b_sum - 6.0 * q2),
                    42.0 * l5 / r + c / (r3 * r) * (g_sum - 42.0 * q2),
                ))
            }
        }
    }
}

/// What the far-field bounds of a coil depend on: sum |N_i| R_i^2, sum |N_i| R_i^4 and the
/// outermost radius. Every bound grows with each, so the componentwise maximum over a set
/// bounds every coil of it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct FarParams {
    pub s2: f64,
    pub s4: f64,
    pub r_max: f64,
}

impl FarParams {
    pub(crate) fn of(m: &Multipole) -> Self {
        Self {
            s2: m.s2,
            s4: m.s4,
            r_max: m.r_max,
        }
    }

    pub(crate) fn max(self, o: Self) -> Self {
        Self {
            s2: self.s2.max(o.s2),
            s4: self.s4.max(o.s4),
            r_max: self.r_max.max(o.r_max),
        }
    }

    /// An upper bound on the moment per ampere, pi sum |N_i| R_i^2 (A m^2 / A).
    pub(crate) fn moment_bound(&self) -> f64 {
        std::f64::consts::PI * self.s2
    }

    /// q = (R_max / r)^2, c = (mu0 / 4) s2 and the sums over k >= 2 of (2k + 2) q^k and
    /// (2k + 2)(2k + 3) q^k: with |c_l| <= (mu0 / 4) s2 R_max^(2k) for l = 2k + 1, the terms from
    /// l = 5 on change B by at most c / r^3 times the first and grad B by c / r^4 times the
    /// second (|B_l| <= (l + 1) |c_l| / r^(l+2), |grad B_l| <= (l + 1)(l + 2) |c_l| / r^(l+3)).
    /// Closed forms from sum k^j q^k (j = 0, 1, 2), no loop: the cutoff certifies every far coil
    /// with these. `None` if r is too close (q above `MAX_TAIL_RATIO`).
    fn tail_sums(&self, r: f64) -> Option<(f64, f64, f64, f64)> {
        let q = (self.r_max / r).powi(2);
        if q.is_nan() || q > MAX_TAIL_RATIO {
            return None;
        }
        let u = 1.0 / (1.0 - q);
        let (a1, a2, a3) = (q * u, q * u * u, q * (1.0 + q) * u * u * u);
        let b_sum = 2.0 * a2 + 2.0 * a1 - 4.0 * q;
        let g_sum = 4.0 * a3 + 10.0 * a2 + 6.0 * a1 - 20.0 * q;
        Some((q, 0.25 * MU0 * self.s2, b_sum, g_sum))
    }

    /// Bounds on |B - B_dipole| and |grad B - grad B_dipole| (operator norm) per ampere at
    /// distance `r` from the centre: the l = 3 term from s4 and |g_3| = 3/4 exactly, the rest
    /// from [`FarParams::tail_sums`]. `None` if r is too close.
    pub(crate) fn dipole_remainder(&self, r: f64) -> Option<(f64, f64)> {
        let (_, c, b_sum, g_sum) = self.tail_sums(r)?;
        let r3 = r * r * r;
        let l3 = 0.25 * MU0 * 0.75 * self.s4 / (r3 * r * r);
        Some((
            4.0 * l3 + c / r3 * b_sum,
            20.0 * l3 / r + c / (r3 * r) * g_sum,
        ))
    }
}

/// B per ampere of a point dipole of moment `moment` at offset `r` (no gradient).
#[inline]
pub(crate) fn dipole_b(moment: Vec3, r: Vec3) -> Vec3 {
    let r2 = r.length_squared();
    let inv_r2 = 1.0 / r2;
    let inv_r3 = inv_r2 / r2.sqrt();
    MU0 / (4.0 * std::f64::consts::PI) * inv_r3 * (3.0 * moment.dot(r) * inv_r2 * r - moment)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn seed() -> Vec<Filament> {
        (0..10)
            .map(|i| Filament::new((24.0 + 14.0 * f64::from(i)) * 1e-6, 1.0))
            .collect()
    }

    #[test]
    fn equivalent_filament_matches_the_dipole_and_octupole_moments() {
        let f = seed();
        let m = Multipole::new(&f);
        let eq = m.equivalent.unwrap();
        let k = |p: i32| f.iter().map(|f| f.radius().powi(p)).sum::<f64>();
        let k1 = eq.turns() * eq.radius().powi(2);
        let k3 = eq.turns() * eq.radius().powi(4);
        assert!((k1 - k(2)).abs() <= 1e-14 * k(2));
        assert!((k3 - k(4)).abs() <= 1e-14 * k(4));
        assert!(eq.radius() > m.r_min && eq.radius() < m.r_max);
        assert!(m.delta5 > 0.0 && m.delta5 < 0.5 * k(6));
    }

    /// The closed-form tails against the series summed term by term.
    #[test]
    fn closed_form_tails_equal_the_summed_series() {
        let m = Multipole::new(&seed());
        for r in [190e-6, 300e-6, 1e-3, 5e-3] {
            let q = (m.r_max / r).powi(2);
            let c = 0.25 * MU0 * m.s2;
            let sum = |from: u32, w: &dyn Fn(f64) -> f64| {
                (from..2000)
                    .map(|k| w(f64::from(k)) * q.powi(k as i32))
                    .sum::<f64>()
            };
            let b = |k: f64| 2.0 * k + 2.0;
            let g = |k: f64| (2.0 * k + 2.0) * (2.0 * k + 3.0);
            let l3 = 0.25 * MU0 * 0.75 * m.s4;
            let want1 = (
                4.0 * l3 / r.powi(5) + c / r.powi(3) * sum(2, &b),
                20.0 * l3 / r.powi(6) + c / r.powi(4) * sum(2, &g),
            );
            let l5 = 0.25 * MU0 * m.delta5 / r.powi(7);
            let want2 = (
                6.0 * l5 + c / r.powi(3) * sum(3, &b),
                42.0 * l5 / r + c / r.powi(4) * sum(3, &g),
            );
            for (got, want) in [
                (m.remainder(r, 1).unwrap(), want1),
                (m.remainder(r, 2).unwrap(), want2),
            ] {
                assert!(
                    (got.0 - want.0).abs() <= 1e-12 * want.0,
                    "{r}: {got:?} {want:?}"
                );
                assert!(
                    (got.1 - want.1).abs() <= 1e-12 * want.1,
                    "{r}: {got:?} {want:?}"
                );
            }
        }
    }

    #[test]
    fn remainders_fall_with_distance_and_refuse_the_near_field() {
        let m = Multipole::new(&seed());
        assert!(m.remainder(160e-6, 1).is_none());
        let (b1, g1) = m.remainder(1e-3, 1).unwrap();
        let (b2, g2) = m.remainder(2e-3, 1).unwrap();
        // The l = 3 term dominates: B falls like r^-5, the gradient like r^-6.
        assert!((b1 / b2 - 32.0).abs() < 3.0, "{}", b1 / b2);
        assert!((g1 / g2 - 64.0).abs() < 7.0, "{}", g1 / g2);
        let (e1, _) = m.remainder(1e-3, 2).unwrap();
        assert!(e1 < 0.1 * b1);
    }
}
