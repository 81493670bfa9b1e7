//! Cost of the safety guard per tick (against the bare driver, same run) and of the wire format.

use std::hint::black_box;

use coilsys_hw::protocol::{Request, decode_request, encode_request};
use coilsys_hw::{CoilSystem, SafetyConfig, SafetyGuard, SimDriver, SpiralTrack};
use criterion::{Criterion, criterion_group, criterion_main};
use magnav_core::CoilDriver;

fn command(n: usize, k: usize) -> Vec<f64> {
    (0..n).map(|i| 0.5 * ((i + k) as f64 * 0.1).sin()).collect()
}

fn ticks(c: &mut Criterion) {
    for (rows, cols) in [(8, 8), (32, 32)] {
        let sys = CoilSystem::microcoil_array(rows, cols, 500e-6, SpiralTrack::seed())
            .unwrap_or_else(|e| panic!("{e}"));
        let n = sys.n_coils();
        let commands: Vec<Vec<f64>> = (0..64).map(|k| command(n, k)).collect();
        let mut bare = SimDriver::from_system(&sys, 0.0, 1).unwrap_or_else(|e| panic!("{e}"));
        let mut k = 0usize;
        c.bench_function(&format!("sim_driver_apply_{n}"), |b| {
            b.iter(|| {
                k += 1;
                black_box(bare.apply(k as f64 * 1e-4, &commands[k % 64]).ok())
            });
        });
        let driver = SimDriver::from_system(&sys, 0.0, 1).unwrap_or_else(|e| panic!("{e}"));
        let mut cfg = SafetyConfig::from_system(&sys, 1e9);
        cfg.max_events = 0;
        let mut guard = SafetyGuard::new(driver, cfg).unwrap_or_else(|e| panic!("{e}"));
        let mut k = 0usize;
        c.bench_function(&format!("guarded_sim_driver_apply_{n}"), |b| {
            b.iter(|| {
                k += 1;
                black_box(guard.apply(k as f64 * 1e-4, &commands[k % 64]).ok())
            });
        });
    }
}

fn wire(c: &mut Criterion) {
    let set = Request::Set(command(64, 3));
    c.bench_function("encode_decode_set_64", |b| {
        b.iter(|| {
            let f = encode_request(black_box(42), black_box(&set));
            black_box(decode_request(&f).ok())
        });
    });
}

criterion_group!(benches, ticks, wire);
criterion_main!(benches);
