//! `WrenchColumns`: the columns `wrench` contracts, kept for other currents at the same pose.
//! Contracted with the currents they were built for they are `wrench` exactly; with other
//! currents on the coils they hold they meet `wrench`'s guarantee; a coil they do not hold is a
//! typed error, never a silent zero.

use magfield::{Magnet, MagnetPose, Material, WrenchColumns, wrench, wrench_every_coil};
use magnav_core::{FieldError, Vec3};
use proptest::prelude::*;

mod common;

use common::{Z_M, ndfeb_robot as robot, pose_over_8x8, tabled_8x8 as arrays};

/// Currents on every `keep`-th coil from `seed`.
fn currents(seed: f64, keep: usize) -> Vec<f64> {
    (0..64)
        .map(|i| {
            if i % keep == 0 {
                ((i as f64) * 0.7 + seed).sin()
            } else {
                0.0
            }
        })
        .collect()
}

#[test]
fn a_coil_without_a_column_is_an_error_not_a_zero() {
    let (plain, _) = arrays();
    let pose = MagnetPose::new(Vec3::new(2.0e-3, 1.5e-3, Z_M), 0.3);
    // Only coil 0 driven: a far coil (63) on the cutoff path has no column.
    let mut one = vec![0.0; 64];
    one[0] = 0.5;
    let kept = WrenchColumns::new(plain, &one, &robot(1e-4), &pose).expect("columns");
    let mut other = one.clone();
    other[63] = 0.5;
    assert!(!kept.covers(&other));
    assert!(matches!(
        kept.wrench(&other, &robot(1e-4)),
        Err(FieldError::InvalidGeometry { .. })
    ));
    let nan = vec![f64::NAN; 64];
    assert!(matches!(
        kept.wrench(&nan, &robot(1e-4)),
        Err(FieldError::NonFinite { .. })
    ));
    // The one-pass form: nothing where `covers` is false, the wrench where it is true, and a
    // NaN current an error either way (even on a coil without a column).
    assert_eq!(kept.try_wrench(&other, &robot(1e-4)), Ok(None));
    assert_eq!(
        kept.try_wrench(&one, &robot(1e-4)),
        kept.wrench(&one, &robot(1e-4)).map(Some)
    );
    let mut late_nan = other.clone();
    late_nan[40] = f64::NAN;
    assert!(matches!(
        kept.try_wrench(&late_nan, &robot(1e-4)),
        Err(FieldError::NonFinite { .. })
    ));
}

/// Regression: the columns of a driven coil the cutoff cuts off (zero, never handed on) were
/// not marked known, so every `wrench` on a large array whose currents reach a far coil failed
/// with "a driven coil whose wrench column was not evaluated".
#[test]
fn regression_a_cut_off_driven_coil_is_a_known_zero() {
    let set = common::array(32);
    let m = robot(1e-4);
    let pose = MagnetPose::new(Vec3::new(0.6e-3, -1.1e-3, Z_M), 0.3);
    let dense: Vec<f64> = (0..1024)
        .map(|i| 0.1 * (f64::from(i) * 0.37).sin())
        .collect();
    let kept = WrenchColumns::new(&set, &dense, &m, &pose).expect("columns");
    assert!(kept.covers(&dense));
    assert_eq!(
        kept.wrench(&dense, &m).expect("covered"),
        wrench(&set, &dense, &m, &pose).expect("wrench")
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Built for some currents, the columns give `wrench` of those currents bit for bit, and of
    /// any other currents on the coils they hold within the tolerance (bit for bit when every
    /// column came from its table, since those do not depend on the currents).
    #[test]
    fn kept_columns_are_the_wrench_of_any_currents_they_cover(
        pose in pose_over_8x8(),
        seed in 0.0..6.3f64,
        other_seed in 0.0..6.3f64,
        keep in 1usize..4,
        tabled in any::<bool>(),
    ) {
        let (plain, with_tables) = arrays();
        let set = if tabled { with_tables } else { plain };
        let m = robot(1e-4);
        let built_for = currents(seed, keep);
        let kept = WrenchColumns::new(set, &built_for, &m, &pose).expect("columns");
        prop_assert_eq!(kept.pose(), &pose);
        prop_assert_eq!(
            kept.wrench(&built_for, &m).expect("covered"),
            wrench(set, &built_for, &m, &pose).expect("wrench")
        );
        // Other currents on every 2 keep-th coil: a subset of the driven ones.
        let other = currents(other_seed, 2 * keep);
        prop_assert!(kept.covers(&other));
        let got = kept.wrench(&other, &m).expect("covered");
        if tabled {
            prop_assert_eq!(got, wrench(set, &other, &m, &pose).expect("wrench"));
        }
        let want = wrench_every_coil(plain, &other, &robot(1e-8), &pose).expect("reference");
        let largest = magfield::actuation_every_coil(plain, &robot(1e-8), &pose)
            .map(|a| {
                (0..64)
                    .map(|c| Vec3::new(a.row(0)[c], a.row(1)[c], a.row(2)[c]).length())
                    .fold(0.0, f64::max)
            })
            .expect("columns");
        let amps: f64 = other.iter().map(|i| i.abs()).sum();
        prop_assert!(
            (got.force_world_n - want.force_world_n).length() <= 1e-4 * largest * amps,
            "{got:?} {want:?}"
        );
    }

    /// A soft magnet's magnetisation follows the currents' centroid field, so its columns keep
    /// the field (a hard magnet's do not): built for some currents, the full columns give
    /// `wrench` of those currents bit for bit, and the planar ones a non-zero force.
    #[test]
    fn a_soft_magnets_kept_columns_follow_the_field(
        pose in pose_over_8x8(),
        seed in 0.0..6.3f64,
        keep in 1usize..4,
        tabled in any::<bool>(),
    ) {
        let (plain, with_tables) = arrays();
        let set = if tabled { with_tables } else { plain };
        let soft = Magnet::cuboid(
            Vec3::new(300e-6, 300e-6, 50e-6),
            Material::Soft { chi_eff: 100.0, saturation_a_per_m: 4.85e5 },
        )
        .and_then(|m| m.with_tolerance(1e-4))
        .expect("a valid robot");
        let i = currents(seed, keep);
        let exact = wrench(set, &i, &soft, &pose).expect("wrench");
        prop_assert!(exact.force_world_n.length() > 0.0);
        let full = WrenchColumns::new(set, &i, &soft, &pose).expect("columns");
        prop_assert_eq!(full.wrench(&i, &soft).expect("covered"), exact);
        let planar = WrenchColumns::planar(set, &i, &soft, &pose).expect("columns");
        // Without the field the magnetisation, and so the force, would be zero.
        prop_assert!(planar.wrench(&i, &soft).expect("covered").force_world_n.length() > 0.0);
    }

    /// A robot turned in place over the array (within its 4 x 4 mm footprint, where every
    /// column comes from its table): the columns turned with it are those evaluated afresh at
    /// the new pose, bit for bit, on the all-tabled set; elsewhere (moved, or no tables) they
    /// refuse and stay as they were.
    #[test]
    fn turned_columns_are_the_columns_at_the_new_heading(
        x in -2.0e-3..2.0e-3f64,
        y in -2.0e-3..2.0e-3f64,
        heading in -4.0..4.0f64,
        turn in -0.5..0.5f64,
        seed in 0.0..6.3f64,
    ) {
        let (plain, tabled) = arrays();
        let (mut kept, turned) = turn_is_exact_or_refused(tabled, x, y, heading, turn, seed)?;
        prop_assert!(turned);
        let (m, i) = (robot(1e-4), currents(seed, 1));
        let pose = MagnetPose::new(Vec3::new(x, y, Z_M), heading);
        let to = MagnetPose::new(pose.p_world, heading + turn);
        prop_assert_eq!(kept.wrench(&i, &m).expect("covered"), wrench(tabled, &i, &m, &to).expect("wrench"));
        let moved = MagnetPose::new(pose.p_world + Vec3::new(1e-9, 0.0, 0.0), heading);
        prop_assert!(!kept.turn(&m, &moved).expect("refused"));
        prop_assert_eq!(kept.pose(), &to);
        let mut untabled = WrenchColumns::new(plain, &i, &m, &pose).expect("columns");
        prop_assert!(!untabled.turn(&m, &to).expect("refused"));
    }

    /// Anywhere, over the array or beyond its edge: a turn either gives the columns a fresh
    /// evaluation gives at the new heading, bit for bit, or refuses and leaves the columns and
    /// their pose as they were.
    #[test]
    fn a_turn_is_exact_or_refused_anywhere(
        x in -3.0e-3..3.0e-3f64,
        y in -3.0e-3..3.0e-3f64,
        heading in -4.0..4.0f64,
        turn in -0.5..0.5f64,
        seed in 0.0..6.3f64,
    ) {
        let (_, tabled) = arrays();
        turn_is_exact_or_refused(tabled, x, y, heading, turn, seed)?;
    }
}

/// [`a_turn_is_exact_or_refused_anywhere`] at one pose: the columns built there for
/// `currents(seed, 1)` and turned by `turn`, and whether the turn was made.
fn turn_is_exact_or_refused(
    set: &magfield::CoilSet,
    x: f64,
    y: f64,
    heading: f64,
    turn: f64,
    seed: f64,
) -> Result<(WrenchColumns, bool), TestCaseError> {
    let m = robot(1e-4);
    let pose = MagnetPose::new(Vec3::new(x, y, Z_M), heading);
    let to = MagnetPose::new(pose.p_world, heading + turn);
    let i = currents(seed, 1);
    let mut kept = WrenchColumns::new(set, &i, &m, &pose).expect("columns");
    let before = kept.wrench(&i, &m).expect("covered");
    let turned = kept.turn(&m, &to).expect("turned or refused");
    if turned {
        prop_assert_eq!(kept.pose(), &to);
        let fresh = WrenchColumns::new(set, &i, &m, &to).expect("columns");
        prop_assert_eq!(
            kept.wrench(&i, &m).expect("covered"),
            fresh.wrench(&i, &m).expect("covered")
        );
    } else {
        prop_assert_eq!(kept.pose(), &pose);
        prop_assert_eq!(kept.wrench(&i, &m).expect("covered"), before);
    }
    Ok((kept, turned))
}

/// Regression: `turned_columns_are_the_columns_at_the_new_heading` drew poses over the whole
/// +-2.2 mm square and failed, at random, near its corners. There, outside the array and 0.62 mm
/// from the centre of its corner coil, the largest column is small, the tables' error bound no
/// longer fits the tolerance it sets, some columns are integrated in full, and the turn
/// refuses, as it must: it was the test's claim that was wrong there, not the turn.
#[test]
fn regression_beyond_the_array_corner_a_turn_refuses_and_keeps_its_columns() {
    let (_, tabled) = arrays();
    let (x, y) = (-0.002188357560303579, 0.0021961830643710293);
    for turn in [0.0, 0.1] {
        let refused = turn_is_exact_or_refused(tabled, x, y, 0.0, turn, 0.0).map(|r| r.1);
        assert!(matches!(refused, Ok(false)), "{refused:?}");
        // Over the corner coil itself the same turn is made.
        let made = turn_is_exact_or_refused(tabled, -1.9e-3, 1.9e-3, 0.0, turn, 0.0).map(|r| r.1);
        assert!(matches!(made, Ok(true)), "{made:?}");
    }
}
