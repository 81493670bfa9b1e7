//! Complete elliptic integrals K(m), E(m) (parameter m = k^2) and the combinations the loop
//! field needs, without cancellation anywhere in 0 <= m < 1.
//!
//! Two branches: below [`SERIES_BRANCH_M`] Taylor series (the axis and the far field, where the
//! closed form's brackets cancel to O(m^2)); above it the arithmetic-geometric mean, which gives
//! K and E together from one loop of about four square roots and converges quadratically even as
//! m -> 1. The caller passes 1 - m separately (computed as alpha^2 / beta^2) so that the
//! near-wire region keeps its digits.

use crate::series::{D_SERIES, DF1_SERIES, E_SERIES, F1_SERIES};

/// Below this parameter the series branch is used.
///
/// At m = 0.1 the closed forms lose at most about 1/m^2 ~ 1e2..1e3 ulps (F1) and the truncated
/// series (18 terms) keep a relative tail below 3e-17, so both branches are accurate at the seam.
pub const SERIES_BRANCH_M: f64 = 0.1;

/// K(m) and E(m), the complete elliptic integrals of the first and second kind.
///
/// `m` is the parameter (k^2), `m1 = 1 - m` its complement, passed separately so that a caller
/// who knows it more accurately than `1.0 - m` (near the wire of a loop) keeps that accuracy.
/// Returns infinities for `m1 <= 0` (K diverges).
///
/// ```
/// let (k, e) = magfield::elliptic::complete_elliptic(0.5, 0.5);
/// assert!((k - 1.854_074_677_301_372).abs() < 1e-15);
/// assert!((e - 1.350_643_881_047_675_5).abs() < 1e-15);
/// ```
#[must_use]
pub fn complete_elliptic(m: f64, m1: f64) -> (f64, f64) {
    if m < SERIES_BRANCH_M {
        let e = horner(&E_SERIES, m);
        (e + m * horner(&D_SERIES, m), e)
    } else {
        agm(m, m1)
    }
}

/// K and E by the arithmetic-geometric mean (Abramowitz & Stegun 17.6).
fn agm(m: f64, m1: f64) -> (f64, f64) {
    if m1 <= 0.0 {
        return (f64::INFINITY, 1.0);
    }
    let mut a = 1.0_f64;
    let mut b = m1.sqrt();
    // E = K (1 - sum_n 2^(n-1) c_n^2), c_0^2 = m.
    let mut sum = 0.5 * m;
    let mut weight = 0.5;
    // Quadratic convergence: 3 steps at m = 0.1, 6 at m1 = 1e-16; the cap is a safety net only.
    for _ in 0..40 {
        let c = 0.5 * (a - b);
        let a_next = 0.5 * (a + b);
        b = (a * b).sqrt();
        a = a_next;
        weight *= 2.0;
        sum += weight * c * c;
        // Once c < 1e-8 a, the next c is below 1e-16 a: a has converged and the sum is complete.
        if c.abs() <= 1e-8 * a {
            break;
        }
    }
    let k = std::f64::consts::FRAC_PI_2 / a;
    (k, k * (1.0 - sum))
}

// Plain multiply-add, not `f64::mul_add`: without a target-cpu that has FMA the latter is a
// software libm call, which made the series branch four times slower than the AGM.
#[inline]
fn horner(coeffs: &[f64], x: f64) -> f64 {
    coeffs.iter().rev().fold(0.0, |acc, c| acc * x + c)
}

/// The elliptic functions of one loop evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EllipticParts {
    /// E(m).
    pub e: f64,
    /// (K - E) / m.
    pub d: f64,
    /// F1(m) = ((2 - m) E - 2 (1 - m) K) / (2 (1 - m) m^2): B_r / r up to a geometric factor.
    pub f1: f64,
    /// dF1/dm.
    pub df1: f64,
}

impl EllipticParts {
    /// The parts at parameter `m`, complement `m1 = 1 - m > 0`.
    pub(crate) fn new(m: f64, m1: f64) -> Self {
        if m < SERIES_BRANCH_M {
            return Self {
                e: horner(&E_SERIES, m),
                d: horner(&D_SERIES, m),
                f1: horner(&F1_SERIES, m),
                df1: horner(&DF1_SERIES, m),
            };
        }
        let (k, e) = agm(m, m1);
        let d = (k - e) / m;
        let f1 = ((2.0 - m) * e - 2.0 * m1 * k) / (2.0 * m1 * m * m);
        // dN/dm = 3 (K - E) / 2 for N = (2 - m) E - 2 (1 - m) K, from the closed forms of dK/dm
        // and dE/dm; the rest is the quotient rule.
        let df1 = (0.75 * d + m * f1) / (m1 * m) - 2.0 * f1 / m;
        Self { e, d, f1, df1 }
    }

    /// E, (K - E)/m and F1 only: what B (without its gradient) needs. Same branches as `new`.
    #[inline]
    pub(crate) fn field_only(m: f64, m1: f64) -> (f64, f64, f64) {
        if m < SERIES_BRANCH_M {
            return (
                horner(&E_SERIES, m),
                horner(&D_SERIES, m),
                horner(&F1_SERIES, m),
            );
        }
        let (k, e) = agm(m, m1);
        let d = (k - e) / m;
        let f1 = ((2.0 - m) * e - 2.0 * m1 * k) / (2.0 * m1 * m * m);
        (e, d, f1)
    }
}

/// Lanes of [`field_only_lanes`] and [`parts_lanes`]: four parameters side by side.
pub(crate) type Lanes = wide::f64x4;

/// [`EllipticParts::field_only`] of four parameters at once, each lane bit for bit the scalar
/// one: a lane takes the branch the scalar takes, and its arithmetic-geometric mean stops at the
/// scalar's step while the other lanes go on. Square roots and divisions are most of a loop
/// field's cost, and the SIMD units do two or four at once.
#[inline]
pub(crate) fn field_only_lanes(m: Lanes, m1: Lanes) -> (Lanes, Lanes, Lanes) {
    let [e, d, f1] = by_branch(m, m1, [&E_SERIES, &D_SERIES, &F1_SERIES], |k, e| {
        let (d, f1) = d_and_f1(m, m1, k, e);
        [e, d, f1]
    });
    (e, d, f1)
}

/// [`EllipticParts::new`] of four parameters at once (E, D, F1, dF1/dm), each lane bit for bit
/// the scalar one, as [`field_only_lanes`].
#[inline]
pub(crate) fn parts_lanes(m: Lanes, m1: Lanes) -> [Lanes; 4] {
    by_branch(
        m,
        m1,
        [&E_SERIES, &D_SERIES, &F1_SERIES, &DF1_SERIES],
        |k, e| {
            let (d, f1) = d_and_f1(m, m1, k, e);
            let df1 = (Lanes::splat(0.75) * d + m * f1) / (m1 * m) - Lanes::splat(2.0) * f1 / m;
            [e, d, f1, df1]
        },
    )
}

/// Each lane's series (below [`SERIES_BRANCH_M`]) or its closed forms from K and E, as the
/// scalar branches choose; a branch no lane takes is not computed.
#[inline]
fn by_branch<const N: usize>(
    m: Lanes,
    m1: Lanes,
    series: [&[f64]; N],
    closed: impl Fn(Lanes, Lanes) -> [Lanes; N],
) -> [Lanes; N] {
    let in_series = m.simd_lt(Lanes::splat(SERIES_BRANCH_M));
    let any_series = in_series.any();
    let taylor: [Lanes; N] = if any_series {
        std::array::from_fn(|i| {
            series[i]
                .iter()
                .rev()
                .fold(Lanes::splat(0.0), |acc, c| acc * m + Lanes::splat(*c))
        })
    } else {
        [Lanes::splat(0.0); N]
    };
    if any_series && in_series.all() {
        return taylor;
    }
    let (k, e) = agm_lanes(m, m1);
    let exact = closed(k, e);
    std::array::from_fn(|i| in_series.select(taylor[i], exact[i]))
}

/// D = (K - E) / m and F1 from K and E, as [`EllipticParts::new`] forms them.
#[inline]
fn d_and_f1(m: Lanes, m1: Lanes, k: Lanes, e: Lanes) -> (Lanes, Lanes) {
    let two = Lanes::splat(2.0);
    let d = (k - e) / m;
    let f1 = ((two - m) * e - two * m1 * k) / (two * m1 * m * m);
    (d, f1)
}

/// [`agm`] of four parameters: each lane's steps are the scalar's, and a lane that has
/// converged keeps its values while the others go on.
#[inline]
fn agm_lanes(m: Lanes, m1: Lanes) -> (Lanes, Lanes) {
    let (zero, half, one, two) = (
        Lanes::splat(0.0),
        Lanes::splat(0.5),
        Lanes::splat(1.0),
        Lanes::splat(2.0),
    );
    // A lane whose complement is not positive gets the scalar's (inf, 1) at the end.
    let not_positive = m1.simd_le(zero);
    let mut a = one;
    let mut b = not_positive.select(zero, m1.sqrt());
    let mut sum = half * m;
    let mut weight = half;
    let mut active = !not_positive;
    let converged = Lanes::splat(1e-8);
    for _ in 0..40 {
        if !active.any() {
            break;
        }
        let c = half * (a - b);
        let a_next = half * (a + b);
        let b_next = (a * b).sqrt();
        let w_next = weight * two;
        let s_next = sum + w_next * c * c;
        // K and E read only a and the sum; a stopped lane's b and weight feed only its own
        // later steps, which are discarded.
        a = active.select(a_next, a);
        sum = active.select(s_next, sum);
        b = b_next;
        weight = w_next;
        active &= !c.abs().simd_le(converged * a_next);
    }
    let k = Lanes::splat(std::f64::consts::FRAC_PI_2) / a;
    (
        not_positive.select(Lanes::splat(f64::INFINITY), k),
        not_positive.select(one, k * (one - sum)),
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Each lane is the scalar `field_only` and `new` bit for bit, with lanes that converge in different
    /// numbers of steps side by side. A converged lane that went on stepping would differ in
    /// the last bit for about one parameter in a thousand, so the sweep is long.
    #[test]
    fn the_lanes_are_the_scalar_parts_bit_for_bit() {
        let bits = |x: f64| x.to_bits();
        // A low-discrepancy sweep of 1 - m over 1e-16 .. 1 for the first lane; the others
        // fixed at a short mean, the series branch, and the far end of the sweep.
        let mut t = 0.0_f64;
        for i in 0..40_000 {
            t = (t + 0.618_033_988_749_894_9) % 1.0;
            let m1_long = 10f64.powf(-16.0 * t);
            let others = [
                (0.5, 0.5),
                (0.05, 0.95),
                (
                    1.0 - 10f64.powf(-16.0 * (1.0 - t)),
                    10f64.powf(-16.0 * (1.0 - t)),
                ),
            ];
            let (m2, m1_2) = others[i % 3];
            let m = [1.0 - m1_long, m2, 0.3 * t, 0.99];
            let m1 = [m1_long, m1_2, 1.0 - 0.3 * t, 0.01];
            let (e, d, f1) = field_only_lanes(Lanes::new(m), Lanes::new(m1));
            let all = parts_lanes(Lanes::new(m), Lanes::new(m1)).map(|v| v.to_array());
            for l in 0..4 {
                let (se, sd, sf1) = EllipticParts::field_only(m[l], m1[l]);
                assert!(
                    bits(e.to_array()[l]) == bits(se)
                        && bits(d.to_array()[l]) == bits(sd)
                        && bits(f1.to_array()[l]) == bits(sf1),
                    "lane {l} at m = {}, 1 - m = {:e}",
                    m[l],
                    m1[l]
                );
                let p = EllipticParts::new(m[l], m1[l]);
                assert_eq!(
                    all.map(|v| bits(v[l])),
                    [p.e, p.d, p.f1, p.df1].map(bits),
                    "all parts, lane {l} at m = {}, 1 - m = {:e}",
                    m[l],
                    m1[l]
                );
            }
        }
        // The complement at zero: K diverges in that lane alone, as in the scalar.
        let (e, _, _) = field_only_lanes(
            Lanes::new([1.0, 0.5, 0.2, 0.7]),
            Lanes::new([0.0, 0.5, 0.8, 0.3]),
        );
        assert_eq!(
            bits(e.to_array()[0]),
            bits(EllipticParts::field_only(1.0, 0.0).0)
        );
        assert_eq!(
            bits(e.to_array()[3]),
            bits(EllipticParts::field_only(0.7, 0.3).0)
        );
    }

    #[test]
    fn branches_agree_at_the_seam() {
        let m = SERIES_BRANCH_M;
        let s = EllipticParts::new(m * (1.0 - 1e-15), 1.0 - m);
        let a = EllipticParts::new(m, 1.0 - m);
        for (x, y) in [(s.e, a.e), (s.d, a.d), (s.f1, a.f1), (s.df1, a.df1)] {
            assert!((x - y).abs() <= 2e-12 * y.abs(), "{x} vs {y}");
        }
    }

    #[test]
    fn legendre_relation_holds() {
        // E K' + E' K - K K' = pi/2 for complementary parameters.
        for m in [0.01, 0.1, 0.3, 0.5, 0.8, 0.99] {
            let (k, e) = complete_elliptic(m, 1.0 - m);
            let (kp, ep) = complete_elliptic(1.0 - m, m);
            let lhs = e * kp + ep * k - k * kp;
            assert!(
                (lhs - std::f64::consts::FRAC_PI_2).abs() < 1e-14,
                "m={m}: {lhs}"
            );
        }
    }

    #[test]
    fn near_one_matches_logarithmic_asymptote() {
        // K ~ ln(4/sqrt(m1)) + (m1/4)(ln(4/sqrt(m1)) - 1), E ~ 1 + (m1/2)(ln(4/sqrt(m1)) - 1/2).
        let m1: f64 = 1e-12;
        let l = (4.0 / m1.sqrt()).ln();
        let (k, e) = complete_elliptic(1.0 - m1, m1);
        assert!((k - (l + 0.25 * m1 * (l - 1.0))).abs() < 1e-13 * k);
        assert!((e - (1.0 + 0.5 * m1 * (l - 0.5))).abs() < 1e-14);
    }

    #[test]
    fn derivative_of_f1_matches_finite_difference() {
        for m in [0.05, 0.2, 0.5, 0.9] {
            let h = 1e-6;
            let fp = EllipticParts::new(m + h, 1.0 - m - h).f1;
            let fm = EllipticParts::new(m - h, 1.0 - m + h).f1;
            let df = EllipticParts::new(m, 1.0 - m).df1;
            assert!(
                ((fp - fm) / (2.0 * h) - df).abs() < 1e-7 * df.abs(),
                "m={m}"
            );
        }
    }
}
