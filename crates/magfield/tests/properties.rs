//! Physical properties of the loop and spiral fields, for random geometry (proptest).
#![allow(clippy::unwrap_used)]

use magfield::{CircularLoop, Coil, CoilSet, PlanarSpiral, dipole_field};
use magnav_core::{FieldError, FieldModel, FieldSample, Mat3, Vec3, units::MU0};
use proptest::prelude::*;

mod common;
use common::unit_vec;

const ZERO_SAMPLE: FieldSample = FieldSample {
    b: Vec3::ZERO,
    grad: Mat3::ZERO,
};

fn point() -> impl Strategy<Value = Vec3> {
    (-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// Loop-frame distance of `p` from the filament of `l`, in radii.
fn wire_distance(l: &CircularLoop, p: Vec3) -> f64 {
    let rot = l.frame().world_from_coil().transpose();
    let q = rot * (p - l.frame().center_world());
    let r = q.x.hypot(q.y);
    (r - l.radius_m()).hypot(q.z) / l.radius_m()
}

/// Central-difference Jacobian J[j][i] = dB_i/dx_j (same layout as FieldSample::grad).
fn fd_jacobian(f: impl Fn(Vec3) -> Vec3, p: Vec3, h: f64) -> Mat3 {
    let col = |e: Vec3| (f(p + h * e) - f(p - h * e)) / (2.0 * h);
    Mat3::from_cols(col(Vec3::X), col(Vec3::Y), col(Vec3::Z))
}

fn frob(m: Mat3) -> f64 {
    (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt()
}

fn arb_loop() -> impl Strategy<Value = CircularLoop> {
    (point(), unit_vec(), 0.2f64..2.0, 1.0f64..50.0)
        .prop_map(|(c, a, r, n)| CircularLoop::new(c * 1e-3, a, r * 1e-3, n).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn gradient_matches_finite_differences_and_b_is_div_and_curl_free(
        l in arb_loop(), p in point()
    ) {
        let p = p * 1e-3;
        prop_assume!(wire_distance(&l, p) > 0.05);
        let s = l.field_per_ampere(p).unwrap();
        let h = 1e-6 * l.radius_m();
        let j = fd_jacobian(|q| l.field_per_ampere(q).unwrap().b, p, h);
        let scale = frob(s.grad).max(s.b.length() / l.radius_m() * 1e-3);
        prop_assert!(frob(j - s.grad) <= 1e-5 * scale, "fd {j:?} vs {:?}", s.grad);
        // div B and curl B of the *finite-difference* Jacobian: B itself is physical.
        let div = j.x_axis.x + j.y_axis.y + j.z_axis.z;
        let curl = Vec3::new(j.y_axis.z - j.z_axis.y, j.z_axis.x - j.x_axis.z, j.x_axis.y - j.y_axis.x);
        prop_assert!(div.abs() <= 1e-5 * scale);
        prop_assert!(curl.length() <= 1e-5 * scale);
    }

    #[test]
    fn analytic_gradient_is_symmetric_and_traceless(l in arb_loop(), p in point()) {
        let p = p * 1e-3;
        prop_assume!(wire_distance(&l, p) > 1e-3);
        let g = l.field_per_ampere(p).unwrap().grad;
        let scale = frob(g);
        prop_assert!(frob(g - g.transpose()) <= 1e-13 * scale);
        prop_assert!((g.x_axis.x + g.y_axis.y + g.z_axis.z).abs() <= 1e-13 * scale);
    }

    #[test]
    fn rigid_motion_of_coil_and_point_together_rotates_the_field(
        l in arb_loop(), p in point(), axis in unit_vec(), angle in -3.0f64..3.0, shift in point()
    ) {
        let p = p * 1e-3;
        prop_assume!(wire_distance(&l, p) > 1e-2);
        let rot = Mat3::from_axis_angle(axis, angle);
        let t = shift * 1e-3;
        let f = l.frame();
        let moved = CircularLoop::new(rot * f.center_world() + t, rot * f.axis_world(),
                                      l.radius_m(), l.turns()).unwrap();
        let a = l.field_per_ampere(p).unwrap();
        let b = moved.field_per_ampere(rot * p + t).unwrap();
        prop_assert!((b.b - rot * a.b).length() <= 1e-12 * a.b.length());
        let g = rot * a.grad * rot.transpose();
        prop_assert!(frob(b.grad - g) <= 1e-11 * frob(g));
    }

    #[test]
    fn field_is_linear_in_turns_and_current(l in arb_loop(), p in point(), i in -5.0f64..5.0) {
        let p = p * 1e-3;
        prop_assume!(wire_distance(&l, p) > 1e-2);
        let f = l.frame();
        let one = CircularLoop::new(f.center_world(), f.axis_world(), l.radius_m(), 1.0).unwrap();
        let a = l.field_per_ampere(p).unwrap().scaled(i);
        let b = one.field_per_ampere(p).unwrap().scaled(i * l.turns());
        prop_assert!((a.b - b.b).length() <= 1e-13 * a.b.length().max(1e-300));
        let set = CoilSet::new(vec![Coil::Loop(l.clone())]);
        let c = set.field(p, &[i]).unwrap();
        prop_assert!((c.b - a.b).length() <= 1e-14 * a.b.length().max(1e-300));
    }

    #[test]
    fn coil_set_superposes_its_coils(a in arb_loop(), b in arb_loop(), p in point(),
                                     ia in -2.0f64..2.0, ib in -2.0f64..2.0) {
        let p = p * 1e-3;
        prop_assume!(wire_distance(&a, p) > 1e-2 && wire_distance(&b, p) > 1e-2);
        let set = CoilSet::new(vec![a.clone().into(), b.clone().into()]);
        let total = set.field(p, &[ia, ib]).unwrap();
        let sum = a.field_per_ampere(p).unwrap().scaled(ia)
            .add(&b.field_per_ampere(p).unwrap().scaled(ib));
        let scale = sum.b.length() + total.b.length();
        prop_assert!((total.b - sum.b).length() <= 1e-14 * scale);
        let floor = scale / a.radius_m().min(b.radius_m());
        prop_assert!(frob(total.grad - sum.grad) <= 1e-14 * (frob(sum.grad) + frob(total.grad) + floor));
    }

    #[test]
    fn spiral_is_the_sum_of_its_turns(c in point(), axis in unit_vec(), p in point()) {
        let c = c * 1e-4;
        let p = p * 2e-4;
        let sp = PlanarSpiral::new(c, axis, 24e-6, 7e-6, 7e-6, 10).unwrap();
        let loops: Vec<CircularLoop> = sp.radii_m().iter()
            .map(|&r| CircularLoop::new(c, axis, r, 1.0).unwrap()).collect();
        prop_assume!(loops.iter().all(|l| wire_distance(l, p) > 1e-2));
        let mut sum = ZERO_SAMPLE;
        for l in &loops { sum = sum.add(&l.field_per_ampere(p).unwrap()); }
        let s = sp.field_per_ampere(p).unwrap();
        prop_assert!((s.b - sum.b).length() <= 1e-13 * sum.b.length());
        // The centre has a zero gradient: floor the scale with |B| / R_inner.
        prop_assert!(frob(s.grad - sum.grad) <= 1e-12 * (frob(sum.grad) + sum.b.length() / 24e-6), "{:?} vs {:?}", s, sum);
    }

    #[test]
    fn far_field_is_the_dipole_to_second_order(l in arb_loop(), dir in unit_vec(), d in 20.0f64..300.0) {
        let r = l.radius_m();
        let p = l.frame().center_world() + dir * (d * r);
        let s = l.field_per_ampere(p).unwrap();
        let dip = dipole_field(l.moment_per_ampere(), p - l.frame().center_world()).unwrap();
        // The loop's next multipole (the octupole) is O((R/d)^2) relative to the dipole.
        let eps = (1.0 / d).powi(2);
        prop_assert!((s.b - dip.b).length() <= 3.0 * eps * dip.b.length());
        prop_assert!(frob(s.grad - dip.grad) <= 6.0 * eps * frob(dip.grad));
    }

    #[test]
    fn on_axis_matches_the_textbook_formula(r in 1e-5f64..1e-1, zr in -50.0f64..50.0, n in 1.0f64..500.0) {
        let l = CircularLoop::new(Vec3::ZERO, Vec3::Z, r, n).unwrap();
        let z = zr * r;
        let s = l.field_per_ampere(Vec3::new(0.0, 0.0, z)).unwrap();
        let exact = MU0 * n * r * r / (2.0 * (r * r + z * z).powf(1.5));
        prop_assert!((s.b.z - exact).abs() <= 1e-14 * exact);
        prop_assert!(s.b.x == 0.0 && s.b.y == 0.0);
        // dBz/dz = -3 mu0 N R^2 z / (2 (R^2 + z^2)^2.5), and dBx/dx = dBy/dy = -dBz/dz / 2.
        let dbz = -3.0 * MU0 * n * r * r * z / (2.0 * (r * r + z * z).powf(2.5));
        let scale = exact / r;
        prop_assert!((s.dbi_dxj(2, 2) - dbz).abs() <= 1e-13 * scale);
        prop_assert!((s.dbi_dxj(0, 0) + 0.5 * dbz).abs() <= 1e-13 * scale);
    }

    #[test]
    fn near_the_axis_the_field_is_continuous(rho in 1e-12f64..1e-3, zr in -3.0f64..3.0, phi in 0.0f64..6.3) {
        // The series branch: the off-axis values approach the axis values to O(rho^2).
        let l = CircularLoop::new(Vec3::ZERO, Vec3::Z, 1e-3, 1.0).unwrap();
        let z = zr * 1e-3;
        let p = Vec3::new(rho * 1e-3 * phi.cos(), rho * 1e-3 * phi.sin(), z);
        let a = l.field_per_ampere(p).unwrap();
        let b = l.field_per_ampere(Vec3::new(0.0, 0.0, z)).unwrap();
        let scale = b.b.length();
        prop_assert!((a.b - b.b).length() <= (2.0 * rho + 1e-14) * scale);
        prop_assert!(frob(a.grad - b.grad) <= (5.0 * rho + 1e-13) * scale / 1e-3);
    }
}

#[test]
fn a_point_on_the_wire_is_a_typed_error_not_a_nan() {
    let l =
        CircularLoop::new(Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0, 1.0, 0.0), 0.5, 3.0).unwrap();
    let rot = l.frame().world_from_coil();
    let on = l.frame().center_world() + rot * Vec3::new(0.5 * 0.6, 0.5 * 0.8, 0.0);
    assert!(matches!(
        l.field_per_ampere(on),
        Err(FieldError::OnWire { coil: 0, .. })
    ));
    let set = CoilSet::new(vec![
        CircularLoop::new(Vec3::new(10.0, 0.0, 0.0), Vec3::Z, 1.0, 1.0)
            .unwrap()
            .into(),
        l.into(),
    ]);
    let mut out = Vec::new();
    assert!(matches!(
        set.unit_fields(on, &mut out),
        Err(FieldError::OnWire { coil: 1, .. })
    ));
    // Just off the wire (1e-6 R) the field is finite and about mu0 N I / (2 pi d).
    let near = CircularLoop::new(Vec3::ZERO, Vec3::Z, 1.0, 1.0).unwrap();
    let s = near
        .field_per_ampere(Vec3::new(1.0 + 1e-6, 0.0, 0.0))
        .unwrap();
    let expected = MU0 / (2.0 * std::f64::consts::PI * 1e-6);
    assert!((s.b.length() - expected).abs() < 1e-4 * expected);
    assert!(matches!(
        near.field_per_ampere(Vec3::new(f64::NAN, 0.0, 0.0)),
        Err(FieldError::NonFinite { .. })
    ));
}

/// Regression: `FieldSample::default()` had glam's identity as its gradient, so
/// `FieldModel::field` added 1 T/m to the diagonal of every superposed gradient.
#[test]
fn regression_coil_set_field_sum_starts_from_a_zero_gradient() {
    let l = CircularLoop::new(Vec3::ZERO, Vec3::Z, 1e-3, 1.0).unwrap();
    let set = CoilSet::new(vec![l.clone().into()]);
    // At the centre the gradient is exactly zero.
    let s = set.field(Vec3::ZERO, &[2.0]).unwrap();
    assert_eq!(s.grad, Mat3::ZERO);
    assert_eq!(s.b, l.field_per_ampere(Vec3::ZERO).unwrap().b * 2.0);
}

#[test]
fn invalid_geometry_is_rejected() {
    assert!(CircularLoop::new(Vec3::ZERO, Vec3::ZERO, 1.0, 1.0).is_err());
    assert!(CircularLoop::new(Vec3::ZERO, Vec3::Z, 0.0, 1.0).is_err());
    assert!(CircularLoop::new(Vec3::ZERO, Vec3::Z, -1.0, 1.0).is_err());
    assert!(PlanarSpiral::from_radii(Vec3::ZERO, Vec3::Z, &[]).is_err());
    assert!(PlanarSpiral::new(Vec3::ZERO, Vec3::Z, 1e-6, 0.0, 0.0, 3).is_err());
}

#[test]
fn seed_microcoil_has_the_reconstructed_radii() {
    let s = PlanarSpiral::seed_microcoil(Vec3::ZERO).unwrap();
    let want: Vec<f64> = (0..10).map(|i| (24.0 + 14.0 * i as f64) * 1e-6).collect();
    for (a, b) in s.radii_m().iter().zip(&want) {
        assert!((a - b).abs() < 1e-18);
    }
    assert!((s.outer_radius_m() - 150e-6).abs() < 1e-18);
}

proptest! {
    /// Far from a coil the field is its dipole's, to the octupole's 1.5 (R / d)^2 and the closed
    /// form's rounding, and where the dipole's underflows it is zero: never NaN. The closed form
    /// lost digits like 5e-16 d / R (13 % off at 1e12 m from a microcoil, 770 % at 1e16 radii),
    /// and from about 1e154 m gave NaN in every entry (`x * x` overflowed, and `r * dQ/dr`
    /// became `inf * 0`).
    #[test]
    fn regression_a_far_point_gives_the_dipole_field_never_nan(
        dir in unit_vec(),
        log_d in -2.0f64..300.0,
        axis in unit_vec(),
    ) {
        let d = 10f64.powf(log_d);
        let p = dir * d;
        let l = CircularLoop::new(Vec3::ZERO, axis, 1e-3, 10.0).unwrap();
        let s = PlanarSpiral::seed_microcoil(Vec3::ZERO).unwrap();
        let set = CoilSet::new(vec![l.clone().into(), s.clone().into()]);
        let (ml, ms) = (l.moment_per_ampere(), s.moment_per_ampere());
        let dipoles = |ms: &[Vec3]| {
            let mut sum = ZERO_SAMPLE;
            for m in ms {
                let f = dipole_field(*m, p).unwrap();
                sum.b += f.b;
                sum.grad += f.grad;
            }
            sum
        };
        let samples = [
            (l.field_per_ampere(p).unwrap(), dipoles(&[ml]), ml.length(), 1e-3),
            (s.field_per_ampere(p).unwrap(), dipoles(&[ms]), ms.length(), 150e-6),
            (set.field(p, &[1.0, 1.0]).unwrap(), dipoles(&[ml, ms]), ml.length() + ms.length(), 1e-3),
        ];
        for (k, (sample, dipole, m, radius)) in samples.iter().enumerate() {
            let finite = sample.b.is_finite() && sample.grad.is_finite();
            prop_assert!(finite, "coil {k} at {d:e} m: {sample:?}");
            // The dipole's largest |B| at d, and the relative error allowed against it.
            let scale = MU0 * m / (2.0 * std::f64::consts::PI) / d.powi(3);
            let rel = 3.0 * (radius / d).powi(2) + 1e-10;
            let err = (sample.b - dipole.b).length();
            prop_assert!(
                err <= rel * scale + 1e-300,
                "coil {k} at {d:e} m: |B - B_dipole| = {err:e} > {:e}", rel * scale
            );
            let g_err = frob(sample.grad - dipole.grad);
            prop_assert!(
                g_err <= 3.0 * rel * scale / d + 1e-300,
                "coil {k} at {d:e} m: |grad - grad_dipole| = {g_err:e}"
            );
        }
    }
}
