//! The error-controlled `actuation` and `wrench` against the converged brute-force volume rule
//! (`actuation_volume` / `wrench_volume` at order 14, where the Gauss-Legendre error of the
//! closest tested pose is below 1e-9 of the largest column).
#![allow(clippy::unwrap_used)]

use std::sync::OnceLock;

use magfield::{
    CoilSet, Magnet, MagnetPose, MagnetSpec, Material, TableDomain, Wrench, actuation,
    actuation_volume, wrench, wrench_volume,
};
use magnav_core::{Actuation, Vec3, units::MU0};
use proptest::prelude::*;

mod common;
use common::{array, largest_column, relative_errors, unit_vec};

const REFERENCE_ORDER: usize = 14;

/// The 4 x 4 array with field tables over every height the property tests reach (centroids
/// 200..800 um, faces up to 125 um below and above), built once.
fn tabled_array() -> &'static CoilSet {
    static SET: OnceLock<CoilSet> = OnceLock::new();
    SET.get_or_init(|| {
        let set = array(4);
        let robot = seed_robot(Vec3::Z);
        let domain = TableDomain::for_planar_robot(&set, &robot, 200e-6, 800e-6, 0.5e-3).unwrap();
        let set = set.with_field_tables(&domain).unwrap();
        let reports = set.field_table_reports();
        println!("test tables: {reports:?}");
        assert_eq!(reports.len(), 1);
        assert_eq!(reports[0].coils, 16);
        set
    })
}

fn hard(m: Vec3) -> Material {
    Material::Hard {
        magnetization_body_a_per_m: m,
    }
}

/// The nickel film's effective susceptibility and saturation, A/m.
const CHI_EFF: f64 = 100.0;
const SATURATION_A_PER_M: f64 = 4.85e5;

fn soft() -> Material {
    Material::Soft {
        chi_eff: CHI_EFF,
        saturation_a_per_m: SATURATION_A_PER_M,
    }
}

fn seed_robot(m: Vec3) -> Magnet {
    Magnet::cuboid(Vec3::new(300e-6, 300e-6, 250e-6), hard(m)).unwrap()
}

fn nickel_film() -> Magnet {
    Magnet::cuboid(Vec3::new(450e-6, 150e-6, 0.5e-6), soft()).unwrap()
}

fn reference(set: &CoilSet, magnet: &Magnet, pose: &MagnetPose) -> Actuation {
    let brute = magnet.clone().with_order(REFERENCE_ORDER).unwrap();
    actuation_volume(set, &brute, pose).unwrap()
}

/// A centroid anywhere over the 4 x 4 array, or within 30 um of a coil's axis (right over it).
fn centroid(z_lo: f64) -> impl Strategy<Value = Vec3> {
    let anywhere = (-1.2e-3f64..1.2e-3, -1.2e-3f64..1.2e-3);
    let over_coil =
        (0usize..4, 0usize..4, -30e-6f64..30e-6, -30e-6f64..30e-6).prop_map(|(ix, iy, dx, dy)| {
            (
                (ix as f64 - 1.5) * 500e-6 + dx,
                (iy as f64 - 1.5) * 500e-6 + dy,
            )
        });
    (prop_oneof![anywhere, over_coil], z_lo..800e-6).prop_map(|((x, y), z)| Vec3::new(x, y, z))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn hard_cuboid_actuation_meets_its_tolerance(
        p in centroid(250e-6), heading in -3.2f64..3.2, dir in unit_vec(),
        tol in prop::sample::select(vec![1e-3, 1e-5, 1e-7])
    ) {
        let set = array(4);
        let magnet = seed_robot(dir * 1e6).with_tolerance(tol).unwrap();
        let pose = MagnetPose::new(p, heading);
        let brute = reference(&set, &magnet, &pose);
        let errs = relative_errors(&actuation(&set, &magnet, &pose).unwrap(), &brute);
        prop_assert!(errs.iter().all(|e| *e <= tol), "tol {tol:e}: force/field/torque errors {errs:?}");
        let errs = relative_errors(&actuation(tabled_array(), &magnet, &pose).unwrap(), &brute);
        prop_assert!(errs.iter().all(|e| *e <= tol), "table path, tol {tol:e}: errors {errs:?}");
    }

    #[test]
    fn soft_film_actuation_meets_its_tolerance(
        p in centroid(200e-6), heading in -3.2f64..3.2,
        tol in prop::sample::select(vec![1e-3, 1e-5, 1e-7])
    ) {
        let set = array(4);
        let magnet = nickel_film().with_tolerance(tol).unwrap();
        let pose = MagnetPose::new(p, heading);
        let brute = reference(&set, &magnet, &pose);
        let errs = relative_errors(&actuation(&set, &magnet, &pose).unwrap(), &brute);
        prop_assert!(errs.iter().all(|e| *e <= tol), "tol {tol:e}: force/field/torque errors {errs:?}");
        let errs = relative_errors(&actuation(tabled_array(), &magnet, &pose).unwrap(), &brute);
        prop_assert!(errs.iter().all(|e| *e <= tol), "table path, tol {tol:e}: errors {errs:?}");
    }

    #[test]
    fn point_dipole_actuation_meets_its_tolerance(
        p in centroid(150e-6), dir in unit_vec(), tol in prop::sample::select(vec![1e-3, 1e-6])
    ) {
        let set = array(4);
        let magnet = Magnet::point_dipole(2.25e-11, hard(dir * 1e6)).unwrap().with_tolerance(tol).unwrap();
        let pose = MagnetPose::new(p, 0.0);
        let errs = relative_errors(&actuation(&set, &magnet, &pose).unwrap(), &actuation_volume(&set, &magnet, &pose).unwrap());
        prop_assert!(errs.iter().all(|e| *e <= tol), "tol {tol:e}: errors {errs:?}");
    }

    #[test]
    fn wrench_matches_the_brute_force_wrench_for_hard_and_soft_magnets(
        p in centroid(250e-6), heading in -3.2f64..3.2, dir in unit_vec(),
        currents in prop::collection::vec(-0.3f64..0.3, 16), is_soft in any::<bool>(),
        weak in any::<bool>()
    ) {
        let magnet = if is_soft { nickel_film() } else { seed_robot(dir * 1e6) };
        // Weak currents leave the film below saturation, where M follows the field.
        let currents: Vec<f64> = currents.iter().map(|i| if weak { i * 1e-4 } else { *i }).collect();
        check_wrench(&magnet, &MagnetPose::new(p, heading), &currents)?;
    }
}

/// The fast and the tabled wrench of `currents` on `magnet` (at tolerance 1e-6) against the
/// brute-force one, within the guarantee: the tolerance times the largest column (at this
/// magnetisation) times sum |I|. A soft magnet's magnetisation follows the centroid field, which
/// the columns know only to the tolerance times the largest field column times sum |I|: below
/// saturation it is off by `chi_eff / mu0` times that along the easy axis, and the wrench by that
/// share of the wrench at saturation as well.
fn check_wrench(magnet: &Magnet, pose: &MagnetPose, currents: &[f64]) -> Result<(), TestCaseError> {
    let set = array(4);
    let tol = 1e-6;
    let magnet = magnet.clone().with_tolerance(tol).unwrap();
    let fast = wrench(&set, currents, &magnet, pose).unwrap();
    let tabled = wrench(tabled_array(), currents, &magnet, pose).unwrap();
    let brute = wrench_volume(
        &set,
        currents,
        &magnet.clone().with_order(REFERENCE_ORDER).unwrap(),
        pose,
    )
    .unwrap();
    let a = reference(&set, &magnet, pose);
    let amps: f64 = currents.iter().map(|i| i.abs()).sum();
    let (m_scale, m_error) = if matches!(magnet.material(), Material::Soft { .. }) {
        let field = a.apply(currents);
        let b = Vec3::new(field[3], field[4], field[5]);
        let h_easy = CHI_EFF * b.dot(pose.heading_dir_world()) / MU0;
        let h_error = CHI_EFF * tol * largest_column(&a, 1) * amps / MU0;
        // Saturated either way: the magnetisation is exact.
        let m_error = if h_easy.abs() - h_error >= SATURATION_A_PER_M {
            0.0
        } else {
            h_error / SATURATION_A_PER_M
        };
        (
            magnet.magnetization_world(pose, b).length() / SATURATION_A_PER_M,
            m_error,
        )
    } else {
        (1.0, 0.0)
    };
    let f_bound = (tol * m_scale + m_error) * largest_column(&a, 0) * amps;
    let t_bound = (tol * m_scale + m_error) * largest_column(&a, 2) * amps;
    for (path, w) in [("fast", &fast), ("table", &tabled)] {
        let Wrench {
            force_world_n: f,
            torque_world_nm: t,
        } = *w;
        prop_assert!(
            (f - brute.force_world_n).length() <= f_bound + 1e-30,
            "{} force {:?} vs {:?} (bound {:e})",
            path,
            f,
            brute.force_world_n,
            f_bound
        );
        prop_assert!(
            (t - brute.torque_world_nm).length() <= t_bound + 1e-30,
            "{} torque {:?} vs {:?} (bound {:e})",
            path,
            t,
            brute.torque_world_nm,
            t_bound
        );
    }
    Ok(())
}

/// A random draw of `wrench_matches_the_brute_force_wrench_for_hard_and_soft_magnets`: a soft
/// film whose applied field nearly cancels along its easy axis, so that its magnetisation is
/// 1e-7 of saturation. The tabled wrench was off by 1.2e-5 of itself: its field table's error
/// (within the tolerance) moves so small a magnetisation by that much, which the test's bound,
/// scaled by the magnetisation alone, did not allow for.
#[test]
fn regression_a_soft_film_across_its_field_keeps_the_wrench_bound() {
    let currents = [
        0.24181231011957252,
        -0.2510605477811985,
        -0.28638963151098423,
        -0.0009184387063303954,
        0.2744028187300329,
        -0.16965242689789758,
        0.21849165854239672,
        0.08267310474038157,
        0.09149571855528846,
        -0.08147790263840912,
        0.20087049783602082,
        -0.010778059389855477,
        0.06605431116325307,
        0.2574426198862344,
        -0.09391568844954788,
        -0.011384590042645042,
    ];
    let p = Vec3::new(
        -8.25474596920836e-6,
        -0.0007493381876002037,
        0.0005083036053906877,
    );
    let pose = MagnetPose::new(p, -2.661910150656497);
    check_wrench(&nickel_film(), &pose, &currents).unwrap();
}

/// The case: the seed robot 275 um over the 8 x 8 array, at the pose the old code took
/// 512 nodes x 64 coils for; the fast path must meet 1e-6 of the largest column.
#[test]
fn seed_robot_over_the_64_coil_array_meets_1e_6() {
    let set = array(8);
    let magnet = seed_robot(Vec3::new(0.0, 0.0, -1e6));
    assert_eq!(magnet.tolerance(), magfield::DEFAULT_TOLERANCE);
    for p in [
        Vec3::new(0.0, 0.0, 275e-6),
        Vec3::new(250e-6, 250e-6, 275e-6),
        Vec3::new(-1.6e-3, 1.1e-3, 300e-6),
    ] {
        let pose = MagnetPose::new(p, 0.4);
        let errs = relative_errors(
            &actuation(&set, &magnet, &pose).unwrap(),
            &reference(&set, &magnet, &pose),
        );
        println!("seed robot at {p:?}: force/field/torque errors {errs:?}");
        assert!(errs.iter().all(|e| *e <= 1e-6), "{errs:?}");
    }
}

/// The table path on the case: tables over the faces' heights (150 and 400 um) of a robot
/// at 275 um, built in well under a second, every column within 1e-6 at poses over the array,
/// over a coil and off its edge (where face nodes leave the table and fall back to exact).
#[test]
fn table_path_over_the_64_coil_array_meets_1e_6() {
    let magnet = seed_robot(Vec3::new(0.0, 0.0, -1e6));
    let plain = array(8);
    let domain = TableDomain::for_planar_robot(&plain, &magnet, 275e-6, 275e-6, 1e-3).unwrap();
    let set = plain.clone().with_field_tables(&domain).unwrap();
    let reports = set.field_table_reports();
    println!("tables over {domain:?}: {reports:?}");
    assert_eq!(reports.len(), 1);
    assert_eq!(reports[0].coils, 64);
    // The faces are 150 um from the turns: a handful of cells (next to the axis, at the lowest
    // face) miss the 2e-10 target and stay exact.
    assert!(
        reports[0].exact_cells * 100 < reports[0].cells,
        "{reports:?}"
    );
    assert!(reports[0].build_seconds < 1.0);
    // Regression (the 120 exact fallbacks that cost a third of the seed pose's time): the few
    // cells whose degree-5 fit is marginal (r ~ 350 and 500 um at the lowest face) are loose,
    // not exact, and their looser bound stays within a few times the tight one.
    assert_eq!(reports[0].exact_cells, 0, "{reports:?}");
    assert!(reports[0].loose_cells > 0, "{reports:?}");
    assert!(
        reports[0].loose_error_bound_t_per_a <= 5.0 * reports[0].error_bound_t_per_a,
        "{reports:?}"
    );
    // Off the array's edge every column is small against the table's bound (relative to the
    // field next to a coil), so the exact path serves it.
    for (p, heading, uses_table) in [
        (Vec3::new(0.0, 0.0, 275e-6), 0.4, true),
        (Vec3::new(250e-6, 250e-6, 275e-6), 0.0, true),
        (Vec3::new(-1.6e-3, 1.1e-3, 275e-6), 1.3, true),
        (Vec3::new(2.9e-3, -2.5e-3, 275e-6), 2.0, false),
    ] {
        let pose = MagnetPose::new(p, heading);
        let brute = reference(&plain, &magnet, &pose);
        let tabled = actuation(&set, &magnet, &pose).unwrap();
        // Whether the tables were used shows in the rounding.
        let exact = actuation(&plain, &magnet, &pose).unwrap();
        assert_eq!(tabled != exact, uses_table, "{p:?}");
        let errs = relative_errors(&tabled, &brute);
        println!("table path at {p:?}: force/field/torque errors {errs:?}");
        assert!(errs.iter().all(|e| *e <= 1e-6), "{errs:?}");
    }
}

/// A domain that reaches down to the turns: the cells there miss the target and are left to the
/// exact field (and nodes on a turn still report it), and the answers stay within tolerance.
#[test]
fn table_cells_near_the_turns_fall_back_to_the_exact_field() {
    let magnet = seed_robot(Vec3::new(0.3e6, 0.0, -1e6))
        .with_tolerance(1e-5)
        .unwrap();
    let plain = array(2);
    let domain = TableDomain::new(40e-6, 400e-6, 1.5e-3).unwrap();
    let set = plain.clone().with_field_tables(&domain).unwrap();
    let report = set.field_table_reports()[0];
    println!("{report:?}");
    assert!(report.exact_cells > 0 && report.exact_cells < report.cells);
    let pose = MagnetPose::new(Vec3::new(100e-6, -200e-6, 260e-6), 0.7);
    let brute = reference(&plain, &magnet, &pose);
    let errs = relative_errors(&actuation(&set, &magnet, &pose).unwrap(), &brute);
    assert!(errs.iter().all(|e| *e <= 1e-5), "{errs:?}");
}

/// Regression: the tolerance is part of the plain data, and specs written before it existed
/// (no `tolerance` key) read back with the default rather than failing.
#[test]
fn regression_magnet_spec_without_tolerance_reads_the_default() {
    let magnet = seed_robot(Vec3::Z).with_tolerance(1e-4).unwrap();
    let spec = MagnetSpec::from(magnet.clone());
    assert_eq!(spec.tolerance, 1e-4);
    assert_eq!(Magnet::try_from(spec).unwrap(), magnet);
    let old = MagnetSpec {
        tolerance: magfield::DEFAULT_TOLERANCE,
        ..spec
    };
    assert_eq!(
        Magnet::try_from(old).unwrap().tolerance(),
        magfield::DEFAULT_TOLERANCE
    );
    assert!(seed_robot(Vec3::Z).with_tolerance(0.0).is_err());
    assert!(seed_robot(Vec3::Z).with_tolerance(f64::NAN).is_err());
}

#[test]
fn calibrate_order_sets_the_tolerance_of_the_fast_path() {
    let set = array(2);
    let pose = MagnetPose::new(Vec3::new(0.0, 0.0, 275e-6), 0.0);
    let mut magnet = seed_robot(Vec3::new(0.0, 0.0, -1e6));
    magnet.calibrate_order(&set, &pose, 1e-4).unwrap();
    assert_eq!(magnet.tolerance(), 1e-4);
}
