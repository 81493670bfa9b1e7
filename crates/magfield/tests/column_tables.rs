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
    assert_eq!(reports.len(), 1, "{reports:?}");
    assert_eq!(reports[0].coils, 64);
    assert_eq!(reports[0].symmetry, 4);
    assert!(
        reports[0].force_error_n_per_a < 1e-6 * reports[0].reference_force_n_per_a,
        "{reports:?}"
    );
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
