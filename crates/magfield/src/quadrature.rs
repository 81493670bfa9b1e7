//! Gauss-Legendre rules and their tensor products over a cuboid.

use magnav_core::Vec3;
use serde::{Deserialize, Serialize};

/// Largest supported Gauss-Legendre order per axis.
pub const MAX_ORDER: usize = 16;

/// One quadrature node of a magnet body: an offset from the centroid and its share of the volume.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuadNode {
    /// Offset from the centroid, body frame, m.
    pub offset_body: Vec3,
    /// Fraction of the body's volume this node stands for (the weights sum to 1).
    pub weight: f64,
}

/// Nodes and weights of the n-point Gauss-Legendre rule on [-1, 1] (weights sum to 2).
///
/// Newton's method on P_n from the Chebyshev-like first guess; converges to machine precision
/// in a handful of steps for every supported order.
#[must_use]
pub fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    let nf = n as f64;
    for i in 0..n {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            // Three-term recurrence for P_n(x); dp = P_n'(x).
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pn1 = if n == 1 { 1.0 } else { p0 };
            dp = nf * (x * pn - pn1) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() <= 1e-16 {
                break;
            }
        }
        out.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    out
}

/// The Gauss-Legendre rules of orders 0..=MAX_ORDER, computed once (they depend on nothing else).
pub(crate) fn cached_rule(n: usize) -> &'static [(f64, f64)] {
    static RULES: std::sync::OnceLock<Vec<Vec<(f64, f64)>>> = std::sync::OnceLock::new();
    let rules = RULES.get_or_init(|| (0..=MAX_ORDER).map(gauss_legendre).collect());
    &rules[n.min(MAX_ORDER)]
}

/// The tensor-product rule of order `n` per axis over a cuboid of edge lengths `size_body_m`.
pub(crate) fn cuboid_nodes(size_body_m: Vec3, n: usize) -> Vec<QuadNode> {
    let rule = gauss_legendre(n);
    let half = 0.5 * size_body_m;
    let mut nodes = Vec::with_capacity(n * n * n);
    for &(xi, wi) in &rule {
        for &(yj, wj) in &rule {
            for &(zk, wk) in &rule {
                nodes.push(QuadNode {
                    offset_body: Vec3::new(xi * half.x, yj * half.y, zk * half.z),
                    weight: wi * wj * wk / 8.0,
                });
            }
        }
    }
    nodes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_integrate_polynomials_of_degree_2n_minus_1_exactly() {
        for n in 1..=MAX_ORDER {
            let rule = gauss_legendre(n);
            for deg in 0..2 * n {
                let got: f64 = rule.iter().map(|(x, w)| w * x.powi(deg as i32)).sum();
                let exact = if deg % 2 == 1 {
                    0.0
                } else {
                    2.0 / (deg as f64 + 1.0)
                };
                assert!(
                    (got - exact).abs() < 1e-13,
                    "n={n} deg={deg}: {got} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn cuboid_weights_sum_to_one() {
        let nodes = cuboid_nodes(Vec3::new(1.0, 2.0, 3.0), 5);
        let s: f64 = nodes.iter().map(|n| n.weight).sum();
        assert!((s - 1.0).abs() < 1e-14);
    }
}
