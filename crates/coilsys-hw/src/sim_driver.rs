//! A simulated coil driver: first-order L/R current dynamics and coil heating.

use magnav_core::{CoilDriver, DriverStatus, HardwareError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::coil_system::CoilSystem;
use crate::thermal::ThermalModel;

/// Parameters of a [`SimDriver`], per coil.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimDriverConfig {
    /// Current time constant L/R of each coil, s (0: the current follows instantly).
    pub tau_s: Vec<f64>,
    /// Resistance of each coil at 20 deg C, ohm (heats the coil).
    pub resistance_ohm: Vec<f64>,
    /// Thermal model of each coil; empty: the driver reports no temperatures.
    pub thermal: Vec<ThermalModel>,
    /// Standard deviation of the current measurement noise, A.
    pub noise_sigma_a: f64,
    /// Seed of the measurement noise.
    pub seed: u64,
}

impl SimDriverConfig {
    /// The dynamics and heating of `system`'s coils, noiseless.
    #[must_use]
    pub fn from_system(system: &CoilSystem) -> Self {
        Self {
            tau_s: system
                .channels
                .iter()
                .map(|c| c.time_constant_s())
                .collect(),
            resistance_ohm: system
                .channels
                .iter()
                .map(|c| c.limits.resistance_ohm)
                .collect(),
            thermal: system.thermal_models(),
            noise_sigma_a: 0.0,
            seed: 0,
        }
    }
}

/// The current after `dt_s` of a first-order lag towards `target_a`, and the mean of I^2 over
/// the step (what heats the coil), both exact for a constant target.
#[must_use]
pub fn first_order_step(current_a: f64, target_a: f64, tau_s: f64, dt_s: f64) -> (f64, f64) {
    LagFactors::new(tau_s, dt_s).step(current_a, target_a)
}

/// The mean current over `dt_s` of a first-order lag from `current_a` towards `target_a`, A:
/// what a substep of that length must be driven with, since forces are linear in the current.
/// Exact for a constant target; `target_a` at `tau_s <= 0`, `current_a` at `dt_s <= 0`.
#[must_use]
pub fn first_order_mean(current_a: f64, target_a: f64, tau_s: f64, dt_s: f64) -> f64 {
    LagFactors::new(tau_s, dt_s).mean(current_a, target_a)
}

/// The exponentials of a first-order lag of time constant `tau_s` over `dt_s`: computed once,
/// they serve every coil of that time constant ([`first_order_step`] and [`first_order_mean`]
/// of each, bit for bit, for three exponentials fewer per coil; identical coils share them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagFactors {
    tau_s: f64,
    dt_s: f64,
    /// e^{-x}, x = dt / tau.
    decay: f64,
    /// (1 - e^{-x}) / x: the mean of e^{-t/tau} over the step.
    m1: f64,
    /// (1 - e^{-2x}) / 2x: the mean of e^{-2t/tau}.
    m2: f64,
}

impl LagFactors {
    /// The factors of a lag of time constant `tau_s` over `dt_s` (none are needed, and none
    /// computed, at `dt_s <= 0` or `tau_s <= 0`; a NaN makes them NaN, as it makes the lag).
    #[must_use]
    pub fn new(tau_s: f64, dt_s: f64) -> Self {
        let (mut decay, mut m1, mut m2) = (1.0, 1.0, 1.0);
        if dt_s.is_nan() || tau_s.is_nan() || (dt_s > 0.0 && tau_s > 0.0) {
            let x = dt_s / tau_s;
            decay = (-x).exp();
            // (1 - e^{-x}) / x, with no cancellation for small x.
            m1 = -(-x).exp_m1() / x;
            m2 = -(-2.0 * x).exp_m1() / (2.0 * x);
        }
        Self {
            tau_s,
            dt_s,
            decay,
            m1,
            m2,
        }
    }

    /// As [`first_order_step`].
    #[must_use]
    pub fn step(&self, current_a: f64, target_a: f64) -> (f64, f64) {
        if self.dt_s <= 0.0 {
            return (current_a, current_a * current_a);
        }
        if self.tau_s <= 0.0 {
            return (target_a, target_a * target_a);
        }
        let d0 = current_a - target_a;
        // I(t) = Ic + d0 e^{-t/tau}; integrate I^2 over [0, dt] and divide by dt.
        let mean_sq = target_a * target_a + 2.0 * target_a * d0 * self.m1 + d0 * d0 * self.m2;
        (target_a + d0 * self.decay, mean_sq.max(0.0))
    }

    /// As [`first_order_mean`].
    #[must_use]
    pub fn mean(&self, current_a: f64, target_a: f64) -> f64 {
        if self.dt_s <= 0.0 {
            return current_a;
        }
        if self.tau_s <= 0.0 {
            return target_a;
        }
        target_a + (current_a - target_a) * self.m1
    }

    /// These factors if they are for `tau_s` (over the same step), else new ones.
    #[must_use]
    pub fn for_tau(self, tau_s: f64) -> Self {
        if self.tau_s == tau_s {
            self
        } else {
            Self::new(tau_s, self.dt_s)
        }
    }
}

/// A simulated driver. `apply(t, I)` first advances the coils from the previous call to `t`
/// under the previous command (zero-order hold), reports the state at `t`, then holds `I`:
/// what flows lags what is commanded by the L/R dynamics.
///
/// An emergency stop zeroes the currents at once and disables the output; commands are then
/// ignored until [`SimDriver::set_enabled`] re-enables it.
#[derive(Debug, Clone)]
pub struct SimDriver {
    config: SimDriverConfig,
    commanded_a: Vec<f64>,
    current_a: Vec<f64>,
    temperature_c: Vec<f64>,
    t_s: Option<f64>,
    enabled: bool,
    rng: ChaCha8Rng,
    noise: Option<Normal<f64>>,
}

impl SimDriver {
    /// A driver at rest (zero current, ambient temperature), enabled.
    ///
    /// # Errors
    /// [`HardwareError::Shape`] when the per-coil lists differ in length,
    /// [`HardwareError::Fault`] for a negative or non-finite parameter.
    pub fn new(config: SimDriverConfig) -> Result<Self, HardwareError> {
        let n = config.tau_s.len();
        if config.resistance_ohm.len() != n {
            return Err(HardwareError::Shape {
                expected: n,
                got: config.resistance_ohm.len(),
            });
        }
        if !config.thermal.is_empty() && config.thermal.len() != n {
            return Err(HardwareError::Shape {
                expected: n,
                got: config.thermal.len(),
            });
        }
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !config
            .tau_s
            .iter()
            .chain(&config.resistance_ohm)
            .all(|&v| ok(v))
            || !ok(config.noise_sigma_a)
        {
            return Err(HardwareError::Fault(
                "sim driver parameters must be finite and >= 0".into(),
            ));
        }
        let noise = (config.noise_sigma_a > 0.0)
            .then(|| Normal::new(0.0, config.noise_sigma_a))
            .transpose()
            .map_err(|e| HardwareError::Fault(e.to_string()))?;
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            temperature_c: config.thermal.iter().map(|t| t.ambient_c).collect(),
            commanded_a: vec![0.0; n],
            current_a: vec![0.0; n],
            t_s: None,
            enabled: true,
            noise,
            config,
        })
    }

    /// A driver for `system`'s coils with the given measurement noise and seed.
    ///
    /// # Errors
    /// As [`SimDriver::new`] (never for a validated system).
    pub fn from_system(
        system: &CoilSystem,
        noise_sigma_a: f64,
        seed: u64,
    ) -> Result<Self, HardwareError> {
        let mut config = SimDriverConfig::from_system(system);
        config.noise_sigma_a = noise_sigma_a;
        config.seed = seed;
        Self::new(config)
    }

    /// Advances currents and temperatures to `t_s` under the command being held.
    /// Times at or before the last one change nothing.
    pub fn advance(&mut self, t_s: f64) {
        let dt = match self.t_s {
            Some(t0) if t_s.is_finite() && t_s > t0 => t_s - t0,
            Some(_) => return,
            None => 0.0,
        };
        if t_s.is_finite() {
            self.t_s = Some(t_s);
        }
        // A NaN time constant matches none: the first coil's factors are made afresh.
        let mut lag = LagFactors::new(f64::NAN, dt);
        for i in 0..self.current_a.len() {
            lag = lag.for_tau(self.config.tau_s[i]);
            let (next, mean_sq) = lag.step(self.current_a[i], self.commanded_a[i]);
            self.current_a[i] = next;
            if let Some(model) = self.config.thermal.get(i) {
                self.temperature_c[i] = model.step(
                    self.config.resistance_ohm[i],
                    self.temperature_c[i],
                    mean_sq.sqrt(),
                    dt,
                );
            }
        }
    }

    /// The state now, with measurement noise on the currents.
    pub fn status(&mut self) -> DriverStatus {
        let mut measured_a = self.current_a.clone();
        if let Some(noise) = &self.noise {
            for v in &mut measured_a {
                *v += noise.sample(&mut self.rng);
            }
        }
        DriverStatus {
            t_s: self.t_s.unwrap_or(0.0),
            measured_a,
            temperature_c: (!self.config.thermal.is_empty()).then(|| self.temperature_c.clone()),
            enabled: self.enabled,
        }
    }

    /// Enables or disables the output; disabling zeroes every current at once.
    pub fn set_enabled(&mut self, enabled: bool) {
        self.enabled = enabled;
        if !enabled {
            self.commanded_a.fill(0.0);
            self.current_a.fill(0.0);
        }
    }

    /// True when the output is enabled.
    #[must_use]
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }

    /// The currents flowing, without measurement noise, A.
    #[must_use]
    pub fn currents_a(&self) -> &[f64] {
        &self.current_a
    }

    /// The command being held, A.
    #[must_use]
    pub fn commanded_a(&self) -> &[f64] {
        &self.commanded_a
    }

    /// Coil temperatures, deg C (empty without thermal models).
    #[must_use]
    pub fn temperatures_c(&self) -> &[f64] {
        &self.temperature_c
    }

    /// Holds `commanded_a` from now on (no time advance); ignored while disabled.
    ///
    /// # Errors
    /// [`HardwareError::Shape`] for a wrong length, [`HardwareError::Fault`] for a non-finite
    /// current (a raw driver has no safety net: put a [`crate::SafetyGuard`] in front).
    pub fn hold(&mut self, commanded_a: &[f64]) -> Result<(), HardwareError> {
        if commanded_a.len() != self.commanded_a.len() {
            return Err(HardwareError::Shape {
                expected: self.commanded_a.len(),
                got: commanded_a.len(),
            });
        }
        if commanded_a.iter().any(|v| !v.is_finite()) {
            return Err(HardwareError::Fault("non-finite current command".into()));
        }
        if self.enabled {
            self.commanded_a.copy_from_slice(commanded_a);
        }
        Ok(())
    }
}

impl CoilDriver for SimDriver {
    fn n_coils(&self) -> usize {
        self.current_a.len()
    }

    fn apply(&mut self, t_s: f64, commanded_a: &[f64]) -> Result<DriverStatus, HardwareError> {
        if commanded_a.len() != self.commanded_a.len() {
            return Err(HardwareError::Shape {
                expected: self.commanded_a.len(),
                got: commanded_a.len(),
            });
        }
        self.advance(t_s);
        let status = self.status();
        self.hold(commanded_a)?;
        Ok(status)
    }

    fn emergency_stop(&mut self) -> Result<(), HardwareError> {
        self.set_enabled(false);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use proptest::prelude::*;

    /// Regression: the first shared factors treated a NaN step or time constant as "no lag"
    /// and gave the finite starting current; the current must come out NaN, as it did before
    /// them (the heating mean square is clamped at zero, as it always was).
    #[test]
    fn regression_a_nan_step_or_time_constant_gives_a_nan_lag() {
        for (tau, dt) in [(f64::NAN, 1e-3), (1e-3, f64::NAN)] {
            let (i, _) = first_order_step(0.5, 1.0, tau, dt);
            assert!(i.is_nan(), "tau {tau} dt {dt}: {i}");
            assert!(first_order_mean(0.5, 1.0, tau, dt).is_nan());
        }
    }

    proptest! {
        /// Factors carried from one coil to the next are the next coil's own: equal time
        /// constants share them, a different one gets fresh ones, and each coil's lag is, bit
        /// for bit, what it would be alone (zero and negative steps and time constants too).
        #[test]
        fn carried_lag_factors_are_each_coils_own(
            taus in prop::collection::vec(prop_oneof![Just(2e-4), Just(5e-4), Just(0.0), 1e-6..1e-2f64], 1..8),
            dt in prop_oneof![Just(0.0), Just(-1e-3), 1e-5..1e-1f64],
            c in -2.0..2.0f64,
            t in -2.0..2.0f64,
        ) {
            let mut lag = LagFactors::new(f64::NAN, dt);
            for &tau in &taus {
                lag = lag.for_tau(tau);
                prop_assert_eq!(lag, LagFactors::new(tau, dt));
                let (alone_i, alone_sq) = first_order_step(c, t, tau, dt);
                let (i, sq) = lag.step(c, t);
                prop_assert_eq!(i.to_bits(), alone_i.to_bits());
                prop_assert_eq!(sq.to_bits(), alone_sq.to_bits());
                prop_assert_eq!(lag.mean(c, t).to_bits(), first_order_mean(c, t, tau, dt).to_bits());
            }
        }
    }

    fn one_coil(tau: f64) -> SimDriver {
        SimDriver::new(SimDriverConfig {
            tau_s: vec![tau],
            resistance_ohm: vec![1.0],
            thermal: vec![],
            noise_sigma_a: 0.0,
            seed: 1,
        })
        .unwrap()
    }

    #[test]
    fn current_lags_command_by_one_time_constant() {
        let mut d = one_coil(1e-3);
        d.apply(0.0, &[1.0]).unwrap();
        let s = d.apply(1e-3, &[1.0]).unwrap();
        let expected = 1.0 - (-1.0f64).exp();
        assert!((s.measured_a[0] - expected).abs() < 1e-12);
    }

    #[test]
    fn mean_square_matches_fine_quadrature() {
        let (i0, ic, tau, dt) = (0.3, -1.2, 2e-3, 5e-3);
        let (_, ms) = first_order_step(i0, ic, tau, dt);
        let n = 100_000;
        let h = dt / n as f64;
        let num: f64 = (0..n)
            .map(|k| {
                let t = (k as f64 + 0.5) * h;
                let i = ic + (i0 - ic) * (-t / tau).exp();
                i * i * h
            })
            .sum::<f64>()
            / dt;
        assert!((ms - num).abs() < 1e-9, "{ms} vs {num}");
    }

    #[test]
    fn mean_current_matches_fine_quadrature() {
        for (i0, ic, tau, dt) in [
            (0.3, -1.2, 2e-3, 5e-3),
            (0.0, 1.0, 1e-4, 5e-3),
            (0.8, 0.2, 1.0, 1e-3),
        ] {
            let mean = first_order_mean(i0, ic, tau, dt);
            let n = 100_000;
            let h = dt / n as f64;
            let num: f64 = (0..n)
                .map(|k| {
                    let t = (k as f64 + 0.5) * h;
                    (ic + (i0 - ic) * (-t / tau).exp()) * h
                })
                .sum::<f64>()
                / dt;
            assert!((mean - num).abs() < 1e-9, "{mean} vs {num}");
        }
        // A microcoil (tau ~ 10 ns): the mean misses the command by tau / dt of the step.
        let (tau, dt) = (1e-8, 5e-3);
        let mean = first_order_mean(0.0, 1.0, tau, dt);
        assert!((mean - (1.0 - tau / dt)).abs() < 1e-12, "{mean}");
        assert_eq!(first_order_mean(0.3, 0.7, 0.0, 1e-3), 0.7);
        assert_eq!(first_order_mean(0.3, 0.7, 1e-3, 0.0), 0.3);
    }

    #[test]
    fn emergency_stop_zeroes_and_latches() {
        let mut d = one_coil(0.0);
        d.apply(0.0, &[0.5]).unwrap();
        d.apply(0.1, &[0.5]).unwrap();
        d.emergency_stop().unwrap();
        let s = d.apply(0.2, &[0.7]).unwrap();
        assert_eq!(s.measured_a, vec![0.0]);
        assert!(!s.enabled);
        assert_eq!(d.currents_a(), &[0.0]);
    }
}
