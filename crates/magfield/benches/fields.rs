//! (a) B + gradient of one loop at one generic point; (b) actuation of one 300 um NdFeB cuboid
//! over the 64-coil array (8 x 8 seed microcoils, pitch 500 um) at z = 275 um, with the same-run
//! baselines (point dipole, one spiral per node) that say where the time goes, and the
//! error-controlled `actuation` (exact coils, then with field tables) against the brute-force
//! `actuation_volume` in the same run, for one robot and for four.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use magfield::{
    CircularLoop, CoilSet, Magnet, MagnetPose, Material, PlanarSpiral, TableDomain, WrenchColumns,
    actuation, actuation_every_coil, actuation_into, actuation_rows_into, actuation_volume, wrench,
    wrench_every_coil,
};
use magnav_core::{FieldModel, RowKind, Vec3};

fn loop_field(c: &mut Criterion) {
    let z_loop = CircularLoop::new(Vec3::ZERO, Vec3::Z, 1e-3, 10.0).unwrap();
    let tilted = CircularLoop::new(
        Vec3::new(1e-4, 0.0, 0.0),
        Vec3::new(0.3, 0.2, 1.0),
        1e-3,
        10.0,
    )
    .unwrap();
    let p = Vec3::new(0.4e-3, 0.3e-3, 0.5e-3);
    c.bench_function("loop_b_grad_generic_point_axis_z", |b| {
        b.iter(|| z_loop.field_per_ampere(black_box(p)).unwrap())
    });
    c.bench_function("loop_b_grad_generic_point_tilted_axis", |b| {
        b.iter(|| tilted.field_per_ampere(black_box(p)).unwrap())
    });
    let near_axis = Vec3::new(1e-6, 0.0, 0.5e-3);
    c.bench_function("loop_b_grad_near_axis_series_branch", |b| {
        b.iter(|| z_loop.field_per_ampere(black_box(near_axis)).unwrap())
    });
    let spiral = PlanarSpiral::seed_microcoil(Vec3::ZERO).unwrap();
    let q = Vec3::new(200e-6, 100e-6, 275e-6);
    c.bench_function("spiral_10_turns_b_grad", |b| {
        b.iter(|| spiral.field_per_ampere(black_box(q)).unwrap())
    });
}

fn robot_actuation(c: &mut Criterion) {
    let radii: Vec<f64> = (0..10).map(|i| (150.0 - 14.0 * i as f64) * 1e-6).collect();
    let set = CoilSet::spiral_array(8, 8, 500e-6, Vec3::ZERO, &radii).unwrap();
    let hard = Material::Hard {
        magnetization_body_a_per_m: Vec3::new(0.0, 0.0, -1.0e6),
    };
    let pose = MagnetPose::new(Vec3::new(0.0, 0.0, 275e-6), 0.0);
    let mut cuboid = Magnet::cuboid(Vec3::new(300e-6, 300e-6, 250e-6), hard).unwrap();
    let order = cuboid.calibrate_order(&set, &pose, 1e-6).unwrap();
    println!(
        "calibrated cuboid order for tol 1e-6: {order} ({} nodes)",
        order.pow(3)
    );
    let dipole = Magnet::point_dipole(cuboid.volume_m3(), hard).unwrap();
    let mut buf = Vec::new();
    c.bench_function("coilset64_unit_fields_one_point", |b| {
        b.iter(|| set.unit_fields(black_box(pose.p_world), &mut buf).unwrap())
    });
    // Brute-force baselines (every coil exactly at every node of the volume rule).
    c.bench_function("actuation64_volume_point_dipole", |b| {
        b.iter(|| actuation_volume(&set, &dipole, black_box(&pose)).unwrap())
    });
    for n in [2usize, 3] {
        let m = cuboid.clone().with_order(n).unwrap();
        c.bench_function(&format!("actuation64_volume_cuboid_order{n}"), |b| {
            b.iter(|| actuation_volume(&set, &m, black_box(&pose)).unwrap())
        });
    }
    c.bench_function(
        &format!("actuation64_volume_cuboid_calibrated_order{order}"),
        |b| b.iter(|| actuation_volume(&set, &cuboid, black_box(&pose)).unwrap()),
    );
    // The error-controlled path, at the calibrated tolerance (1e-6) and looser ones.
    c.bench_function("actuation64_fast_point_dipole_tol1e-6", |b| {
        b.iter(|| actuation(&set, &dipole, black_box(&pose)).unwrap())
    });
    for tol in [1e-6, 1e-4, 1e-3] {
        let m = cuboid.clone().with_tolerance(tol).unwrap();
        c.bench_function(&format!("actuation64_fast_cuboid_tol{tol:e}"), |b| {
            b.iter(|| actuation(&set, &m, black_box(&pose)).unwrap())
        });
    }
    // The table path: one table for the 64 identical spirals over the faces' heights.
    let domain = TableDomain::for_planar_robot(&set, &cuboid, 275e-6, 275e-6, 1e-3).unwrap();
    let t0 = std::time::Instant::now();
    let tabled = set.clone().with_field_tables(&domain).unwrap();
    println!(
        "table build {:.1} ms over {domain:?}: {:?}",
        t0.elapsed().as_secs_f64() * 1e3,
        tabled.field_table_reports()
    );
    for tol in [1e-6, 1e-4] {
        let m = cuboid.clone().with_tolerance(tol).unwrap();
        c.bench_function(&format!("actuation64_table_cuboid_tol{tol:e}"), |b| {
            b.iter(|| actuation(&tabled, &m, black_box(&pose)).unwrap())
        });
    }
    // Four robots over the array (the 4-robot budget is 100 us).
    let poses: Vec<MagnetPose> = [
        (0.0, 0.0),
        (-1.0e-3, 0.6e-3),
        (1.2e-3, -0.9e-3),
        (0.5e-3, 1.4e-3),
    ]
    .iter()
    .enumerate()
    .map(|(k, &(x, y))| MagnetPose::new(Vec3::new(x, y, 275e-6), 0.3 * k as f64))
    .collect();
    let m6 = cuboid.clone().with_tolerance(1e-6).unwrap();
    for (name, s) in [("fast", &set), ("table", &tabled)] {
        c.bench_function(&format!("actuation64_{name}_4_robots_tol1e-6"), |b| {
            b.iter(|| {
                for p in &poses {
                    black_box(actuation(s, &m6, black_box(p)).unwrap());
                }
            })
        });
    }
    c.bench_function("actuation64_volume_4_robots_calibrated", |b| {
        b.iter(|| {
            for p in &poses {
                black_box(actuation_volume(&set, &cuboid, black_box(p)).unwrap());
            }
        })
    });
    let currents: Vec<f64> = (0..64).map(|i| 0.1 * ((i as f64) * 0.7).sin()).collect();
    c.bench_function("wrench64_fast_cuboid_tol1e-6_all_coils_driven", |b| {
        b.iter(|| wrench(&set, &currents, &cuboid, black_box(&pose)).unwrap())
    });
}

/// The coil cutoff: one NdFeB-like robot (300 x 300 x 250 um, M = (0, 0, -5.1e4) A/m, centroid
/// 275 um above the coils, tolerance 1e-4) over 8 x 8 and 32 x 32 arrays of the seed microcoil,
/// every coil integrated (`actuation_every_coil`, before) against the cutoff (`actuation`,
/// after), with and without the runner's field tables, in the same run.
fn cutoff(c: &mut Criterion) {
    let radii: Vec<f64> = (0..10).map(|i| (150.0 - 14.0 * i as f64) * 1e-6).collect();
    let robot = Magnet::cuboid(
        Vec3::new(300e-6, 300e-6, 250e-6),
        Material::Hard {
            magnetization_body_a_per_m: Vec3::new(0.0, 0.0, -5.1e4),
        },
    )
    .unwrap()
    .with_tolerance(1e-4)
    .unwrap();
    let pose = MagnetPose::new(Vec3::new(0.0, 0.0, 275e-6), 0.0);
    for n in [8usize, 32] {
        let plain = CoilSet::spiral_array(n, n, 500e-6, Vec3::ZERO, &radii).unwrap();
        let domain = TableDomain::for_planar_robot(&plain, &robot, 275e-6, 275e-6, 1e-3).unwrap();
        let tabled = plain.clone().with_field_tables(&domain).unwrap();
        for (kind, set) in [("exact", &plain), ("table", &tabled)] {
            c.bench_function(&format!("cutoff_{n}x{n}_{kind}_every_coil"), |b| {
                b.iter(|| actuation_every_coil(set, &robot, black_box(&pose)).unwrap())
            });
            c.bench_function(&format!("cutoff_{n}x{n}_{kind}_cutoff"), |b| {
                b.iter(|| actuation(set, &robot, black_box(&pose)).unwrap())
            });
        }
        // Column tables on top of the field tables: the whole face integral per coil from one
        // (rho, psi) lookup.
        let t0 = std::time::Instant::now();
        let columns = tabled
            .clone()
            .with_column_tables(&robot, 275e-6, 1.5 * n as f64 * 500e-6)
            .unwrap();
        println!(
            "column table build {:.1} ms: {:?}",
            t0.elapsed().as_secs_f64() * 1e3,
            columns.column_table_reports()
        );
        c.bench_function(&format!("cutoff_{n}x{n}_columns_cutoff"), |b| {
            b.iter(|| actuation(&columns, &robot, black_box(&pose)).unwrap())
        });
        // The swarm's maps, into last tick's buffer: all nine rows, and the force rows alone
        // (their cutoff is the force's).
        let mut map = actuation(&columns, &robot, &pose).unwrap();
        c.bench_function(&format!("cutoff_{n}x{n}_columns_cutoff_into"), |b| {
            b.iter(|| actuation_into(&columns, &robot, black_box(&pose), &mut map).unwrap())
        });
        let force = [RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ];
        c.bench_function(&format!("cutoff_{n}x{n}_columns_cutoff_force_rows"), |b| {
            b.iter(|| {
                actuation_rows_into(&columns, &robot, black_box(&pose), &force, &mut map).unwrap()
            })
        });
        // At the runner's control tolerance (its loop's maps; its world stays at 1e-4).
        let control = robot.clone().with_tolerance(3e-4).unwrap();
        c.bench_function(
            &format!("cutoff_{n}x{n}_columns_cutoff_force_rows_tol3e-4"),
            |b| {
                b.iter(|| {
                    actuation_rows_into(&columns, &control, black_box(&pose), &force, &mut map)
                        .unwrap()
                })
            },
        );
        let currents: Vec<f64> = (0..n * n).map(|i| 0.1 * ((i as f64) * 0.7).sin()).collect();
        c.bench_function(&format!("cutoff_{n}x{n}_table_wrench_every_coil"), |b| {
            b.iter(|| wrench_every_coil(&tabled, &currents, &robot, black_box(&pose)).unwrap())
        });
        c.bench_function(&format!("cutoff_{n}x{n}_table_wrench_cutoff"), |b| {
            b.iter(|| wrench(&tabled, &currents, &robot, black_box(&pose)).unwrap())
        });
        c.bench_function(&format!("cutoff_{n}x{n}_columns_wrench_cutoff"), |b| {
            b.iter(|| wrench(&columns, &currents, &robot, black_box(&pose)).unwrap())
        });
        // The runner's world: the columns kept for the next substep, whole or for a robot in
        // the plane (force and the torque about z).
        c.bench_function(&format!("cutoff_{n}x{n}_wrench_columns_new"), |b| {
            b.iter(|| WrenchColumns::new(&columns, &currents, &robot, black_box(&pose)).unwrap())
        });
        c.bench_function(&format!("cutoff_{n}x{n}_wrench_columns_planar"), |b| {
            b.iter(|| WrenchColumns::planar(&columns, &currents, &robot, black_box(&pose)).unwrap())
        });
        // A robot held in place by friction turns: its kept planar columns turned to another
        // heading and back (every column from its table on 8 x 8; the cutoff's split beyond).
        let mut kept = WrenchColumns::planar(&columns, &currents, &robot, &pose).unwrap();
        let headings = [MagnetPose::new(pose.p_world, 0.1), pose];
        let mut k = 0;
        c.bench_function(&format!("cutoff_{n}x{n}_wrench_columns_turn"), |b| {
            b.iter(|| {
                k ^= 1;
                assert!(kept.turn(&robot, black_box(&headings[k])).unwrap());
            })
        });
    }
}

/// What a run's setup costs on an 8 x 8 array (fig8's): the field table, then the column table
/// of the seed NdFeB cuboid at 275 um, sampled from face integrals of the exact spiral field
/// (ten filaments a node) at 1e-9.
fn table_builds(c: &mut Criterion) {
    let radii: Vec<f64> = (0..10).map(|i| (150.0 - 14.0 * i as f64) * 1e-6).collect();
    let set = CoilSet::spiral_array(8, 8, 500e-6, Vec3::ZERO, &radii).unwrap();
    let hard = Material::Hard {
        magnetization_body_a_per_m: Vec3::new(0.0, 0.0, -1.0e6),
    };
    let cuboid = Magnet::cuboid(Vec3::new(300e-6, 300e-6, 250e-6), hard).unwrap();
    let domain = TableDomain::for_planar_robot(&set, &cuboid, 275e-6, 275e-6, 1e-3).unwrap();
    let mut group = c.benchmark_group("setup_8x8");
    group.sample_size(10);
    group.bench_function("field_table", |b| {
        b.iter(|| set.clone().with_field_tables(black_box(&domain)).unwrap())
    });
    let tabled = set.clone().with_field_tables(&domain).unwrap();
    group.bench_function("column_table", |b| {
        b.iter(|| {
            tabled
                .clone()
                .with_column_tables(black_box(&cuboid), 275e-6, domain.rho_max_m)
                .unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, loop_field, robot_actuation, cutoff, table_builds);
criterion_main!(benches);
