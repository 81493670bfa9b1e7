//! The model, the conflict rule, the validator and the distance fields.
#![allow(clippy::unwrap_used, missing_docs)]

use coordinator::{
    Conflict, ConflictRule, DistanceField, Grid, Instance, Plan, UNREACHABLE, Violation, validate,
};
use magnav_core::Cell;
use proptest::prelude::*;

fn open(w: u32, h: u32) -> Grid {
    Grid::from_passable(w, h, vec![true; (w * h) as usize]).unwrap()
}

fn v(g: &Grid, x: u32, y: u32) -> u32 {
    g.vertex(Cell::new(x, y)).unwrap()
}

fn instance(g: &Grid, starts: &[(u32, u32)], goals: &[(u32, u32)]) -> Instance {
    let c = |p: &[(u32, u32)]| p.iter().map(|&(x, y)| Cell::new(x, y)).collect::<Vec<_>>();
    Instance::new(g.clone(), &c(starts), &c(goals)).unwrap()
}

#[test]
fn grid_neighbours_skip_obstacles_and_borders() {
    let g = Grid::from_rows(&["..", "@."]).unwrap();
    assert_eq!(g.neighbours(v(&g, 0, 0)), &[v(&g, 1, 0)]);
    assert!(g.neighbours(v(&g, 0, 1)).is_empty());
    assert_eq!(g.free_count(), 3);
    assert!(g.is_step(v(&g, 1, 0), v(&g, 1, 1)));
    assert!(
        !g.is_step(v(&g, 0, 0), v(&g, 1, 1)),
        "diagonal is not a move"
    );
}

#[test]
fn instance_rejects_blocked_and_shared_cells() {
    let g = Grid::from_rows(&["..", "@."]).unwrap();
    assert!(Instance::new(g.clone(), &[Cell::new(0, 1)], &[Cell::new(0, 0)]).is_err());
    assert!(
        Instance::new(
            g.clone(),
            &[Cell::new(0, 0), Cell::new(0, 0)],
            &[Cell::new(1, 0), Cell::new(1, 1)]
        )
        .is_err()
    );
    assert!(Instance::new(g, &[Cell::new(5, 0)], &[Cell::new(0, 0)]).is_err());
}

#[test]
fn validator_accepts_a_following_move_and_names_each_violation() {
    let g = open(4, 1);
    let inst = instance(&g, &[(0, 0), (1, 0)], &[(1, 0), (2, 0)]);
    let ok = Plan {
        configs: vec![vec![0, 1], vec![1, 2]],
    };
    validate(&inst, &ok, &ConflictRule::STANDARD).unwrap();
    // A following move is not a rotation.
    validate(&inst, &ok, &ConflictRule::EXECUTABLE).unwrap();
    // ... but robots side by side are too close under separation 2.
    assert!(matches!(
        validate(
            &inst,
            &ok,
            &ConflictRule {
                min_separation: 2,
                forbid_rotations: false
            }
        ),
        Err(Violation::Conflict(Conflict::Separation { t: 0, .. }))
    ));
    let jump = Plan {
        configs: vec![vec![0, 1], vec![0, 3], vec![1, 2]],
    };
    assert_eq!(
        validate(&inst, &jump, &ConflictRule::STANDARD),
        Err(Violation::IllegalMove { agent: 1, t: 0 })
    );
    let wrong_goal = Plan {
        configs: vec![vec![0, 1], vec![0, 2]],
    };
    assert_eq!(
        validate(&inst, &wrong_goal, &ConflictRule::STANDARD),
        Err(Violation::WrongGoal { agent: 0 })
    );
    let wrong_start = Plan {
        configs: vec![vec![1, 2]],
    };
    assert_eq!(
        validate(&inst, &wrong_start, &ConflictRule::STANDARD),
        Err(Violation::WrongStart { agent: 0 })
    );
    let swap_inst = instance(&g, &[(0, 0), (1, 0)], &[(1, 0), (0, 0)]);
    let swap = Plan {
        configs: vec![vec![0, 1], vec![1, 0]],
    };
    assert!(matches!(
        validate(&swap_inst, &swap, &ConflictRule::STANDARD),
        Err(Violation::Conflict(Conflict::Swap { t: 0, .. }))
    ));
    let vertex_inst = instance(&g, &[(0, 0), (2, 0)], &[(1, 0), (2, 0)]);
    let vertex = Plan {
        configs: vec![vec![0, 2], vec![1, 1], vec![1, 2]],
    };
    assert!(matches!(
        validate(&vertex_inst, &vertex, &ConflictRule::STANDARD),
        Err(Violation::Conflict(Conflict::Vertex { t: 1, .. }))
    ));
}

#[test]
fn rotation_of_four_is_allowed_by_default_and_banned_for_execution() {
    let g = open(2, 2);
    let (a, b, c, d) = (v(&g, 0, 0), v(&g, 1, 0), v(&g, 1, 1), v(&g, 0, 1));
    let inst = instance(
        &g,
        &[(0, 0), (1, 0), (1, 1), (0, 1)],
        &[(1, 0), (1, 1), (0, 1), (0, 0)],
    );
    let plan = Plan {
        configs: vec![vec![a, b, c, d], vec![b, c, d, a]],
    };
    validate(&inst, &plan, &ConflictRule::STANDARD).unwrap();
    assert!(matches!(
        validate(&inst, &plan, &ConflictRule::EXECUTABLE),
        Err(Violation::Conflict(Conflict::Rotation { t: 0, .. }))
    ));
    assert!(matches!(
        ConflictRule::EXECUTABLE.step_conflict(&g, 0, &plan.configs[0], &plan.configs[1]),
        Some(Conflict::Rotation { .. })
    ));
}

#[test]
fn plan_costs_count_arrival_for_good() {
    // Agent 0 reaches its goal at t = 1, leaves, and is back at t = 3: cost 3.
    let plan = Plan {
        configs: vec![vec![0, 5], vec![1, 5], vec![2, 5], vec![1, 5]],
    };
    assert_eq!(plan.cost(0), 3);
    assert_eq!(plan.cost(1), 0);
    assert_eq!(plan.sum_of_costs(), 3);
    assert_eq!(plan.makespan(), 3);
    let g = open(6, 1);
    let mut text = Vec::new();
    plan.write_movingai(&g, &mut text).unwrap();
    assert_eq!(
        String::from_utf8(text).unwrap(),
        "0: (0,0) (1,0) (2,0) (1,0)\n1: (5,0) (5,0) (5,0) (5,0)\n"
    );
}

#[test]
fn bfs_is_unreachable_behind_walls() {
    let g = Grid::from_rows(&[".@.", ".@.", ".@."]).unwrap();
    let f = DistanceField::bfs(&g, v(&g, 0, 0));
    assert_eq!(f.get(v(&g, 0, 2)), 2);
    assert_eq!(f.get(v(&g, 2, 0)), UNREACHABLE);
    assert_eq!(f.get(v(&g, 1, 1)), UNREACHABLE);
}

fn arb_grid() -> impl Strategy<Value = Grid> {
    (2u32..9, 2u32..9).prop_flat_map(|(w, h)| {
        proptest::collection::vec(proptest::bool::weighted(0.75), (w * h) as usize)
            .prop_map(move |p| Grid::from_passable(w, h, p).unwrap())
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// BFS distances satisfy Bellman's equation: 0 at the goal, 1 + the best neighbour elsewhere.
    #[test]
    fn bfs_satisfies_bellman(g in arb_grid(), seed in 0usize..1000) {
        let free: Vec<u32> = (0..g.len() as u32).filter(|&v| g.is_free(v)).collect();
        prop_assume!(!free.is_empty());
        let goal = free[seed % free.len()];
        let f = DistanceField::bfs(&g, goal);
        for &v in &free {
            let best = g.neighbours(v).iter().map(|&u| f.get(u)).min().unwrap_or(UNREACHABLE);
            let want = if v == goal { 0 } else if best == UNREACHABLE { UNREACHABLE } else { best + 1 };
            prop_assert_eq!(f.get(v), want);
        }
    }

    /// The solvers' fast step check and the validator's pairwise check agree on random steps.
    #[test]
    fn fast_step_check_agrees_with_validator(
        seed in any::<u64>(), n in 1usize..6, sep in 1u32..3, rot in any::<bool>()
    ) {
        let g = open(3, 3);
        let rule = ConflictRule { min_separation: sep, forbid_rotations: rot };
        let mut s = seed;
        let mut next = |m: usize| { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); ((s >> 33) as usize) % m };
        let mut from: Vec<u32> = Vec::new();
        while from.len() < n {
            let c = next(9) as u32;
            if !from.contains(&c) { from.push(c); }
        }
        let to: Vec<u32> = from.iter().map(|&u| {
            let mut opts = g.neighbours(u).to_vec();
            opts.push(u);
            opts[next(opts.len())]
        }).collect();
        let inst = Instance::new(
            g.clone(),
            &from.iter().map(|&u| g.cell(u)).collect::<Vec<_>>(),
            &{
                // Goals must be distinct for an instance; a vertex conflict in `to` is still checked.
                let mut goals: Vec<Cell> = Vec::new();
                for &u in &to { let c = g.cell(u); if !goals.contains(&c) { goals.push(c); } }
                prop_assume!(goals.len() == to.len());
                goals
            },
        ).unwrap();
        let plan = Plan { configs: vec![from.clone(), to.clone()] };
        let start_ok = rule.config_conflict(&g, 0, &from).is_none();
        let fast = start_ok && rule.step_conflict(&g, 0, &from, &to).is_none();
        prop_assert_eq!(fast, validate(&inst, &plan, &rule).is_ok());
    }
}
