//! Configuration space: obstacles given as parry2d shapes, inflated by the robot's footprint, become
//! blocked grid cells (a cell is blocked when the robot centred on it would touch an obstacle).

use magnav_core::{Cell, Vec2};
use parry2d_f64::math::Pose;
use parry2d_f64::query::intersection_test;
use parry2d_f64::shape::SharedShape;
use thiserror::Error;

use crate::grid::OccupancyGrid;

/// An obstacle: a shape (cuboid, convex polygon, compound, ...) at a pose in the world frame (m).
#[derive(Clone)]
pub struct Obstacle {
    /// Pose of the shape's local frame in the world frame.
    pub world_from_shape: Pose,
    /// The shape, in metres.
    pub shape: SharedShape,
}

impl std::fmt::Debug for Obstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Obstacle")
            .field("world_from_shape", &self.world_from_shape)
            .field("shape_type", &self.shape.shape_type())
            .finish()
    }
}

/// The robot's footprint for inflation.
#[derive(Clone)]
pub enum Footprint {
    /// A disc of this radius (m) about the robot's centre: heading-independent, conservative.
    Disc {
        /// Radius, m.
        radius_m: f64,
    },
    /// The robot's own shape (body frame, m) at a fixed heading.
    Shape {
        /// The body shape; its local origin is the robot's centre.
        shape: SharedShape,
        /// Heading, rad, counter-clockwise from +x.
        heading_rad: f64,
    },
}

impl std::fmt::Debug for Footprint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Disc { radius_m } => f.debug_struct("Disc").field("radius_m", radius_m).finish(),
            Self::Shape { shape, heading_rad } => f
                .debug_struct("Shape")
                .field("shape_type", &shape.shape_type())
                .field("heading_rad", heading_rad)
                .finish(),
        }
    }
}

impl Footprint {
    /// The smallest disc about the robot's centre that holds the footprint at every heading.
    #[must_use]
    pub fn bounding_disc(&self) -> Self {
        Self::Disc {
            radius_m: self.reach_m(),
        }
    }

    /// Largest distance from the robot's centre to a point of the footprint (upper bound), m.
    fn reach_m(&self) -> f64 {
        match self {
            Self::Disc { radius_m } => *radius_m,
            Self::Shape { shape, .. } => {
                let s = shape.compute_local_bounding_sphere();
                s.center.length() + s.radius
            }
        }
    }
}

/// Why inflation failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CSpaceError {
    /// A disc radius that is negative or not finite.
    #[error("footprint radius {0} m is not finite and non-negative")]
    BadRadius(f64),
    /// parry has no intersection test for this pair of shapes.
    #[error("parry cannot test {obstacle} against footprint {footprint}")]
    Unsupported {
        /// Obstacle shape type.
        obstacle: String,
        /// Footprint shape type.
        footprint: String,
    },
}

/// Blocks every cell whose centre, with the footprint placed there, touches an obstacle. Returns
/// the number of cells that became blocked (already-blocked cells stay blocked).
///
/// Only cells inside each obstacle's bounding box grown by the footprint's reach are tested, so the
/// cost scales with the obstacles' area, not the grid's.
///
/// # Errors
/// [`CSpaceError`] for a bad radius or an unsupported shape pair (the grid may then be partly
/// inflated).
pub fn inflate(
    grid: &mut OccupancyGrid,
    obstacles: &[Obstacle],
    footprint: &Footprint,
) -> Result<usize, CSpaceError> {
    if let Footprint::Disc { radius_m } = footprint
        && !(radius_m.is_finite() && *radius_m >= 0.0)
    {
        return Err(CSpaceError::BadRadius(*radius_m));
    }
    let reach = footprint.reach_m();
    let mut newly_blocked = 0;
    for obstacle in obstacles {
        let aabb = obstacle.shape.compute_aabb(&obstacle.world_from_shape);
        let Some((lo, hi)) = cell_range(
            grid,
            aabb.mins - Vec2::splat(reach),
            aabb.maxs + Vec2::splat(reach),
        ) else {
            continue;
        };
        for y in lo.y..=hi.y {
            for x in lo.x..=hi.x {
                let cell = Cell::new(x, y);
                if grid.is_blocked(cell) {
                    continue;
                }
                let p_world = grid.cell_center_world(cell);
                if touches(obstacle, footprint, p_world)? {
                    // In-bounds by construction of the range.
                    let _ = grid.set_blocked(cell, true);
                    newly_blocked += 1;
                }
            }
        }
    }
    Ok(newly_blocked)
}

/// Whether the footprint centred at `p_world` touches the obstacle.
fn touches(obstacle: &Obstacle, footprint: &Footprint, p_world: Vec2) -> Result<bool, CSpaceError> {
    match footprint {
        Footprint::Disc { radius_m } => {
            Ok(obstacle
                .shape
                .distance_to_point(&obstacle.world_from_shape, p_world, true)
                <= *radius_m)
        }
        Footprint::Shape { shape, heading_rad } => {
            let world_from_body = Pose::new(p_world, *heading_rad);
            intersection_test(
                &obstacle.world_from_shape,
                obstacle.shape.as_ref(),
                &world_from_body,
                shape.as_ref(),
            )
            .map(|r| r.intersecting)
            .map_err(|_| CSpaceError::Unsupported {
                obstacle: format!("{:?}", obstacle.shape.shape_type()),
                footprint: format!("{:?}", shape.shape_type()),
            })
        }
    }
}

/// The inclusive range of cells whose centres may lie in the world box, `None` if it misses the grid.
fn cell_range(grid: &OccupancyGrid, lo_world: Vec2, hi_world: Vec2) -> Option<(Cell, Cell)> {
    let to_grid = |p: Vec2| (p - grid.origin_world()) / grid.cell_size_m() - Vec2::splat(0.5);
    let (lo, hi) = (to_grid(lo_world), to_grid(hi_world));
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let max = Vec2::new(f64::from(grid.width() - 1), f64::from(grid.height() - 1));
    let lo = lo.ceil().max(Vec2::ZERO);
    let hi = hi.floor().min(max);
    if lo.x > hi.x || lo.y > hi.y {
        return None;
    }
    Some((
        Cell::new(lo.x as u32, lo.y as u32),
        Cell::new(hi.x as u32, hi.y as u32),
    ))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::grid::Connectivity;

    fn grid(n: u32, cell: f64) -> OccupancyGrid {
        OccupancyGrid::new(n, n, cell, Vec2::ZERO, Connectivity::Eight).unwrap()
    }

    /// Distance from a point to an axis-aligned box, the analytic oracle.
    fn box_distance(p: Vec2, centre: Vec2, half: Vec2) -> f64 {
        let d = ((p - centre).abs() - half).max(Vec2::ZERO);
        d.length()
    }

    #[test]
    fn disc_inflation_of_a_cuboid_matches_the_analytic_distance() {
        let mut g = grid(60, 1e-4);
        let centre = Vec2::new(3.02e-3, 2.51e-3);
        let half = Vec2::new(0.8e-3, 0.4e-3);
        let r = 0.35e-3;
        let obstacle = Obstacle {
            world_from_shape: Pose::from_translation(centre),
            shape: SharedShape::cuboid(half.x, half.y),
        };
        let n = inflate(&mut g, &[obstacle], &Footprint::Disc { radius_m: r }).unwrap();
        let mut expect = 0;
        for y in 0..60 {
            for x in 0..60 {
                let c = Cell::new(x, y);
                let d = box_distance(g.cell_center_world(c), centre, half);
                // Skip centres within rounding of the boundary.
                if (d - r).abs() > 1e-12 {
                    assert_eq!(g.is_blocked(c), d < r, "cell {c:?} distance {d}");
                }
                expect += usize::from(g.is_blocked(c));
            }
        }
        assert_eq!(n, expect);
        assert!(n > 0);
    }

    #[test]
    fn heading_matters_for_a_shaped_footprint_and_the_disc_is_conservative() {
        // A thin bar robot next to a wall: along the wall it fits, across it does not.
        let wall = Obstacle {
            world_from_shape: Pose::from_translation(Vec2::new(0.0, 5.0)),
            shape: SharedShape::cuboid(100.0, 0.5),
        };
        let bar = SharedShape::cuboid(2.0, 0.2);
        let probe = Cell::new(50, 7); // centre y = 7.5, 2.0 above the wall top at 5.5
        let mut along = grid(100, 1.0);
        inflate(
            &mut along,
            std::slice::from_ref(&wall),
            &Footprint::Shape {
                shape: bar.clone(),
                heading_rad: 0.0,
            },
        )
        .unwrap();
        let mut across = grid(100, 1.0);
        inflate(
            &mut across,
            std::slice::from_ref(&wall),
            &Footprint::Shape {
                shape: bar.clone(),
                heading_rad: std::f64::consts::FRAC_PI_2,
            },
        )
        .unwrap();
        assert!(!along.is_blocked(probe));
        assert!(across.is_blocked(probe));
        let mut disc = grid(100, 1.0);
        let fp = Footprint::Shape {
            shape: bar,
            heading_rad: 0.3,
        };
        inflate(&mut disc, std::slice::from_ref(&wall), &fp.bounding_disc()).unwrap();
        let mut shaped = grid(100, 1.0);
        inflate(&mut shaped, &[wall], &fp).unwrap();
        for y in 0..100 {
            for x in 0..100 {
                let c = Cell::new(x, y);
                assert!(
                    !shaped.is_blocked(c) || disc.is_blocked(c),
                    "disc must cover shape at {c:?}"
                );
            }
        }
    }

    #[test]
    fn compound_and_convex_polygon_obstacles_block_their_interior() {
        let tri = SharedShape::convex_hull(&[
            Vec2::new(0.0, 0.0),
            Vec2::new(4.0, 0.0),
            Vec2::new(0.0, 4.0),
        ])
        .unwrap();
        let compound = SharedShape::compound(vec![
            (
                Pose::from_translation(Vec2::new(10.0, 10.0)),
                SharedShape::cuboid(1.0, 1.0),
            ),
            (
                Pose::from_translation(Vec2::new(15.0, 10.0)),
                SharedShape::ball(1.0),
            ),
        ]);
        let mut g = grid(20, 1.0);
        let obstacles = [
            Obstacle {
                world_from_shape: Pose::from_translation(Vec2::new(1.0, 1.0)),
                shape: tri,
            },
            Obstacle {
                world_from_shape: Pose::identity(),
                shape: compound,
            },
        ];
        inflate(&mut g, &obstacles, &Footprint::Disc { radius_m: 0.0 }).unwrap();
        assert!(g.is_blocked(Cell::new(1, 1)));
        assert!(g.is_blocked(Cell::new(10, 10)));
        assert!(g.is_blocked(Cell::new(14, 9)));
        assert!(!g.is_blocked(Cell::new(12, 12)));
        assert!(!g.is_blocked(Cell::new(5, 5)));
        assert!(matches!(
            inflate(&mut g, &obstacles, &Footprint::Disc { radius_m: -1.0 }),
            Err(CSpaceError::BadRadius(_))
        ));
    }
}
