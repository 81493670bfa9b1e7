//! The incremental distance oracle: after every batch of obstacle changes each field equals a
//! breadth-first search from scratch, and the work stays local.
#![allow(clippy::unwrap_used, missing_docs)]

use coordinator::{CellChange, DistanceField, DistanceTable, Grid, UNREACHABLE};
use magnav_core::Cell;
use proptest::prelude::*;

fn v(g: &Grid, x: u32, y: u32) -> u32 {
    g.vertex(Cell::new(x, y)).unwrap()
}

fn passability(g: &Grid) -> Vec<bool> {
    (0..g.len() as u32).map(|c| g.is_free(c)).collect()
}

fn assert_matches_bfs(table: &DistanceTable, grid: &Grid) {
    for (i, &goal) in table.goals().iter().enumerate() {
        assert_eq!(
            table.field(i),
            &DistanceField::bfs(grid, goal),
            "field of goal {goal}"
        );
    }
}

#[test]
fn blocking_a_corridor_cuts_off_what_lies_behind_and_unblocking_restores_it() {
    let mut grid = Grid::from_rows(&["....", "@@.@", "...."]).unwrap();
    let goal = v(&grid, 0, 0);
    let mut table = DistanceTable::new(&grid, &[goal]);
    assert_eq!(table.get(0, v(&grid, 0, 2)), 6);
    let (gap, wall) = (v(&grid, 2, 1), v(&grid, 0, 1));
    table.apply(&mut grid, &[CellChange::block(gap)]).unwrap();
    assert_eq!(table.get(0, v(&grid, 0, 2)), UNREACHABLE);
    assert_eq!(table.get(0, v(&grid, 2, 1)), UNREACHABLE);
    assert_eq!(table.get(0, v(&grid, 3, 0)), 3);
    assert_matches_bfs(&table, &grid);
    // Opening another gap gives a shorter route than before.
    table
        .apply(
            &mut grid,
            &[CellChange::unblock(gap), CellChange::unblock(wall)],
        )
        .unwrap();
    assert_eq!(table.get(0, v(&grid, 0, 2)), 2);
    assert_matches_bfs(&table, &grid);
}

#[test]
fn a_blocked_goal_is_unreachable_everywhere_until_freed() {
    let mut grid = Grid::from_rows(&["...", "...", "..."]).unwrap();
    let goal = v(&grid, 1, 1);
    let mut table = DistanceTable::new(&grid, &[goal, v(&grid, 0, 0)]);
    table.apply(&mut grid, &[CellChange::block(goal)]).unwrap();
    assert!(table.field(0).as_slice().iter().all(|&d| d == UNREACHABLE));
    assert_eq!(table.get(1, v(&grid, 2, 2)), 4);
    table
        .apply(&mut grid, &[CellChange::unblock(goal)])
        .unwrap();
    assert_eq!(table.get(0, v(&grid, 2, 2)), 2);
    assert_matches_bfs(&table, &grid);
}

#[test]
fn update_rejects_changes_outside_the_grid_and_foreign_grids_without_touching_anything() {
    let mut grid = Grid::from_rows(&["...", "..."]).unwrap();
    let mut table = DistanceTable::new(&grid, &[0]);
    let before = (table.clone(), grid.clone());
    let bad = [CellChange::block(1), CellChange::block(6)];
    assert!(table.apply(&mut grid, &bad).is_err());
    assert_eq!((table.clone(), grid.clone()), before);
    let other = Grid::from_rows(&["....", "...."]).unwrap();
    assert!(table.update(&other, &[CellChange::block(1)]).is_err());
    assert_eq!(table, before.0);
}

/// Goal in a corner of an open 64 x 64 grid; a cell far from it, off its row and column, is
/// blocked. Every cell behind it still has an equally short staircase route, so only the cell
/// itself changes: the update must not sweep the grid.
#[test]
fn blocking_a_far_cell_touches_few_vertices() {
    let (w, h) = (64, 64);
    let mut grid = Grid::from_passable(w, h, vec![true; (w * h) as usize]).unwrap();
    let goals: Vec<u32> = [(0, 0), (1, 0), (0, 1), (2, 2), (5, 3)]
        .iter()
        .map(|&(x, y)| v(&grid, x, y))
        .collect();
    let mut table = DistanceTable::new(&grid, &goals);
    let far = v(&grid, 40, 37);
    let stats = table.apply(&mut grid, &[CellChange::block(far)]).unwrap();
    assert_matches_bfs(&table, &grid);
    let cells = grid.len() * goals.len();
    assert!(stats.expanded <= goals.len(), "{stats:?}");
    assert!(stats.scanned * 100 < cells, "{stats:?} for {cells} cells");

    // On the goal's row the cells behind the new obstacle do get longer routes: the work is
    // the cells that change (one row) and their neighbours, still far below the grid.
    let mut grid = Grid::from_passable(w, h, vec![true; (w * h) as usize]).unwrap();
    let mut table = DistanceTable::new(&grid, &[v(&grid, 0, 10)]);
    let before = table.field(0).clone();
    let on_row = v(&grid, 20, 10);
    let stats = table
        .apply(&mut grid, &[CellChange::block(on_row)])
        .unwrap();
    assert_matches_bfs(&table, &grid);
    let changed = (0..grid.len() as u32)
        .filter(|&c| before.get(c) != table.get(0, c))
        .count();
    assert_eq!(changed, 64 - 20, "the obstacle and the row behind it");
    assert!(stats.expanded <= 2 * changed, "{stats:?}");
    assert!(stats.scanned <= 10 * changed, "{stats:?}");
}

#[test]
fn set_free_keeps_the_neighbour_lists_of_a_grid_built_from_scratch() {
    let mut grid = Grid::from_rows(&["..@.", "....", "@..."]).unwrap();
    for (c, free) in [(5, false), (2, true), (0, false), (5, true), (15, false)] {
        grid.set_free(c, free);
        assert_eq!(grid, Grid::from_passable(4, 3, passability(&grid)).unwrap());
    }
}

fn arb_grid() -> impl Strategy<Value = Grid> {
    (1u32..16, 1u32..16).prop_flat_map(|(w, h)| {
        proptest::collection::vec(proptest::bool::weighted(0.7), (w * h) as usize)
            .prop_map(move |p| Grid::from_passable(w, h, p).unwrap())
    })
}

/// Batches of (cell index seed, new state); cells are taken modulo the grid size so batches
/// name cells twice, name cells that do not change, and flip goals.
fn arb_batches() -> impl Strategy<Value = Vec<Vec<(usize, bool)>>> {
    proptest::collection::vec(
        proptest::collection::vec((any::<usize>(), proptest::bool::weighted(0.4)), 1..7),
        1..10,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// The model test: incremental fields equal BFS from scratch after every batch, including
    /// which cells are unreachable.
    #[test]
    fn incremental_fields_equal_bfs_after_every_batch(
        mut grid in arb_grid(),
        goal_seeds in proptest::collection::vec(any::<usize>(), 1..5),
        batches in arb_batches(),
    ) {
        let n = grid.len();
        let goals: Vec<u32> = goal_seeds.iter().map(|s| (s % n) as u32).collect();
        let mut table = DistanceTable::new(&grid, &goals);
        for batch in batches {
            let changes: Vec<CellChange> = batch
                .iter()
                .map(|&(s, free)| CellChange { vertex: (s % n) as u32, free })
                .collect();
            let stats = table.apply(&mut grid, &changes).unwrap();
            // LPA*'s bound: a vertex is expanded at most twice per field.
            prop_assert!(stats.expanded <= 2 * n * goals.len(), "{:?}", stats);
            for (i, &goal) in goals.iter().enumerate() {
                prop_assert_eq!(table.field(i), &DistanceField::bfs(&grid, goal));
            }
        }
    }

    /// `update` on a grid changed by the caller agrees with `apply`, and a field repairs alone.
    #[test]
    fn update_after_set_free_equals_apply(
        grid in arb_grid(), goal_seed in any::<usize>(), batch in proptest::collection::vec((any::<usize>(), any::<bool>()), 1..8),
    ) {
        let n = grid.len();
        let goal = (goal_seed % n) as u32;
        let changes: Vec<CellChange> = batch
            .iter()
            .map(|&(s, free)| CellChange { vertex: (s % n) as u32, free })
            .collect();
        let (mut g1, mut g2) = (grid.clone(), grid.clone());
        let mut t1 = DistanceTable::new(&grid, &[goal]);
        t1.apply(&mut g1, &changes).unwrap();
        for c in &changes {
            g2.set_free(c.vertex, c.free);
        }
        let mut f = DistanceField::bfs(&grid, goal);
        f.update(&g2, &changes).unwrap();
        prop_assert_eq!(&g1, &g2);
        prop_assert_eq!(t1.field(0), &f);
        prop_assert_eq!(&g2, &Grid::from_passable(g2.width(), g2.height(), passability(&g2)).unwrap());
    }
}
