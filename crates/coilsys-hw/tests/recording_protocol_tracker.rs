//! Recording and replay, the wire format, and the simulated camera.
#![allow(clippy::unwrap_used)]

use coilsys_hw::protocol::{
    DeviceStats, DeviceStatus, Reply, Request, decode_reply, decode_request, encode_reply,
    encode_request,
};
use coilsys_hw::{
    CoilSystem, RecordingDriver, ReplayDriver, SimDriver, SimTracker, TrackerConfig, read_session,
};
use magnav_core::{CoilDriver, Pose2, Tracker, Vec2};
use proptest::prelude::*;

#[test]
fn a_recorded_session_replays_bit_for_bit() {
    let sys = CoilSystem::four_coil().unwrap();
    let driver = SimDriver::from_system(&sys, 1e-3, 11).unwrap();
    let mut rec = RecordingDriver::new(driver, Vec::new());
    let mut statuses = Vec::new();
    for k in 0..50 {
        let t = k as f64 * 1e-3;
        let c: Vec<f64> = (0..4).map(|i| ((k + i) as f64 * 0.3).sin()).collect();
        statuses.push(rec.apply(t, &c).unwrap());
    }
    assert!(rec.apply(0.05, &[0.0; 3]).is_err());
    rec.emergency_stop().unwrap();
    let (_, bytes) = rec.finish().unwrap();
    let entries = read_session(bytes.as_slice()).unwrap();
    assert_eq!(entries.len(), 2 * 51 + 1);
    let mut replay = ReplayDriver::new(entries);
    assert_eq!(replay.n_coils(), 4);
    for (k, (t, c)) in replay.commands().into_iter().take(50).enumerate() {
        let s = replay.apply(t, &c).unwrap();
        assert_eq!(s, statuses[k], "status {k}");
    }
    // The recorded error comes back as an error, then the e-stop.
    assert!(replay.apply(0.05, &[0.0; 3]).is_err());
    replay.emergency_stop().unwrap();
    assert!(replay.finished());
}

#[test]
fn replay_refuses_a_diverging_command() {
    let sys = CoilSystem::four_coil().unwrap();
    let mut rec = RecordingDriver::new(SimDriver::from_system(&sys, 0.0, 1).unwrap(), Vec::new());
    rec.apply(0.0, &[0.1, 0.2, 0.3, 0.4]).unwrap();
    let (_, bytes) = rec.finish().unwrap();
    let mut replay = ReplayDriver::new(read_session(bytes.as_slice()).unwrap());
    assert!(
        replay
            .apply(0.0, &[0.1, 0.2, 0.3, 0.400_000_000_000_1])
            .is_err()
    );
    assert!(read_session(&b"cmd,0,3,1,2\n"[..]).is_err());
    assert!(read_session(&b"bogus,0\n"[..]).is_err());
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e6f64..1e6,
        Just(0.0),
        Just(-0.0),
        Just(f64::MIN_POSITIVE),
        Just(f64::MAX),
        Just(5e-324)
    ]
}

fn request() -> impl Strategy<Value = Request> {
    prop_oneof![
        any::<u64>().prop_map(|session| Request::Hello { session }),
        any::<bool>().prop_map(Request::Enable),
        prop::collection::vec(finite(), 0..70).prop_map(Request::Set),
        Just(Request::Heartbeat),
        Just(Request::Status),
        Just(Request::EmergencyStop),
        Just(Request::Stats),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn requests_round_trip_and_any_damage_is_caught(seq in 0u64..u64::MAX, r in request(),
                                                    at in any::<prop::sample::Index>(), bit in 0u8..7) {
        let f = encode_request(seq, &r);
        let (s, back) = decode_request(&f).unwrap();
        prop_assert_eq!(s, seq);
        // Bit-exact, including -0.0 and subnormals.
        match (&r, &back) {
            (Request::Set(a), Request::Set(b)) => {
                prop_assert_eq!(a.len(), b.len());
                for (x, y) in a.iter().zip(b) {
                    prop_assert_eq!(x.to_bits(), y.to_bits());
                }
            }
            _ => prop_assert_eq!(&r, &back),
        }
        let mut bytes = f.trim_end().as_bytes().to_vec();
        let i = at.index(bytes.len());
        bytes[i] ^= 1 << bit;
        if let Ok(damaged) = String::from_utf8(bytes) {
            prop_assert!(decode_request(&damaged).is_err());
        }
    }

    #[test]
    fn replies_round_trip(seq in any::<u64>(), measured in prop::collection::vec(finite(), 0..40),
                          faults in any::<u32>(), enabled in any::<bool>(), n in 0u64..1000) {
        let status = Reply::Status(DeviceStatus {
            t_s: 12.5,
            enabled,
            faults,
            temperature_c: measured.iter().map(|v| v * 0.5).collect(),
            measured_a: measured,
        });
        let stats = Reply::Stats(DeviceStats { frames_ok: n, frames_bad: n + 1, duplicates: 2, stale: 3, applied_sets: n, gaps: 0, watchdog_trips: 1 });
        for r in [status, stats, Reply::Hello { last_seq: n, n_channels: 64 }] {
            prop_assert_eq!(decode_reply(&encode_reply(seq, &r)).unwrap(), (seq, r));
        }
    }

    #[test]
    fn tracker_is_deterministic_per_seed(seed in any::<u64>()) {
        let cfg = TrackerConfig { seed, ..TrackerConfig::default() };
        let run = || {
            let mut tr = SimTracker::new(cfg).unwrap();
            (0..50).map(|k| {
                let t = k as f64 * 1e-3;
                tr.observe(t, &[Pose2::new(Vec2::new(t, 0.0), 0.0)]).unwrap()
            }).collect::<Vec<_>>()
        };
        prop_assert_eq!(run(), run());
    }
}

#[test]
fn tracker_noise_has_the_configured_sigma_and_bias() {
    let bias = Vec2::new(5e-6, -3e-6);
    let mut tr = SimTracker::new(TrackerConfig {
        bias_m: bias,
        latency_s: 0.0,
        dropout_probability: 0.0,
        seed: 42,
        ..TrackerConfig::default()
    })
    .unwrap();
    let truth = [Pose2::new(Vec2::new(1e-3, 2e-3), 0.5)];
    let mut errs = Vec::new();
    for k in 0..4000 {
        // One call per 100 Hz frame.
        let o = tr.observe(k as f64 * 0.01, &truth).unwrap()[0].unwrap();
        errs.push(o.pose.p_world - truth[0].p_world);
    }
    let n = errs.len() as f64;
    let mean = errs.iter().fold(Vec2::ZERO, |a, &e| a + e) / n;
    let var_x = errs.iter().map(|e| (e.x - mean.x).powi(2)).sum::<f64>() / (n - 1.0);
    let sigma = var_x.sqrt();
    // Standard error of the mean is 20 um / sqrt(4000) = 0.32 um; of sigma about 1.1 %.
    assert!((mean - bias).length() < 1.5e-6, "{mean:?}");
    assert!((sigma - 20e-6).abs() < 1.0e-6, "{sigma}");
}

#[test]
fn tracker_drops_about_the_configured_fraction() {
    let mut tr = SimTracker::new(TrackerConfig {
        dropout_probability: 0.2,
        latency_s: 0.0,
        seed: 3,
        ..TrackerConfig::default()
    })
    .unwrap();
    let truth = [Pose2::default(); 2];
    let mut seen = 0;
    let frames = 2000;
    for k in 0..frames {
        seen += tr
            .observe(k as f64 * 0.01, &truth)
            .unwrap()
            .iter()
            .flatten()
            .count();
    }
    let frac = 1.0 - seen as f64 / (2 * frames) as f64;
    // Binomial standard deviation sqrt(0.16 / 4000) = 0.0063.
    assert!((frac - 0.2).abs() < 0.03, "{frac}");
}
