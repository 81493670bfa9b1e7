//! Random problems shared by the integration tests (included with `mod common;`).
#![allow(dead_code, clippy::unwrap_used, clippy::needless_range_loop)]

use magnav_core::{Actuation, AllocationRequest, CoilLimits, RobotDemand, RowKind};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random request with owned storage.
#[derive(Debug, Clone)]
pub struct Case {
    pub robots: Vec<RobotDemand>,
    pub limits: Vec<CoilLimits>,
    pub previous_a: Vec<f64>,
    pub dt_s: f64,
}

impl Case {
    pub fn request(&self) -> AllocationRequest<'_> {
        AllocationRequest {
            robots: &self.robots,
            limits: &self.limits,
            previous_a: &self.previous_a,
            dt_s: self.dt_s,
        }
    }
}

/// What kind of demand to draw.
#[derive(Debug, Clone, Copy)]
pub enum Demand {
    /// `A x0` for an interior `x0`.
    Reachable,
    /// `A x0` blown up far beyond the box.
    Unreachable,
    /// All zero.
    Zero,
    /// 1e6 times a reachable one.
    Huge,
}

/// A random single- or multi-robot case. `ill` makes the rows nearly dependent.
pub fn random_case(
    seed: u64,
    n: usize,
    rows_per_robot: usize,
    robots: usize,
    ill: bool,
    slew: bool,
    demand: Demand,
) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let kinds = [RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ][..rows_per_robot].to_vec();
    let limits: Vec<CoilLimits> = (0..n)
        .map(|_| CoilLimits {
            max_current_a: rng.random_range(0.2..2.0),
            resistance_ohm: rng.random_range(0.5..5.0),
            max_slew_a_per_s: if slew {
                Some(rng.random_range(5.0..100.0))
            } else {
                None
            },
        })
        .collect();
    let previous_a: Vec<f64> = limits
        .iter()
        .map(|l| rng.random_range(-l.max_current_a..l.max_current_a))
        .collect();
    let dt_s = 0.01;
    let mut demands = Vec::new();
    for _ in 0..robots {
        let mut act = Actuation::zeros(kinds.clone(), n);
        for r in 0..kinds.len() {
            for l in 0..n {
                act.row_mut(r)[l] = rng.random_range(-1.0..1.0) * 1e-6;
            }
        }
        if ill && kinds.len() > 1 {
            let base = act.row(0).to_vec();
            for l in 0..n {
                let noise = rng.random_range(-1.0..1.0) * 1e-6;
                act.row_mut(1)[l] = base[l] * 0.7 + 1e-4 * noise;
            }
        }
        demands.push(act);
    }
    // Interior point of the box for the reachable demand.
    let x0: Vec<f64> = limits
        .iter()
        .zip(&previous_a)
        .map(|(l, p)| {
            let (lo, hi) = l.interval(*p, dt_s);
            lo + (hi - lo) * rng.random_range(0.05..0.95)
        })
        .collect();
    let factor = match demand {
        Demand::Reachable => 1.0,
        Demand::Unreachable => 50.0,
        Demand::Zero => 0.0,
        Demand::Huge => 1e6,
    };
    let robots = demands
        .into_iter()
        .map(|act| {
            let f = act.apply(&x0);
            let targets = act
                .kinds()
                .iter()
                .copied()
                .zip(f.iter().map(|v| v * factor))
                .collect();
            RobotDemand {
                actuation: act,
                targets,
            }
        })
        .collect();
    Case {
        robots,
        limits,
        previous_a,
        dt_s,
    }
}
