//! The safety guard: limits, slew, thermal derating and trips, watchdog, tracking, e-stop.
#![allow(clippy::unwrap_used)]

use coilsys_hw::{
    CoilSystem, SafetyConfig, SafetyEventKind, SafetyGuard, SimDriver, ThermalModel, TripCause,
};
use magnav_core::{CoilDriver, CoilLimits, DriverStatus, HardwareError};
use proptest::prelude::*;

/// Records everything that reaches it; the current follows the command instantly.
#[derive(Debug, Default)]
struct Probe {
    n: usize,
    applied: Vec<(f64, Vec<f64>)>,
    estops: usize,
}

impl CoilDriver for Probe {
    fn n_coils(&self) -> usize {
        self.n
    }
    fn apply(&mut self, t_s: f64, commanded_a: &[f64]) -> Result<DriverStatus, HardwareError> {
        self.applied.push((t_s, commanded_a.to_vec()));
        Ok(DriverStatus {
            t_s,
            measured_a: commanded_a.to_vec(),
            temperature_c: None,
            enabled: true,
        })
    }
    fn emergency_stop(&mut self) -> Result<(), HardwareError> {
        self.estops += 1;
        Ok(())
    }
}

const N: usize = 3;
const MAX_A: f64 = 1.0;
const SLEW: f64 = 1000.0;

fn config(thermal: bool, heartbeat_s: f64) -> SafetyConfig {
    SafetyConfig {
        limits: vec![
            CoilLimits {
                max_current_a: MAX_A,
                resistance_ohm: 2.69,
                max_slew_a_per_s: Some(SLEW),
            };
            N
        ],
        thermal: if thermal {
            vec![ThermalModel::copper(60.0, 3e-4, 25.0, 100.0); N]
        } else {
            vec![]
        },
        heartbeat_timeout_s: heartbeat_s,
        tracking_timeout_s: None,
        derate_band_k: 10.0,
        max_events: 1_000_000,
    }
}

fn nasty_current() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -2.0f64..2.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(f64::MAX),
        1 => Just(-f64::MAX),
        1 => -1e300f64..1e300,
        2 => 0.95f64..1.05,
        1 => Just(-0.0),
    ]
}

fn nasty_dt() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => 1e-4f64..5e-3,
        2 => Just(0.0),     // bursts at one instant
        1 => 1e-9f64..1e-6, // bursts
        1 => 5e-3f64..0.2,  // pauses, some past the heartbeat
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(192))]

    #[test]
    fn no_command_sequence_exceeds_limit_or_slew(
        steps in prop::collection::vec((nasty_dt(), prop::collection::vec(nasty_current(), N)), 1..120),
        thermal in any::<bool>(),
    ) {
        let mut guard = SafetyGuard::new(Probe { n: N, ..Probe::default() }, config(thermal, 0.05)).unwrap();
        let mut t = 0.0;
        for (dt, cmd) in &steps {
            t += dt;
            guard.apply(t, cmd).unwrap();
        }
        let events = guard.events().to_vec();
        let probe = guard.inner();
        prop_assert_eq!(probe.applied.len(), steps.len());
        let mut prev: (f64, Vec<f64>) = (0.0, vec![0.0; N]);
        for (t, sent) in &probe.applied {
            let dt = t - prev.0;
            for (c, &v) in sent.iter().enumerate() {
                prop_assert!(v.is_finite(), "NaN reached the driver");
                prop_assert!(v.abs() <= MAX_A, "coil {c}: {v} A past the limit");
                let step = (v - prev.1[c]).abs();
                if step > SLEW * dt + 1e-12 {
                    // Only a safety intervention may move faster, and only towards zero.
                    let intervened = events.iter().any(|e| e.t_s == *t && matches!(
                        e.kind,
                        SafetyEventKind::Tripped { .. } | SafetyEventKind::Derated { .. }
                            | SafetyEventKind::SlewLimited { .. }
                    ));
                    prop_assert!(intervened && v.abs() < prev.1[c].abs(),
                        "coil {c} slewed {step} A in {dt} s without intervention");
                }
            }
            prev = (*t, sent.clone());
        }
    }

    #[test]
    fn watchdog_trips_within_one_timeout_and_never_early(
        gaps in prop::collection::vec(0.0f64..0.08, 1..40),
        poll_every in 1e-3f64..1e-2,
    ) {
        let timeout = 0.05;
        let mut guard = SafetyGuard::new(Probe { n: N, ..Probe::default() }, config(false, timeout)).unwrap();
        let mut t = 0.0;
        let mut last_cmd = 0.0;
        guard.apply(0.0, &[0.5, -0.5, 0.0]).unwrap();
        for gap in gaps {
            // Poll through the silence, then command again.
            let next = t + gap;
            let mut tp = t + poll_every;
            while tp < next {
                guard.poll(tp).unwrap();
                let silent = tp - last_cmd;
                if silent > timeout {
                    prop_assert_eq!(guard.trip(), Some(TripCause::Watchdog));
                    let (_, last) = guard.inner().applied.last().unwrap();
                    prop_assert!(last.iter().all(|&v| v == 0.0), "not zeroed after {} s", silent);
                } else if guard.trip().is_none() {
                    prop_assert!(silent <= timeout);
                }
                tp += poll_every;
            }
            if guard.trip().is_some() {
                // A latched watchdog keeps zeroing until reset, whatever is commanded.
                guard.apply(next, &[0.9, 0.9, 0.9]).unwrap();
                let (_, last) = guard.inner().applied.last().unwrap();
                prop_assert!(last.iter().all(|&v| v == 0.0));
                return Ok(());
            }
            // No trip so far: every silence was within the timeout.
            prop_assert!(gap <= timeout || next - last_cmd <= timeout + poll_every);
            t = next;
            guard.apply(t, &[0.5, -0.5, 0.0]).unwrap();
            if guard.trip().is_none() {
                last_cmd = t;
            }
        }
    }
}

#[test]
fn sustained_full_current_is_derated_and_the_coil_never_reaches_t_max() {
    let sys = CoilSystem::microcoil_array(1, 2, 500e-6, coilsys_hw::SpiralTrack::seed()).unwrap();
    let driver = SimDriver::from_system(&sys, 0.0, 1).unwrap();
    let mut guard = SafetyGuard::new(driver, SafetyConfig::from_system(&sys, 0.05)).unwrap();
    let dt = 1e-4;
    let mut peak = 0.0f64;
    for k in 0..20_000 {
        guard.apply(k as f64 * dt, &[1.0, 0.2]).unwrap();
        peak = peak.max(guard.inner().temperatures_c()[0]);
    }
    let t_max = sys.channels[0].thermal.max_c;
    assert!(guard.trip().is_none(), "{:?}", guard.trip());
    assert!(peak < t_max, "true temperature {peak} reached {t_max}");
    assert!(peak > t_max - 10.0, "the derating band was entered: {peak}");
    // It settles where the derated limit equals the sustainable current, below 1 A.
    let held = guard.sent_a()[0];
    let i_cont = sys.max_continuous_current_a(0).unwrap();
    assert!(held < i_cont && held > 0.5 * i_cont, "{held} vs {i_cont}");
    // The cool coil is untouched.
    assert_eq!(guard.sent_a()[1], 0.2);
    assert!(
        guard
            .events()
            .iter()
            .any(|e| matches!(e.kind, SafetyEventKind::Derated { coil: 0, .. }))
    );
}

#[test]
fn regression_reported_overtemperature_cuts_the_current_in_the_same_tick() {
    // Bug: a temperature reported by the driver was only checked at the next command, so a
    // coil at T_max kept its current for a whole tick.
    /// A driver whose coil 1 is already hot (a temperature the guard's model cannot know).
    struct Hot(Vec<Vec<f64>>);
    impl CoilDriver for Hot {
        fn n_coils(&self) -> usize {
            N
        }
        fn apply(&mut self, t_s: f64, c: &[f64]) -> Result<DriverStatus, HardwareError> {
            self.0.push(c.to_vec());
            Ok(DriverStatus {
                t_s,
                measured_a: c.to_vec(),
                temperature_c: Some(vec![30.0, 100.5, 30.0]),
                enabled: true,
            })
        }
        fn emergency_stop(&mut self) -> Result<(), HardwareError> {
            Ok(())
        }
    }
    let mut guard = SafetyGuard::new(Hot(vec![]), config(true, 1.0)).unwrap();
    guard.apply(0.0, &[0.3; N]).unwrap();
    assert_eq!(guard.trip(), Some(TripCause::Thermal { coil: 1 }));
    assert_eq!(guard.sent_a(), &[0.0; N]);
    // The command went out once, then zeros at once, in the same call.
    assert_eq!(guard.inner().0.last().unwrap(), &vec![0.0; N]);
    assert!(!guard.reset(0.002), "still hot: must not re-arm");
}

#[test]
fn stale_tracking_trips_and_fresh_tracking_allows_reset() {
    let mut cfg = config(false, 1.0);
    cfg.tracking_timeout_s = Some(0.02);
    let mut guard = SafetyGuard::new(
        Probe {
            n: N,
            ..Probe::default()
        },
        cfg,
    )
    .unwrap();
    guard.note_tracking(0.0);
    for k in 0..10 {
        let t = k as f64 * 1e-3;
        guard.note_tracking(t);
        guard.apply(t, &[0.001; N]).unwrap();
    }
    assert!(guard.trip().is_none());
    // Tracking stops; commands continue.
    for k in 10..40 {
        guard.apply(k as f64 * 1e-3, &[0.001; N]).unwrap();
    }
    assert_eq!(guard.trip(), Some(TripCause::TrackingStale));
    assert_eq!(guard.inner().applied.last().unwrap().1, vec![0.0; N]);
    assert!(!guard.reset(0.040));
    guard.note_tracking(0.040);
    assert!(guard.reset(0.041));
    guard.apply(0.042, &[0.001; N]).unwrap();
    assert_eq!(guard.sent_a(), &[0.001; N]);
}

#[test]
fn emergency_stop_reaches_the_driver_and_latches() {
    let mut guard = SafetyGuard::new(
        Probe {
            n: N,
            ..Probe::default()
        },
        config(false, 1.0),
    )
    .unwrap();
    guard.apply(0.0, &[0.0; N]).unwrap();
    guard.apply(0.01, &[0.3; N]).unwrap();
    guard.emergency_stop().unwrap();
    assert_eq!(guard.inner().estops, 1);
    guard.apply(0.02, &[0.3; N]).unwrap();
    assert_eq!(guard.inner().applied.last().unwrap().1, vec![0.0; N]);
    assert_eq!(guard.trip(), Some(TripCause::EmergencyStop));
    assert!(guard.reset(0.03));
    guard.apply(0.031, &[0.3; N]).unwrap();
    assert_eq!(guard.sent_a(), &[0.3; N]);
}

#[test]
fn wrong_shape_and_bad_config_are_refused_without_touching_the_driver() {
    let mut guard = SafetyGuard::new(
        Probe {
            n: N,
            ..Probe::default()
        },
        config(false, 1.0),
    )
    .unwrap();
    assert!(matches!(
        guard.apply(0.0, &[0.1; 2]),
        Err(HardwareError::Shape { .. })
    ));
    assert!(guard.apply(f64::NAN, &[0.1; N]).is_err());
    assert!(guard.inner().applied.is_empty());
    let mut bad = config(false, 1.0);
    bad.limits[0].max_current_a = f64::NAN;
    assert!(
        SafetyGuard::new(
            Probe {
                n: N,
                ..Probe::default()
            },
            bad
        )
        .is_err()
    );
    assert!(SafetyGuard::new(Probe::default(), config(false, 1.0)).is_err());
}
