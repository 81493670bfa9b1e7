//! Magnet models: force as the gradient of the energy, the dipole limit, interactions, soft magnets.
#![allow(clippy::unwrap_used)]

use magfield::{
    CircularLoop, Coil, CoilSet, Magnet, MagnetPose, MagnetState, Material, PlanarSpiral,
    actuation, actuation_volume, dipole_dipole_force, dipole_dipole_torque, dipole_dipole_wrench,
    dipole_field, magnet_interaction, wrench, wrench_volume,
};
use magnav_core::{FieldModel, Vec3, units::MU0};
use proptest::prelude::*;

fn v3(r: f64) -> impl Strategy<Value = Vec3> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// Four seed microcoils around the origin, as in the 64-coil Table 2 case.
fn quad_coils() -> CoilSet {
    [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
        .iter()
        .map(|&(x, y)| {
            Coil::Spiral(
                PlanarSpiral::seed_microcoil(Vec3::new(x * 250e-6, y * 250e-6, 0.0)).unwrap(),
            )
        })
        .collect()
}

fn hard(m: Vec3) -> Material {
    Material::Hard {
        magnetization_body_a_per_m: m,
    }
}

/// Energy -m.B summed over the nodes; its negative gradient is the force on a hard magnet.
fn energy(set: &CoilSet, currents: &[f64], magnet: &Magnet, pose: &MagnetPose) -> f64 {
    let m = magnet.magnetization_world(pose, Vec3::ZERO);
    let rot = pose.world_from_body();
    magnet
        .nodes()
        .iter()
        .map(|n| {
            let p = pose.p_world + rot * n.offset_body;
            -magnet.volume_m3() * n.weight * m.dot(set.field(p, currents).unwrap().b)
        })
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn hard_magnet_force_is_minus_the_energy_gradient(
        xy in v3(200e-6), z in 260e-6f64..400e-6, heading in -3.0f64..3.0, m in v3(1e6),
        currents in prop::collection::vec(-1.0f64..1.0, 4), cuboid in any::<bool>()
    ) {
        let set = quad_coils();
        let pose = MagnetPose::new(Vec3::new(xy.x, xy.y, z), heading);
        let magnet = if cuboid {
            Magnet::cuboid(Vec3::new(300e-6, 200e-6, 100e-6), hard(m)).unwrap().with_order(3).unwrap()
        } else {
            Magnet::point_dipole(1e-11, hard(m)).unwrap()
        };
        // The energy is summed over the volume rule's nodes: its gradient is that rule's force.
        let f = wrench_volume(&set, &currents, &magnet, &pose).unwrap().force_world_n;
        let h = 1e-8;
        let mut g = Vec3::ZERO;
        for (k, e) in [Vec3::X, Vec3::Y, Vec3::Z].iter().enumerate() {
            let mut pp = pose; pp.p_world += h * *e;
            let mut pm = pose; pm.p_world -= h * *e;
            g[k] = -(energy(&set, &currents, &magnet, &pp) - energy(&set, &currents, &magnet, &pm)) / (2.0 * h);
        }
        prop_assert!((f - g).length() <= 1e-5 * f.length().max(1e-15), "F {f:?} vs -grad U {g:?}");
        // Hard magnets are linear: the actuation map applied to the currents is the wrench.
        let a = actuation_volume(&set, &magnet, &pose).unwrap().apply(&currents);
        prop_assert!((Vec3::new(a[0], a[1], a[2]) - f).length() <= 1e-12 * f.length());
        // The same linearity holds for the error-controlled pair.
        let fast = wrench(&set, &currents, &magnet, &pose).unwrap().force_world_n;
        let a = actuation(&set, &magnet, &pose).unwrap().apply(&currents);
        prop_assert!((Vec3::new(a[0], a[1], a[2]) - fast).length() <= 1e-12 * fast.length());
    }

    #[test]
    fn shrinking_cuboid_converges_to_the_point_dipole(
        xy in v3(300e-6), z in 200e-6f64..500e-6, m in v3(1e6), heading in -3.0f64..3.0
    ) {
        let set = quad_coils();
        let pose = MagnetPose::new(Vec3::new(xy.x, xy.y, z), heading);
        let shape = Vec3::new(3.0, 2.0, 1.5) * 20e-6;
        let vol = shape.x * shape.y * shape.z;
        let dip = actuation(&set, &Magnet::point_dipole(vol, hard(m)).unwrap(), &pose).unwrap();
        let err = |scale: f64| {
            // Same moment V M: shrink the body, raise M.
            let mag = hard(m / scale.powi(3));
            let c = Magnet::cuboid(shape * scale, mag).unwrap().with_order(4).unwrap();
            let a = actuation(&set, &c, &pose).unwrap();
            (0..4).map(|i| (a.force_per_ampere(i) - dip.force_per_ampere(i)).length())
                .fold(0.0, f64::max)
        };
        let scale_f = (0..4).map(|i| dip.force_per_ampere(i).length()).fold(0.0, f64::max);
        let (e1, e2) = (err(1.0), err(0.5));
        // The leading correction is O(size^2): halving the size quarters the difference.
        prop_assert!(e1 <= 0.2 * scale_f, "e1 {e1:e} vs {scale_f:e}");
        prop_assert!(e2 <= 0.3 * e1 + 1e-12 * scale_f, "e1 {e1:e}, e2 {e2:e}");
    }

    #[test]
    fn dipole_pair_obeys_the_closed_form_and_newtons_third_law(
        m1 in v3(1e-6), m2 in v3(1e-6), r in v3(1e-3)
    ) {
        prop_assume!(r.length() > 1e-4);
        let f12 = dipole_dipole_force(m1, m2, r);
        let f21 = dipole_dipole_force(m2, m1, -r);
        prop_assert!((f12 + f21).length() <= 1e-12 * f12.length().max(1e-300));
        // The force is (m2.grad) B1 at the target.
        let s = dipole_field(m1, r).unwrap();
        prop_assert!((s.grad * m2 - f12).length() <= 1e-12 * f12.length().max(1e-300));
        // Total angular momentum: tau1 + tau2 + r x F2 = 0 (about the source).
        let t2 = dipole_dipole_torque(m1, m2, r);
        let t1 = dipole_dipole_torque(m2, m1, -r);
        let scale = t1.length() + t2.length() + (r.cross(f12)).length();
        prop_assert!((t1 + t2 + r.cross(f12)).length() <= 1e-11 * scale.max(1e-300));
        // And two point-dipole magnets reduce to the closed form.
        let a = Magnet::point_dipole(1.0, hard(m1)).unwrap();
        let b = Magnet::point_dipole(1.0, hard(m2)).unwrap();
        let w = magnet_interaction(
            &MagnetState { magnet: &a, pose: MagnetPose::new(Vec3::ZERO, 0.0), magnetization_world: m1 },
            &MagnetState { magnet: &b, pose: MagnetPose::new(r, 0.0), magnetization_world: m2 },
        ).unwrap();
        prop_assert!((w.force_world_n - f12).length() <= 1e-12 * f12.length().max(1e-300));
        prop_assert!((w.torque_world_nm - t2).length() <= 1e-12 * t2.length().max(1e-300));
    }

    /// The one-pass pair (the runner's robot-robot pull) is the target's moment in the
    /// source's field from the gradient tensor: (m2 . grad) B1 and m2 x B1; zero for coincident
    /// dipoles, never zero for a NaN.
    #[test]
    fn dipole_pair_wrench_is_the_moment_in_the_field(
        m1 in v3(1e-6), m2 in v3(1e-6), r in v3(1e-3)
    ) {
        prop_assume!(r.length() > 1e-4);
        let w = dipole_dipole_wrench(m1, m2, r);
        let s = dipole_field(m1, r).unwrap();
        let (f, t) = (s.grad * m2, m2.cross(s.b));
        prop_assert!((w.force_world_n - f).length() <= 1e-13 * f.length().max(1e-300));
        prop_assert!((w.torque_world_nm - t).length() <= 1e-13 * t.length().max(1e-300));
        prop_assert_eq!(dipole_dipole_wrench(m1, m2, Vec3::ZERO), magfield::Wrench::default());
        prop_assert!(!dipole_dipole_wrench(m1, m2 * f64::NAN, r).force_world_n.is_finite());
    }
}

#[test]
fn cuboid_pair_approaches_dipoles_far_apart_and_differs_when_close() {
    let size = Vec3::new(300e-6, 300e-6, 250e-6);
    let m = Vec3::new(0.0, 0.0, -1e6);
    let c = Magnet::cuboid(size, hard(m))
        .unwrap()
        .with_order(5)
        .unwrap();
    let vol = c.volume_m3();
    let state = |p: Vec3| MagnetState {
        magnet: &c,
        pose: MagnetPose::new(p, 0.0),
        magnetization_world: m,
    };
    for (d, tol) in [(5e-3, 2e-3), (2e-3, 1e-2)] {
        let r = Vec3::new(d, 0.0, 0.0);
        let w = magnet_interaction(&state(Vec3::ZERO), &state(r)).unwrap();
        let f = dipole_dipole_force(m * vol, m * vol, r);
        let rel = (w.force_world_n - f).length() / f.length();
        assert!(rel < tol, "d = {d}: rel {rel}");
    }
    // Two dense NdFeB robots 2 mm apart side by side (parallel moments along z) repel with about
    // 3 mu0 m^2 / (4 pi d^4) = 9.5 uN: more than the 0.7 uN drive force of Table 2.
    let w = magnet_interaction(&state(Vec3::ZERO), &state(Vec3::new(2e-3, 0.0, 0.0))).unwrap();
    assert!(
        w.force_world_n.x > 9e-6 && w.force_world_n.x < 1e-5,
        "{:?}",
        w.force_world_n
    );
}

#[test]
fn soft_magnet_follows_the_easy_axis_and_saturates() {
    let ms = 4.85e5;
    let soft = Material::Soft {
        chi_eff: 100.0,
        saturation_a_per_m: ms,
    };
    let magnet = Magnet::cuboid(Vec3::new(450e-6, 150e-6, 0.5e-6), soft).unwrap();
    let pose = MagnetPose::new(Vec3::ZERO, 0.5);
    let u = pose.heading_dir_world();
    // Weak field along the heading: linear, M = chi H.
    let b = 1e-4 * u + Vec3::new(0.0, 0.0, 3e-4);
    let m = magnet.magnetization_world(&pose, b);
    assert!((m - u * (100.0 * 1e-4 / MU0)).length() < 1e-9 * m.length());
    // Strong field against the heading: saturated, pointing backwards along the easy axis.
    let m = magnet.magnetization_world(&pose, -0.1 * u);
    assert!((m + u * ms).length() < 1e-9 * ms);
    // A field across the easy axis does not magnetise it.
    let across = Vec3::new(-u.y, u.x, 0.0);
    assert!(magnet.magnetization_world(&pose, across * 0.1).length() < 1e-6);
    // The linear map assumes saturation along the heading.
    assert!((magnet.actuation_magnetization_world(&pose) - u * ms).length() < 1e-9 * ms);
}

#[test]
fn saturated_soft_magnet_wrench_matches_its_actuation_map() {
    // A 4-coil-like pair facing the workspace; strong currents saturate the film along the heading.
    let set: CoilSet = [Vec3::new(-15e-3, 0.0, 0.0), Vec3::new(15e-3, 0.0, 0.0)]
        .iter()
        .map(|&c| Coil::Loop(CircularLoop::new(c, -Vec3::X, 10e-3, 250.0).unwrap()))
        .collect();
    let soft = Material::Soft {
        chi_eff: 1e3,
        saturation_a_per_m: 4.85e5,
    };
    let magnet = Magnet::point_dipole(3.4e-12, soft).unwrap();
    let pose = MagnetPose::new(Vec3::new(1e-3, 0.5e-3, 0.0), 0.0);
    // Coils with axis -x and positive current make B along -x: negative currents put B along +x,
    // the heading, as the actuation map's operating point assumes.
    let currents = [-2.0, -1.0];
    let w = wrench(&set, &currents, &magnet, &pose).unwrap();
    let a = actuation(&set, &magnet, &pose).unwrap();
    let f = a.force(&currents);
    assert!((w.force_world_n - f).length() <= 1e-12 * f.length());
    // Below saturation the true force is smaller than the saturated map says.
    let weak = [-2e-4, -1e-4];
    let w = wrench(&set, &weak, &magnet, &pose).unwrap();
    assert!(w.force_world_n.length() < 0.5 * a.force(&weak).length());
}

#[test]
fn dipole_torque_is_m_cross_b_and_rows_are_in_canonical_order() {
    let set: CoilSet = vec![Coil::Loop(
        CircularLoop::new(Vec3::ZERO, Vec3::Z, 1e-3, 10.0).unwrap(),
    )]
    .into_iter()
    .collect();
    let m = Vec3::new(1e5, 0.0, 0.0);
    let magnet = Magnet::point_dipole(1e-12, hard(m)).unwrap();
    let pose = MagnetPose::new(Vec3::new(0.2e-3, 0.1e-3, 0.5e-3), 0.3);
    let a = actuation(&set, &magnet, &pose).unwrap();
    assert_eq!(a.kinds(), magnav_core::RowKind::ALL);
    let s = set.coils()[0].field_per_ampere(pose.p_world).unwrap();
    let m_world = pose.world_from_body() * m * 1e-12;
    let t = m_world.cross(s.b);
    let col: Vec<f64> = (0..9).map(|r| a.row(r)[0]).collect();
    assert!((Vec3::new(col[6], col[7], col[8]) - t).length() <= 1e-12 * t.length());
    assert!((Vec3::new(col[3], col[4], col[5]) - s.b).length() <= 1e-15 * s.b.length());
}

#[test]
fn calibrated_order_meets_its_tolerance() {
    let set = quad_coils();
    let pose = MagnetPose::new(Vec3::new(0.0, 0.0, 275e-6), 0.0);
    let mut c = Magnet::cuboid(Vec3::new(300e-6, 300e-6, 250e-6), hard(Vec3::Z * -5.1e4)).unwrap();
    let loose = c.calibrate_order(&set, &pose, 1e-3).unwrap();
    let tight = c.calibrate_order(&set, &pose, 1e-7).unwrap();
    assert!(loose < tight, "{loose} vs {tight}");
    assert_eq!(c.order(), tight);
    let a = actuation(&set, &c, &pose).unwrap();
    let reference = actuation_volume(&set, &c.clone().with_order(14).unwrap(), &pose).unwrap();
    for i in 0..4 {
        let d = (a.force_per_ampere(i) - reference.force_per_ampere(i)).length();
        assert!(
            d <= 1e-6 * reference.force_per_ampere(i).length(),
            "coil {i}: {d:e}"
        );
    }
    let dip = Magnet::point_dipole(1e-12, hard(Vec3::Z)).unwrap();
    let mut dip2 = dip.clone();
    assert_eq!(dip2.calibrate_order(&set, &pose, 1e-6).unwrap(), 1);
    assert!(c.calibrate_order(&set, &pose, 0.0).is_err());
}
