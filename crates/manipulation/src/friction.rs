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
//! else u_k = g_k s / (D_k s + L) with s = |u| the root of sum g_k^2 / (D_k s + L)^2 = 1, a
//! convex decreasing function of s that Newton's method solves monotonically from s = 0.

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
    // phi(s) = sum g_k^2 / (D_k s + L)^2 - 1, phi(0) > 0, convex and decreasing.
    let mut s = 0.0;
    for _ in 0..100 {
        let (mut phi, mut dphi) = (-1.0, 0.0);
        for k in 0..3 {
            let den = d[k] * s + limit_n;
            let q = g[k] * g[k] / (den * den);
            phi += q;
            dphi -= 2.0 * q * d[k] / den;
        }
        if dphi >= 0.0 {
            break;
        }
        let step = -phi / dphi;
        s += step;
        if step.abs() <= 1e-15 * s {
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

    proptest! {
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
