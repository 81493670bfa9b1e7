//! MinPower against clarabel on the identical QP, and the joint multi-robot allocation.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use current_opt::{
    DirectionPreserving, MinPower, OracleAccuracy, RobotScales, StackedProblem, max_scale_clarabel,
    min_power_clarabel,
};
use magnav_core::{
    Actuation, AllocationOutcome, AllocationRequest, CoilLimits, CurrentAllocator, RobotDemand,
    RowKind, Vec2, Vec3,
};

const KINDS: [RowKind; 3] = [RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ];

/// Force per ampere on a down-pointing magnet above a coil modelled as a vertical dipole.
fn dipole_force_per_ampere(coil: Vec2, robot: Vec3) -> Vec3 {
    let (m_coil, m_robot) = (3e-7, 1.1e-6);
    let bz = |p: Vec3| {
        let r = p - Vec3::new(coil.x, coil.y, 0.0);
        let d = r.length();
        1e-7 * m_coil * (3.0 * r.z * r.z / d.powi(5) - 1.0 / d.powi(3))
    };
    let h = 1e-7;
    let g = |e: Vec3| (bz(robot + e * h) - bz(robot - e * h)) / (2.0 * h);
    -m_robot * Vec3::new(g(Vec3::X), g(Vec3::Y), g(Vec3::Z))
}

fn array_robot(p: Vec2, force: Vec3) -> RobotDemand {
    side_array_robot(8, p, force)
}

/// A robot at `p` over a `side x side` array, pitch 500 um, centred on the origin.
fn side_array_robot(side: usize, p: Vec2, force: Vec3) -> RobotDemand {
    let pitch = 500e-6;
    let half = (side as f64 - 1.0) / 2.0;
    let mut a = Actuation::zeros(KINDS.to_vec(), side * side);
    for l in 0..side * side {
        let c = Vec2::new(
            ((l % side) as f64 - half) * pitch,
            ((l / side) as f64 - half) * pitch,
        );
        let f = dipole_force_per_ampere(c, Vec3::new(p.x, p.y, 275e-6));
        a.set(RowKind::ForceX, l, f.x);
        a.set(RowKind::ForceY, l, f.y);
        a.set(RowKind::ForceZ, l, f.z);
    }
    RobotDemand {
        actuation: a,
        targets: KINDS
            .iter()
            .copied()
            .zip([force.x, force.y, force.z])
            .collect(),
    }
}

/// The 4-coil system: x pair, y pair, all four pull down a little; slightly asymmetric coils.
fn four_coil_robot(force: Vec3) -> RobotDemand {
    let g = 1.2e-6;
    let mut a = Actuation::zeros(KINDS.to_vec(), 4);
    let rows = [
        [g, 0.03 * g, -0.97 * g, -0.02 * g],
        [0.02 * g, 1.05 * g, 0.01 * g, -g],
        [-0.1 * g, -0.12 * g, -0.09 * g, -0.11 * g],
    ];
    for (r, row) in rows.iter().enumerate() {
        a.row_mut(r).copy_from_slice(row);
    }
    RobotDemand {
        actuation: a,
        targets: KINDS
            .iter()
            .copied()
            .zip([force.x, force.y, force.z])
            .collect(),
    }
}

#[derive(Clone)]
struct Setup {
    robots: Vec<RobotDemand>,
    limits: Vec<CoilLimits>,
    previous: Vec<f64>,
}

impl Setup {
    fn new(robots: Vec<RobotDemand>) -> Self {
        let n = robots[0].actuation.n_coils();
        let limits = (0..n)
            .map(|l| CoilLimits {
                max_current_a: 1.0,
                resistance_ohm: 1.0 + 0.01 * l as f64,
                max_slew_a_per_s: Some(200.0),
            })
            .collect();
        Self {
            robots,
            limits,
            previous: vec![0.0; n],
        }
    }

    fn request(&self) -> AllocationRequest<'_> {
        AllocationRequest {
            robots: &self.robots,
            limits: &self.limits,
            previous_a: &self.previous,
            dt_s: 0.01,
        }
    }
}

/// A 10 ms control loop's demands: each robot's force turns by 0.5 degree per tick about z,
/// back and forth over 16 ticks (every step is a small change, as in closed loop).
fn drifting(setup: &Setup) -> Vec<Vec<RobotDemand>> {
    let ticks: Vec<f64> = (0..16).chain((1..15).rev()).map(|k| k as f64).collect();
    ticks
        .iter()
        .map(|k| {
            let (s, c) = (k * 0.5f64).to_radians().sin_cos();
            setup
                .robots
                .iter()
                .map(|robot| {
                    let mut robot = robot.clone();
                    let fx = robot.targets[0].1;
                    let fy = robot.targets[1].1;
                    robot.targets[0].1 = c * fx - s * fy;
                    robot.targets[1].1 = s * fx + c * fy;
                    robot
                })
                .collect()
        })
        .collect()
}

/// One request per tick of `ticks`, with `setup`'s coils.
fn tick_requests<'a>(
    setup: &'a Setup,
    ticks: &'a [Vec<RobotDemand>],
) -> Vec<AllocationRequest<'a>> {
    ticks
        .iter()
        .map(|robots| AllocationRequest {
            robots,
            ..setup.request()
        })
        .collect()
}

/// MinPower cold (every call from zero: the worst case of a tick), warm on a drifting demand
/// (the closed-loop case), and clarabel on the identical QP, in one run.
fn compare(c: &mut Criterion, name: &str, setup: &Setup, expect_active: Option<bool>) {
    let request = setup.request();
    let mut alloc = MinPower::new();
    alloc.set_warm_start(false);
    let report = alloc.allocate_report(&request).unwrap();
    assert_eq!(
        report.allocation.outcome,
        AllocationOutcome::Exact,
        "{name}"
    );
    let active = report
        .bounds
        .iter()
        .any(|b| *b != current_opt::BoundState::Free);
    if let Some(expect) = expect_active {
        assert_eq!(active, expect, "{name}: bounds active");
    }
    eprintln!(
        "{name}: {} rows x {} coils, bounds active: {active}, cold Newton steps: {}",
        report
            .allocation
            .achieved
            .iter()
            .map(Vec::len)
            .sum::<usize>(),
        setup.limits.len(),
        report.iterations
    );
    let problem = StackedProblem::from_request(&request).unwrap();
    c.bench_function(&format!("min_power/{name}"), |b| {
        b.iter(|| black_box(alloc.allocate(black_box(&request)).unwrap()));
    });
    let ticks = drifting(setup);
    let requests = tick_requests(setup, &ticks);
    let mut warm = MinPower::new();
    warm.set_warm_start(true);
    let mut steps = 0;
    for r in &requests {
        assert_eq!(
            warm.allocate(r).unwrap().outcome,
            AllocationOutcome::Exact,
            "{name} drift"
        );
        steps = steps.max(warm.last_iterations());
    }
    eprintln!("{name}: warm drifting demand, at most {steps} Newton steps per tick");
    let mut k = 0;
    c.bench_function(&format!("min_power_warm/{name}"), |b| {
        b.iter(|| {
            k = (k + 1) % requests.len();
            black_box(warm.allocate(black_box(&requests[k])).unwrap())
        });
    });
    c.bench_function(&format!("clarabel/{name}"), |b| {
        b.iter(|| {
            black_box(min_power_clarabel(black_box(&problem), OracleAccuracy::Default).unwrap())
        });
    });
}

/// 100 robots on the 16 x 16 two-pitch lattice of a 32 x 32 array, each asked `force_n` (in a
/// direction that turns from robot to robot) and 0.1 uN down.
fn swarm_setup(force_n: f64) -> Setup {
    let sites: Vec<Vec2> = (0..256usize)
        .filter(|s| (s * 97) % 256 < 100)
        .map(|s| {
            Vec2::new(
                ((2 * (s % 16)) as f64 - 15.0) * 500e-6,
                ((2 * (s / 16)) as f64 - 15.0) * 500e-6,
            )
        })
        .collect();
    assert_eq!(sites.len(), 100);
    Setup::new(
        sites
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let (s, co) = (k as f64).sin_cos();
                side_array_robot(32, *p, Vec3::new(force_n * co, force_n * s, -0.1e-6))
            })
            .collect(),
    )
}

/// 100 robots on the 16 x 16 two-pitch lattice of a 32 x 32 array (1024 coils, 300 rows): the
/// truncated Newton matrix against the exact one (the same optimum), warm along a drifting demand.
fn swarm(c: &mut Criterion) {
    let setup = swarm_setup(0.3e-6);
    let request = setup.request();
    let ticks = drifting(&setup);
    let requests = tick_requests(&setup, &ticks);
    for (label, sparse) in [("truncated_newton", true), ("exact_newton", false)] {
        let mut cold = MinPower::new();
        cold.set_warm_start(false);
        cold.set_sparse_newton(sparse);
        let report = cold.allocate_report(&request).unwrap();
        assert_eq!(report.allocation.outcome, AllocationOutcome::Exact);
        eprintln!(
            "swarm_100robots_32x32 {label}: cold Newton steps {}, finished truncated: {}",
            report.iterations,
            cold.last_solve_truncated()
        );
        c.bench_function(&format!("min_power/swarm_100robots_32x32/{label}"), |b| {
            b.iter(|| black_box(cold.allocate(black_box(&request)).unwrap()));
        });
        let mut warm = MinPower::new();
        warm.set_warm_start(true);
        warm.set_sparse_newton(sparse);
        let mut steps = 0;
        for r in &requests {
            assert_eq!(warm.allocate(r).unwrap().outcome, AllocationOutcome::Exact);
            steps = steps.max(warm.last_iterations());
        }
        eprintln!(
            "swarm_100robots_32x32 {label}: warm drifting demand, at most {steps} Newton steps"
        );
        let mut k = 0;
        c.bench_function(
            &format!("min_power_warm/swarm_100robots_32x32/{label}"),
            |b| {
                b.iter(|| {
                    k = (k + 1) % requests.len();
                    black_box(warm.allocate(black_box(&requests[k])).unwrap())
                });
            },
        );
    }
}

/// Zeroes each robot's force columns below `tolerance` of its largest, as the runner prunes
/// them (at its loop maps' tolerance: 1e-4 until session 23, 3e-4 since).
fn prune(setup: &mut Setup, tolerance: f64) {
    for d in &mut setup.robots {
        let n = d.actuation.n_coils();
        let norms: Vec<f64> = (0..n)
            .map(|l| d.actuation.force_per_ampere(l).length())
            .collect();
        let floor = tolerance * norms.iter().copied().fold(0.0, f64::max);
        for (l, norm) in norms.iter().enumerate() {
            if *norm <= floor {
                for r in 0..d.actuation.rows() {
                    d.actuation.row_mut(r)[l] = 0.0;
                }
            }
        }
    }
}

/// The swarm with each robot's force columns below 1e-4 of its largest zeroed, as the runner
/// prunes them (the actuation's own error; 18 % of the entries are left): the products by coil
/// against the dense ones (`git stash` for the baseline), cold and as RobotScales.
fn pruned_swarm(c: &mut Criterion) {
    let mut setup = swarm_setup(0.3e-6);
    prune(&mut setup, 1e-4);
    let request = setup.request();
    let mut cold = MinPower::new();
    cold.set_warm_start(false);
    let report = cold.allocate_report(&request).unwrap();
    assert_eq!(report.allocation.outcome, AllocationOutcome::Exact);
    c.bench_function("min_power/swarm_100robots_32x32_pruned", |b| {
        b.iter(|| black_box(cold.allocate(black_box(&request)).unwrap()));
    });
    let mut per_robot = RobotScales::new();
    c.bench_function("robot_scales/swarm_100robots_32x32_pruned", |b| {
        b.iter(|| black_box(per_robot.allocate(black_box(&request)).unwrap()));
    });
    // Stopped at the runner's relative residual instead of the kernel's 1e-12 and its polish.
    let mut loose = RobotScales::new().with_residual_tolerance(1e-9).unwrap();
    c.bench_function(
        "robot_scales/swarm_100robots_32x32_pruned/residual_1e-9",
        |b| {
            b.iter(|| black_box(loose.allocate(black_box(&request)).unwrap()));
        },
    );
    // The Cholesky factor at every Newton step: the baseline of the conjugate gradients.
    let mut direct = RobotScales::new().with_iterative_steps(false);
    c.bench_function(
        "robot_scales/swarm_100robots_32x32_pruned/direct_steps",
        |b| {
            b.iter(|| black_box(direct.allocate(black_box(&request)).unwrap()));
        },
    );
}

/// The same swarm asked more than the coils can make together: the largest common scale by the
/// exact solver alone (the runner's 10 % and a tight 1e-3), against clarabel's LP of that scale,
/// which the search used to start from (and then certify with exact probes).
fn crowded_swarm(c: &mut Criterion) {
    // The first force, doubling from 3 uN, that the coils cannot make for all robots at once.
    let setup = (0..8)
        .map(|k| swarm_setup(3e-6 * f64::from(1 << k)))
        .find(|s| {
            MinPower::new().allocate(&s.request()).unwrap().outcome != AllocationOutcome::Exact
        })
        .expect("some force is beyond the coils");
    let request = setup.request();
    let problem = StackedProblem::from_request(&request).unwrap();
    let lp = max_scale_clarabel(&problem, OracleAccuracy::Tight).unwrap();
    let mut group = c.benchmark_group("crowded_swarm_100robots_32x32");
    group.sample_size(10);
    for tolerance in [0.1, 1e-3] {
        let mut dp = DirectionPreserving::new()
            .with_tolerance(tolerance)
            .unwrap();
        let out = dp.allocate(&request).unwrap();
        eprintln!(
            "crowded_swarm_100robots_32x32: tolerance {tolerance}: {:?} (clarabel's largest {:.6})",
            out.outcome, lp.extra[0]
        );
        group.bench_function(format!("direction_preserving_{tolerance}"), |b| {
            b.iter(|| black_box(dp.allocate(black_box(&request)).unwrap()));
        });
    }
    let mut per_robot = RobotScales::new();
    let out = per_robot.allocate(&request).unwrap();
    let scales = per_robot.scales();
    eprintln!(
        "crowded_swarm_100robots_32x32: robot scales: smallest {:?}, median {:.4}",
        out.outcome,
        {
            let mut s = scales.to_vec();
            s.sort_by(f64::total_cmp);
            s[s.len() / 2]
        }
    );
    group.bench_function("robot_scales", |b| {
        b.iter(|| black_box(per_robot.allocate(black_box(&request)).unwrap()));
    });
    let mut direct = RobotScales::new().with_iterative_steps(false);
    group.bench_function("robot_scales_direct_steps", |b| {
        b.iter(|| black_box(direct.allocate(black_box(&request)).unwrap()));
    });
    // Pruned as the runner's (its rows go by coil): the shortfall solve's Newton steps by
    // conjugate gradients against the Cholesky factor at every step.
    let mut pruned = setup.clone();
    prune(&mut pruned, 1e-4);
    let pruned_request = pruned.request();
    for (label, iterative) in [
        ("robot_scales_pruned", true),
        ("robot_scales_pruned_direct_steps", false),
    ] {
        let mut allocator = RobotScales::new().with_iterative_steps(iterative);
        group.bench_function(label, |b| {
            b.iter(|| black_box(allocator.allocate(black_box(&pruned_request)).unwrap()));
        });
    }
    let mut loose = RobotScales::new().with_residual_tolerance(1e-9).unwrap();
    group.bench_function("robot_scales_pruned_residual_1e-9", |b| {
        b.iter(|| black_box(loose.allocate(black_box(&pruned_request)).unwrap()));
    });
    // Pruned at the runner's loop-map tolerance since session 23: 40 % fewer coils a robot.
    let mut sparser = setup.clone();
    prune(&mut sparser, 3e-4);
    let sparser_request = sparser.request();
    group.bench_function("robot_scales_pruned_3e-4_residual_1e-9", |b| {
        b.iter(|| black_box(loose.allocate(black_box(&sparser_request)).unwrap()));
    });
    // The runner's swarm since session 24: the shortfall solve's Newton matrix from every entry.
    let mut full = RobotScales::new()
        .with_residual_tolerance(1e-9)
        .unwrap()
        .with_truncated_shortfall(false);
    group.bench_function(
        "robot_scales_pruned_3e-4_residual_1e-9_full_shortfall",
        |b| {
            b.iter(|| black_box(full.allocate(black_box(&sparser_request)).unwrap()));
        },
    );
    group.bench_function("clarabel_max_scale", |b| {
        b.iter(|| {
            black_box(max_scale_clarabel(black_box(&problem), OracleAccuracy::Tight).unwrap())
        });
    });
    group.finish();
}

/// The smallest force along a fixed direction (growing by 10 %) that saturates some coil while
/// staying reachable: a realistic "bounds active" case for the array.
fn bounded_array_setup() -> Setup {
    let mut scale = 1e-6;
    for _ in 0..200 {
        let setup = Setup::new(vec![array_robot(
            Vec2::ZERO,
            Vec3::new(1.0, 0.25, -0.4) * scale,
        )]);
        let report = MinPower::new().allocate_report(&setup.request()).unwrap();
        let active = report
            .bounds
            .iter()
            .any(|b| *b != current_opt::BoundState::Free);
        if active && report.allocation.outcome == AllocationOutcome::Exact {
            return setup;
        }
        scale *= 1.1;
    }
    panic!("no reachable force saturates a coil");
}

fn benches(c: &mut Criterion) {
    compare(
        c,
        "4coil_free",
        &Setup::new(vec![four_coil_robot(Vec3::new(0.9e-6, 0.2e-6, -0.05e-6))]),
        Some(false),
    );
    compare(
        c,
        "4coil_bounds",
        &Setup::new(vec![four_coil_robot(Vec3::new(1.6e-6, 0.3e-6, -0.2e-6))]),
        Some(true),
    );
    compare(
        c,
        "64coil_free",
        &Setup::new(vec![array_robot(
            Vec2::ZERO,
            Vec3::new(0.3e-6, 0.1e-6, -0.2e-6),
        )]),
        Some(false),
    );
    compare(c, "64coil_bounds", &bounded_array_setup(), Some(true));

    let spots3 = [
        Vec2::new(-1.0e-3, -0.5e-3),
        Vec2::new(0.5e-3, 0.0),
        Vec2::new(1.25e-3, 1.25e-3),
    ];
    let three = Setup::new(
        spots3
            .iter()
            .map(|p| array_robot(*p, Vec3::new(0.3e-6, -0.1e-6, -0.2e-6)))
            .collect(),
    );
    let spots10: Vec<Vec2> = (0..10)
        .map(|k| {
            Vec2::new(
                ((k % 4) as f64 - 1.5) * 1.0e-3 + 0.25e-3,
                ((k / 4) as f64 - 1.0) * 1.0e-3 + 0.25e-3,
            )
        })
        .collect();
    let ten = Setup::new(
        spots10
            .iter()
            .map(|p| array_robot(*p, Vec3::new(0.05e-6, 0.02e-6, -0.05e-6)))
            .collect(),
    );
    compare(c, "joint_3robots", &three, None);
    compare(c, "joint_10robots", &ten, None);
    swarm(c);
    pruned_swarm(c);
    crowded_swarm(c);
}

criterion_group!(allocate, benches);
criterion_main!(allocate);
