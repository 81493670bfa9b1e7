//! One 5 ms world substep of fig9's push: three NdFeB robots pressing on the back face of a
//! 2.3 mm SU-8 plate, the outer two harder so the plate turns, each robot held at its heading
//! by a torque as the field would. This is the contact solve `sim-runner`'s push runs at every
//! world step of every tick.
//!
//! `cargo bench -p manipulation --bench contact`

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use magnav_core::{Pose2, Vec2};
use manipulation::{
    BodyState, ContactWorld, ConvexShape, PassiveBody, QuasiStaticSolver, SolverBody, SolverConfig,
};

fn at(x: f64, y: f64) -> BodyState {
    BodyState {
        pose: Pose2::new(Vec2::new(x, y), 0.0),
        ..Default::default()
    }
}

fn pushing_world() -> ContactWorld {
    // fig9's plate on a 1 um water film (sim-runner's push setup): the film's Couette drag
    // mu A / gap and mu J / gap dominate the sphere's.
    let side = 2.3e-3;
    let plate = PassiveBody {
        shape: ConvexShape::rectangle(side, side).expect("a valid plate"),
        height_m: 100e-6,
        mass_kg: 1190.0 * side * side * 100e-6,
        drag_n_s_per_m: 1e-3 * side * side / 1e-6,
        rotational_drag_n_m_s: 1e-3 * side.powi(4) / 6.0 / 1e-6,
        mu_static: 0.3,
        mu_kinetic: 0.15,
        fluid_density_kg_m3: 998.0,
        gravity_m_s2: 9.80665,
    };
    let robot_shape = ConvexShape::rectangle(300e-6, 300e-6).expect("a valid robot");
    let mut bodies = vec![SolverBody::passive(&plate, at(0.0, 0.0))];
    // Touching the plate's back face (x = -1.15 mm) at three lateral offsets.
    for (y, push) in [(-0.8e-3, 0.7e-6), (0.0, 0.4e-6), (0.8e-3, 0.5e-6)] {
        let mut robot = SolverBody::robot(
            robot_shape.clone(),
            at(-1.3e-3, y),
            // The 300 um NdFeB cube on its film.
            9.3e-5,
            1e-3 * 300e-6f64.powi(4) / 6.0 / 1e-6,
            1.435e-6,
            0.3,
            0.15,
        );
        robot.applied_force_n = Vec2::new(push, 0.02e-6);
        robot.applied_torque_n_m = 2e-12;
        bodies.push(robot);
    }
    ContactWorld {
        bodies,
        obstacles: vec![],
    }
}

fn contact_step(c: &mut Criterion) {
    let solver = QuasiStaticSolver::new(SolverConfig::default()).expect("the default config");
    // Pressed for a while first, so the step measured is a steady push, not the first touch.
    let mut world = pushing_world();
    for _ in 0..20 {
        solver.step(&mut world, 5e-3).expect("a valid step");
    }
    c.bench_function("push_three_robots_5ms", |b| {
        b.iter_batched(
            || world.clone(),
            |mut w| solver.step(&mut w, 5e-3).expect("a valid step"),
            BatchSize::SmallInput,
        );
    });
}

criterion_group!(benches, contact_step);
criterion_main!(benches);
