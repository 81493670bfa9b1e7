//! Random pushes never leave penetration above the tolerance and never tunnel through a thin wall.

use magnav_core::{Pose2, Vec2};
use manipulation::{
    BodyState, ContactWorld, ConvexShape, PassiveBody, QuasiStaticSolver, SolverBody, SolverConfig,
    StaticObstacle,
};
use proptest::prelude::*;

fn at(x: f64, y: f64, heading: f64) -> BodyState {
    BodyState {
        pose: Pose2::new(Vec2::new(x, y), heading),
        ..Default::default()
    }
}

fn robot(x: f64, y: f64, heading: f64) -> SolverBody {
    let shape = ConvexShape::rectangle(300e-6, 300e-6).unwrap_or_else(|_| unreachable!());
    SolverBody::robot(
        shape,
        at(x, y, heading),
        1.27e-5,
        2.5e-13,
        1.435e-6,
        0.3,
        0.15,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Two robots push a hexagonal body from random places in random directions inside a box.
    #[test]
    fn random_pushes_keep_penetration_below_tolerance(
        fa in prop::array::uniform2(-3e-6..3e-6f64),
        fb in prop::array::uniform2(-3e-6..3e-6f64),
        ya in -0.5e-3..0.5e-3f64, yb in -0.5e-3..0.5e-3f64, turn in -0.5..0.5f64,
    ) {
        let hexagon: Vec<Vec2> = (0..6)
            .map(|k| 0.4e-3 * Vec2::from_angle(f64::from(k) * std::f64::consts::FRAC_PI_3 + turn))
            .collect();
        let (shape, _) = ConvexShape::new(&hexagon).unwrap_or_else(|_| unreachable!());
        let body = PassiveBody::uniform_prism(shape, 100e-6, 1190.0, 1e-3, 3.0, 0.3, 0.15)
            .unwrap_or_else(|_| unreachable!());
        let walls = vec![
            StaticObstacle::aabb(Vec2::new(-1.6e-3, -1.6e-3), Vec2::new(1.6e-3, -1.5e-3)).unwrap_or_else(|_| unreachable!()),
            StaticObstacle::aabb(Vec2::new(-1.6e-3, 1.5e-3), Vec2::new(1.6e-3, 1.6e-3)).unwrap_or_else(|_| unreachable!()),
            StaticObstacle::aabb(Vec2::new(-1.6e-3, -1.6e-3), Vec2::new(-1.5e-3, 1.6e-3)).unwrap_or_else(|_| unreachable!()),
            StaticObstacle::aabb(Vec2::new(1.5e-3, -1.6e-3), Vec2::new(1.6e-3, 1.6e-3)).unwrap_or_else(|_| unreachable!()),
        ];
        let mut world = ContactWorld {
            bodies: vec![
                robot(-1.0e-3, ya, 0.0),
                robot(1.0e-3, yb, 0.3),
                SolverBody::passive(&body, at(0.0, 0.0, 0.0)),
            ],
            obstacles: walls,
        };
        world.bodies[0].applied_force_n = Vec2::new(fa[0], fa[1]) + Vec2::new(2e-6, 0.0);
        world.bodies[1].applied_force_n = Vec2::new(fb[0], fb[1]) - Vec2::new(2e-6, 0.0);
        let solver = QuasiStaticSolver::new(SolverConfig::default()).unwrap_or_else(|_| unreachable!());
        for _ in 0..20 {
            let report = solver.step(&mut world, 0.01).unwrap_or_else(|e| panic!("{e}"));
            prop_assert!(report.max_penetration_m <= solver.config.penetration_tolerance_m,
                "penetration {} m", report.max_penetration_m);
        }
        for b in &world.bodies {
            let p = b.state.pose.p_world;
            prop_assert!(p.x.abs() < 1.5e-3 && p.y.abs() < 1.5e-3, "a body left the box: {p:?}");
        }
    }

    /// A robot driven at 100x the working force (metres per second) at a 10 um wall stays on
    /// its side (the wall is long enough that sliding along it never reaches an end).
    #[test]
    fn a_hard_push_never_tunnels_through_a_thin_wall(
        force in 5e-5..2e-4f64, angle in -1.0..1.0f64, y in -0.5e-3..0.5e-3f64,
    ) {
        let wall = StaticObstacle::aabb(Vec2::new(0.0, -0.1), Vec2::new(10e-6, 0.1)).unwrap_or_else(|_| unreachable!());
        let mut world = ContactWorld { bodies: vec![robot(-0.5e-3, y, 0.2)], obstacles: vec![wall] };
        world.bodies[0].applied_force_n = force * Vec2::from_angle(angle);
        let solver = QuasiStaticSolver::new(SolverConfig::default()).unwrap_or_else(|_| unreachable!());
        for _ in 0..4 {
            let report = solver.step(&mut world, 1e-3).unwrap_or_else(|e| panic!("{e}"));
            prop_assert!(report.max_penetration_m <= solver.config.penetration_tolerance_m);
            let reach = world.bodies[0]
                .shape
                .vertices_m()
                .iter()
                .map(|&v| world.bodies[0].state.pose.world_from_body(v).x)
                .fold(f64::NEG_INFINITY, f64::max);
            prop_assert!(reach <= solver.config.penetration_tolerance_m, "robot reaches x = {reach}");
        }
    }
}
