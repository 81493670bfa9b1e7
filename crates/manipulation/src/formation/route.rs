//! Paths: the object's route with few turns on the grid inflated by the formation footprint,
//! and robot transit paths around the object and each other.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use magnav_core::{Cell, Planner, Pose2, Vec2};
use parry2d_f64::shape::SharedShape;
use planner_dstar::{AStar, Footprint, Obstacle, OccupancyGrid, inflate};

use crate::contact::parry_pose;
use crate::error::ManipulationError;
use crate::shape::ConvexShape;
use crate::world::StaticObstacle;

/// Four axis directions (E, N, W, S) as cell steps.
const DIRS: [(i64, i64); 4] = [(1, 0), (0, 1), (-1, 0), (0, -1)];

/// `grid` with every cell blocked where a disc of `radius_m` centred on it touches an obstacle.
///
/// # Errors
/// [`ManipulationError::Inflation`] when the planner crate rejects the inflation.
pub fn inflated(
    grid: &OccupancyGrid,
    obstacles: &[Obstacle],
    radius_m: f64,
) -> Result<OccupancyGrid, ManipulationError> {
    let mut g = grid.clone();
    inflate(&mut g, obstacles, &Footprint::Disc { radius_m })
        .map_err(|e| ManipulationError::Inflation(e.to_string()))?;
    Ok(g)
}

/// The planner-crate form of static obstacles.
#[must_use]
pub fn planner_obstacles(obstacles: &[StaticObstacle]) -> Vec<Obstacle> {
    obstacles.iter().map(StaticObstacle::to_planner).collect()
}

fn cell_of(grid: &OccupancyGrid, p: Vec2, what: &'static str) -> Result<Cell, ManipulationError> {
    grid.cell_at_world(p).ok_or(ManipulationError::OutsideGrid {
        what,
        x: p.x,
        y: p.y,
    })
}

/// The object's route from `start` to `goal` on the already inflated `grid`: axis-aligned
/// straight segments with the fewest turns among near-shortest routes (each step costs 1, each
/// turn `turn_penalty` steps), as its corner points; the first and last are `start` and `goal`
/// themselves. A* on the same grid proves reachability first.
///
/// # Errors
/// [`ManipulationError::OutsideGrid`] or [`ManipulationError::NoObjectRoute`].
pub fn object_route(
    grid: &OccupancyGrid,
    start: Vec2,
    goal: Vec2,
    turn_penalty: u32,
) -> Result<Vec<Vec2>, ManipulationError> {
    let s = cell_of(grid, start, "object start")?;
    let g = cell_of(grid, goal, "goal")?;
    if grid.is_blocked(s) || grid.is_blocked(g) {
        return Err(ManipulationError::NoObjectRoute);
    }
    let mut astar = AStar::new(grid.clone(), s, g).map_err(|_| ManipulationError::NoObjectRoute)?;
    astar.plan().map_err(|_| ManipulationError::NoObjectRoute)?;
    // Dijkstra over (cell, heading): a turn costs `turn_penalty` extra steps.
    let (w, h) = (i64::from(grid.width()), i64::from(grid.height()));
    let index = |c: Cell, d: usize| ((c.y as usize) * grid.width() as usize + c.x as usize) * 4 + d;
    let n = (w * h) as usize * 4;
    let mut dist = vec![u64::MAX; n];
    let mut parent = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    for d in 0..4 {
        dist[index(s, d)] = 0;
        heap.push(Reverse((0u64, index(s, d))));
    }
    let cell_at = |i: usize| {
        let c = i / 4;
        Cell::new(
            (c % grid.width() as usize) as u32,
            (c / grid.width() as usize) as u32,
        )
    };
    let mut reached = None;
    while let Some(Reverse((cost, i))) = heap.pop() {
        if cost > dist[i] {
            continue;
        }
        let (c, d) = (cell_at(i), i % 4);
        if c == g {
            reached = Some(i);
            break;
        }
        for (nd, &(dx, dy)) in DIRS.iter().enumerate() {
            let (x, y) = (i64::from(c.x) + dx, i64::from(c.y) + dy);
            if x < 0 || y < 0 || x >= w || y >= h {
                continue;
            }
            let nc = Cell::new(x as u32, y as u32);
            if grid.is_blocked(nc) {
                continue;
            }
            let step = 1 + if nd == d { 0 } else { u64::from(turn_penalty) };
            let j = index(nc, nd);
            if cost + step < dist[j] {
                dist[j] = cost + step;
                parent[j] = i;
                heap.push(Reverse((cost + step, j)));
            }
        }
    }
    let mut i = reached.ok_or(ManipulationError::NoObjectRoute)?;
    let mut cells = vec![cell_at(i)];
    while parent[i] != usize::MAX {
        i = parent[i];
        cells.push(cell_at(i));
    }
    cells.reverse();
    let mut corners = planner_dstar::waypoints(grid, &cells, true);
    if let Some(first) = corners.first_mut() {
        *first = start;
    }
    if corners.len() == 1 {
        corners.push(goal);
    } else if let Some(last) = corners.last_mut() {
        *last = goal;
    }
    Ok(corners)
}

/// A robot's transit path from `from` to `to` on `base` (obstacles already inflated by the
/// robot radius plus clearance), also avoiding the object at `object_pose` and the discs of
/// radius `robot_radius_m` at `others`; cell centres between the exact ends.
///
/// # Errors
/// [`ManipulationError::OutsideGrid`], [`ManipulationError::Inflation`], or
/// [`ManipulationError::NoRobotPath`] (with `robot` as the only entry) when there is no path.
#[allow(clippy::too_many_arguments)]
pub fn robot_path(
    base: &OccupancyGrid,
    object: &ConvexShape,
    object_pose: &Pose2,
    others: &[Vec2],
    robot_radius_m: f64,
    inflate_m: f64,
    from: Vec2,
    to: Vec2,
    robot: usize,
) -> Result<Vec<Vec2>, ManipulationError> {
    let mut extra = vec![Obstacle {
        world_from_shape: parry_pose(object_pose),
        shape: SharedShape::new(object.polygon().clone()),
    }];
    extra.extend(others.iter().map(|&p| Obstacle {
        world_from_shape: parry_pose(&Pose2::new(p, 0.0)),
        shape: SharedShape::ball(robot_radius_m),
    }));
    let grid = inflated(base, &extra, inflate_m)?;
    let s = cell_of(&grid, from, "robot")?;
    let g = cell_of(&grid, to, "robot target")?;
    let no_path = || ManipulationError::NoRobotPath {
        remaining: vec![robot],
    };
    if grid.is_blocked(g) {
        return Err(no_path());
    }
    let mut astar = AStar::new(grid, s, g).map_err(|_| no_path())?;
    astar.plan().map_err(|_| no_path())?;
    let cells = astar.path().ok_or_else(no_path)?;
    let mut pts = planner_dstar::waypoints(astar.grid(), &cells, false);
    if let Some(first) = pts.first_mut() {
        *first = from;
    }
    pts.push(to);
    Ok(pts)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use planner_dstar::Connectivity;

    #[test]
    fn route_around_a_block_has_the_fewest_turns() {
        // 40 x 40 cells of 0.1; a wall from x = 1.5 to 2.5 up to y = 3.0 forces up-right-down
        // or, with a long detour... the route must be three straight segments (two turns).
        let grid = OccupancyGrid::new(40, 40, 0.1, Vec2::ZERO, Connectivity::Eight).unwrap();
        let wall = StaticObstacle::aabb(Vec2::new(1.5, 0.0), Vec2::new(2.5, 3.0)).unwrap();
        let g = inflated(&grid, &planner_obstacles(&[wall]), 0.3).unwrap();
        let start = Vec2::new(0.55, 0.55);
        let goal = Vec2::new(3.55, 0.55);
        let corners = object_route(&g, start, goal, 10).unwrap();
        assert_eq!(corners.len(), 4, "{corners:?}");
        for w in corners.windows(2) {
            let d = w[1] - w[0];
            assert!(d.x.abs() < 1e-9 || d.y.abs() < 1e-9, "axis-aligned: {d:?}");
        }
        assert!(corners[1].y > 3.0 + 0.3 && corners[2].y > 3.0 + 0.3);
    }
}
