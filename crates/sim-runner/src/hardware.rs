//! The hardware boundary in the simulated loop: every command passes `coilsys-hw`'s
//! [`SafetyGuard`] into a [`SimDriver`] (L/R current dynamics, coil heating), and the world is
//! driven by the currents the driver reports, not by the allocator's wish.
//!
//! The microcoils heat faster than the loop ticks (thermal time constant 18 ms against a 10 ms
//! tick; one tick at 1 A warms a coil by ~70 K), so a guard that only derates after the fact would
//! cut a coil in the middle of a move. The allocator is therefore given, each tick, the largest
//! current that keeps every coil below the guard's derating threshold at the end of the next tick
//! ([`HardwareLoop::limits_for_next_tick`]): the guard then never has to intervene, and if it does
//! (a bug, a model mismatch) that is an event in the log.

use coilsys_hw::{LagFactors, SafetyConfig, SafetyEvent, SafetyGuard, SimDriver, SimDriverConfig};
use magnav_core::{CoilDriver, CoilLimits};
use rayon::prelude::*;

use crate::build::CoilRig;

/// Coils from which the next tick's thermal limits are searched on every core (a 32 x 32
/// array's 1024; fig8's 64 stay on one).
const PARALLEL_COILS: usize = 512;

/// The guarded, simulated coil driver of one run.
#[derive(Debug)]
pub struct HardwareLoop {
    guard: SafetyGuard<SimDriver>,
    /// Every coil's L/R time constant, s (the driver's).
    tau_s: Vec<f64>,
    /// Every coil's last thermally limited I^2 (A^2), where the next tick's search starts.
    last_safe_sq: Vec<Option<f64>>,
}

impl HardwareLoop {
    /// A noiseless driver and a guard for `rig`'s coils with the scenario's limits. The watchdog
    /// fires after `heartbeat_timeout_s` without a command.
    ///
    /// # Errors
    /// A message if the guard or the driver rejects the configuration.
    pub fn new(rig: &CoilRig, heartbeat_timeout_s: f64) -> Result<Self, String> {
        let system = &rig.system;
        let tau_s: Vec<f64> = system
            .channels
            .iter()
            .map(coilsys_hw::CoilChannel::time_constant_s)
            .collect();
        let driver = SimDriver::new(SimDriverConfig {
            tau_s: tau_s.clone(),
            resistance_ohm: rig.limits.iter().map(|l| l.resistance_ohm).collect(),
            thermal: system.thermal_models(),
            noise_sigma_a: 0.0,
            seed: 0,
        })
        .map_err(|e| e.to_string())?;
        let mut config = SafetyConfig::from_system(system, heartbeat_timeout_s);
        config.limits.clone_from(&rig.limits);
        let guard = SafetyGuard::new(driver, config).map_err(|e| e.to_string())?;
        Ok(Self {
            guard,
            tau_s,
            last_safe_sq: Vec::new(),
        })
    }

    /// Every coil's mean current and mean squared current over the `h_s` that follow a command,
    /// from `start_a` (what the driver reported when it took the command) towards what the guard
    /// sent, through the coil's L/R lag.
    ///
    /// The world's forces over a substep are linear in the mean currents, and its heat in the
    /// mean squares. The driver's report is the current at the start of the substep, which is
    /// still the previous command's: a world driven by it would run the first substep of every
    /// tick on the last tick's currents (`regression_the_first_substep_flows_the_new_command`).
    #[must_use]
    pub fn over_substep(&self, start_a: &[f64], h_s: f64) -> (Vec<f64>, Vec<f64>) {
        // A NaN time constant matches none: the first coil's factors are made afresh.
        let mut lag = LagFactors::new(f64::NAN, h_s);
        start_a
            .iter()
            .zip(self.guard.sent_a())
            .zip(&self.tau_s)
            .map(|((&i0, &target), &tau)| {
                lag = lag.for_tau(tau);
                (lag.mean(i0, target), lag.step(i0, target).1)
            })
            .unzip()
    }

    /// Per-coil limits for the allocation of the next tick of length `dt_s`, commanded at
    /// substeps of `substep_s` (the last guard update was one substep ago): the scenario's, with
    /// the current capped so that the guard's estimate stays at or below its derating threshold.
    ///
    /// The guard heats each coil with the larger of the current sent and the current the driver
    /// last measured, and the driver's report at a new command is still the old current. From
    /// its last update the guard integrates: the held current for one substep (until this
    /// tick's command), the larger of held and new for the next, the new one for the rest of the
    /// tick, and the new one again for the first substep of the next tick, whatever is commanded
    /// then. So the new current must keep the estimate below the threshold one substep beyond
    /// the tick.
    #[must_use]
    pub fn limits_for_next_tick(&mut self, dt_s: f64, substep_s: f64) -> Vec<CoilLimits> {
        let parallel = self.guard.config().limits.len() >= PARALLEL_COILS;
        self.next_tick_limits(dt_s, substep_s, parallel)
    }

    /// [`Self::limits_for_next_tick`], the coils searched on every core when `parallel`.
    fn next_tick_limits(&mut self, dt_s: f64, substep_s: f64, parallel: bool) -> Vec<CoilLimits> {
        let h = substep_s.min(dt_s);
        let config = self.guard.config();
        let temps = self.guard.temperatures_c();
        let (sent, measured) = (self.guard.sent_a(), self.guard.measured_a());
        self.last_safe_sq.resize(config.limits.len(), None);
        let limit = |(i, (l, hint)): (usize, (&CoilLimits, &mut Option<f64>))| {
            let (Some(model), Some(&t_last)) = (config.thermal.get(i), temps.get(i)) else {
                return *l;
            };
            // What the guard heats the coil with until this tick's command: the larger of what
            // it sent and what the driver last reported. With one substep a tick the report is
            // the current of the tick before the sent one, and a limit on the sent one alone
            // let the estimate pass the threshold and trip the guard
            // (`regression_one_substep_a_tick_does_not_trip_the_guard`).
            let i_held = [sent, measured]
                .iter()
                .map(|v| v.get(i).copied().unwrap_or(0.0).abs())
                .fold(0.0, f64::max);
            let r = l.resistance_ohm;
            let t = model.step(r, t_last, i_held, h);
            let threshold = model.max_c - config.derate_band_k;
            let max_current_a = largest_safe_current(
                model,
                r,
                t,
                i_held,
                (h, dt_s),
                threshold,
                l.max_current_a,
                *hint,
            );
            *hint = (max_current_a > 0.0 && max_current_a < l.max_current_a)
                .then_some(max_current_a * max_current_a);
            CoilLimits {
                max_current_a,
                ..*l
            }
        };
        // Each coil's search is its own: a large array's go to both cores (fig8's 64 coils cost
        // about what handing them over would, session 16).
        if !parallel {
            config
                .limits
                .iter()
                .zip(self.last_safe_sq.iter_mut())
                .enumerate()
                .map(limit)
                .collect()
        } else {
            config
                .limits
                .par_iter()
                .zip(self.last_safe_sq.par_iter_mut())
                .enumerate()
                .map(limit)
                .collect()
        }
    }

    /// Commands `commanded_a` at `t_s` through the guard (or holds the last command, re-sent as a
    /// heartbeat, at a substep time) and returns the currents the driver reports flowing then.
    ///
    /// # Errors
    /// A message when the guard or driver fails (a shape mismatch, a non-finite time).
    pub fn apply(&mut self, t_s: f64, commanded_a: &[f64]) -> Result<Vec<f64>, String> {
        self.guard
            .apply(t_s, commanded_a)
            .map(|status| status.measured_a)
            .map_err(|e| e.to_string())
    }

    /// Starts the guard's clock at `t_s` with every coil at zero (so the first real command is
    /// slew-limited from zero over a known interval, not over none).
    ///
    /// # Errors
    /// As [`Self::apply`].
    pub fn start(&mut self, t_s: f64) -> Result<(), String> {
        let zeros = vec![0.0; self.guard.config().limits.len()];
        self.apply(t_s, &zeros).map(|_| ())
    }

    /// The currents the guard last sent to the driver, A.
    #[must_use]
    pub fn sent_a(&self) -> &[f64] {
        self.guard.sent_a()
    }

    /// The guard's interventions since the last call.
    pub fn take_events(&mut self) -> Vec<SafetyEvent> {
        self.guard.take_events()
    }

    /// The guard's estimate of every coil's temperature, deg C.
    #[must_use]
    pub fn temperatures_c(&self) -> &[f64] {
        self.guard.temperatures_c()
    }
}

/// Width of the final bracket on I^2, relative to the squared limit: about 5e-8 A on a 1 A
/// limit, the returned current always on the safe side of it. (It was 1e-12, then 1e-9: 17, then
/// 9 evaluations per coil and tick on fig8, where every coil runs at its thermal limit; at this
/// width the secant's first pair closes the bracket, 4.5 on average. A test on the end
/// temperature instead would stop early on the plateau a held current makes: below the held
/// current, the first substep's heating does not depend on the new one.)
const SAFE_CURRENT_RELATIVE_SQUARED: f64 = 1e-7;

/// Half-width of the bracket a warm start probes around the last tick's answer, relative.
const WARM_BRACKET: f64 = 1e-4;

/// The largest current (up to `limit_a`) that, after the rest of this substep at `i_held_a`
/// (or more) and one tick of `dt_s` (`steps = (substep, dt_s)`), leaves the coil at or below
/// `threshold_c`, starting from `t_c`; 0 when even no current does. `hint_sq` (A^2), the last
/// tick's answer squared, only narrows the first bracket (a tick moves a coil's temperature
/// little): two evaluations around it instead of the search from [0, limit].
///
/// The temperature excess is nearly linear in I^2 (Joule heat), so a secant through the
/// bracket lands within rounding of the root; each step evaluates a pair of points half the
/// final width either side of the secant's, which closes the bracket at once when the secant
/// was that close (a hot coil with a hint costs four evaluations, against nine for a
/// regula falsi that moves one end at a time).
#[allow(clippy::too_many_arguments)]
fn largest_safe_current(
    model: &coilsys_hw::ThermalModel,
    r_ohm: f64,
    t_c: f64,
    i_held_a: f64,
    (h, dt_s): (f64, f64),
    threshold_c: f64,
    limit_a: f64,
    hint_sq: Option<f64>,
) -> f64 {
    // Temperature excess over the threshold, the hotter of the end of this substep and the end
    // of the tick, for a current sqrt(s): it rises monotonically with |I|. One exponential an
    // evaluation: below the held current the substep's end does not depend on s (computed
    // once); from it on the current is constant over both, the temperature moves
    // monotonically, and the hotter end is the tick's when it rises (one step of h + dt) and
    // the substep's when it falls.
    let t1_held = model.step(r_ohm, t_c, i_held_a, h);
    let excess = |s: f64| {
        let current = s.sqrt();
        if current <= i_held_a {
            return (t1_held - threshold_c)
                .max(model.step(r_ohm, t1_held, current, dt_s) - threshold_c);
        }
        let rising = model.rate_c_per_s(r_ohm, t_c, current) >= 0.0;
        model.step(r_ohm, t_c, current, if rising { h + dt_s } else { h }) - threshold_c
    };
    let full = limit_a * limit_a;
    let width = SAFE_CURRENT_RELATIVE_SQUARED * full;
    // A bracket [lo, hi] on s with excess(lo) <= 0 < excess(hi), and the values there.
    let mut bracket = None;
    if let Some(g) = hint_sq.filter(|g| *g > 0.0 && *g < full) {
        // Probe away from the hint, the step growing 16-fold, until the root is passed: a
        // tick usually moves it by less than the first step, and a narrow bracket is one the
        // secant closes at once.
        let f_g = excess(g);
        let mut known = (g, f_g);
        let mut step = WARM_BRACKET;
        bracket = loop {
            if f_g <= 0.0 {
                let probe = (g * (1.0 + step)).min(full);
                let f_p = excess(probe);
                if f_p > 0.0 {
                    break Some((known, (probe, f_p)));
                }
                if probe >= full {
                    return limit_a;
                }
                known = (probe, f_p);
            } else {
                let probe = g * (1.0 - step);
                let f_p = excess(probe);
                if f_p <= 0.0 {
                    break Some(((probe, f_p), known));
                }
                known = (probe, f_p);
                if step >= 0.5 {
                    break Some(((0.0, f64::NAN), known));
                }
            }
            // Up, the probes reach the limit itself; down, half the hint, then zero is the
            // bracket's end.
            step = if f_g <= 0.0 {
                step * 16.0
            } else {
                (step * 16.0).min(0.5)
            };
        };
    }
    let ((mut lo, mut f_lo), (mut hi, mut f_hi)) =
        bracket.unwrap_or(((0.0, f64::NAN), (full, f64::NAN)));
    if f_hi.is_nan() {
        // A coil cool enough for its full limit is decided by one evaluation.
        f_hi = excess(full);
        if f_hi <= 0.0 {
            return limit_a;
        }
    }
    if f_lo.is_nan() {
        f_lo = excess(0.0);
        if f_lo > 0.0 {
            return 0.0;
        }
    }
    // `lo` always on the safe side; a bracket end kept twice in a row has its value halved
    // (Illinois), so that a curved stretch cannot stall the secant at one end.
    let mut side = 0i8;
    for _ in 0..100 {
        if hi - lo <= width {
            break;
        }
        let secant = lo - f_lo * (hi - lo) / (f_hi - f_lo);
        let s = if secant > lo && secant < hi {
            secant
        } else {
            0.5 * (lo + hi)
        };
        let (mut moved_lo, mut moved_hi) = (false, false);
        // A little inside half the width, so that rounding cannot leave the pair's bracket
        // just wider than `width`.
        for x in [s - 0.45 * width, s + 0.45 * width] {
            if x <= lo || x >= hi {
                continue;
            }
            let f = excess(x);
            if f <= 0.0 {
                (lo, f_lo, moved_lo) = (x, f, true);
            } else {
                // Every point beyond an unsafe one is unsafe too.
                (hi, f_hi, moved_hi) = (x, f, true);
                break;
            }
        }
        match (moved_lo, moved_hi) {
            (true, false) => {
                if side == -1 {
                    f_hi *= 0.5;
                }
                side = -1;
            }
            (false, true) => {
                if side == 1 {
                    f_lo *= 0.5;
                }
                side = 1;
            }
            _ => side = 0,
        }
    }
    lo.sqrt()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::scenario::CoilSystemSpec;

    fn array() -> CoilRig {
        crate::build::coil_rig(&CoilSystemSpec::MicrocoilArray {
            rows: 2,
            cols: 2,
            pitch_um: Some(500.0),
            max_current_a: Some(1.0),
        })
        .unwrap()
    }

    /// The guard neither derated, clamped nor tripped since the last call, and coil 0 is at or
    /// below its derating threshold (90 deg C).
    fn assert_guard_silent(hw: &mut HardwareLoop, tick: u32) {
        let events = hw.take_events();
        assert!(
            events.iter().all(|e| !matches!(
                e.kind,
                coilsys_hw::SafetyEventKind::Derated { .. }
                    | coilsys_hw::SafetyEventKind::Clamped { .. }
                    | coilsys_hw::SafetyEventKind::Tripped { .. }
            )),
            "tick {tick}: {events:?}"
        );
        assert!(hw.temperatures_c()[0] <= 90.0 + 1e-6, "tick {tick}");
    }

    /// Driving a coil at whatever the one-tick-ahead limit allows, tick after tick, never makes
    /// the guard derate or clamp, and the coil settles at its continuous limit.
    #[test]
    fn the_next_tick_limit_keeps_the_guard_silent() {
        let rig = array();
        let mut hw = HardwareLoop::new(&rig, 0.05).unwrap();
        let (dt, substeps) = (0.01, 4);
        let h = dt / f64::from(substeps);
        hw.start(-h).unwrap();
        let mut last = 0.0;
        for tick in 0..300 {
            let limits = hw.limits_for_next_tick(dt, h);
            let command = [limits[0].max_current_a, 0.0, 0.0, 0.0];
            last = command[0];
            let t = f64::from(tick) * dt;
            let mut flowing = Vec::new();
            for s in 0..substeps {
                flowing = hw.apply(t + f64::from(s) * h, &command).unwrap();
            }
            assert!(flowing[0].abs() <= 1.0 + 1e-12);
            assert_guard_silent(&mut hw, tick);
        }
        // From cold the full 1 A is allowed for a tick; hot, about the continuous limit of
        // the threshold temperature (0.595 A at 100 deg C; lower at 90).
        assert!(last < 0.6 && last > 0.4, "{last}");
    }

    /// Regression (fig8 with `substeps: 1` tripped the guard at 0.54 s on every seed, and the
    /// robots stood still for the rest of the run): with one substep a tick, the driver's report
    /// at the guard's last update is the current of the tick before the one sent, and the guard
    /// heats with the larger of the two until the next command. The limits assumed the sent
    /// one. A coil switched on at its limit every other tick and off between then passed the
    /// derating threshold.
    #[test]
    fn regression_one_substep_a_tick_does_not_trip_the_guard() {
        let rig = array();
        let mut hw = HardwareLoop::new(&rig, 0.05).unwrap();
        let dt = 0.01;
        hw.start(-dt).unwrap();
        let mut on_ticks = 0;
        for tick in 0..200 {
            let limits = hw.limits_for_next_tick(dt, dt);
            let on = tick % 2 == 0;
            let command = [
                if on { limits[0].max_current_a } else { 0.0 },
                0.0,
                0.0,
                0.0,
            ];
            if on && command[0] > 0.6 {
                on_ticks += 1;
            }
            hw.apply(f64::from(tick) * dt, &command).unwrap();
            assert_guard_silent(&mut hw, tick);
        }
        // The coil is still driven hard: the guard heats it with the last on-current through
        // the off tick after it, so the next on-tick's limit is small, and the one after that
        // is 0.66 A again (a limit that gave up would give zeros).
        assert!(on_ticks >= 45, "{on_ticks} ticks above 0.6 A");
    }

    /// On every core or on one, the limits and the hints they leave are the same bit for bit,
    /// tick after tick, on an array where some coils run hot and some cool.
    #[test]
    fn the_limits_on_every_core_are_those_on_one() {
        let rig = crate::build::coil_rig(&CoilSystemSpec::MicrocoilArray {
            rows: 32,
            cols: 32,
            pitch_um: Some(500.0),
            max_current_a: Some(1.0),
        })
        .unwrap();
        let (dt, h) = (0.01, 0.005);
        let mut one = HardwareLoop::new(&rig, 0.05).unwrap();
        one.start(-h).unwrap();
        let mut every = HardwareLoop::new(&rig, 0.05).unwrap();
        every.start(-h).unwrap();
        for tick in 0..20 {
            let serial = one.next_tick_limits(dt, h, false);
            let parallel = every.next_tick_limits(dt, h, true);
            let bits = |l: &[CoilLimits]| -> Vec<u64> {
                l.iter().map(|c| c.max_current_a.to_bits()).collect()
            };
            assert_eq!(bits(&serial), bits(&parallel), "tick {tick}");
            assert_eq!(one.last_safe_sq, every.last_safe_sq, "tick {tick}");
            // Each coil at its own fraction of its limit, none in step with another's.
            let command: Vec<f64> = serial
                .iter()
                .enumerate()
                .map(|(i, l)| l.max_current_a * ((i * 37) % 101) as f64 / 100.0)
                .collect();
            let t = f64::from(tick) * dt;
            for s in 0..2 {
                one.apply(t + f64::from(s) * h, &command).unwrap();
                every.apply(t + f64::from(s) * h, &command).unwrap();
            }
        }
        // The hot coils' searches started from their hints.
        assert!(one.last_safe_sq.iter().filter(|h| h.is_some()).count() > 300);
    }

    /// A driver that reported a non-finite current (the guard keeps it as infinite, and heats
    /// with it) leaves the coil's temperature unknown: its limit is zero, with or without a
    /// hint, never a NaN or the full current.
    #[test]
    fn a_coil_of_unknown_current_gets_no_current() {
        let model = coilsys_hw::ThermalModel::copper(60.0, 5e-3 / 60.0, 20.0, 100.0);
        let (r, h, dt) = (2.7, 0.005, 0.01);
        let t = model.step(r, 40.0, f64::INFINITY, h);
        for hint in [None, Some(0.25)] {
            let limit = largest_safe_current(&model, r, t, f64::INFINITY, (h, dt), 90.0, 1.0, hint);
            assert_eq!(limit, 0.0, "hint {hint:?}");
        }
    }

    /// Regression: a hint far below a limit that is itself below the full current (a cool,
    /// fast coil) probed upwards at a step capped at half the hint, forever (the proptest below
    /// hung on such a draw).
    #[test]
    fn regression_a_hint_far_below_the_limit_still_ends() {
        let model = coilsys_hw::ThermalModel::copper(60.0, 5e-3 / 60.0, 20.0, 100.0);
        let (steps, threshold, r) = ((0.0025, 0.01), 90.0, 2.7);
        let cold = largest_safe_current(&model, r, 20.0, 0.0, steps, threshold, 1.0, None);
        assert!(cold > 0.0 && cold < 1.0, "{cold}");
        let warm = largest_safe_current(&model, r, 20.0, 0.0, steps, threshold, 1.0, Some(1e-12));
        assert!((warm - cold).abs() <= 1e-6, "{warm} vs {cold}");
    }

    proptest::proptest! {
        /// The limit is safe (the tick ends at or below the threshold) and tight (1 uA more
        /// would not be), from any temperature and held current.
        #[test]
        fn the_safe_current_is_safe_and_tight(
            t_c in 20.0f64..99.0,
            i_held in 0.0f64..1.0,
            tau_ms in 5.0f64..200.0,
        ) {
            let model = coilsys_hw::ThermalModel::copper(60.0, tau_ms * 1e-3 / 60.0, 20.0, 100.0);
            let (h, dt, threshold, r) = (0.0025, 0.01, 90.0, 2.7);
            let i = largest_safe_current(&model, r, t_c, i_held, (h, dt), threshold, 1.0, None);
            let end = |current: f64| {
                let t1 = model.step(r, t_c, current.max(i_held), h);
                t1.max(model.step(r, t1, current, dt))
            };
            proptest::prop_assert!((0.0..=1.0).contains(&i));
            if i > 0.0 {
                proptest::prop_assert!(end(i) <= threshold, "{} > {threshold}", end(i));
            } else {
                proptest::prop_assert!(end(1e-6) > threshold || end(0.0) > threshold);
            }
            if i < 1.0 && end(0.0) <= threshold {
                proptest::prop_assert!(end(i + 1e-6) > threshold, "not tight: {i}");
            }
        }

        /// A warm start from any hint gives the cold search's answer, to the bracket's width.
        #[test]
        fn a_hint_only_narrows_the_search(
            t_c in 20.0f64..99.0,
            i_held in 0.0f64..1.0,
            tau_ms in 5.0f64..200.0,
            hint in 0.0f64..1.2,
        ) {
            let model = coilsys_hw::ThermalModel::copper(60.0, tau_ms * 1e-3 / 60.0, 20.0, 100.0);
            let (h, dt, threshold, r) = (0.0025, 0.01, 90.0, 2.7);
            let steps = (h, dt);
            let cold = largest_safe_current(&model, r, t_c, i_held, steps, threshold, 1.0, None);
            let warm = largest_safe_current(
                &model, r, t_c, i_held, steps, threshold, 1.0, Some(hint * hint),
            );
            let end = |current: f64| {
                let t1 = model.step(r, t_c, current.max(i_held), h);
                t1.max(model.step(r, t1, current, dt))
            };
            proptest::prop_assert!((warm - cold).abs() <= 1e-6, "{warm} vs {cold}");
            if warm > 0.0 {
                proptest::prop_assert!(end(warm) <= threshold, "{} > {threshold}", end(warm));
            }
        }
    }
}
