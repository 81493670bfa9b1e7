//! Solver speed on the MovingAI benchmark: all 461 agents of `random-32-32-10-random-1`.
#![allow(clippy::unwrap_used, missing_docs)]

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

use coordinator::{Instance, Outcome, SolveConfig, Solver, solve};
use criterion::{Criterion, criterion_group, criterion_main};

fn instance(agents: usize) -> Instance {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    Instance::load(
        &d.join("maps/random-32-32-10.map"),
        &d.join("scen-random/random-32-32-10-random-1.scen"),
        agents,
    )
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let cfg = SolveConfig {
        time_limit: Duration::from_secs(10),
        ..SolveConfig::default()
    };
    let mut group = c.benchmark_group("random-32-32-10-random-1");
    group.sample_size(10);
    for agents in [100, 461] {
        let inst = instance(agents);
        for solver in [Solver::Lacam, Solver::Pibt] {
            group.bench_function(format!("{}/{agents}", solver.name()), |b| {
                b.iter(|| {
                    let r = solve(black_box(&inst), solver, &cfg);
                    assert!(matches!(r.outcome, Outcome::Solved(_)));
                    r
                });
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
