//! Far coils at O(1) each, with a rigorous bound: the coil's point dipole acting on the magnet's
//! total moment, or exactly zero.
//!
//! For a coil at distance d from the centroid (centre to centre) the *point model* of its column
//! is B1(p) for the field, (mu . grad) B1(p) for the force and mu x B1(p) for the torque, with
//! B1 the coil's dipole field and mu = M V. Its error has two parts (`docs/physics.md`, "Coil
//! cutoff"):
//!
//! * the coil's multipole tail B - B1 ([`FarParams::dipole_remainder`], at d - rho over the
//!   magnet's bounding ball of radius rho);
//! * the magnet's extent: B1 varies over the body. A body symmetric about its centroid has no odd
//!   moments, and every component of B1 and its derivatives is harmonic, so the second-order term
//!   (1/2) tr(S H) (S = <s s^T>, H the Hessian) equals (1/2) tr((S - lambda I) H) for any lambda:
//!   at most (1/2) (I_max - I_min) |H|, where the I are S's eigenvalues (L_k^2 / 12 for a
//!   cuboid), zero for a cube. The fourth-order remainder is bounded by <|s|^4>. Derivatives come
//!   from B1 = (mu0 / 4 pi) grad (m . grad)(1/r) and |n-th derivative of 1/r| <= n! / r^(n+1) as
//!   a symmetric n-linear form (the directional derivative is n! P_n / r^(n+1), |P_n| <= 1, and a
//!   symmetric form's norm is attained on the diagonal).
//!
//! A column whose whole size is bounded below the allowance is zero: |B| <= |B1| + tail, and
//! the force and torque likewise over the bounding ball. |B1| and |grad B1| are largest on the
//! coil's axis; on a planar array (every axis along z, every centre in one plane) the magnet is
//! seen nearly edge-on from the far coils, where both are about half that
//! ([`Extent::above_coil_plane`]), and the zero cutoff comes about a fifth closer.

use magnav_core::Vec3;

use crate::magnet::{Body, Magnet};
use crate::multipole::FarParams;

use crate::dipole::MU0_4PI;

/// Absolute bounds (or allowances) for one column's force (N/A), field (T/A), torque (N m/A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Triple {
    pub force: f64,
    pub field: f64,
    pub torque: f64,
}

impl Triple {
    /// Every part within `allow` (NaN never fits).
    pub(crate) fn fits(&self, allow: &Triple) -> bool {
        self.force <= allow.force && self.field <= allow.field && self.torque <= allow.torque
    }
}

/// The magnet as the far-field bounds see it (at the actuation magnetisation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Extent {
    /// |M| V, A m^2.
    mu: f64,
    /// Where only the torque about the world's z axis is read ([`Extent::planar_torque`]),
    /// |M_xy| V: (M x B)_z = M_x B_y - M_y B_x is at most |M_xy| |B|. `None`: the whole torque.
    mu_turning_z: Option<f64>,
    /// Radius of the bounding ball about the centroid, m.
    rho: f64,
    /// sqrt(<|s|^2>), m: bounds <|s|> (Cauchy-Schwarz), the torque's lever arm.
    rms: f64,
    /// I_max - I_min of the second-moment tensor <s s^T>, m^2.
    spread: f64,
    /// <|s|^4>, m^4.
    fourth: f64,
    /// Where every coil's axis is the world's z and every centre lies in one plane z = z0, the
    /// centroid's height |z - z0| above it ([`Extent::above_coil_plane`]). `None`: coils of any
    /// axis anywhere.
    plane_height: Option<f64>,
}

impl Extent {
    pub(crate) fn of(magnet: &Magnet, m_world: Vec3) -> Self {
        let mu = m_world.length() * magnet.volume_m3();
        match *magnet.body() {
            Body::PointDipole { .. } => Self {
                mu,
                mu_turning_z: None,
                rho: 0.0,
                rms: 0.0,
                spread: 0.0,
                fourth: 0.0,
                plane_height: None,
            },
            Body::Cuboid { size_body_m: l } => {
                // Uniform on [-L/2, L/2]: <x^2> = L^2 / 12, <x^4> = L^4 / 80.
                let i = (l * l) / 12.0;
                let fourth = (l.x.powi(4) + l.y.powi(4) + l.z.powi(4)) / 80.0
                    + 2.0 * (i.x * i.y + i.y * i.z + i.z * i.x);
                Self {
                    mu,
                    mu_turning_z: None,
                    rho: 0.5 * l.length(),
                    rms: (i.x + i.y + i.z).sqrt(),
                    spread: i.max_element() - i.min_element(),
                    fourth,
                    plane_height: None,
                }
            }
        }
    }

    /// The bounds of the torque about the world's z axis alone (the only torque a robot moving
    /// in the plane feels), for magnetisation `m_world`: the part of the torque that turns the
    /// moment, M x B, scales with M's horizontal part only, and vanishes for a vertical moment;
    /// the lever arm's part, s x (M.grad) B, keeps its bound.
    pub(crate) fn planar_torque(self, magnet: &Magnet, m_world: Vec3) -> Self {
        Self {
            mu_turning_z: Some(m_world.truncate().length() * magnet.volume_m3()),
            ..self
        }
    }

    /// The column bounds of coils whose axes are all the world's z and whose centres all lie in
    /// one plane, `height_m` below the centroid (`None` or a non-finite height: no such plane).
    ///
    /// Seen from such a coil the magnet is nearly edge-on, and a dipole's field and gradient
    /// there are about half what they are on its axis. For a dipole m at offset r, with
    /// c = |m.r| / (|m| |r|), |B1| = k |m| sqrt(1 + 3 c^2) / |r|^3, and the gradient's
    /// eigenvalues are (3 k |m| / |r|^4) (c, -c/2 +- sqrt(1 + 5 c^2 / 4)): its norm is
    /// (3 k |m| / |r|^4) (c/2 + sqrt(1 + 5 c^2 / 4)). Both grow with c, from 1 and 1 in the
    /// coils' plane to 2 and 2 on the axis (the bounds without a plane). Over the magnet's
    /// bounding ball c <= (height + rho) / (d - rho).
    pub(crate) fn above_coil_plane(self, height_m: Option<f64>) -> Self {
        Self {
            plane_height: height_m.filter(|h| h.is_finite()).map(f64::abs),
            ..self
        }
    }

    /// The dipole's field and gradient factors at distance `r` from a coil, for points at most
    /// `lift` off the coils' plane: 2 and 2 without a plane ([`Extent::above_coil_plane`]).
    fn dipole_factors(&self, r: f64, lift: f64) -> (f64, f64) {
        match self.plane_height {
            None => (2.0, 2.0),
            Some(h) => {
                let c = ((h + lift) / r).min(1.0);
                (
                    (1.0 + 3.0 * c * c).sqrt(),
                    0.5 * c + (1.0 + 1.25 * c * c).sqrt(),
                )
            }
        }
    }

    /// Bounds on the point model's error for a coil of parameters `far` whose centre is `d`
    /// from the centroid; `None` where the coil's multipole series is not known to converge
    /// over the magnet.
    pub(crate) fn model_error(&self, far: &FarParams, d: f64) -> Option<Triple> {
        let r = d - self.rho;
        if r.is_nan() || r <= 0.0 {
            return None;
        }
        let (eb_r, eg_r) = far.dipole_remainder(r)?;
        let (eb_d, _) = far.dipole_remainder(d)?;
        // (mu0 / 4 pi) |mu| |m_coil|: the scale of every derivative term.
        let k = MU0_4PI * self.mu * far.moment_bound();
        let (d2, r2) = (d * d, r * r);
        let (d5, r7) = (d2 * d2 * d, r2 * r2 * r2 * r);
        // Force: (1/2) spread 5! / d^6 + <|s|^4> 7! / 4! / r^8; torque: M x <B1> gives
        // (1/2) spread 4! / d^5 + <|s|^4> 6! / 4! / r^7, <s x (M.grad) B1> gives
        // spread 4! / d^5 + <|s|^4> 6! / 3! / r^7.
        let torque = match self.mu_turning_z {
            None => {
                self.mu * (eb_r + self.rms * eg_r)
                    + k * (36.0 * self.spread / d5 + 150.0 * self.fourth / r7)
            }
            // M x <B1> with |M_xy| for |M|; the lever arm's terms as they are.
            Some(mu_z) => {
                let k_z = MU0_4PI * mu_z * far.moment_bound();
                mu_z * eb_r
                    + k_z * (12.0 * self.spread / d5 + 30.0 * self.fourth / r7)
                    + self.mu * self.rms * eg_r
                    + k * (24.0 * self.spread / d5 + 120.0 * self.fourth / r7)
            }
        };
        Some(Triple {
            force: self.mu * eg_r
                + k * (60.0 * self.spread / (d5 * d) + 210.0 * self.fourth / (r7 * r)),
            field: eb_d,
            torque,
        })
    }

    /// Bounds on the column itself (how far it is from zero), as [`Extent::model_error`]: the
    /// smaller of two. One bounds the coil's field over the magnet's bounding ball (at d - rho).
    /// The other is the point model's own size at the centroid (at d) plus its error: past the
    /// point model's reach that is the sharper, by about (d / (d - rho))^4 for the force.
    pub(crate) fn column_size(&self, far: &FarParams, d: f64) -> Option<Triple> {
        let r = d - self.rho;
        if r.is_nan() || r <= 0.0 {
            return None;
        }
        let (eb_r, eg_r) = far.dipole_remainder(r)?;
        let (eb_d, _) = far.dipole_remainder(d)?;
        let km = MU0_4PI * far.moment_bound();
        let (b_factor, g_factor) = self.dipole_factors(r, self.rho);
        let (b_ball, g_ball) = (
            b_factor * km / (r * r * r) + eb_r,
            (3.0 * g_factor) * km / (r * r * r * r) + eg_r,
        );
        let mu_turning = self.mu_turning_z.unwrap_or(self.mu);
        let torque = match self.mu_turning_z {
            None => self.mu * (b_ball + self.rms * g_ball),
            Some(mu_z) => mu_z * b_ball + self.mu * self.rms * g_ball,
        };
        let (b_factor_d, g_factor_d) = self.dipole_factors(d, 0.0);
        let b_d = b_factor_d * km / (d * d * d);
        let ball = Triple {
            force: self.mu * g_ball,
            field: b_d + eb_d,
            torque,
        };
        let Some(err) = self.model_error(far, d) else {
            return Some(ball);
        };
        // The point model: (mu . grad) B1, B1 and mu x B1 at the centroid.
        let point = Triple {
            force: self.mu * (3.0 * g_factor_d) * km / (d * d * d * d) + err.force,
            field: b_d + err.field,
            torque: mu_turning * b_d + err.torque,
        };
        Some(Triple {
            force: ball.force.min(point.force),
            field: ball.field.min(point.field),
            torque: ball.torque.min(point.torque),
        })
    }
}

/// The smallest distance (to a relative 1e-3, rounded up) from which `bound` fits `allow` for
/// good, given that `bound` only falls with distance; infinity if it never does.
///
/// Every answer is a distance at which `bound` was evaluated and fits, so any search order is
/// as rigorous as bisection; the order only sets the cost. The bounds are sums of inverse powers
/// of the distance, nearly straight in log-log, so the search steps by the log-log secant of
/// the bound's largest excess over `allow` (four to eight evaluations, at most a dozen, where
/// bisection took fourteen or more), and by halving in log d past a dozen steps.
pub(crate) fn threshold(
    allow: &Triple,
    rho: f64,
    far: &FarParams,
    bound: impl Fn(f64) -> Option<Triple>,
) -> f64 {
    // Whether the bound fits at d, and its largest log-excess over the allowance there (a
    // guide only: the decisions are `fits`').
    let probe = |d: f64| match bound(d) {
        Some(b) => (b.fits(allow), log_excess(&b, allow)),
        None => (false, f64::INFINITY),
    };
    // Below this the tail series is not known to converge anywhere on the magnet.
    let mut lo = (rho + 1.25 * far.r_max) * (1.0 + 1e-12);
    if lo.is_nan() || lo <= 0.0 {
        lo = f64::MIN_POSITIVE;
    }
    let (fits_lo, mut e_lo) = probe(lo);
    if fits_lo {
        return lo;
    }
    // The first guess falls like d^-3 from lo (the slowest leading term: the field's), so it is
    // usually past the threshold; past an unfit guess the log-log secant through the last two
    // reaches a fifth beyond its root (the bracket doubles where there is no secant).
    let mut hi = if e_lo.is_finite() && e_lo > 0.0 {
        lo * (e_lo / 3.0).exp().max(2.0)
    } else {
        2.0 * lo
    };
    let mut extensions = 0;
    let mut e_hi = loop {
        if !hi.is_finite() || extensions > 128 {
            return f64::INFINITY;
        }
        let (fits_hi, e) = probe(hi);
        if fits_hi {
            break e;
        }
        let grow = if e.is_finite() && e_lo.is_finite() && e_lo > e {
            let slope = (e_lo - e) / (hi / lo).ln();
            (1.2 * e / slope).exp().max(1.1)
        } else {
            2.0
        };
        // Nothing below an unfit distance fits either.
        (lo, e_lo) = (hi, e);
        hi *= grow;
        extensions += 1;
    };
    // The secant's retained end has its excess halved each time the same end is kept
    // (Illinois), so that both ends close in; past a dozen steps, plain halving in log d.
    let (mut steps, mut below, mut last_fit) = (0, true, None);
    while hi - lo > 1e-3 * hi {
        let mut trial = (lo * hi).sqrt();
        if steps < 12 && e_lo.is_finite() && e_hi.is_finite() && e_lo > 0.0 && e_lo > e_hi {
            let guess = lo * (hi / lo).powf(e_lo / (e_lo - e_hi));
            // Just short of the guess and just past it in turn.
            let aimed = guess * if below { 1.0 - 4e-4 } else { 1.0 + 4e-4 };
            below = !below;
            if aimed > lo && aimed < hi {
                trial = aimed;
            }
        }
        steps += 1;
        let (fits_trial, e) = probe(trial);
        if fits_trial {
            (hi, e_hi) = (trial, e);
            if last_fit == Some(true) {
                e_lo *= 0.5;
            }
            last_fit = Some(true);
        } else {
            (lo, e_lo) = (trial, e);
            if last_fit == Some(false) {
                e_hi *= 0.5;
            }
            last_fit = Some(false);
        }
    }
    hi
}

/// The largest ln(bound / allowance) over the three parts (minus infinity where every part is
/// unconstrained; NaN parts, such as 0 / 0, are passed over).
fn log_excess(b: &Triple, allow: &Triple) -> f64 {
    [
        (b.force, allow.force),
        (b.field, allow.field),
        (b.torque, allow.torque),
    ]
    .into_iter()
    .map(|(v, a)| (v / a).ln())
    .fold(f64::NEG_INFINITY, f64::max)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::dipole::point_model;
    use crate::magnet::Material;

    fn seed() -> (Magnet, Vec3) {
        let m = Vec3::new(0.0, 0.0, -5.1e4);
        let magnet = Magnet::cuboid(
            Vec3::new(300e-6, 300e-6, 250e-6),
            Material::Hard {
                magnetization_body_a_per_m: m,
            },
        )
        .unwrap();
        (magnet, m)
    }

    #[test]
    fn cuboid_moments_match_a_fine_midpoint_sum() {
        let (magnet, m) = seed();
        let e = Extent::of(&magnet, m);
        let n = 60;
        let (mut s2, mut s4, mut rho) = (0.0, 0.0, 0.0_f64);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let u = |a: usize, l: f64| ((a as f64 + 0.5) / n as f64 - 0.5) * l;
                    let s = Vec3::new(u(i, 300e-6), u(j, 300e-6), u(k, 250e-6));
                    s2 += s.length_squared();
                    s4 += s.length_squared().powi(2);
                    rho = rho.max(s.length());
                }
            }
        }
        let count = (n * n * n) as f64;
        assert!((e.rms.powi(2) - s2 / count).abs() < 1e-3 * e.rms.powi(2));
        assert!((e.fourth - s4 / count).abs() < 2e-3 * e.fourth);
        assert!(e.rho >= rho && e.rho < 1.02 * rho);
        assert!((e.spread - (300e-6f64.powi(2) - 250e-6f64.powi(2)) / 12.0).abs() < 1e-20);
        assert!((e.mu - 5.1e4 * 300e-6 * 300e-6 * 250e-6).abs() < 1e-18);
    }

    /// The bounds against the truth: one seed microcoil, the column from the order-14 volume
    /// rule (converged far beyond these errors at these distances), magnets of every kind and
    /// orientation. Both bounds must hold; the printout shows how loose they are.
    #[test]
    fn model_error_and_column_size_bound_the_truth() {
        use crate::{CoilSet, MagnetPose, PlanarSpiral, actuation_volume};
        let coil = PlanarSpiral::seed_microcoil(Vec3::ZERO).unwrap();
        let far = FarParams::of(coil.multipole());
        let coil_moment = coil.moment_per_ampere();
        let set: CoilSet = std::iter::once(coil.into()).collect();
        let mut unit = crate::test_rng::uniform(0x9e37_79b9_7f4a_7c15u64);
        let mut loosest = [f64::INFINITY; 3];
        let mut tightest = [f64::INFINITY; 3];
        for case in 0..300 {
            let dir = Vec3::new(unit() - 0.5, unit() - 0.5, unit() - 0.5).normalize();
            let magnet = match case % 3 {
                0 => Magnet::cuboid(
                    Vec3::new(300e-6, 300e-6, 250e-6),
                    Material::Hard {
                        magnetization_body_a_per_m: dir * 1e6,
                    },
                ),
                1 => Magnet::cuboid(
                    Vec3::new(450e-6, 150e-6, 0.5e-6),
                    Material::Soft {
                        chi_eff: 100.0,
                        saturation_a_per_m: 4.85e5,
                    },
                ),
                _ => Magnet::point_dipole(
                    2.25e-11,
                    Material::Hard {
                        magnetization_body_a_per_m: dir * 1e6,
                    },
                ),
            }
            .unwrap()
            .with_order(14)
            .unwrap();
            let d = 0.9e-3 + 5e-3 * unit() * unit();
            let azimuth = std::f64::consts::TAU * unit();
            let z = (250e-6 + 500e-6 * unit()).min(0.9 * d);
            let h = (d * d - z * z).sqrt();
            let pose = MagnetPose::new(
                Vec3::new(h * azimuth.cos(), h * azimuth.sin(), z),
                std::f64::consts::TAU * unit(),
            );
            let m_world = magnet.actuation_magnetization_world(&pose);
            let extent = Extent::of(&magnet, m_world);
            // The coil faces +z from the origin: its plane is z = 0.
            let above = extent.above_coil_plane(Some(z));
            let (Some(err), Some(size), Some(planar)) = (
                extent.model_error(&far, d),
                extent.column_size(&far, d),
                above.column_size(&far, d),
            ) else {
                continue;
            };
            let a = actuation_volume(&set, &magnet, &pose).unwrap();
            let truth = [
                Vec3::new(a.row(0)[0], a.row(1)[0], a.row(2)[0]),
                Vec3::new(a.row(3)[0], a.row(4)[0], a.row(5)[0]),
                Vec3::new(a.row(6)[0], a.row(7)[0], a.row(8)[0]),
            ];
            let (f, b, t) = point_model(coil_moment, m_world * magnet.volume_m3(), pose.p_world);
            let model = [f, b, t];
            let bounds = [err.force, err.field, err.torque];
            let sizes = [size.force, size.field, size.torque];
            let planar = [planar.force, planar.field, planar.torque];
            for g in 0..3 {
                assert!(
                    truth[g].length() <= planar[g] && planar[g] <= sizes[g],
                    "case {case} d {d} z {z} group {g}: planar size {:e} against {:e} and {:e}",
                    planar[g],
                    truth[g].length(),
                    sizes[g]
                );
                tightest[g] = tightest[g].min(planar[g] / truth[g].length());
                let e = (model[g] - truth[g]).length();
                assert!(
                    e <= bounds[g],
                    "case {case} d {d} group {g}: error {e:e} > bound {:e}",
                    bounds[g]
                );
                assert!(truth[g].length() <= sizes[g], "case {case} group {g}: size");
                if e > 0.0 {
                    loosest[g] = loosest[g].min(bounds[g] / e);
                }
            }
        }
        println!("smallest bound / error (force, field, torque): {loosest:?}");
        println!("smallest planar size / column (force, field, torque): {tightest:?}");
    }

    /// Edge-on from a far coil of a flat array the column bound is about half the bound for a
    /// coil of any axis at that distance, and it falls off with the height above the plane.
    #[test]
    fn the_coil_plane_halves_an_edge_on_column_bound() {
        let (magnet, m) = seed();
        let e = Extent::of(&magnet, m);
        let far = FarParams::of(
            crate::PlanarSpiral::seed_microcoil(Vec3::ZERO)
                .unwrap()
                .multipole(),
        );
        for d in [3e-3, 5e-3, 8e-3] {
            let any = e.column_size(&far, d).unwrap();
            let low = e
                .above_coil_plane(Some(275e-6))
                .column_size(&far, d)
                .unwrap();
            let high = e.above_coil_plane(Some(d)).column_size(&far, d).unwrap();
            assert!(low.force < 0.55 * any.force, "{d}: {low:?} {any:?}");
            assert!(low.field < 0.55 * any.field, "{d}: {low:?} {any:?}");
            // Straight above the coil (c = 1) the plane gives nothing, but the centroid's point
            // model still beats the bounding ball.
            assert!(
                high.force <= any.force && high.force > 0.7 * any.force,
                "{d}"
            );
            assert_eq!(e.above_coil_plane(Some(f64::NAN)), e);
        }
    }

    #[test]
    fn point_model_is_the_dipole_dipole_interaction() {
        let (m, mu, r) = (
            Vec3::new(1e-7, -2e-7, 3e-7),
            Vec3::new(-4e-7, 0.5e-7, 1e-6),
            Vec3::new(1.1e-3, -0.4e-3, 0.3e-3),
        );
        let (f, b, t) = point_model(m, mu, r);
        let s = crate::dipole::dipole_field(m, r).unwrap();
        let close = |a: Vec3, b: Vec3| (a - b).length() <= 1e-13 * b.length();
        assert!(close(b, s.b));
        assert!(close(f, s.grad * mu));
        assert!(close(f, crate::dipole::dipole_dipole_force(m, mu, r)));
        assert!(close(t, mu.cross(s.b)));
    }

    /// The secant search ends where bisection would (the first fitting distance, to 1e-3) in a
    /// handful of evaluations: sums of two inverse powers of any degree and weight, for any
    /// allowance, and the cutoff's own bounds.
    #[test]
    fn thresholds_take_a_handful_of_evaluations() {
        let far = FarParams {
            s2: 9.186e-8,
            s4: 1.3537e-15,
            r_max: 150e-6,
        };
        let mut unit = crate::test_rng::uniform(0x2545_f491_4f6c_dd1du64);
        let mut most = 0;
        let mut hist = [0usize; 30];
        for _ in 0..2000 {
            let (k1, k2) = (2.0 + 6.0 * unit(), 2.0 + 6.0 * unit());
            let (c1, c2) = (
                10f64.powf(-20.0 + 8.0 * unit()),
                10f64.powf(-24.0 + 8.0 * unit()),
            );
            let allow = Triple {
                force: 10f64.powf(-12.0 + 4.0 * unit()),
                field: f64::INFINITY,
                torque: f64::INFINITY,
            };
            let calls = std::cell::Cell::new(0);
            let bound = |d: f64| {
                calls.set(calls.get() + 1);
                Some(Triple {
                    force: c1 / d.powf(k1) + c2 / d.powf(k2),
                    field: 0.0,
                    torque: 0.0,
                })
            };
            let d = threshold(&allow, 250e-6, &far, bound);
            let fits = |d: f64| bound(d).unwrap().fits(&allow);
            let lo = (250e-6 + 1.25 * far.r_max) * (1.0 + 1e-12);
            if d == lo {
                continue;
            }
            let n = calls.get();
            assert!(
                fits(d) && !fits(d * (1.0 - 1e-3)),
                "{k1} {k2} {c1:e} {c2:e}: {d}"
            );
            most = most.max(n);
            hist[n.min(29)] += 1;
        }
        let (runs, total) = hist
            .iter()
            .enumerate()
            .fold((0, 0), |(r, t), (n, k)| (r + k, t + n * k));
        // Bisection: fourteen or more each.
        assert!(most <= 12 && total <= 7 * runs, "{hist:?}");
        // The cutoff's bounds for the seed robot, as `cutoff_columns` asks for them.
        let (magnet, m) = seed();
        let e = Extent::of(&magnet, m).above_coil_plane(Some(275e-6));
        let cut = Triple {
            force: 2.7e-10,
            field: 4.8e-8,
            torque: 5.7e-14,
        };
        for bound in [
            &(|d| e.model_error(&far, d)) as &dyn Fn(f64) -> Option<Triple>,
            &|d| e.column_size(&far, d),
        ] {
            let calls = std::cell::Cell::new(0);
            let d = threshold(&cut, e.rho, &far, |d| {
                calls.set(calls.get() + 1);
                bound(d)
            });
            assert!(bound(d).unwrap().fits(&cut) && !bound(0.999 * d).unwrap().fits(&cut));
            assert!(calls.get() <= 8, "{} evaluations", calls.get());
        }
    }

    #[test]
    fn thresholds_are_where_the_monotone_bound_starts_to_fit() {
        let (magnet, m) = seed();
        let e = Extent::of(&magnet, m);
        let far = FarParams {
            s2: 9.186e-8,
            s4: 1.3537e-15,
            r_max: 150e-6,
        };
        let allow = Triple {
            force: 2.7e-10,
            field: 4.8e-8,
            torque: 5.7e-14,
        };
        let d = threshold(&allow, e.rho, &far, |d| e.model_error(&far, d));
        assert!(e.model_error(&far, d).unwrap().fits(&allow));
        assert!(!e.model_error(&far, 0.999 * d).unwrap().fits(&allow));
        assert!(d > 1e-3 && d < 5e-3, "{d}");
        let z = threshold(&allow, e.rho, &far, |d| e.column_size(&far, d));
        assert!(z > d, "{z} {d}");
        let never = Triple {
            force: 0.0,
            field: 0.0,
            torque: 0.0,
        };
        assert_eq!(
            threshold(&never, e.rho, &far, |d| e.model_error(&far, d)),
            f64::INFINITY
        );
    }
}
