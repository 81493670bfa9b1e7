//! The safety guard: the only way currents should reach a driver.

use magnav_core::{CoilDriver, CoilLimits, DriverStatus, HardwareError};
use serde::{Deserialize, Serialize};

use crate::coil_system::CoilSystem;
use crate::thermal::ThermalModel;

/// What the guard enforces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafetyConfig {
    /// Per-coil current, resistance and slew limits, coil order.
    pub limits: Vec<CoilLimits>,
    /// Per-coil thermal models; empty: no thermal enforcement.
    pub thermal: Vec<ThermalModel>,
    /// Longest silence between commands before every current is zeroed, s.
    pub heartbeat_timeout_s: f64,
    /// Oldest tracking the guard accepts, s (`None`: tracking is not supervised).
    pub tracking_timeout_s: Option<f64>,
    /// Derating starts this far below T_max: the current limit falls linearly from its full
    /// value there to zero at T_max, K.
    pub derate_band_k: f64,
    /// Events kept before the oldest are dropped (counted in [`SafetyGuard::dropped_events`]).
    pub max_events: usize,
}

impl SafetyConfig {
    /// The limits and thermal models of `system`, a heartbeat timeout, no tracking
    /// supervision, a 10 K derating band.
    #[must_use]
    pub fn from_system(system: &CoilSystem, heartbeat_timeout_s: f64) -> Self {
        Self {
            limits: system.limits(),
            thermal: system.thermal_models(),
            heartbeat_timeout_s,
            tracking_timeout_s: None,
            derate_band_k: 10.0,
            max_events: 100_000,
        }
    }

    /// Checks every parameter.
    ///
    /// # Errors
    /// [`HardwareError::Fault`] naming the first bad parameter.
    pub fn validate(&self) -> Result<(), HardwareError> {
        let bad = |what: String| Err(HardwareError::Fault(format!("safety config: {what}")));
        for (i, l) in self.limits.iter().enumerate() {
            if !(l.max_current_a.is_finite() && l.max_current_a >= 0.0) {
                return bad(format!("coil {i}: max current {}", l.max_current_a));
            }
            if !(l.resistance_ohm.is_finite() && l.resistance_ohm >= 0.0) {
                return bad(format!("coil {i}: resistance {}", l.resistance_ohm));
            }
            if l.max_slew_a_per_s
                .is_some_and(|s| !(s.is_finite() && s >= 0.0))
            {
                return bad(format!("coil {i}: slew {:?}", l.max_slew_a_per_s));
            }
        }
        if !self.thermal.is_empty() && self.thermal.len() != self.limits.len() {
            return bad(format!(
                "{} thermal models for {} coils",
                self.thermal.len(),
                self.limits.len()
            ));
        }
        for (i, t) in self.thermal.iter().enumerate() {
            let ok = [t.r_th_k_per_w, t.c_th_j_per_k, t.ambient_c, t.max_c]
                .iter()
                .all(|v| v.is_finite())
                && t.tempco_per_k.is_finite()
                && t.reference_c.is_finite()
                && t.r_th_k_per_w > 0.0
                && t.c_th_j_per_k > 0.0
                && t.max_c > t.ambient_c;
            if !ok {
                return bad(format!("coil {i}: thermal model"));
            }
        }
        if !(self.heartbeat_timeout_s.is_finite() && self.heartbeat_timeout_s > 0.0) {
            return bad(format!("heartbeat timeout {}", self.heartbeat_timeout_s));
        }
        if self
            .tracking_timeout_s
            .is_some_and(|s| !(s.is_finite() && s > 0.0))
        {
            return bad(format!("tracking timeout {:?}", self.tracking_timeout_s));
        }
        if !(self.derate_band_k.is_finite() && self.derate_band_k > 0.0) {
            return bad(format!("derate band {}", self.derate_band_k));
        }
        Ok(())
    }
}

/// Why the guard zeroed everything. A trip latches until [`SafetyGuard::reset`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TripCause {
    /// No command for longer than the heartbeat timeout.
    Watchdog,
    /// Tracking older than the tracking timeout.
    TrackingStale,
    /// A coil reached its maximum temperature.
    Thermal {
        /// The coil.
        coil: usize,
    },
    /// [`CoilDriver::emergency_stop`] was called.
    EmergencyStop,
}

/// One intervention of the guard.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SafetyEventKind {
    /// A NaN or infinite current was replaced by zero.
    NonFiniteCommand {
        /// The coil.
        coil: usize,
    },
    /// A current above the coil's limit was clamped to it.
    Clamped {
        /// The coil.
        coil: usize,
        /// What was asked, A.
        requested_a: f64,
        /// The limit, A.
        limit_a: f64,
    },
    /// A current within the limit but above the thermally derated limit was cut to it.
    Derated {
        /// The coil.
        coil: usize,
        /// The guard's temperature estimate, deg C.
        temperature_c: f64,
        /// The derated limit, A.
        limit_a: f64,
    },
    /// A change faster than the slew limit was slowed.
    SlewLimited {
        /// The coil.
        coil: usize,
        /// What was asked (after clamping), A.
        requested_a: f64,
        /// What was sent, A.
        applied_a: f64,
    },
    /// A command of the wrong length was refused (the driver was not touched).
    ShapeRejected {
        /// Coils.
        expected: usize,
        /// Currents given.
        got: usize,
    },
    /// Everything was zeroed and the guard latched.
    Tripped {
        /// Why.
        cause: TripCause,
        /// The quantity that tripped it: silence or tracking age (s), or temperature (deg C).
        value: f64,
    },
    /// The latch was cleared.
    Reset,
}

/// An intervention and when it happened.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafetyEvent {
    /// Time, s.
    pub t_s: f64,
    /// What happened.
    pub kind: SafetyEventKind,
}

/// Wraps any [`CoilDriver`] so that nothing a caller does can put a current above its limit
/// (or a NaN) on the driver.
///
/// Each [`CoilDriver::apply`] replaces non-finite currents by zero, clamps to the limit, derates
/// the limit as the coil's estimated temperature nears T_max, and slew-limits from what was
/// last sent. Supervision ([`SafetyGuard::poll`] and every `apply`) zeroes everything and
/// latches when commands stop for longer than the heartbeat timeout, when tracking goes
/// stale, when a coil reaches T_max, or on an emergency stop. Zeroing is immediate and is the
/// only change faster than the slew limit the guard ever sends (besides derating, which only
/// lowers magnitudes). Every intervention is recorded as a [`SafetyEvent`].
///
/// The temperature estimate integrates each coil's thermal model with the larger of the
/// current sent and the current the driver measured; a temperature the driver reports
/// replaces the estimate when it is higher.
#[derive(Debug)]
pub struct SafetyGuard<D> {
    inner: D,
    config: SafetyConfig,
    sent_a: Vec<f64>,
    measured_a: Vec<f64>,
    temperature_c: Vec<f64>,
    last_t: Option<f64>,
    last_command_t: Option<f64>,
    last_tracking_t: Option<f64>,
    start_t: Option<f64>,
    trip: Option<TripCause>,
    events: Vec<SafetyEvent>,
    dropped_events: u64,
}

impl<D: CoilDriver> SafetyGuard<D> {
    /// Guards `inner` (assumed at zero current) with `config`.
    ///
    /// # Errors
    /// [`HardwareError::Fault`] for an invalid config, [`HardwareError::Shape`] when the
    /// driver's coil count differs from the config's.
    pub fn new(inner: D, config: SafetyConfig) -> Result<Self, HardwareError> {
        config.validate()?;
        let n = config.limits.len();
        if inner.n_coils() != n {
            return Err(HardwareError::Shape {
                expected: n,
                got: inner.n_coils(),
            });
        }
        Ok(Self {
            temperature_c: config.thermal.iter().map(|t| t.ambient_c).collect(),
            sent_a: vec![0.0; n],
            measured_a: vec![0.0; n],
            inner,
            config,
            last_t: None,
            last_command_t: None,
            last_tracking_t: None,
            start_t: None,
            trip: None,
            events: Vec::new(),
            dropped_events: 0,
        })
    }

    /// The guarded driver, read-only (mutable access would bypass the guard).
    #[must_use]
    pub fn inner(&self) -> &D {
        &self.inner
    }

    /// Gives the driver back.
    #[must_use]
    pub fn into_inner(self) -> D {
        self.inner
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// The currents last sent to the driver, A.
    #[must_use]
    pub fn sent_a(&self) -> &[f64] {
        &self.sent_a
    }

    /// The currents the driver last reported, A (infinite where it reported a non-finite one).
    /// Until the next command the temperature estimate integrates, per coil, the larger of
    /// these and [`Self::sent_a`].
    #[must_use]
    pub fn measured_a(&self) -> &[f64] {
        &self.measured_a
    }

    /// The guard's coil temperature estimates, deg C (empty without thermal models).
    #[must_use]
    pub fn temperatures_c(&self) -> &[f64] {
        &self.temperature_c
    }

    /// The active trip, if any.
    #[must_use]
    pub fn trip(&self) -> Option<TripCause> {
        self.trip
    }

    /// Events so far (oldest first).
    #[must_use]
    pub fn events(&self) -> &[SafetyEvent] {
        &self.events
    }

    /// Removes and returns the events so far.
    pub fn take_events(&mut self) -> Vec<SafetyEvent> {
        std::mem::take(&mut self.events)
    }

    /// Events discarded because `max_events` was reached.
    #[must_use]
    pub fn dropped_events(&self) -> u64 {
        self.dropped_events
    }

    /// The current limit of `coil` at its estimated temperature, A.
    #[must_use]
    pub fn derated_limit_a(&self, coil: usize) -> f64 {
        let Some(l) = self.config.limits.get(coil) else {
            return 0.0;
        };
        match (self.config.thermal.get(coil), self.temperature_c.get(coil)) {
            (Some(m), Some(&t)) => {
                let f = ((m.max_c - t) / self.config.derate_band_k).clamp(0.0, 1.0);
                // NaN temperature (never expected) derates to zero.
                l.max_current_a * if f.is_nan() { 0.0 } else { f }
            }
            _ => l.max_current_a,
        }
    }

    /// Records that tracking delivered an observation taken at `t_obs_s`.
    pub fn note_tracking(&mut self, t_obs_s: f64) {
        if t_obs_s.is_finite() {
            self.last_tracking_t = Some(self.last_tracking_t.map_or(t_obs_s, |t| t.max(t_obs_s)));
        }
    }

    /// Supervises at `t_s` without a command: trips on a silent caller, stale tracking or
    /// overheating, and drives zeros to the driver while tripped.
    ///
    /// # Errors
    /// [`HardwareError::Fault`] for a non-finite time; the driver's error when zeroing fails.
    pub fn poll(&mut self, t_s: f64) -> Result<(), HardwareError> {
        if !t_s.is_finite() {
            return Err(HardwareError::Fault("non-finite time".into()));
        }
        self.supervise(t_s);
        if self.trip.is_some() {
            self.send(t_s, None)?;
        }
        Ok(())
    }

    /// Clears a trip when the cause is gone (every coil below T_max minus the derating band,
    /// fresh tracking when it is supervised). Returns true when the guard is armed again.
    pub fn reset(&mut self, t_s: f64) -> bool {
        let Some(_) = self.trip else {
            return true;
        };
        let cool = self
            .config
            .thermal
            .iter()
            .zip(&self.temperature_c)
            .all(|(m, &t)| t < m.max_c - self.config.derate_band_k);
        let tracking_ok = match (self.config.tracking_timeout_s, self.last_tracking_t) {
            (None, _) => true,
            (Some(timeout), Some(last)) => t_s - last <= timeout,
            (Some(_), None) => false,
        };
        if cool && tracking_ok && t_s.is_finite() {
            self.trip = None;
            self.last_command_t = Some(t_s);
            self.push_event(t_s, SafetyEventKind::Reset);
            true
        } else {
            false
        }
    }

    fn push_event(&mut self, t_s: f64, kind: SafetyEventKind) {
        if self.events.len() >= self.config.max_events {
            self.dropped_events += 1;
        } else {
            self.events.push(SafetyEvent { t_s, kind });
        }
    }

    fn trip_now(&mut self, t_s: f64, cause: TripCause, value: f64) {
        if self.trip.is_none() {
            self.trip = Some(cause);
            self.push_event(t_s, SafetyEventKind::Tripped { cause, value });
        }
    }

    /// Trips when a coil is at or above its T_max; true when it did just now.
    fn check_thermal(&mut self, t_s: f64) -> bool {
        let hot = self
            .config
            .thermal
            .iter()
            .zip(&self.temperature_c)
            .position(|(m, &t)| t >= m.max_c || t.is_nan());
        match hot {
            Some(coil) if self.trip.is_none() => {
                let t = self.temperature_c[coil];
                self.trip_now(t_s, TripCause::Thermal { coil }, t);
                true
            }
            _ => false,
        }
    }

    /// Advances the temperature estimates to `t_s` and checks every trip condition.
    fn supervise(&mut self, t_s: f64) {
        let start = *self.start_t.get_or_insert(t_s);
        if let Some(t0) = self.last_t
            && t_s > t0
        {
            let dt = t_s - t0;
            for (i, m) in self.config.thermal.iter().enumerate() {
                let i_a = self.sent_a[i].abs().max(self.measured_a[i].abs());
                let r = self.config.limits[i].resistance_ohm;
                self.temperature_c[i] = m.step(r, self.temperature_c[i], i_a, dt);
            }
        }
        self.last_t = Some(self.last_t.map_or(t_s, |t| t.max(t_s)));
        self.check_thermal(t_s);
        if let Some(last) = self.last_command_t {
            let silent = t_s - last;
            if silent > self.config.heartbeat_timeout_s {
                self.trip_now(t_s, TripCause::Watchdog, silent);
            }
        }
        if let Some(timeout) = self.config.tracking_timeout_s {
            let age = t_s - self.last_tracking_t.unwrap_or(start);
            if age > timeout {
                self.trip_now(t_s, TripCause::TrackingStale, age);
            }
        }
    }

    /// Sends `out` (or zeros) to the driver and folds its status into the estimates.
    fn send(&mut self, t_s: f64, out: Option<Vec<f64>>) -> Result<DriverStatus, HardwareError> {
        let out = out.unwrap_or_else(|| vec![0.0; self.sent_a.len()]);
        let result = self.inner.apply(t_s, &out);
        self.sent_a = out;
        let status = result?;
        if status.measured_a.len() == self.measured_a.len() {
            for (m, &v) in self.measured_a.iter_mut().zip(&status.measured_a) {
                *m = if v.is_finite() { v } else { f64::INFINITY };
            }
        }
        if let Some(reported) = &status.temperature_c
            && reported.len() == self.temperature_c.len()
        {
            for (t, &r) in self.temperature_c.iter_mut().zip(reported) {
                if r > *t {
                    *t = r;
                }
            }
            // A reported over-temperature must not wait for the next tick to cut the current.
            if self.check_thermal(t_s) {
                let zeros = vec![0.0; self.sent_a.len()];
                let again = self.inner.apply(t_s, &zeros);
                self.sent_a = zeros;
                return again;
            }
        }
        Ok(status)
    }

    /// The safe version of `commanded_a` for a tick of `dt_s`, with events.
    fn shape_command(&mut self, t_s: f64, dt_s: f64, commanded_a: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(commanded_a.len());
        for (coil, &requested) in commanded_a.iter().enumerate() {
            let full = self.config.limits[coil];
            let limit = self.derated_limit_a(coil);
            let mut v = requested;
            if !v.is_finite() {
                self.push_event(t_s, SafetyEventKind::NonFiniteCommand { coil });
                v = 0.0;
            }
            if v.abs() > limit {
                let kind = if v.abs() > full.max_current_a {
                    SafetyEventKind::Clamped {
                        coil,
                        requested_a: v,
                        limit_a: full.max_current_a,
                    }
                } else {
                    SafetyEventKind::Derated {
                        coil,
                        temperature_c: self.temperature_c.get(coil).copied().unwrap_or(f64::NAN),
                        limit_a: limit,
                    }
                };
                self.push_event(t_s, kind);
                v = v.clamp(-limit, limit);
            }
            let derated = CoilLimits {
                max_current_a: limit,
                ..full
            };
            let (lo, hi) = derated.interval(self.sent_a[coil], dt_s);
            if v < lo || v > hi {
                let applied = v.clamp(lo, hi);
                self.push_event(
                    t_s,
                    SafetyEventKind::SlewLimited {
                        coil,
                        requested_a: v,
                        applied_a: applied,
                    },
                );
                v = applied;
            }
            // The last word: whatever happened above, never past the limit, never NaN.
            v = v.clamp(-limit, limit);
            out.push(if v.is_finite() { v } else { 0.0 });
        }
        out
    }
}

impl<D: CoilDriver> CoilDriver for SafetyGuard<D> {
    fn n_coils(&self) -> usize {
        self.sent_a.len()
    }

    fn apply(&mut self, t_s: f64, commanded_a: &[f64]) -> Result<DriverStatus, HardwareError> {
        if !t_s.is_finite() {
            return Err(HardwareError::Fault("non-finite time".into()));
        }
        let n = self.sent_a.len();
        if commanded_a.len() != n {
            let t = self.last_t.unwrap_or(t_s);
            self.push_event(
                t,
                SafetyEventKind::ShapeRejected {
                    expected: n,
                    got: commanded_a.len(),
                },
            );
            return Err(HardwareError::Shape {
                expected: n,
                got: commanded_a.len(),
            });
        }
        let dt = self.last_t.map_or(0.0, |t0| (t_s - t0).max(0.0));
        self.supervise(t_s);
        self.last_command_t = Some(self.last_command_t.map_or(t_s, |t| t.max(t_s)));
        if self.trip.is_some() {
            return self.send(t_s, None);
        }
        let out = self.shape_command(t_s, dt, commanded_a);
        self.send(t_s, Some(out))
    }

    fn emergency_stop(&mut self) -> Result<(), HardwareError> {
        let t = self.last_t.unwrap_or(0.0);
        // An emergency stop overrides whatever tripped before: the operator's word is final.
        self.trip = Some(TripCause::EmergencyStop);
        self.push_event(
            t,
            SafetyEventKind::Tripped {
                cause: TripCause::EmergencyStop,
                value: 0.0,
            },
        );
        self.sent_a.fill(0.0);
        self.inner.emergency_stop()
    }
}
