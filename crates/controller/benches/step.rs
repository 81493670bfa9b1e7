//! Time per controller command and per physics substep, with same-run baselines.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use controller::{
    AppliedLoads, Drag, DynamicsConfig, PidConfig, PidController, PlantModel, RobotDynamics,
    StepReport, suggest_config,
};
use criterion::{Criterion, criterion_group, criterion_main};
use magnav_core::{ControlInput, Controller, RobotState, Vec2, Vec3};

fn input(k: u32) -> ControlInput {
    let t = f64::from(k) * 0.01;
    ControlInput {
        t_s: t,
        measured_p_world: Vec2::new(1e-4 * t.sin(), 2e-5 * t.cos()),
        reference_p_world: Vec2::new(1e-3 * t, 0.0),
        reference_v_world: Vec2::new(1e-3, 0.0),
        achieved_force_world: None,
    }
}

fn controllers(c: &mut Criterion) {
    let dynamics = RobotDynamics::new(DynamicsConfig::four_coil_robot()).unwrap();
    let plant = PlantModel::from_dynamics(&dynamics);
    let mut full = PidController::new(suggest_config(&plant, 0.01, 20e-6, 1e-6).unwrap()).unwrap();
    let mut seed = PidController::new(PidConfig::seed_pi(2e-4, 1.5e-3, 0.01)).unwrap();
    let mut k = 0u32;
    c.bench_function("controller/seed_pi_command (baseline: bare Eq. 7)", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            black_box(seed.command(black_box(&input(k))).unwrap())
        });
    });
    c.bench_function(
        "controller/full_pid_command (filter, ff, anti-windup)",
        |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                black_box(full.command(black_box(&input(k))).unwrap())
            });
        },
    );
}

fn substeps(c: &mut Criterion) {
    let loads = AppliedLoads {
        force_world: Vec3::new(3e-8, 1e-8, -1e-9),
        torque_z: 1e-13,
    };
    let state = RobotState {
        v_world: Vec2::new(1e-3, 2e-4),
        omega_rad_s: 0.5,
        ..RobotState::default()
    };
    let stokes = RobotDynamics::new(DynamicsConfig::four_coil_robot()).unwrap();
    let mut paper_cfg = DynamicsConfig::four_coil_robot();
    paper_cfg.drag.drag = Drag::PaperFlatPlate {
        re_min: 1e-2,
        re_max: 5e5,
    };
    let paper = RobotDynamics::new(paper_cfg).unwrap();
    // Baseline: one explicit Euler substep of the same linear drag ODE (what exactness costs).
    let (m, g) = (stokes.inertial_mass_kg(), stokes.drag().stokes_n_s_per_m());
    c.bench_function("dynamics/euler_substep (baseline)", |b| {
        b.iter(|| {
            let s = black_box(state);
            let h = black_box(1e-4);
            let a = (loads.force_xy() - g * s.v_world) / m;
            black_box((s.pose.p_world + s.v_world * h, s.v_world + a * h))
        });
    });
    // A robot already sliding along its force: the common case in a tracking run.
    let straight = RobotState {
        v_world: loads.force_xy().normalize() * 2e-3,
        ..RobotState::default()
    };
    c.bench_function("dynamics/exact_substep_straight_sliding", |b| {
        b.iter(|| {
            let mut r = StepReport::default();
            black_box(stokes.substep(black_box(&straight), &loads, black_box(1e-3), &mut r))
        });
    });
    c.bench_function(
        "dynamics/exact_substep_stokes_friction (turning, worst case)",
        |b| {
            b.iter(|| {
                let mut r = StepReport::default();
                black_box(stokes.substep(black_box(&state), &loads, black_box(1e-3), &mut r))
            });
        },
    );
    c.bench_function("dynamics/exact_substep_paper_mode (accelerating)", |b| {
        b.iter(|| {
            let mut r = StepReport::default();
            black_box(paper.substep(black_box(&state), &loads, black_box(1e-3), &mut r))
        });
    });
    c.bench_function("dynamics/step_10ms_10_substeps", |b| {
        b.iter(|| black_box(stokes.step(black_box(&state), &loads, 0.01, 10).unwrap()));
    });
}

criterion_group!(benches, controllers, substeps);
criterion_main!(benches);
