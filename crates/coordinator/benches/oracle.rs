//! The incremental distance oracle against recomputing every field by BFS, same batches: the
//! 100 goals of `random-32-32-10-random-1`, batches toggling 1 to 5 random non-goal cells.
#![allow(clippy::unwrap_used, missing_docs)]

use std::hint::black_box;
use std::path::PathBuf;

use coordinator::{CellChange, DistanceTable, Grid, Instance, Vertex};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const AGENTS: usize = 100;
const BATCHES: usize = 64;

fn instance() -> Instance {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    Instance::load(
        &d.join("maps/random-32-32-10.map"),
        &d.join("scen-random/random-32-32-10-random-1.scen"),
        AGENTS,
    )
    .unwrap()
}

/// Batches of 1 to 5 distinct cells (free or blocked, never a goal) to toggle.
fn batches(grid: &Grid, goals: &[Vertex]) -> Vec<Vec<Vertex>> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let cells: Vec<Vertex> = (0..grid.len() as Vertex)
        .filter(|v| !goals.contains(v))
        .collect();
    (0..BATCHES)
        .map(|_| {
            let k = rng.random_range(1..=5);
            let mut batch = Vec::with_capacity(k);
            while batch.len() < k {
                let c = cells[rng.random_range(0..cells.len())];
                if !batch.contains(&c) {
                    batch.push(c);
                }
            }
            batch
        })
        .collect()
}

fn toggles(grid: &Grid, batch: &[Vertex]) -> Vec<CellChange> {
    batch
        .iter()
        .map(|&vertex| CellChange {
            vertex,
            free: !grid.is_free(vertex),
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let inst = instance();
    let batches = batches(&inst.grid, &inst.goals);
    let mut group = c.benchmark_group("oracle/random-32-32-10/100-goals");

    // Each iteration toggles one batch and toggles it back (two updates), so the map stays the
    // benchmark map; both contenders do the same grid edits.
    let mut grid = inst.grid.clone();
    let mut table = DistanceTable::new(&grid, &inst.goals);
    let mut expanded = 0;
    for batch in &batches {
        for _ in 0..2 {
            let changes = toggles(&grid, batch);
            expanded += table.apply(&mut grid, &changes).unwrap().expanded;
            assert_eq!(table, DistanceTable::new(&grid, &inst.goals));
        }
    }
    eprintln!(
        "incremental: {:.1} expansions per update over {} fields of {} free cells",
        expanded as f64 / (2 * BATCHES) as f64,
        AGENTS,
        grid.free_count()
    );

    let mut i = 0;
    group.bench_function("incremental (toggle + restore)", |b| {
        b.iter(|| {
            let batch = &batches[i % BATCHES];
            i += 1;
            for _ in 0..2 {
                let changes = toggles(&grid, batch);
                black_box(table.apply(&mut grid, black_box(&changes)).unwrap());
            }
        });
    });
    let mut grid = inst.grid.clone();
    let mut i = 0;
    group.bench_function("bfs recompute (toggle + restore)", |b| {
        b.iter(|| {
            let batch = &batches[i % BATCHES];
            i += 1;
            for _ in 0..2 {
                let changes = toggles(&grid, batch);
                grid.apply(black_box(&changes));
                black_box(DistanceTable::new(&grid, &inst.goals));
            }
        });
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
