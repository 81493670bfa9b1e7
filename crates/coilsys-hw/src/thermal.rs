//! First-order coil heating: `C dT/dt = P - (T - T_amb) / R_th` with `P = R(T) I^2`.

use serde::{Deserialize, Serialize};

use crate::conductor::COPPER_TEMPCO_PER_K;

/// The lumped thermal model of one coil and the temperature it must never reach.
///
/// The copper resistance rises with temperature, `R(T) = R_ref (1 + alpha (T - T_ref))`, so the
/// heating power grows as the coil warms. With a constant current the equation is linear in `T`
/// and [`ThermalModel::step`] integrates it exactly, however long the step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThermalModel {
    /// Thermal resistance from the coil to ambient, K/W.
    pub r_th_k_per_w: f64,
    /// Heat capacity of the coil, J/K.
    pub c_th_j_per_k: f64,
    /// Ambient temperature, deg C.
    pub ambient_c: f64,
    /// Temperature the coil must not reach, deg C (the safety guard trips there).
    pub max_c: f64,
    /// Temperature coefficient of the resistance, 1/K.
    pub tempco_per_k: f64,
    /// Temperature at which the coil's nominal resistance holds, deg C.
    pub reference_c: f64,
}

impl ThermalModel {
    /// A copper coil (tempco 0.00393/K, resistance given at 20 deg C).
    #[must_use]
    pub fn copper(r_th_k_per_w: f64, c_th_j_per_k: f64, ambient_c: f64, max_c: f64) -> Self {
        Self {
            r_th_k_per_w,
            c_th_j_per_k,
            ambient_c,
            max_c,
            tempco_per_k: COPPER_TEMPCO_PER_K,
            reference_c: 20.0,
        }
    }

    /// Resistance at `temperature_c` of a coil whose resistance at the reference is `r_ref_ohm`.
    #[must_use]
    pub fn resistance_ohm(&self, r_ref_ohm: f64, temperature_c: f64) -> f64 {
        r_ref_ohm * (1.0 + self.tempco_per_k * (temperature_c - self.reference_c))
    }

    /// Joule power at `temperature_c` and `current_a`, W.
    #[must_use]
    pub fn power_w(&self, r_ref_ohm: f64, temperature_c: f64, current_a: f64) -> f64 {
        self.resistance_ohm(r_ref_ohm, temperature_c) * current_a * current_a
    }

    /// Thermal time constant with no current, s.
    #[must_use]
    pub fn time_constant_s(&self) -> f64 {
        self.r_th_k_per_w * self.c_th_j_per_k
    }

    /// `dT/dt = a + b T` for a constant current: returns `(a, b)`.
    fn linear_coefficients(&self, r_ref_ohm: f64, current_a: f64) -> (f64, f64) {
        let ri2 = r_ref_ohm * current_a * current_a;
        let a = (ri2 * (1.0 - self.tempco_per_k * self.reference_c)
            + self.ambient_c / self.r_th_k_per_w)
            / self.c_th_j_per_k;
        let b = (ri2 * self.tempco_per_k - 1.0 / self.r_th_k_per_w) / self.c_th_j_per_k;
        (a, b)
    }

    /// The rate of change of the temperature at `temperature_c` under `current_a`, K/s. With
    /// a constant current the temperature moves monotonically, in this direction, towards the
    /// steady state (or away, past thermal runaway).
    #[must_use]
    pub fn rate_c_per_s(&self, r_ref_ohm: f64, temperature_c: f64, current_a: f64) -> f64 {
        let (a, b) = self.linear_coefficients(r_ref_ohm, current_a);
        a + b * temperature_c
    }

    /// Temperature after `dt_s` at a constant `current_a`, starting from `temperature_c`.
    ///
    /// Exact: `T(dt) = T0 + (a + b T0) dt phi(b dt)` with `phi(x) = (e^x - 1) / x`, which is
    /// also right for `b = 0` and for thermal runaway (`b > 0`).
    #[must_use]
    pub fn step(&self, r_ref_ohm: f64, temperature_c: f64, current_a: f64, dt_s: f64) -> f64 {
        if dt_s <= 0.0 {
            return temperature_c;
        }
        let (a, b) = self.linear_coefficients(r_ref_ohm, current_a);
        let x = b * dt_s;
        let phi = if x == 0.0 { 1.0 } else { x.exp_m1() / x };
        temperature_c + (a + b * temperature_c) * dt_s * phi
    }

    /// The temperature a constant current settles at, deg C; `None` when the current is past
    /// thermal runaway (the resistance rises faster than the coil can shed the heat).
    #[must_use]
    pub fn steady_state_c(&self, r_ref_ohm: f64, current_a: f64) -> Option<f64> {
        let (a, b) = self.linear_coefficients(r_ref_ohm, current_a);
        (b < 0.0).then(|| -a / b)
    }

    /// The largest current the coil can carry forever without reaching [`Self::max_c`], A.
    #[must_use]
    pub fn max_continuous_current_a(&self, r_ref_ohm: f64) -> f64 {
        let r_hot = self.resistance_ohm(r_ref_ohm, self.max_c);
        ((self.max_c - self.ambient_c) / (self.r_th_k_per_w * r_hot))
            .max(0.0)
            .sqrt()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn coil() -> ThermalModel {
        ThermalModel::copper(60.0, 5e-3, 25.0, 100.0)
    }

    /// Classic RK4 on the nonlinear-looking form, as an independent oracle.
    fn rk4(m: &ThermalModel, r: f64, t0: f64, i: f64, dt: f64, n: usize) -> f64 {
        let f = |t: f64| (m.power_w(r, t, i) - (t - m.ambient_c) / m.r_th_k_per_w) / m.c_th_j_per_k;
        let h = dt / n as f64;
        let mut t = t0;
        for _ in 0..n {
            let k1 = f(t);
            let k2 = f(t + 0.5 * h * k1);
            let k3 = f(t + 0.5 * h * k2);
            let k4 = f(t + h * k3);
            t += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        t
    }

    #[test]
    fn exact_step_matches_rk4() {
        let m = coil();
        for &(i, dt) in &[(0.0, 0.5), (0.3, 0.1), (1.0, 0.2), (2.0, 0.05)] {
            let exact = m.step(2.69, 30.0, i, dt);
            let num = rk4(&m, 2.69, 30.0, i, dt, 20_000);
            assert!(
                (exact - num).abs() < 1e-9 * num.abs(),
                "{i} {dt}: {exact} vs {num}"
            );
        }
    }

    #[test]
    fn no_current_decays_with_rc_time_constant() {
        let m = coil();
        let tau = m.time_constant_s();
        let t = m.step(1.0, 125.0, 0.0, tau);
        let expected = 25.0 + 100.0 * (-1.0f64).exp();
        assert!((t - expected).abs() < 1e-12 * expected);
    }

    #[test]
    fn long_step_reaches_steady_state_and_max_continuous_current_sits_at_max() {
        let m = coil();
        let i = m.max_continuous_current_a(2.69);
        let ss = m.steady_state_c(2.69, i).unwrap();
        assert!((ss - m.max_c).abs() < 1e-9, "{ss}");
        let t = m.step(2.69, 25.0, i, 1e3 * m.time_constant_s());
        assert!((t - ss).abs() < 1e-9, "{t} vs {ss}");
    }

    /// The rate is the equation's right-hand side, and its sign says where a step goes.
    #[test]
    fn the_rate_is_the_right_hand_side_and_points_the_way() {
        let m = coil();
        for &(t, i) in &[(30.0, 0.0), (30.0, 0.5), (90.0, 0.5), (25.0, 1.5)] {
            let rhs = (m.power_w(2.69, t, i) - (t - m.ambient_c) / m.r_th_k_per_w) / m.c_th_j_per_k;
            let rate = m.rate_c_per_s(2.69, t, i);
            assert!(
                (rate - rhs).abs() <= 1e-12 * rhs.abs().max(1.0),
                "{rate} vs {rhs}"
            );
            let moved = m.step(2.69, t, i, 0.05) - t;
            assert_eq!(moved > 0.0, rate > 0.0, "t {t} i {i}");
        }
    }

    #[test]
    fn runaway_has_no_steady_state() {
        let m = coil();
        // b > 0 when R alpha I^2 > 1 / R_th.
        let i = (1.0 / (m.r_th_k_per_w * 2.69 * m.tempco_per_k)).sqrt() * 1.01;
        assert!(m.steady_state_c(2.69, i).is_none());
        assert!(m.step(2.69, 25.0, i, 100.0) > 1e3);
    }
}
