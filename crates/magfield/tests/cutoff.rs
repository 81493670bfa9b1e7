//! The coil cutoff: `actuation` / `wrench` (far coils from the point model or zero) against
//! `actuation_every_coil` (every coil integrated) on 8 x 8 and 32 x 32 arrays, and against the
//! converged brute-force volume rule where that is affordable.
#![allow(clippy::unwrap_used)]

use magfield::{
    CoilSet, Magnet, MagnetPose, Material, TableDomain, WrenchColumns, actuation,
    actuation_every_coil, actuation_into, actuation_rows_into, actuation_volume, wrench,
    wrench_every_coil,
};
use magnav_core::{Actuation, RowKind, Vec3};
use proptest::prelude::*;
use std::sync::OnceLock;

mod common;
use common::{array, column, largest_column, relative_errors, seed_radii, unit_vec};

/// The benchmark's robot: NdFeB-like, 300 x 300 x 250 um, M = (0, 0, -5.1e4) A/m.
fn robot(m: Vec3, tol: f64) -> Magnet {
    Magnet::cuboid(
        Vec3::new(300e-6, 300e-6, 250e-6),
        Material::Hard {
            magnetization_body_a_per_m: m,
        },
    )
    .unwrap()
    .with_tolerance(tol)
    .unwrap()
}

fn film(tol: f64) -> Magnet {
    Magnet::cuboid(
        Vec3::new(450e-6, 150e-6, 0.5e-6),
        Material::Soft {
            chi_eff: 100.0,
            saturation_a_per_m: 4.85e5,
        },
    )
    .unwrap()
    .with_tolerance(tol)
    .unwrap()
}

/// The 32 x 32 array with the runner's field tables (robot centroid 275 um), built once.
fn tabled32() -> &'static CoilSet {
    static SET: OnceLock<CoilSet> = OnceLock::new();
    SET.get_or_init(|| {
        let set = array(32);
        let m = robot(Vec3::new(0.0, 0.0, -5.1e4), 1e-4);
        let domain = TableDomain::for_planar_robot(&set, &m, 275e-6, 275e-6, 1e-3).unwrap();
        set.with_field_tables(&domain).unwrap()
    })
}

/// [`tabled32`] with the column tables of the runner's robot (M along -z, tolerance 1e-4,
/// centroid 275 um) out to 24 mm, built once.
fn columns32() -> &'static CoilSet {
    static SET: OnceLock<CoilSet> = OnceLock::new();
    SET.get_or_init(|| {
        let mut set = tabled32().clone();
        set.build_column_tables(&robot(Vec3::new(0.0, 0.0, -5.1e4), 1e-4), 275e-6, 24e-3)
            .unwrap();
        set
    })
}

fn zero_columns(a: &Actuation) -> usize {
    (0..a.n_coils())
        .filter(|&c| (0..9).all(|r| a.row(r)[c] == 0.0))
        .count()
}

/// A centroid over the n x n array (pitch 500 um), or off its edge, at 250..600 um.
fn centroid(n: usize) -> impl Strategy<Value = Vec3> {
    let half = 0.25e-3 * n as f64 + 1.0e-3;
    (-half..half, -half..half, 250e-6f64..600e-6).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// Poses over the middle of the 32 x 32 array, near an edge, over a corner and off the array.
fn poses_32x32() -> [(Vec3, f64); 4] {
    [
        (Vec3::new(0.0, 0.0, 275e-6), 0.0),
        (Vec3::new(1.3e-3, -0.4e-3, 275e-6), 0.7),
        (Vec3::new(-7.0e-3, 6.9e-3, 275e-6), 2.1),
        (Vec3::new(9.5e-3, -2.0e-3, 400e-6), -1.0),
    ]
}

/// The case: the bench robot over the 32 x 32 array at tolerance 1e-4, at poses over
/// the middle, near an edge, over a corner and off the array: every row of the cut-off map
/// within 1e-4 of the largest column of the every-coil map, many far columns exactly zero.
#[test]
fn cutoff_on_the_32x32_array_matches_every_coil() {
    let set = array(32);
    let m = robot(Vec3::new(0.0, 0.0, -5.1e4), 1e-4);
    for (p, heading) in poses_32x32() {
        let pose = MagnetPose::new(p, heading);
        let full = actuation_every_coil(&set, &m, &pose).unwrap();
        for s in [&set, tabled32()] {
            let cut = actuation(s, &m, &pose).unwrap();
            let errs = relative_errors(&cut, &full);
            println!(
                "32x32 at {p:?} (tables: {}): errors {errs:?}, {} zero columns",
                !s.field_table_reports().is_empty(),
                zero_columns(&cut)
            );
            assert!(errs.iter().all(|e| *e <= 1e-4), "{p:?}: {errs:?}");
            assert_eq!(cut.n_coils(), 1024);
        }
    }
    // From a corner the far corner is 21 mm away: its columns are certified zero.
    let corner = MagnetPose::new(Vec3::new(-7.75e-3, -7.75e-3, 275e-6), 0.0);
    let cut = actuation(&set, &m, &corner).unwrap();
    assert!(zero_columns(&cut) > 50, "{}", zero_columns(&cut));
}

/// On the 8 x 8 array the cut-off map is held against the converged brute force (order 14),
/// not only against the every-coil map.
#[test]
fn cutoff_on_the_8x8_array_meets_the_tolerance_against_the_brute_force() {
    let set = array(8);
    for (m, p, heading, tol) in [
        (
            robot(Vec3::new(0.0, 0.0, -5.1e4), 1e-4),
            Vec3::new(0.0, 0.0, 275e-6),
            0.0,
            1e-4,
        ),
        (
            robot(Vec3::new(0.3e6, 0.0, -1e6), 1e-5),
            Vec3::new(-1.6e-3, 1.1e-3, 300e-6),
            0.4,
            1e-5,
        ),
        (film(1e-4), Vec3::new(1.9e-3, 0.2e-3, 250e-6), 1.2, 1e-4),
    ] {
        let pose = MagnetPose::new(p, heading);
        let brute = actuation_volume(&set, &m.clone().with_order(14).unwrap(), &pose).unwrap();
        let cut = actuation(&set, &m, &pose).unwrap();
        let errs = relative_errors(&cut, &brute);
        println!("8x8 at {p:?}, tol {tol:e}: errors {errs:?}");
        assert!(errs.iter().all(|e| *e <= tol), "{p:?}: {errs:?}");
    }
}

/// `wrench` is `actuation . currents` (a hard magnet is linear in the currents), within the
/// tolerance times the largest column times sum |I|, with dense and with sparse currents.
#[test]
fn wrench_is_the_actuation_map_applied_to_the_currents() {
    let set = array(32);
    let m = robot(Vec3::new(0.0, 0.0, -5.1e4), 1e-4);
    let pose = MagnetPose::new(Vec3::new(0.6e-3, -1.1e-3, 275e-6), 0.3);
    let a = actuation(&set, &m, &pose).unwrap();
    let dense: Vec<f64> = (0..1024)
        .map(|i| 0.1 * (f64::from(i) * 0.37).sin())
        .collect();
    let sparse: Vec<f64> = (0..1024)
        .map(|i| if i % 7 == 3 { 0.2 } else { 0.0 })
        .collect();
    for currents in [dense, sparse] {
        let w = wrench(&set, &currents, &m, &pose).unwrap();
        let w_every = wrench_every_coil(&set, &currents, &m, &pose).unwrap();
        let y = a.apply(&currents);
        let amps: f64 = currents.iter().map(|i| i.abs()).sum();
        let (f_bound, t_bound) = (
            1e-4 * largest_column(&a, 0) * amps,
            1e-4 * largest_column(&a, 2) * amps,
        );
        let f = Vec3::new(y[0], y[1], y[2]);
        let t = Vec3::new(y[6], y[7], y[8]);
        assert!((w.force_world_n - f).length() <= f_bound, "{w:?} vs {f:?}");
        assert!(
            (w.torque_world_nm - t).length() <= t_bound,
            "{w:?} vs {t:?}"
        );
        assert!((w.force_world_n - w_every.force_world_n).length() <= f_bound);
        assert!((w.torque_world_nm - w_every.torque_world_nm).length() <= t_bound);
    }
}

/// The spatial index is derived from the coils: a coil pushed after the first call is found.
/// Regression: with the robot right over that lone coil (M along its axis) the scale set's
/// torque scale was exactly zero, its allowance infinite, and the far array's torque columns
/// came out 1 % of the largest off; a zero scale now falls back to every coil's dipole estimate.
#[test]
fn regression_lone_coil_under_the_robot_keeps_a_finite_torque_allowance() {
    let mut set = array(8);
    let m = robot(Vec3::new(0.0, 0.0, -5.1e4), 1e-4);
    let pose = MagnetPose::new(Vec3::new(6e-3, 0.0, 275e-6), 0.0);
    let before = actuation(&set, &m, &pose).unwrap();
    assert_eq!(before.n_coils(), 64);
    set.push(
        magfield::PlanarSpiral::from_radii(Vec3::new(6e-3, 0.0, 0.0), Vec3::Z, &seed_radii())
            .unwrap(),
    );
    let after = actuation(&set, &m, &pose).unwrap();
    let full = actuation_every_coil(&set, &m, &pose).unwrap();
    // The new coil right under the robot is the largest column, not a cut-off zero.
    assert!(
        (column(&after, 0, 64) - column(&full, 0, 64)).length() <= 1e-4 * largest_column(&full, 0)
    );
    assert_eq!(largest_column(&after, 0), column(&after, 0, 64).length());
    let errs = relative_errors(&after, &full);
    assert!(errs.iter().all(|e| *e <= 1e-4), "{errs:?}");
}

/// The force and torque bounds of `wrench` against `wrench_every_coil`: both sides err by up
/// to tol x largest column x sum |I| (for the soft film, times its magnetisation and that
/// magnetisation's own error over Ms, as `wrench` documents).
fn wrench_bounds(
    set: &CoilSet,
    m: &Magnet,
    pose: &MagnetPose,
    currents: &[f64],
    soft: bool,
) -> (f64, f64) {
    let a = actuation_every_coil(set, m, pose).unwrap();
    let amps: f64 = currents.iter().map(|i| i.abs()).sum();
    let y = a.apply(currents);
    // `wrench`'s guarantee for the film: its magnetisation, as a share of the saturation, plus
    // the error of that magnetisation below saturation. It follows the centroid field, known to
    // the tolerance: chi_eff / mu0 times the field's bound, as far as the clamp at +-Ms lets
    // it move (nothing deep in saturation).
    let m_scale = if soft {
        let ms = 4.85e5;
        let chi_over_mu0 = 100.0 / magnav_core::units::MU0;
        let b = Vec3::new(y[3], y[4], y[5]);
        let m_easy = chi_over_mu0 * b.dot(pose.heading_dir_world());
        let m_error = chi_over_mu0 * m.tolerance() * largest_column(&a, 1) * amps;
        let clamp = |x: f64| x.clamp(-ms, ms);
        let moved = (clamp(m_easy + m_error) - clamp(m_easy))
            .abs()
            .max((clamp(m_easy - m_error) - clamp(m_easy)).abs());
        (m.magnetization_world(pose, b).length() + moved) / ms
    } else {
        1.0
    };
    let bound = |group| 2.0 * m.tolerance() * largest_column(&a, group) * amps * m_scale;
    (bound(0), bound(2))
}

/// Regression: `planar_columns_hold_the_force_and_the_torque_about_z` and
/// `cutoff_wrench_matches_every_coil_wrench` failed, rarely, for the soft film: their bound
/// scaled the force's by the film's magnetisation over Ms and left out what `wrench` documents
/// beside it, the error of a magnetisation that follows a centroid field known only to the
/// tolerance. Here (proptest's shrunk case) the film is far below saturation and that error is
/// larger than the magnetisation itself; the planar columns hold the documented bound.
#[test]
fn regression_the_films_bound_includes_its_magnetisations_error() {
    let driven: [(usize, f64); 30] = [
        (0, 0.23846945049646215),
        (21, 0.20416864475718735),
        (51, 0.07589377843834945),
        (54, -0.29808343483324207),
        (57, -0.11862667164253281),
        (60, -0.1959423545015029),
        (81, -0.13650723358443045),
        (87, 0.03676433514533014),
        (90, -0.12844745459380252),
        (93, 0.04592322741570041),
        (114, 0.12595121653728636),
        (117, -0.11957309589296504),
        (120, -0.008321976813640417),
        (144, -0.13958005978568339),
        (147, -0.23009716508315747),
        (150, 0.10902081222047924),
        (153, 0.15487246053156514),
        (156, 0.14651697589881654),
        (180, -0.23329153567208571),
        (183, 0.25016759612625067),
        (186, -0.058957272441241215),
        (210, 0.09068553691254054),
        (213, 0.2096862764532167),
        (219, -0.12305793676568422),
        (243, 0.21086825774705664),
        (246, -0.23369803468220898),
        (279, 0.2672002060053967),
        (339, 0.05649675734501671),
        (390, 0.07942415447616927),
        (897, 0.29846459802904346),
    ];
    let mut currents = vec![0.0; 1024];
    for (i, a) in driven {
        currents[i] = a;
    }
    let plain = array(32);
    let m = film(1e-4);
    let pose = MagnetPose::new(
        Vec3::new(
            0.0032066584084182,
            -0.006173291231231651,
            0.0003856351127379631,
        ),
        2.4292856084743084,
    );
    let (f_bound, _) = wrench_bounds(&plain, &m, &pose, &currents, true);
    // Asked as for a hard magnet: the bound at saturation (no share of Ms), which the old bound
    // scaled by `share` alone.
    let (f_without, _) = wrench_bounds(&plain, &m, &pose, &currents, false);
    let a = actuation_every_coil(&plain, &m, &pose).unwrap();
    let y = a.apply(&currents);
    let ms = 4.85e5;
    let share = m
        .magnetization_world(&pose, Vec3::new(y[3], y[4], y[5]))
        .length()
        / ms;
    // Below saturation, the magnetisation's error is most of the bound (more than twice the
    // old one).
    assert!(share < 0.5, "{share}");
    assert!(
        f_bound > 2.0 * share * f_without,
        "{f_bound:e} vs {:e}",
        share * f_without
    );
    let planar = WrenchColumns::planar(&plain, &currents, &m, &pose)
        .unwrap()
        .wrench(&currents, &m)
        .unwrap();
    let every = wrench_every_coil(&plain, &currents, &m, &pose).unwrap();
    let err = (planar.force_world_n - every.force_world_n).length();
    assert!(err <= f_bound, "{err:e} > {f_bound:e}");
}

const FORCE: [RowKind; 3] = [RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ];
const FIELD: [RowKind; 3] = [RowKind::FieldX, RowKind::FieldY, RowKind::FieldZ];
const TORQUE: [RowKind; 3] = [RowKind::TorqueX, RowKind::TorqueY, RowKind::TorqueZ];

/// The worst column error of `group`'s rows in `got` over that group's largest column of
/// `reference` (both looked up by kind: `got` may hold some groups only).
fn group_error(got: &Actuation, reference: &Actuation, group: [RowKind; 3]) -> f64 {
    let col = |a: &Actuation, c: usize| {
        let v = |k: RowKind| a.row_of(k).unwrap()[c];
        Vec3::new(v(group[0]), v(group[1]), v(group[2]))
    };
    let largest = (0..reference.n_coils())
        .map(|c| col(reference, c).length())
        .fold(0.0, f64::max);
    let err = (0..reference.n_coils())
        .map(|c| (col(got, c) - col(reference, c)).length())
        .fold(0.0, f64::max);
    err / largest
}

/// Coils with a nonzero entry in any of `group`'s rows.
fn reached(a: &Actuation, group: [RowKind; 3]) -> usize {
    (0..a.n_coils())
        .filter(|&c| group.iter().any(|k| a.row_of(*k).unwrap()[c] != 0.0))
        .count()
}

/// A swarm's map: the force rows alone, within 1e-4 of the every-coil map's largest force
/// column, at the poses of `cutoff_on_the_32x32_array_matches_every_coil`, and over the array
/// over fewer than half the coils the force rows of the nine-row map reach (there the field
/// and torque set the cutoff: 376 against 1020 over the middle).
#[test]
fn force_rows_alone_meet_the_tolerance_over_fewer_coils() {
    let set = array(32);
    let m = robot(Vec3::new(0.0, 0.0, -5.1e4), 1e-4);
    for (p, heading) in poses_32x32() {
        let pose = MagnetPose::new(p, heading);
        let full = actuation_every_coil(&set, &m, &pose).unwrap();
        for s in [&set, tabled32()] {
            let mut map = Actuation::zeros(Vec::new(), 0);
            actuation_rows_into(s, &m, &pose, &[RowKind::ForceY], &mut map).unwrap();
            assert_eq!(map.kinds(), FORCE, "{p:?}");
            let err = group_error(&map, &full, FORCE);
            let nine = actuation(s, &m, &pose).unwrap();
            println!(
                "32x32 at {p:?}: force error {err:e}, {} coils reached ({} in the nine-row map)",
                reached(&map, FORCE),
                reached(&nine, FORCE)
            );
            assert!(err <= 1e-4, "{p:?}: {err:e}");
            // Off the array's edge (the last pose) every coil is far and within reach of both.
            let over_the_array = p.x.abs().max(p.y.abs()) < 8e-3;
            let fewer = if over_the_array { 2 } else { 1 };
            assert!(
                fewer * reached(&map, FORCE) <= reached(&nine, FORCE),
                "{p:?}: {} of {}",
                reached(&map, FORCE),
                reached(&nine, FORCE)
            );
        }
    }
}

/// No row, no map: a typed error, not an empty map.
#[test]
fn a_map_of_no_rows_is_an_error() {
    let m = robot(Vec3::new(0.0, 0.0, -5.1e4), 1e-4);
    let pose = MagnetPose::new(Vec3::new(0.0, 0.0, 275e-6), 0.0);
    let mut map = Actuation::zeros(Vec::new(), 0);
    assert!(actuation_rows_into(tabled32(), &m, &pose, &[], &mut map).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Any nonempty choice of row groups, at random poses, magnetisation directions and
    /// tolerances on the 32 x 32 array (with and without tables): the map holds exactly the
    /// chosen groups, each within the tolerance of the every-coil map, and a reused buffer
    /// gives the fresh map bit for bit; all three groups give `actuation`'s map.
    #[test]
    fn a_map_of_some_row_groups_meets_the_tolerance(
        p in centroid(32), heading in -3.2f64..3.2, dir in unit_vec(),
        tol in prop::sample::select(vec![1e-3, 1e-4, 1e-5]), tables in any::<bool>(),
        choice in 1usize..8, q in centroid(32)
    ) {
        let plain = array(32);
        let set = if tables { tabled32() } else { &plain };
        let m = robot(dir * 5.1e4, tol);
        let pose = MagnetPose::new(p, heading);
        let groups: Vec<[RowKind; 3]> = [FORCE, FIELD, TORQUE]
            .into_iter()
            .enumerate()
            .filter(|(g, _)| choice & (1 << g) != 0)
            .map(|(_, group)| group)
            .collect();
        // One row of each chosen group asks for the whole group.
        let kinds: Vec<RowKind> = groups.iter().map(|g| g[2]).collect();
        let mut map = actuation(set, &m, &MagnetPose::new(q, -heading)).unwrap();
        actuation_rows_into(set, &m, &pose, &kinds, &mut map).unwrap();
        let rows: Vec<RowKind> = groups.iter().flatten().copied().collect();
        prop_assert_eq!(map.kinds(), &rows[..]);
        let full = actuation_every_coil(&plain, &m, &pose).unwrap();
        for group in &groups {
            let err = group_error(&map, &full, *group);
            prop_assert!(err <= tol, "{:?}: {err:e} > {tol:e}", group[0]);
        }
        let mut fresh = Actuation::zeros(Vec::new(), 0);
        actuation_rows_into(set, &m, &pose, &kinds, &mut fresh).unwrap();
        prop_assert_eq!(&map, &fresh);
        if groups.len() == 3 {
            prop_assert_eq!(map, actuation(set, &m, &pose).unwrap());
        }
    }

    /// Random poses, magnetisation directions and tolerances on the 32 x 32 array (with and
    /// without tables): every row of the cut-off map within the tolerance of the every-coil map.
    #[test]
    fn cutoff_matches_every_coil_on_32x32(
        p in centroid(32), heading in -3.2f64..3.2, dir in unit_vec(),
        tol in prop::sample::select(vec![1e-3, 1e-4, 1e-5]), tables in any::<bool>()
    ) {
        let plain = array(32);
        let set = if tables { tabled32() } else { &plain };
        let m = robot(dir * 5.1e4, tol);
        let pose = MagnetPose::new(p, heading);
        let errs = relative_errors(
            &actuation(set, &m, &pose).unwrap(),
            &actuation_every_coil(&plain, &m, &pose).unwrap(),
        );
        prop_assert!(errs.iter().all(|e| *e <= tol), "tol {tol:e}: {errs:?}");
    }

    /// `actuation_into` a map left from another pose gives the fresh map of this pose, bit for
    /// bit (the far coils it cuts to zero included).
    #[test]
    fn a_reused_map_is_the_fresh_one(
        p in centroid(32), q in centroid(32), heading in -3.2f64..3.2, dir in unit_vec()
    ) {
        let m = robot(dir * 5.1e4, 1e-4);
        let pose = MagnetPose::new(p, heading);
        let mut reused = actuation(tabled32(), &m, &MagnetPose::new(q, -heading)).unwrap();
        actuation_into(tabled32(), &m, &pose, &mut reused).unwrap();
        prop_assert_eq!(reused, actuation(tabled32(), &m, &pose).unwrap());
    }

    /// `wrench` with the cutoff against `wrench_every_coil`, hard and soft (the film below
    /// saturation for weak currents, where M follows the field), sparse or dense currents on
    /// the 32 x 32 array: within tol x largest column x sum |I| (times |M| / Ms for the film).
    #[test]
    fn cutoff_wrench_matches_every_coil_wrench(
        p in centroid(32), heading in -3.2f64..3.2, dir in unit_vec(), soft in any::<bool>(),
        currents in prop::collection::vec(-0.3f64..0.3, 1024), keep in 1usize..8,
        weak in any::<bool>()
    ) {
        let set = array(32);
        let tol = 1e-4;
        let m = if soft { film(tol) } else { robot(dir * 5.1e4, tol) };
        let currents: Vec<f64> = currents
            .iter()
            .enumerate()
            .map(|(i, c)| if i % keep == 0 { if weak { c * 1e-4 } else { *c } } else { 0.0 })
            .collect();
        let pose = MagnetPose::new(p, heading);
        let cut = wrench(&set, &currents, &m, &pose).unwrap();
        let every = wrench_every_coil(&set, &currents, &m, &pose).unwrap();
        let (f_bound, t_bound) = wrench_bounds(&set, &m, &pose, &currents, soft);
        prop_assert!((cut.force_world_n - every.force_world_n).length() <= f_bound + 1e-30,
            "force {:?} vs {:?}", cut.force_world_n, every.force_world_n);
        prop_assert!((cut.torque_world_nm - every.torque_world_nm).length() <= t_bound + 1e-30,
            "torque {:?} vs {:?}", cut.torque_world_nm, every.torque_world_nm);
    }

    /// `WrenchColumns::planar` (the runner's world) on the 32 x 32 array, hard magnets in any
    /// direction and the soft film, sparse or dense currents: the force and the torque about z
    /// within `cutoff_wrench_matches_every_coil_wrench`'s bounds of `wrench_every_coil`, the
    /// torque's bound from the largest torque column as there.
    #[test]
    fn planar_columns_hold_the_force_and_the_torque_about_z(
        p in centroid(32), heading in -3.2f64..3.2, dir in unit_vec(), soft in any::<bool>(),
        currents in prop::collection::vec(-0.3f64..0.3, 1024), keep in 1usize..8,
        tables in any::<bool>()
    ) {
        let plain = array(32);
        let set = if tables { tabled32() } else { &plain };
        let tol = 1e-4;
        let m = if soft { film(tol) } else { robot(dir * 5.1e4, tol) };
        let currents: Vec<f64> = currents
            .iter()
            .enumerate()
            .map(|(i, c)| if i % keep == 0 { *c } else { 0.0 })
            .collect();
        let pose = MagnetPose::new(p, heading);
        let planar = WrenchColumns::planar(set, &currents, &m, &pose)
            .unwrap()
            .wrench(&currents, &m)
            .unwrap();
        let every = wrench_every_coil(&plain, &currents, &m, &pose).unwrap();
        let (f_bound, t_bound) = wrench_bounds(&plain, &m, &pose, &currents, soft);
        prop_assert!((planar.force_world_n - every.force_world_n).length() <= f_bound + 1e-30,
            "force {:?} vs {:?}", planar.force_world_n, every.force_world_n);
        prop_assert!((planar.torque_world_nm.z - every.torque_world_nm.z).abs() <= t_bound + 1e-30,
            "torque z {:e} vs {:e} (bound {t_bound:e})",
            planar.torque_world_nm.z, every.torque_world_nm.z);
    }

    /// The soft film's moment lies in the plane (|M_xy| = |M|), so the planar bounds are the
    /// whole torque's and its centroid field (which its magnetisation follows) is kept:
    /// `WrenchColumns::planar` is `WrenchColumns::new` to rounding, for weak currents (M
    /// follows the field) and strong ones (saturated).
    #[test]
    fn planar_columns_of_the_film_are_the_whole_columns(
        p in centroid(32), heading in -3.2f64..3.2, tables in any::<bool>(),
        currents in prop::collection::vec(-0.3f64..0.3, 1024), weak in any::<bool>()
    ) {
        let plain = array(32);
        let set = if tables { tabled32() } else { &plain };
        let m = film(1e-4);
        let scale = if weak { 1e-4 } else { 1.0 };
        let currents: Vec<f64> = currents.iter().map(|c| c * scale).collect();
        let pose = MagnetPose::new(p, heading);
        let planar = WrenchColumns::planar(set, &currents, &m, &pose)
            .unwrap()
            .wrench(&currents, &m)
            .unwrap();
        let whole = WrenchColumns::new(set, &currents, &m, &pose)
            .unwrap()
            .wrench(&currents, &m)
            .unwrap();
        let f = whole.force_world_n.length();
        let t = whole.torque_world_nm.length();
        prop_assert!((planar.force_world_n - whole.force_world_n).length() <= 1e-9 * f + 1e-30,
            "force {:?} vs {:?}", planar.force_world_n, whole.force_world_n);
        prop_assert!((planar.torque_world_nm.z - whole.torque_world_nm.z).abs() <= 1e-9 * t + 1e-30,
            "torque z {:e} vs {:e}", planar.torque_world_nm.z, whole.torque_world_nm.z);
    }

    /// Column by column (one coil at one ampere), `WrenchColumns::planar` against the
    /// every-coil map: each coil's force within the tolerance of the largest force column and
    /// its torque about z within the tolerance of the largest torque column, for a hard magnet
    /// in any direction (a tilted moment's M x B has a z component the bounds must keep).
    #[test]
    fn planar_columns_meet_the_tolerance_coil_by_coil(
        p in centroid(32), heading in -3.2f64..3.2, dir in unit_vec(), tables in any::<bool>(),
        first in 0usize..16
    ) {
        let plain = array(32);
        let set = if tables { tabled32() } else { &plain };
        let tol = 1e-4;
        let m = robot(dir * 5.1e4, tol);
        let pose = MagnetPose::new(p, heading);
        let a = actuation_every_coil(&plain, &m, &pose).unwrap();
        let (f_max, t_max) = (largest_column(&a, 0), largest_column(&a, 2));
        let mut unit = vec![0.0; 1024];
        for i in (first..1024).step_by(16) {
            unit[i] = 1.0;
            let w = WrenchColumns::planar(set, &unit, &m, &pose)
                .unwrap()
                .wrench(&unit, &m)
                .unwrap();
            unit[i] = 0.0;
            let f_err = (w.force_world_n - column(&a, 0, i)).length();
            let t_err = (w.torque_world_nm.z - column(&a, 2, i).z).abs();
            prop_assert!(f_err <= tol * f_max, "coil {i}: force {:e}", f_err / f_max);
            prop_assert!(t_err <= tol * t_max, "coil {i}: torque z {:e}", t_err / t_max);
        }
    }

    /// A robot held in place turns under its torque. On the 32 x 32 array with column tables
    /// (beyond the all-tabled sets) its kept columns turn too, for either magnetisation along
    /// z: turned, they are those `WrenchColumns::new` or `planar` gives at the new heading, bit
    /// for bit, and meet the tolerance there against the every-coil wrench (the force, and the
    /// torque about z or whole); moved by a nanometre, they refuse.
    #[test]
    fn turned_columns_on_32x32_are_the_columns_at_the_new_heading(
        x in -7.5e-3f64..7.5e-3, y in -7.5e-3f64..7.5e-3, heading in -3.2f64..3.2, turn in -0.5f64..0.5,
        currents in prop::collection::vec(-0.3f64..0.3, 1024), keep in 1usize..4,
        up in any::<bool>(), planar in any::<bool>()
    ) {
        let set = columns32();
        let m = robot(Vec3::new(0.0, 0.0, if up { 5.1e4 } else { -5.1e4 }), 1e-4);
        let currents: Vec<f64> = currents
            .iter()
            .enumerate()
            .map(|(i, c)| if i % keep == 0 { *c } else { 0.0 })
            .collect();
        let make = |pose: &MagnetPose| {
            if planar {
                WrenchColumns::planar(set, &currents, &m, pose).unwrap()
            } else {
                WrenchColumns::new(set, &currents, &m, pose).unwrap()
            }
        };
        let pose = MagnetPose::new(Vec3::new(x, y, 275e-6), heading);
        let to = MagnetPose::new(pose.p_world, heading + turn);
        let mut kept = make(&pose);
        prop_assert!(kept.turn(&m, &to).unwrap());
        prop_assert_eq!(kept.pose(), &to);
        let turned = kept.wrench(&currents, &m).unwrap();
        prop_assert_eq!(turned, make(&to).wrench(&currents, &m).unwrap());
        let plain = array(32);
        let every = wrench_every_coil(&plain, &currents, &m, &to).unwrap();
        let (f_bound, t_bound) = wrench_bounds(&plain, &m, &to, &currents, false);
        prop_assert!((turned.force_world_n - every.force_world_n).length() <= f_bound,
            "force {:?} vs {:?}", turned.force_world_n, every.force_world_n);
        let t_err = if planar {
            (turned.torque_world_nm.z - every.torque_world_nm.z).abs()
        } else {
            (turned.torque_world_nm - every.torque_world_nm).length()
        };
        prop_assert!(t_err <= t_bound, "torque {t_err:e} over {t_bound:e}");
        let moved = MagnetPose::new(to.p_world + Vec3::new(1e-9, 0.0, 0.0), heading);
        prop_assert!(!kept.turn(&m, &moved).unwrap());
        prop_assert_eq!(kept.pose(), &to);
    }

    /// The columns the runner's world keeps know the coils the cutoff never reaches as zeros
    /// (on a set with column tables, whose cutoff does not depend on which coils are driven):
    /// built for sparse currents, they cover the same currents plus the coil farthest from the
    /// robot and give the wrench a fresh evaluation of those currents gives, bit for bit. The
    /// coil nearest the robot switched on is not covered, however weak its current.
    #[test]
    fn kept_columns_cover_coils_switched_on_beyond_the_cutoffs_reach(
        x in -7.5e-3f64..7.5e-3, y in -7.5e-3f64..7.5e-3, heading in -3.2f64..3.2,
        currents in prop::collection::vec(-0.3f64..0.3, 1024), keep in 2usize..8,
        extra in 1e-6f64..0.3, planar in any::<bool>()
    ) {
        let set = columns32();
        let m = robot(Vec3::new(0.0, 0.0, -5.1e4), 1e-4);
        let pose = MagnetPose::new(Vec3::new(x, y, 275e-6), heading);
        let distance = |i: usize| (set.coils()[i].center_world() - pose.p_world).length();
        let by_distance = |a: &usize, b: &usize| distance(*a).total_cmp(&distance(*b));
        let far = (0..1024).max_by(by_distance).unwrap();
        let near = (0..1024).min_by(by_distance).unwrap();
        let mut built_for: Vec<f64> = currents
            .iter()
            .enumerate()
            .map(|(i, c)| if i % keep == 0 { *c } else { 0.0 })
            .collect();
        built_for[far] = 0.0;
        built_for[near] = 0.0;
        let make = |currents: &[f64]| {
            if planar {
                WrenchColumns::planar(set, currents, &m, &pose).unwrap()
            } else {
                WrenchColumns::new(set, currents, &m, &pose).unwrap()
            }
        };
        let kept = make(&built_for);
        let mut far_on = built_for.clone();
        far_on[far] = extra;
        prop_assert!(kept.covers(&far_on), "coil {far}, {:.1} mm away", distance(far) * 1e3);
        prop_assert_eq!(
            kept.wrench(&far_on, &m).unwrap(),
            make(&far_on).wrench(&far_on, &m).unwrap()
        );
        let mut near_on = built_for.clone();
        near_on[near] = extra;
        prop_assert!(!kept.covers(&near_on));
        prop_assert_eq!(kept.try_wrench(&near_on, &m).unwrap(), None);
    }

    /// Random poses on the 8 x 8 array against the converged brute force, hard and soft.
    #[test]
    fn cutoff_meets_the_tolerance_on_8x8(
        p in centroid(8), heading in -3.2f64..3.2, dir in unit_vec(), soft in any::<bool>(),
        tol in prop::sample::select(vec![1e-3, 1e-4])
    ) {
        let set = array(8);
        let m = if soft { film(tol) } else { robot(dir * 5.1e4, tol) };
        let pose = MagnetPose::new(p, heading);
        let brute = actuation_volume(&set, &m.clone().with_order(14).unwrap(), &pose).unwrap();
        let errs = relative_errors(&actuation(&set, &m, &pose).unwrap(), &brute);
        prop_assert!(errs.iter().all(|e| *e <= tol), "tol {tol:e}: {errs:?}");
    }
}
