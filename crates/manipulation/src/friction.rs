//! The overdamped response of one body to a planar wrench under Coulomb substrate friction.
//!
//! With u = (v_x, v_y, rho omega) and g = (F_x, F_y, tau / rho) (rho: the friction lever arm,
//! [`crate::ConvexShape::mean_radius_m`]), the velocity minimises
//!
//! ```text
//! Phi(u) = 1/2 u^T D u - g^T u + L |u|,   D = diag(c_t, c_t, c_r / rho^2),   L = mu N
//! ```
//!
//! (Rayleigh dissipation of the drag, minus the power of the load, plus the friction
//! dissipation of an ellipsoidal limit surface). Its minimiser is u = 0 when |g| <= L (stiction),
//! else u_k = g_k s / (D_k s + L) with s = |u| the root of sum g_k^2 / (D_k s + L)^2 = 1. Newton's
//! method finds it on the inverse square root of that sum, a concave increasing function of s
//! (linear when the load is all force or all torque), monotonically from a lower bound.

use magnav_core::Vec2;

/// The per-body constants the response needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Mobility {
    /// Translational drag, N s/m.
    pub c_t: f64,
    /// Rotational drag, N m s/rad.
    pub c_r: f64,
    /// Friction lever arm, m.
    pub rho: f64,
}

/// Newton steps of [`respond`]'s root, at most: from its start it converges monotonically and,
/// for a load that is all force or all torque, in one step.
const MAX_NEWTON_STEPS: usize = 100;

/// Velocity and angular rate of a body under the wrench (`force`, `torque`) with the friction
/// limit `limit_n` = mu N.
#[must_use]
pub(crate) fn respond(m: &Mobility, limit_n: f64, force: Vec2, torque: f64) -> (Vec2, f64) {
    let g = [force.x, force.y, torque / m.rho];
    let d = [m.c_t, m.c_t, m.c_r / (m.rho * m.rho)];
    let g_norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    if g_norm <= limit_n {
        return (Vec2::ZERO, 0.0);
    }
    if limit_n <= 0.0 {
        return (Vec2::new(g[0] / d[0], g[1] / d[1]), g[2] / d[2] / m.rho);
    }
    // The root of S(s) = sum g_k^2 / (D_k s + L)^2 = 1, by Newton's method on
    // psi(s) = S(s)^(-1/2): a weighted power mean (exponent -2) of the affine D_k s + L, so
    // concave and increasing, and exactly linear when the D_k of the load's components are
    // equal. Newton's iterates on a concave increasing function rise monotonically to the root
    // from any point left of it, such as s_lo = (|g| - L) / D_max (there every term is at least
    // g_k^2 / |g|^2, so S >= 1). On phi = S - 1, which is convex, from s = 0, fig9's contact
    // solves took 16 steps a call on average (12 % of the calls ran to the cap of 100 without
    // meeting the relative test), four fifths of the run's time.
    let d_max = d[0].max(d[1]).max(d[2]);
    let mut s = (g_norm - limit_n) / d_max;
    for _ in 0..MAX_NEWTON_STEPS {
        let (mut sum, mut slope) = (0.0, 0.0);
        for k in 0..3 {
            let den = d[k] * s + limit_n;
            let q = g[k] * g[k] / (den * den);
            sum += q;
            slope += q * d[k] / den;
        }
        // At or past the root to rounding (the iterates come from its left, where S >= 1).
        // While S > 1 some g_k is nonzero, so the slope is positive.
        if sum <= 1.0 {
            break;
        }
        // (1 - psi) / psi' with psi = S^(-1/2), psi' = S^(-3/2) sum q_k D_k / den_k.
        let step = (sum * sum.sqrt() - sum) / slope;
        s += step;
        if step <= 1e-15 * s {
            break;
        }
    }
    let u = |k: usize| g[k] * s / (d[k] * s + limit_n);
    (Vec2::new(u(0), u(1)), u(2) / m.rho)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const M: Mobility = Mobility {
        c_t: 2e-5,
        c_r: 3e-12,
        rho: 3e-4,
    };

    #[test]
    fn pure_translation_is_drag_limited_above_the_friction_limit() {
        let (v, w) = respond(&M, 1e-7, Vec2::new(5e-7, 0.0), 0.0);
        assert!((v.x - 4e-7 / 2e-5).abs() < 1e-12 * v.x, "{}", v.x);
        assert_eq!((v.y, w), (0.0, 0.0));
        let (v, w) = respond(&M, 1e-7, Vec2::new(0.6e-7, 0.7e-7), 0.0);
        assert_eq!(
            (v, w),
            (Vec2::ZERO, 0.0),
            "|F| = 0.92e-7 N is below the limit"
        );
    }

    /// fig9's plate on its water film: a thousand times the robot's rotational drag per lever
    /// arm, so its rotation and translation answer on very different scales.
    const PLATE: Mobility = Mobility {
        c_t: 5.3e-3,
        c_r: 4.7e-9,
        rho: 0.9e-3,
    };

    /// The root of `sum g_k^2 / (D_k s + L)^2 = 1` by bisection to adjacent floats: the oracle.
    fn root_by_bisection(m: &Mobility, limit: f64, g: [f64; 3]) -> f64 {
        let d = [m.c_t, m.c_t, m.c_r / (m.rho * m.rho)];
        let sum = |s: f64| {
            (0..3)
                .map(|k| g[k] * g[k] / (d[k] * s + limit).powi(2))
                .sum::<f64>()
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        while sum(hi) > 1.0 {
            hi *= 2.0;
        }
        loop {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                return lo;
            }
            if sum(mid) > 1.0 { lo = mid } else { hi = mid }
        }
    }

    proptest! {
        /// Newton's root is the bisection's to a few ulps of the velocity, for robots and for
        /// the plate, from all force to all torque.
        #[test]
        fn the_response_matches_the_bisection_root(
            plate in any::<bool>(), fx in -1e-6..1e-6f64, fy in -1e-6..1e-6f64,
            tq_scale in -3.0..3.0f64, tq_sign in any::<bool>(), limit in 1e-9..5e-7f64,
        ) {
            let m = if plate { PLATE } else { M };
            // Torques from a thousandth to a thousand times the force's lever-arm moment.
            let f = Vec2::new(fx, fy).length().max(1e-9);
            let tq = if tq_sign { 1.0 } else { -1.0 } * f * m.rho * 10f64.powf(tq_scale);
            let g = [fx, fy, tq / m.rho];
            prop_assume!((g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() > limit * (1.0 + 1e-9));
            let s = root_by_bisection(&m, limit, g);
            let d = [m.c_t, m.c_t, m.c_r / (m.rho * m.rho)];
            let u: Vec<f64> = (0..3).map(|k| g[k] * s / (d[k] * s + limit)).collect();
            let (v, w) = respond(&m, limit, Vec2::new(fx, fy), tq);
            let got = [v.x, v.y, w * m.rho];
            let norm = u.iter().map(|x| x * x).sum::<f64>().sqrt();
            for k in 0..3 {
                prop_assert!((got[k] - u[k]).abs() <= 1e-12 * norm, "{k}: {} vs {} (|u| {norm})", got[k], u[k]);
            }
        }

        /// The response is the minimiser: no random perturbation lowers Phi, and the friction
        /// force it implies lies on (or, at rest, inside) the limit ellipsoid.
        #[test]
        fn response_minimises_the_dissipation_potential(
            fx in -1e-6..1e-6f64, fy in -1e-6..1e-6f64, tq in -3e-10..3e-10f64,
            limit in 0.0..5e-7f64, du in prop::array::uniform3(-1.0..1.0f64),
        ) {
            let (v, w) = respond(&M, limit, Vec2::new(fx, fy), tq);
            let phi = |vx: f64, vy: f64, om: f64| {
                let u = [vx, vy, M.rho * om];
                0.5 * (M.c_t * (vx * vx + vy * vy) + M.c_r * om * om) - (fx * vx + fy * vy + tq * om)
                    + limit * (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt()
            };
            let base = phi(v.x, v.y, w);
            let scale = 1e-3 * (v.length() + 1e-3);
            let pert = phi(v.x + scale * du[0], v.y + scale * du[1], w + scale * du[2] / M.rho);
            prop_assert!(pert >= base - 1e-12 * base.abs().max(1e-30), "{pert} < {base}");
            // Friction force = load - drag force.
            let f = Vec2::new(fx, fy) - M.c_t * v;
            let t = (tq - M.c_r * w) / M.rho;
            let mag = (f.length_squared() + t * t).sqrt();
            prop_assert!(mag <= limit * (1.0 + 1e-9) + 1e-24);
        }
    }
}
