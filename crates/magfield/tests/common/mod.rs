//! What the integration tests share: the seed's spiral arrays, random unit vectors, and the
//! column-wise comparison of two actuation maps.
#![allow(clippy::unwrap_used, dead_code)]

use magfield::{CoilSet, Magnet, MagnetPose, Material, TableDomain};
use magnav_core::{Actuation, Vec3};
use proptest::prelude::*;

/// Radii of the seed microcoil's ten turns, outermost first, m.
pub fn seed_radii() -> Vec<f64> {
    (0..10)
        .map(|i| (150.0 - 14.0 * f64::from(i)) * 1e-6)
        .collect()
}

/// An n x n array of seed spirals, 500 um apart, centred on the origin.
pub fn array(n: usize) -> CoilSet {
    CoilSet::spiral_array(n, n, 500e-6, Vec3::ZERO, &seed_radii()).unwrap()
}

/// A uniformly distributed unit vector.
pub fn unit_vec() -> impl Strategy<Value = Vec3> {
    (0.0..std::f64::consts::TAU, -1.0f64..1.0).prop_map(|(phi, c)| {
        let s = (1.0 - c * c).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), c)
    })
}

/// Column `c` of row group `group` (0 force, 1 field, 2 torque).
pub fn column(a: &Actuation, group: usize, c: usize) -> Vec3 {
    Vec3::new(
        a.row(3 * group)[c],
        a.row(3 * group + 1)[c],
        a.row(3 * group + 2)[c],
    )
}

/// The largest column of a row group.
pub fn largest_column(a: &Actuation, group: usize) -> f64 {
    (0..a.n_coils())
        .map(|c| column(a, group, c).length())
        .fold(0.0, f64::max)
}

/// Worst column error of each row group (force, field, torque) over that group's largest
/// column of `reference`.
pub fn relative_errors(got: &Actuation, reference: &Actuation) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (g, o) in out.iter_mut().enumerate() {
        let err = (0..reference.n_coils())
            .map(|c| (column(got, g, c) - column(reference, g, c)).length())
            .fold(0.0, f64::max);
        *o = err / largest_column(reference, g);
    }
    out
}

/// The runner's robot height over the seed arrays, m.
pub const Z_M: f64 = 275e-6;

/// A robot's pose over the middle of the 8 x 8 seed array (within 2.2 mm of its centre, at
/// [`Z_M`]), at any heading.
pub fn pose_over_8x8() -> impl Strategy<Value = MagnetPose> {
    (-2.2e-3..2.2e-3f64, -2.2e-3..2.2e-3f64, -4.0..4.0f64)
        .prop_map(|(x, y, heading)| MagnetPose::new(Vec3::new(x, y, Z_M), heading))
}

/// The seed's NdFeB robot (300 x 300 x 250 um, M = (0, 0, -5.1e4) A/m) at tolerance `tol`.
pub fn ndfeb_robot(tol: f64) -> Magnet {
    Magnet::cuboid(
        Vec3::new(300e-6, 300e-6, 250e-6),
        Material::Hard {
            magnetization_body_a_per_m: Vec3::new(0.0, 0.0, -5.1e4),
        },
    )
    .and_then(|m| m.with_tolerance(tol))
    .expect("a valid robot")
}

/// The 8 x 8 seed array with field tables, and the same with column tables for
/// `ndfeb_robot(1e-4)` at [`Z_M`] out to 6 mm (built once per test binary).
pub fn tabled_8x8() -> &'static (CoilSet, CoilSet) {
    static SETS: std::sync::OnceLock<(CoilSet, CoilSet)> = std::sync::OnceLock::new();
    SETS.get_or_init(|| {
        let plain = array(8);
        let domain = TableDomain::for_planar_robot(&plain, &ndfeb_robot(1e-4), Z_M, Z_M, 1e-3)
            .expect("domain");
        let fields = plain.with_field_tables(&domain).expect("field tables");
        let mut columns = fields.clone();
        columns
            .build_column_tables(&ndfeb_robot(1e-4), Z_M, 6e-3)
            .expect("column tables");
        (fields, columns)
    })
}
