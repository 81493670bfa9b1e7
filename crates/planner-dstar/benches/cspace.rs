//! C-space inflation of a 200x200 grid by parry2d obstacles.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use magnav_core::Vec2;
use parry2d_f64::math::Pose;
use parry2d_f64::shape::SharedShape;
use planner_dstar::{Connectivity, Footprint, Obstacle, OccupancyGrid, inflate};

fn obstacles() -> Vec<Obstacle> {
    let mut out = Vec::new();
    // 12 obstacles of 0.5-2 mm on a 10 mm workspace: boxes, triangles, and L-shaped compounds.
    for k in 0..12 {
        let centre = Vec2::new(
            0.8e-3 + 0.75e-3 * f64::from(k),
            1.5e-3 + 0.6e-3 * f64::from((k * 7) % 12),
        );
        let shape = match k % 3 {
            0 => SharedShape::cuboid(0.6e-3, 0.25e-3),
            1 => SharedShape::convex_hull(&[
                Vec2::new(-0.5e-3, -0.4e-3),
                Vec2::new(0.6e-3, -0.3e-3),
                Vec2::new(0.0, 0.7e-3),
            ])
            .unwrap(),
            _ => SharedShape::compound(vec![
                (Pose::identity(), SharedShape::cuboid(0.8e-3, 0.15e-3)),
                (
                    Pose::translation(-0.65e-3, 0.5e-3),
                    SharedShape::cuboid(0.15e-3, 0.5e-3),
                ),
            ]),
        };
        out.push(Obstacle {
            world_from_shape: Pose::new(centre, 0.3 * f64::from(k)),
            shape,
        });
    }
    out
}

fn cspace(c: &mut Criterion) {
    let grid = OccupancyGrid::new(200, 200, 50e-6, Vec2::ZERO, Connectivity::Eight).unwrap();
    let obs = obstacles();
    let mut group = c.benchmark_group("cspace_200x200_12_obstacles");
    let disc = Footprint::Disc { radius_m: 225e-6 };
    group.bench_function("disc_footprint", |b| {
        b.iter_batched(
            || grid.clone(),
            |mut g| inflate(&mut g, &obs, &disc).unwrap(),
            BatchSize::SmallInput,
        );
    });
    let bar = Footprint::Shape {
        shape: SharedShape::cuboid(300e-6, 100e-6),
        heading_rad: 0.7,
    };
    group.bench_function("shaped_footprint", |b| {
        b.iter_batched(
            || grid.clone(),
            |mut g| inflate(&mut g, &obs, &bar).unwrap(),
            BatchSize::SmallInput,
        );
    });
    group.finish();
}

criterion_group!(benches, cspace);
criterion_main!(benches);
