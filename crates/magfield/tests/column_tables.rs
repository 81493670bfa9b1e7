//! Column tables (`CoilSet::build_column_tables`): the tabulated column of a magnet over a coil
//! equals the face integral within the actuation's guarantee, for any pose.

use magfield::{MagnetPose, actuation, actuation_every_coil, wrench, wrench_every_coil};
use magnav_core::{Actuation, Vec3};
use proptest::prelude::*;

mod common;
use common::{Z_M, ndfeb_robot as robot, tabled_8x8 as arrays};

/// The largest column error of `got` against `want`, for each of force, field and torque,
/// relative to the largest column of `want`.
fn relative_errors(got: &Actuation, want: &Actuation) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (g, group) in out.iter_mut().enumerate() {
        let col = |a: &Actuation, c: usize| {
            Vec3::new(a.row(3 * g)[c], a.row(3 * g + 1)[c], a.row(3 * g + 2)[c])
        };
        let n = want.n_coils();
        let largest = (0..n).map(|c| col(want, c).length()).fold(0.0, f64::max);
        let worst = (0..n)
            .map(|c| (col(got, c) - col(want, c)).length())
            .fold(0.0, f64::max);
        *group = worst / largest;
    }
    out
}

#[test]
fn one_table_serves_the_whole_array() {
    let (_, columns) = arrays();
    let reports = columns.column_table_reports();
    // `--nocapture` shows the figures docs/physics.md quotes.
    println!("{reports:?}");
    assert_eq!(reports.len(), 1, "{reports:?}");
    assert_eq!(reports[0].coils, 64);
    assert_eq!(reports[0].symmetry, 4);
    assert!(
        reports[0].force_error_n_per_a < 1e-6 * reports[0].reference_force_n_per_a,
        "{reports:?}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// Mirror symmetry, which lets a table sample only half the headings of a period: across
    /// the plane through the coil's axis and the centroid, the body at heading psi from the
    /// offset is the body at -psi, and both circulations (the coil's current, the along-z
    /// moment) reverse. In the frame with the offset on +x, the force's y component and the
    /// torque's x and z components change sign; the rest, and the field, do not.
    #[test]
    fn a_mirrored_heading_mirrors_the_column(
        rho in 0.0..3e-3f64,
        phi in -3.2..3.2f64,
        psi in -3.2..3.2f64,
    ) {
        let coil = common::array(1);
        let m = robot(1e-9);
        let at = |rho: f64, heading: f64| {
            let pose = MagnetPose::new(
                Vec3::new(rho * phi.cos(), rho * phi.sin(), Z_M),
                heading,
            );
            let a = actuation_every_coil(&coil, &m, &pose).expect("integral");
            // Into the frame with the offset on +x.
            let (s, c) = (-phi).sin_cos();
            let turn = |v: Vec3| Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z);
            [0, 1, 2].map(|g| turn(common::column(&a, g, 0)))
        };
        let [f, b, t] = at(rho, phi + psi);
        let [f_m, b_m, t_m] = at(rho, phi - psi);
        // Each part against its size beside the turns (on the axis the torque is zero, and
        // what is left of it is rounding).
        let scale = at(250e-6, phi + 0.4).map(Vec3::length);
        let close = |got: Vec3, want: Vec3, g: usize| (got - want).length() <= 1e-7 * scale[g];
        prop_assert!(close(f_m, Vec3::new(f.x, -f.y, f.z), 0), "force {f:?} {f_m:?}");
        prop_assert!(close(b_m, b, 1), "field {b:?} {b_m:?}");
        prop_assert!(close(t_m, Vec3::new(-t.x, t.y, -t.z), 2), "torque {t:?} {t_m:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    /// The error-controlled actuation and wrench choose their rules per coil and pose from the
    /// tolerance, never from the volume rule's order: the runner does not calibrate that order
    /// (it serves the brute-force `_volume` references), and its loop is the same bit for bit.
    #[test]
    fn the_volume_order_does_not_reach_the_error_controlled_paths(
        x in -2.2e-3..2.2e-3f64,
        y in -2.2e-3..2.2e-3f64,
        heading in -10.0..10.0f64,
        order in 1usize..10,
    ) {
        let currents: Vec<f64> = (0..64).map(|i| ((i as f64) * 0.7 + heading).sin()).collect();
        let pose = MagnetPose::new(Vec3::new(x, y, Z_M), heading);
        let plain = robot(1e-4);
        let ordered = plain.clone().with_order(order).expect("order");
        prop_assume!(plain.order() != order);
        for set in [&arrays().0, &arrays().1] {
            let a = actuation(set, &plain, &pose).expect("actuation");
            let b = actuation(set, &ordered, &pose).expect("actuation");
            prop_assert_eq!(a.as_slice(), b.as_slice());
            let w = wrench(set, &currents, &plain, &pose).expect("wrench");
            let v = wrench(set, &currents, &ordered, &pose).expect("wrench");
            prop_assert_eq!(w, v);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Any pose over the array: the tabled actuation meets the magnet's tolerance against the
    /// uncut, untabled integral.
    #[test]
    fn the_tabled_actuation_meets_the_tolerance(
        x in -2.2e-3..2.2e-3f64,
        y in -2.2e-3..2.2e-3f64,
        heading in -10.0..10.0f64,
    ) {
        let (fields, columns) = arrays();
        let m = robot(1e-4);
        let pose = MagnetPose::new(Vec3::new(x, y, Z_M), heading);
        let got = actuation(columns, &m, &pose).expect("tabled");
        let want = actuation_every_coil(fields, &robot(1e-8), &pose).expect("reference");
        let e = relative_errors(&got, &want);
        prop_assert!(e.iter().all(|&e| e <= 1e-4), "{e:?}");
    }

    /// The world's wrench through the tables equals the integral for any currents.
    #[test]
    fn the_tabled_wrench_meets_the_tolerance(
        x in -2.2e-3..2.2e-3f64,
        y in -2.2e-3..2.2e-3f64,
        heading in -10.0..10.0f64,
        phase in 0.0..6.3f64,
    ) {
        let (fields, columns) = arrays();
        let currents: Vec<f64> = (0..64).map(|i| ((i as f64) * 0.7 + phase).sin()).collect();
        let pose = MagnetPose::new(Vec3::new(x, y, Z_M), heading);
        let got = wrench(columns, &currents, &robot(1e-4), &pose).expect("tabled");
        let want = wrench_every_coil(fields, &currents, &robot(1e-8), &pose).expect("reference");
        let a = actuation_every_coil(fields, &robot(1e-8), &pose).expect("columns");
        let largest = (0..64)
            .map(|c| Vec3::new(a.row(0)[c], a.row(1)[c], a.row(2)[c]).length())
            .fold(0.0, f64::max);
        let amps: f64 = currents.iter().map(|i| i.abs()).sum();
        prop_assert!(
            (got.force_world_n - want.force_world_n).length() <= 1e-4 * largest * amps,
            "{got:?} {want:?}"
        );
    }
}
