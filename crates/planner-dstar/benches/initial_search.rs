//! Initial (from-scratch) search: our A* and D* Lite against the `pathfinding` crate's `astar`
//! with the same octile heuristic and neighbour rule, on the same scenario rows, in the same run.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use magnav_core::{Cell, Planner};
use planner_dstar::{AStar, DStarLite, OccupancyGrid};

fn pathfinding_astar(grid: &OccupancyGrid, start: Cell, goal: Cell) -> u64 {
    pathfinding::prelude::astar(
        &start,
        |&c| grid.neighbours(c),
        |&c| grid.heuristic(c, goal),
        |&c| c == goal,
    )
    .map_or(u64::MAX, |(_, c)| c)
}

fn bench_map(c: &mut Criterion, set: &str, name: &str, stride: usize) {
    let (grid, scens) = common::load(set, name);
    // Every `stride`-th row: all path-length buckets, a few seconds per sample at most.
    let rows: Vec<(Cell, Cell)> = scens
        .iter()
        .step_by(stride)
        .map(|s| (s.start, s.goal))
        .collect();
    let mut group = c.benchmark_group(format!("initial_search/{name}_{}rows", rows.len()));
    group.sample_size(10);
    group.bench_function("pathfinding_astar", |b| {
        b.iter(|| {
            rows.iter()
                .map(|&(s, g)| pathfinding_astar(&grid, s, g))
                .sum::<u64>()
        });
    });
    let mut astar = AStar::new(grid.clone(), rows[0].0, rows[0].1).unwrap();
    group.bench_function("astar", |b| {
        b.iter(|| {
            rows.iter()
                .map(|&(s, g)| {
                    astar.reset(s, g).unwrap();
                    astar.plan().unwrap();
                    astar.path_cost().unwrap()
                })
                .sum::<u64>()
        });
    });
    let mut dstar = DStarLite::new(grid.clone(), rows[0].0, rows[0].1).unwrap();
    group.bench_function("dstar_lite", |b| {
        b.iter(|| {
            rows.iter()
                .map(|&(s, g)| {
                    dstar.reset(s, g).unwrap();
                    dstar.plan().unwrap();
                    black_box(dstar.path_cost().unwrap())
                })
                .sum::<u64>()
        });
    });
    group.finish();
}

fn initial_search(c: &mut Criterion) {
    bench_map(c, "random", "random512-10-0", 20);
    bench_map(c, "dao", "den312d", 4);
}

criterion_group!(benches, initial_search);
criterion_main!(benches);
