//! Model-based tests: D* Lite against Dijkstra from scratch through random interleavings of cell
//! changes and start moves, plus regression tests for the classic D* Lite bugs.
#![allow(clippy::unwrap_used)]

use std::collections::HashSet;

use magnav_core::{Cell, CellChange, PlanError, Planner};
use planner_dstar::cost::{COST_ONE, Cost, INF};
use planner_dstar::dijkstra::{cost_field, shortest_cost};
use planner_dstar::{AStar, Connectivity, DStarLite, OccupancyGrid, validate_path};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn is_no_path<T>(r: &Result<T, PlanError>) -> bool {
    matches!(r, Err(PlanError::NoPath { .. }))
}

fn random_grid(
    rng: &mut ChaCha8Rng,
    w: u32,
    h: u32,
    density: f64,
    conn: Connectivity,
) -> OccupancyGrid {
    let passable: Vec<bool> = (0..w * h).map(|_| !rng.random_bool(density)).collect();
    OccupancyGrid::from_passable(w, h, &passable, conn).unwrap()
}

fn random_cell(rng: &mut ChaCha8Rng, g: &OccupancyGrid) -> Cell {
    Cell::new(
        rng.random_range(0..g.width()),
        rng.random_range(0..g.height()),
    )
}

/// A random blocked cell, if the grid has one (so start moves land on obstacles often).
fn random_blocked_cell(rng: &mut ChaCha8Rng, g: &OccupancyGrid) -> Option<Cell> {
    let blocked: Vec<Cell> = (0..g.height())
        .flat_map(|y| (0..g.width()).map(move |x| Cell::new(x, y)))
        .filter(|&c| g.is_blocked(c))
        .collect();
    (!blocked.is_empty()).then(|| blocked[rng.random_range(0..blocked.len())])
}

/// A random start move: mostly along the path (the robot's case), often onto an obstacle (a robot
/// pushed into an inflated cell), sometimes anywhere.
fn random_move(rng: &mut ChaCha8Rng, d: &DStarLite) -> Cell {
    match d.next_step() {
        Some(n) if rng.random_bool(0.5) => n,
        _ if rng.random_bool(0.5) => {
            random_blocked_cell(rng, d.grid()).unwrap_or_else(|| random_cell(rng, d.grid()))
        }
        _ => random_cell(rng, d.grid()),
    }
}

fn random_change(rng: &mut ChaCha8Rng, g: &OccupancyGrid) -> CellChange {
    let c = random_cell(rng, g);
    match rng.random_range(0..10) {
        0..=4 => CellChange::Block(c),
        5..=7 => CellChange::Unblock(c),
        _ => CellChange::Cost(c, rng.random_range(COST_ONE..4 * COST_ONE)),
    }
}

/// Every property that must hold after a plan, against Dijkstra on the planner's own grid.
fn check_against_oracle(d: &mut DStarLite) -> Result<(), TestCaseError> {
    let grid = d.grid().clone();
    let (start, goal) = (d.start(), d.goal());
    let oracle = shortest_cost(&grid, start, goal);
    let result = d.plan();
    let mut astar = AStar::new(grid.clone(), start, goal).unwrap();
    let a_result = astar.plan();
    match oracle {
        None => {
            prop_assert!(is_no_path(&result), "expected NoPath, got {result:?}");
            prop_assert!(is_no_path(&a_result));
            prop_assert_eq!(d.path(), None);
            prop_assert_eq!(d.next_step(), None);
        }
        Some(c) => {
            prop_assert!(
                result.is_ok(),
                "expected a path of cost {c}, got {result:?}"
            );
            prop_assert_eq!(d.path_cost(), Some(c));
            prop_assert_eq!(astar.path_cost(), Some(c));
            if start != goal {
                prop_assert_eq!(d.rhs(start), c, "rhs(start) is the exact distance");
                prop_assert!(d.g(start) == c || d.g(start) > c, "g(start) >= rhs(start)");
            }
            let path = d.path().unwrap();
            let walked = validate_path(&grid, &path, start, goal)
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(walked, c);
            let unique: HashSet<Cell> = path.iter().copied().collect();
            prop_assert_eq!(unique.len(), path.len(), "path repeats a cell");
            // g of every later path cell is its exact distance to the goal.
            let field = cost_field(&grid, goal);
            for &cell in &path[1..] {
                let exact = field[cell.y as usize * grid.width() as usize + cell.x as usize];
                prop_assert_eq!(d.g(cell).min(d.rhs(cell)), exact, "cell {:?}", cell);
            }
            prop_assert_eq!(d.next_step(), path.get(1).or(path.first()).copied());
        }
    }
    Ok(())
}

/// Follows `next_step` to the goal on a copy: no cell twice, total cost = the optimum.
fn check_following(d: &DStarLite) -> Result<(), TestCaseError> {
    let mut walker = d.clone();
    let grid = walker.grid().clone();
    let Some(optimum) = shortest_cost(&grid, walker.start(), walker.goal()) else {
        return Ok(());
    };
    walker.plan().unwrap();
    let mut seen = HashSet::from([walker.start()]);
    let mut total: Cost = 0;
    while walker.start() != walker.goal() {
        let next = walker.next_step().unwrap();
        // Each step leaves the robot's own cell (only the first one can be blocked).
        total += grid.departure_cost(walker.start(), next).unwrap();
        prop_assert!(seen.insert(next), "revisited {next:?}");
        walker.move_start(next).unwrap();
        walker.plan().unwrap();
    }
    prop_assert_eq!(total, optimum);
    Ok(())
}

fn reachable_count(grid: &OccupancyGrid, from: Cell) -> usize {
    cost_field(grid, from).iter().filter(|&&c| c != INF).count()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// After every update_cells / move_start, D* Lite's answer equals Dijkstra from scratch exactly,
    /// and following next_step reaches the goal without repeating a cell.
    #[test]
    fn interleaved_changes_and_moves_match_dijkstra(
        seed in any::<u64>(),
        w in 4u32..18, h in 4u32..18,
        density in 0.0f64..0.35,
        eight in any::<bool>(),
        steps in 1usize..25,
    ) {
        let conn = if eight { Connectivity::Eight } else { Connectivity::Four };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let grid = random_grid(&mut rng, w, h, density, conn);
        let (start, goal) = (random_cell(&mut rng, &grid), random_cell(&mut rng, &grid));
        let mut d = DStarLite::new(grid, start, goal).unwrap();
        check_against_oracle(&mut d)?;
        for _ in 0..steps {
            if rng.random_bool(0.5) {
                let n = rng.random_range(1..6);
                let mut changes: Vec<CellChange> = (0..n).map(|_| random_change(&mut rng, d.grid())).collect();
                if rng.random_bool(0.2) {
                    // An obstacle appears on the robot itself.
                    changes.push(CellChange::Block(d.start()));
                }
                d.update_cells(&changes).unwrap();
            } else {
                let next = random_move(&mut rng, &d);
                d.move_start(next).unwrap();
            }
            check_against_oracle(&mut d)?;
        }
        check_following(&d)?;
    }

    /// Dense maps where the robot keeps landing on obstacles: each blocked start escapes exactly
    /// as Dijkstra says, and leaving it restores the obstacle for everybody else (the old start's
    /// rhs must be repaired on move_start, with k_m up to date).
    #[test]
    fn moves_onto_blocked_cells_match_dijkstra(
        seed in any::<u64>(),
        w in 3u32..14, h in 3u32..14,
        density in 0.2f64..0.5,
        eight in any::<bool>(),
        steps in 1usize..30,
    ) {
        let conn = if eight { Connectivity::Eight } else { Connectivity::Four };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let grid = random_grid(&mut rng, w, h, density, conn);
        let start = random_blocked_cell(&mut rng, &grid).unwrap_or(Cell::new(0, 0));
        let goal = random_cell(&mut rng, &grid);
        let mut d = DStarLite::new(grid, start, goal).unwrap();
        check_against_oracle(&mut d)?;
        for _ in 0..steps {
            if rng.random_bool(0.25) {
                let c = random_cell(&mut rng, d.grid());
                let ch = if d.grid().is_blocked(c) { CellChange::Unblock(c) } else { CellChange::Block(c) };
                d.update_cells(&[ch]).unwrap();
            } else {
                let next = random_move(&mut rng, &d);
                d.move_start(next).unwrap();
            }
            // Several moves between plans too: k_m must stay right across unplanned moves.
            if rng.random_bool(0.7) {
                check_against_oracle(&mut d)?;
            }
        }
        check_against_oracle(&mut d)?;
        check_following(&d)?;
    }

    /// Walling off the goal is proved (NoPath) within 2 x reachable expansions; freeing it brings
    /// the optimum back.
    #[test]
    fn walled_off_goal_is_no_path_within_budget_and_recovers(
        seed in any::<u64>(), w in 6u32..30, h in 6u32..30, density in 0.0f64..0.3, eight in any::<bool>(),
    ) {
        let conn = if eight { Connectivity::Eight } else { Connectivity::Four };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut grid = random_grid(&mut rng, w, h, density, conn);
        let goal = Cell::new(rng.random_range(1..w - 1), rng.random_range(1..h - 1));
        grid.set_blocked(goal, false).unwrap();
        let field = cost_field(&grid, goal);
        let component: Vec<Cell> = (0..w * h)
            .filter(|&k| field[k as usize] != INF)
            .map(|k| Cell::new(k % w, k / w))
            .collect();
        let start = component[rng.random_range(0..component.len())];
        let reachable = reachable_count(&grid, start);
        let optimum = shortest_cost(&grid, start, goal).unwrap();
        let original = grid.clone();
        let mut d = DStarLite::new(grid, start, goal).unwrap();
        d.plan().unwrap();
        prop_assert_eq!(d.path_cost(), Some(optimum));

        let ring: Vec<Cell> = [(-1i32, -1i32), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)]
            .iter()
            .map(|&(dx, dy)| Cell::new((goal.x as i32 + dx) as u32, (goal.y as i32 + dy) as u32))
            .collect();
        let wall: Vec<CellChange> = ring.iter().map(|&c| CellChange::Block(c)).collect();
        d.update_cells(&wall).unwrap();
        let r = d.plan();
        // A start on the ring is the robot's own cell: it may still step orthogonally into the
        // goal (a diagonal step would cut a blocked corner).
        let ring_escape = shortest_cost(d.grid(), start, goal);
        if let Some(c) = ring_escape {
            prop_assert!(start == goal || ring.contains(&start));
            prop_assert!(r.is_ok(), "{r:?}");
            prop_assert_eq!(d.path_cost(), Some(c));
        } else {
            prop_assert!(is_no_path(&r), "{r:?}");
            prop_assert!(d.last_expansions() <= 2 * reachable as u64,
                "{} expansions for {} reachable cells", d.last_expansions(), reachable);
        }
        let unwall: Vec<CellChange> = ring
            .iter()
            .map(|&c| if original.is_blocked(c) { CellChange::Block(c) } else { CellChange::Unblock(c) })
            .collect();
        d.update_cells(&unwall).unwrap();
        d.plan().unwrap();
        prop_assert_eq!(d.path_cost(), Some(optimum));
    }

    /// A budget never changes the answer: repeated budgeted plans converge to the optimum.
    #[test]
    fn budgeted_plans_converge_to_the_optimum(seed in any::<u64>(), budget in 1u64..40) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let grid = random_grid(&mut rng, 20, 20, 0.2, Connectivity::Eight);
        let (start, goal) = (random_cell(&mut rng, &grid), random_cell(&mut rng, &grid));
        let oracle = shortest_cost(&grid, start, goal);
        let mut d = DStarLite::new(grid, start, goal).unwrap();
        d.set_budget(Some(budget));
        let mut result = d.plan();
        let mut rounds = 0;
        while let Err(PlanError::BudgetExceeded { budget: b }) = result {
            prop_assert_eq!(b, budget);
            prop_assert_eq!(d.path(), None);
            rounds += 1;
            prop_assert!(rounds < 2000, "budgeted planning must make progress");
            result = d.plan();
        }
        match oracle {
            Some(c) => prop_assert_eq!(d.path_cost(), Some(c)),
            None => prop_assert!(is_no_path(&result)),
        }
    }
}

fn corridor(len: u32) -> OccupancyGrid {
    OccupancyGrid::from_passable(len, 1, &vec![true; len as usize], Connectivity::Eight).unwrap()
}

#[test]
fn regression_start_equals_goal() {
    let mut d = DStarLite::new(corridor(5), Cell::new(2, 0), Cell::new(2, 0)).unwrap();
    assert_eq!(d.plan(), Ok(Default::default()));
    assert_eq!(d.path(), Some(vec![Cell::new(2, 0)]));
    assert_eq!(d.next_step(), Some(Cell::new(2, 0)));
    assert_eq!(d.path_cost(), Some(0));
    // Even on a blocked cell the robot's own cell reaches itself.
    d.update_cells(&[CellChange::Block(Cell::new(2, 0))])
        .unwrap();
    assert!(d.plan().is_ok());
    assert_eq!(d.path(), Some(vec![Cell::new(2, 0)]));
    // Leaving the goal afterwards plans normally (the goal is blocked: NoPath, then freed).
    d.move_start(Cell::new(0, 0)).unwrap();
    assert!(matches!(d.plan(), Err(PlanError::NoPath { .. })));
    d.update_cells(&[CellChange::Unblock(Cell::new(2, 0))])
        .unwrap();
    d.plan().unwrap();
    assert_eq!(d.path().unwrap().len(), 3);
    let mut a = AStar::new(corridor(5), Cell::new(1, 0), Cell::new(1, 0)).unwrap();
    a.plan().unwrap();
    assert_eq!(a.path(), Some(vec![Cell::new(1, 0)]));
}

#[test]
fn regression_empty_queue_terminates_with_no_path() {
    // The goal's only neighbour is blocked: the queue empties after one expansion.
    let mut grid = corridor(6);
    grid.set_blocked(Cell::new(4, 0), true).unwrap();
    let mut d = DStarLite::new(grid, Cell::new(0, 0), Cell::new(5, 0)).unwrap();
    assert!(matches!(d.plan(), Err(PlanError::NoPath { .. })));
    assert!(d.last_expansions() <= 1);
    assert_eq!(d.queue_len(), 0);
    // Planning again on the empty queue is immediate and still correct.
    assert!(matches!(d.plan(), Err(PlanError::NoPath { .. })));
    assert_eq!(d.last_expansions(), 0);
}

#[test]
fn regression_false_no_path_after_unblock() {
    let mut d = DStarLite::new(corridor(8), Cell::new(0, 0), Cell::new(7, 0)).unwrap();
    d.plan().unwrap();
    d.update_cells(&[CellChange::Block(Cell::new(3, 0))])
        .unwrap();
    assert!(matches!(d.plan(), Err(PlanError::NoPath { .. })));
    d.update_cells(&[CellChange::Unblock(Cell::new(3, 0))])
        .unwrap();
    d.plan().unwrap();
    assert_eq!(d.path().unwrap().len(), 8);
}

/// The robot's own cell is traversable to itself: a blocked start used to give a false NoPath.
#[test]
fn regression_blocked_start_reaches_the_goal() {
    let mut d = DStarLite::new(corridor(8), Cell::new(0, 0), Cell::new(7, 0)).unwrap();
    d.plan().unwrap();
    d.update_cells(&[CellChange::Block(Cell::new(0, 0))])
        .unwrap();
    d.plan().unwrap();
    let path = d.path().unwrap();
    assert_eq!(path.len(), 8);
    assert_eq!(
        validate_path(d.grid(), &path, Cell::new(0, 0), Cell::new(7, 0)),
        Ok(7 * planner_dstar::cost::STRAIGHT)
    );
    assert_eq!(d.next_step(), Some(Cell::new(1, 0)));
    let mut a = AStar::new(d.grid().clone(), Cell::new(0, 0), Cell::new(7, 0)).unwrap();
    a.plan().unwrap();
    assert_eq!(a.path(), Some(path));
    d.update_cells(&[CellChange::Unblock(Cell::new(0, 0))])
        .unwrap();
    d.plan().unwrap();
    assert_eq!(d.path().unwrap().len(), 8);
}

/// Moving onto an obstacle escapes it (the new start's rhs must be re-derived from its departures
/// on move_start, even after a search that exhausted the queue); moving off it again makes it an
/// obstacle for the new start (a stale rhs through the old start would be a false path).
#[test]
fn regression_move_onto_and_off_a_blocked_cell() {
    let mut grid = corridor(8);
    grid.set_blocked(Cell::new(3, 0), true).unwrap();
    let goal = Cell::new(7, 0);
    let mut d = DStarLite::new(grid, Cell::new(2, 0), goal).unwrap();
    assert!(matches!(d.plan(), Err(PlanError::NoPath { .. })));
    assert_eq!(d.queue_len(), 0);
    d.move_start(Cell::new(3, 0)).unwrap();
    d.plan().unwrap();
    assert_eq!(d.path_cost(), Some(4 * planner_dstar::cost::STRAIGHT));
    assert_eq!(d.path().unwrap().len(), 5);
    d.move_start(Cell::new(2, 0)).unwrap();
    assert!(matches!(d.plan(), Err(PlanError::NoPath { .. })));
    // A blocked cell that is not the robot's has no moves: rhs = min over none = INF.
    assert_eq!(d.rhs(Cell::new(3, 0)), INF);
    let mut a = AStar::new(d.grid().clone(), Cell::new(2, 0), goal).unwrap();
    assert!(matches!(a.plan(), Err(PlanError::NoPath { .. })));
    d.move_start(Cell::new(3, 0)).unwrap();
    d.plan().unwrap();
    assert_eq!(d.path_cost(), Some(4 * planner_dstar::cost::STRAIGHT));
    d.move_start(Cell::new(4, 0)).unwrap();
    d.plan().unwrap();
    assert_eq!(d.path_cost(), Some(3 * planner_dstar::cost::STRAIGHT));
}

/// A blocked start walled in by blocked neighbours is a typed NoPath (no panic, no loop), and
/// the corner rule still holds when leaving it: a free diagonal between two blocked orthogonals
/// is no way out.
#[test]
fn regression_walled_in_blocked_start_is_no_path() {
    let grid = OccupancyGrid::from_passable(5, 5, &[true; 25], Connectivity::Eight).unwrap();
    let (start, goal) = (Cell::new(2, 2), Cell::new(4, 4));
    let mut d = DStarLite::new(grid, start, goal).unwrap();
    let mut wall = vec![CellChange::Block(start)];
    for (dx, dy) in [
        (-1i32, -1i32),
        (0, -1),
        (1, -1),
        (-1, 0),
        (1, 0),
        (-1, 1),
        (0, 1),
        (1, 1),
    ] {
        let c = Cell::new((2 + dx) as u32, (2 + dy) as u32);
        wall.push(CellChange::Block(c));
    }
    d.update_cells(&wall).unwrap();
    assert!(matches!(d.plan(), Err(PlanError::NoPath { .. })));
    d.update_cells(&[CellChange::Unblock(Cell::new(3, 3))])
        .unwrap();
    assert!(matches!(d.plan(), Err(PlanError::NoPath { .. })));
    let mut a = AStar::new(d.grid().clone(), start, goal).unwrap();
    assert!(matches!(a.plan(), Err(PlanError::NoPath { .. })));
    assert_eq!(shortest_cost(d.grid(), start, goal), None);
    d.update_cells(&[CellChange::Unblock(Cell::new(3, 2))])
        .unwrap();
    d.plan().unwrap();
    let expect = shortest_cost(d.grid(), start, goal);
    // (2,2) -> (3,2) -> (4,3) -> (4,4).
    assert_eq!(
        expect,
        Some(2 * planner_dstar::cost::STRAIGHT + planner_dstar::cost::DIAGONAL)
    );
    assert_eq!(d.path_cost(), expect);
    // With a budget the walled-in case still ends typed.
    d.update_cells(&[CellChange::Block(Cell::new(3, 2))])
        .unwrap();
    d.set_budget(Some(1));
    let mut r = d.plan();
    let mut rounds = 0;
    while matches!(r, Err(PlanError::BudgetExceeded { budget: 1 })) {
        rounds += 1;
        assert!(rounds < 100);
        r = d.plan();
    }
    assert!(matches!(r, Err(PlanError::NoPath { .. })), "{r:?}");
}

/// Changes right after the start moved must see the updated k_m: a seeded walk with dense
/// changes around the robot, checked against Dijkstra after each step.
#[test]
fn regression_km_after_start_moves() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for round in 0..40 {
        let grid = random_grid(&mut rng, 24, 24, 0.15, Connectivity::Eight);
        let (start, goal) = (Cell::new(0, 0), Cell::new(23, 23));
        let mut d = DStarLite::new(grid, start, goal).unwrap();
        d.update_cells(&[CellChange::Unblock(start), CellChange::Unblock(goal)])
            .unwrap();
        let _ = d.plan();
        for _ in 0..30 {
            if let Some(next) = d.next_step() {
                d.move_start(next).unwrap();
            }
            let s = d.start();
            let changes: Vec<CellChange> = (0..4)
                .map(|_| {
                    let c = Cell::new(
                        (s.x + rng.random_range(0..5)).saturating_sub(2).min(23),
                        (s.y + rng.random_range(0..5)).saturating_sub(2).min(23),
                    );
                    if c == s || rng.random_bool(0.5) {
                        CellChange::Unblock(c)
                    } else {
                        CellChange::Block(c)
                    }
                })
                .collect();
            d.update_cells(&changes).unwrap();
            let oracle = shortest_cost(d.grid(), d.start(), goal);
            let r = d.plan();
            assert_eq!(r.is_ok(), oracle.is_some(), "round {round}");
            assert_eq!(d.path_cost(), oracle, "round {round}");
        }
    }
}

/// Path extraction must not ping-pong between two cells after many toggles (the oscillation bug
/// of reading next steps from inconsistent g values).
#[test]
fn regression_oscillation_path_never_repeats() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let grid = random_grid(&mut rng, 40, 40, 0.1, Connectivity::Eight);
    let (start, goal) = (Cell::new(0, 20), Cell::new(39, 20));
    let mut d = DStarLite::new(grid, start, goal).unwrap();
    d.update_cells(&[CellChange::Unblock(start), CellChange::Unblock(goal)])
        .unwrap();
    for _ in 0..300 {
        let toggles: Vec<CellChange> = (0..10)
            .map(|_| {
                let c = random_cell(&mut rng, d.grid());
                if d.grid().is_blocked(c) || c == d.start() || c == goal {
                    CellChange::Unblock(c)
                } else {
                    CellChange::Block(c)
                }
            })
            .collect();
        d.update_cells(&toggles).unwrap();
        if d.plan().is_ok() {
            let path = d.path().unwrap();
            let unique: HashSet<Cell> = path.iter().copied().collect();
            assert_eq!(unique.len(), path.len());
            assert_eq!(d.path_cost(), shortest_cost(d.grid(), d.start(), goal));
            if let Some(n) = d.next_step() {
                d.move_start(n).unwrap();
            }
        }
    }
}

#[test]
fn out_of_bounds_changes_apply_nothing() {
    let mut d = DStarLite::new(corridor(4), Cell::new(0, 0), Cell::new(3, 0)).unwrap();
    d.plan().unwrap();
    let r = d.update_cells(&[
        CellChange::Block(Cell::new(1, 0)),
        CellChange::Block(Cell::new(9, 0)),
    ]);
    assert!(matches!(r, Err(PlanError::OutOfBounds { .. })));
    assert!(!d.grid().is_blocked(Cell::new(1, 0)));
    assert!(d.move_start(Cell::new(0, 1)).is_err());
    assert!(DStarLite::new(corridor(4), Cell::new(0, 0), Cell::new(4, 0)).is_err());
    assert!(AStar::new(corridor(4), Cell::new(5, 0), Cell::new(0, 0)).is_err());
    d.plan().unwrap();
    assert_eq!(d.path().unwrap().len(), 4);
}
