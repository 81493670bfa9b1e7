//! Replanning while a robot walks its path and 1-20 cells toggle each step (moving obstacles):
//! D* Lite repairs, A* searches from scratch, both replaying the same scripted walk.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use magnav_core::{Cell, CellChange, Planner};
use planner_dstar::{AStar, DStarLite, OccupancyGrid};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One step of the script: the cells that toggle, then where the robot is.
struct Step {
    changes: Vec<CellChange>,
    robot: Cell,
}

/// Where the toggling cells are.
#[derive(Clone, Copy)]
enum Near {
    Robot,
    Goal,
}

fn toggles(
    rng: &mut ChaCha8Rng,
    grid: &OccupancyGrid,
    centre: Cell,
    keep: [Cell; 2],
) -> Vec<CellChange> {
    let n = rng.random_range(1..=20);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let x = i64::from(centre.x) + rng.random_range(-6i64..=6);
        let y = i64::from(centre.y) + rng.random_range(-6i64..=6);
        if x < 0 || y < 0 || x >= i64::from(grid.width()) || y >= i64::from(grid.height()) {
            continue;
        }
        let c = Cell::new(x as u32, y as u32);
        if keep.contains(&c) {
            continue;
        }
        out.push(if grid.is_blocked(c) {
            CellChange::Unblock(c)
        } else {
            CellChange::Block(c)
        });
    }
    out
}

/// Scripts `steps` steps with D* Lite driving the robot; returns the planned start state too.
fn script(
    grid: &OccupancyGrid,
    start: Cell,
    goal: Cell,
    near: Near,
    steps: usize,
) -> (DStarLite, Vec<Step>) {
    let mut d = DStarLite::new(grid.clone(), start, goal).unwrap();
    d.plan().unwrap();
    let initial = d.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        let robot = d.next_step().unwrap_or(d.start());
        let centre = match near {
            Near::Robot => robot,
            Near::Goal => goal,
        };
        let changes = toggles(&mut rng, d.grid(), centre, [robot, goal]);
        d.move_start(robot).unwrap();
        d.update_cells(&changes).unwrap();
        let _ = d.plan();
        out.push(Step { changes, robot });
    }
    (initial, out)
}

fn replan(c: &mut Criterion) {
    let (grid, scens) = common::load("random", "random512-10-0");
    // The longest row: the robot walks 50 of its ~670 cells.
    let s = scens
        .iter()
        .max_by(|a, b| a.optimal.total_cmp(&b.optimal))
        .unwrap();
    for (label, near) in [("near_robot", Near::Robot), ("near_goal", Near::Goal)] {
        let (initial, steps) = script(&grid, s.start, s.goal, near, 50);
        let mut group = c.benchmark_group(format!("replan_50_steps/{label}"));
        group.sample_size(10);
        group.bench_function("dstar_lite", |b| {
            b.iter_batched(
                || initial.clone(),
                |mut d| {
                    for st in &steps {
                        d.move_start(st.robot).unwrap();
                        d.update_cells(&st.changes).unwrap();
                        let _ = d.plan();
                    }
                    d
                },
                BatchSize::LargeInput,
            );
        });
        group.bench_function("astar_from_scratch", |b| {
            b.iter_batched(
                || AStar::new(grid.clone(), s.start, s.goal).unwrap(),
                |mut a| {
                    for st in &steps {
                        a.move_start(st.robot).unwrap();
                        a.update_cells(&st.changes).unwrap();
                        let _ = a.plan();
                    }
                    a
                },
                BatchSize::LargeInput,
            );
        });
        group.finish();
    }
}

criterion_group!(benches, replan);
criterion_main!(benches);
