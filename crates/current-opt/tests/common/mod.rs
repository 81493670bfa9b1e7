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
    /// Every robot's targets times `k`.
    pub fn scale_demands(&mut self, k: f64) {
        for demand in &mut self.robots {
            for target in &mut demand.targets {
                target.1 *= k;
            }
        }
    }

    /// Zeroes each robot's entries of the coils whose force per ampere on it is at most `tol`
    /// times its largest, as the runner prunes a swarm's maps; returns the fraction of the
    /// stacked matrix's entries left nonzero.
    pub fn prune_faint_forces(&mut self, tol: f64) -> f64 {
        let (mut kept, mut all) = (0usize, 0usize);
        for demand in &mut self.robots {
            let act = &mut demand.actuation;
            let n = act.n_coils();
            let norms: Vec<f64> = (0..n).map(|l| act.force_per_ampere(l).length()).collect();
            let floor = tol * norms.iter().copied().fold(0.0, f64::max);
            for r in 0..act.rows() {
                for (v, norm) in act.row_mut(r).iter_mut().zip(&norms) {
                    if *norm <= floor {
                        *v = 0.0;
                    }
                }
            }
            kept += demand.targets.len() * norms.iter().filter(|v| **v > floor).count();
            all += demand.targets.len() * n;
        }
        kept as f64 / all.max(1) as f64
    }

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

/// Force per ampere on a vertical point dipole (1.1e-6 A m^2, pointing down) at `robot` from a
/// coil at `coil` on the plane z = 0 modelled as a vertical dipole (3e-7 A m^2 per ampere):
/// every entry is non-zero and falls like the fourth power of the distance, as on a real array.
pub fn dipole_force_per_ampere(coil: [f64; 2], robot: [f64; 3]) -> [f64; 3] {
    let (m_coil, m_robot) = (3e-7, 1.1e-6);
    let bz = |p: [f64; 3]| {
        let r = [p[0] - coil[0], p[1] - coil[1], p[2]];
        let d = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
        1e-7 * m_coil * (3.0 * r[2] * r[2] / d.powi(5) - 1.0 / d.powi(3))
    };
    let h = 1e-7;
    let mut f = [0.0; 3];
    for (axis, out) in f.iter_mut().enumerate() {
        let (mut plus, mut minus) = (robot, robot);
        plus[axis] += h;
        minus[axis] -= h;
        *out = -m_robot * (bz(plus) - bz(minus)) / (2.0 * h);
    }
    f
}

/// A swarm on a `side x side` array (pitch 500 um): `robots` robots on distinct sites of a
/// lattice two pitches apart (jittered by up to 100 um), three force rows each from
/// [`dipole_force_per_ampere`], demands `A x0` for an `x0` drawn inside the box. Coil limits
/// are drawn from 0.02 to 1 A so that the optimum has coils at their bounds.
pub fn swarm_case(seed: u64, side: usize, robots: usize) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pitch = 500e-6;
    let n = side * side;
    let limits: Vec<CoilLimits> = (0..n)
        .map(|_| CoilLimits::new(rng.random_range(0.02..1.0), 2.7))
        .collect();
    let previous_a = vec![0.0; n];
    let sites = side / 2;
    let mut free: Vec<usize> = (0..sites * sites).collect();
    let kinds = vec![RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ];
    let mut acts = Vec::new();
    for _ in 0..robots.min(sites * sites) {
        let s = free.swap_remove(rng.random_range(0..free.len()));
        let half = (side as f64 - 1.0) / 2.0;
        let p = [
            ((2 * (s % sites)) as f64 + 0.5 - half) * pitch + rng.random_range(-1e-4..1e-4),
            ((2 * (s / sites)) as f64 + 0.5 - half) * pitch + rng.random_range(-1e-4..1e-4),
            275e-6,
        ];
        let mut act = Actuation::zeros(kinds.clone(), n);
        for l in 0..n {
            let c = [
                ((l % side) as f64 - half) * pitch,
                ((l / side) as f64 - half) * pitch,
            ];
            let f = dipole_force_per_ampere(c, p);
            for r in 0..3 {
                act.row_mut(r)[l] = f[r];
            }
        }
        acts.push(act);
    }
    let x0: Vec<f64> = limits
        .iter()
        .map(|l| l.max_current_a * rng.random_range(-0.95..0.95))
        .collect();
    let robots = acts
        .into_iter()
        .map(|act| {
            let f = act.apply(&x0);
            RobotDemand {
                targets: act.kinds().iter().copied().zip(f).collect(),
                actuation: act,
            }
        })
        .collect();
    Case {
        robots,
        limits,
        previous_a,
        dt_s: 0.01,
    }
}
