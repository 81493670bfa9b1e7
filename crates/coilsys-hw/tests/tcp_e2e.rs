//! End to end over loopback TCP: the TcpDriver against the emulator (in-process and binary).
#![allow(clippy::unwrap_used)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use coilsys_hw::protocol::{Reply, Request, decode_reply, encode_request};
use coilsys_hw::{
    ChannelMap, EmulatorConfig, EmulatorHandle, FaultConfig, TcpDriver, TcpDriverConfig,
    spawn_emulator,
};
use magnav_core::CoilDriver;

fn emulator(n: usize, faults: FaultConfig, seed: u64) -> EmulatorHandle {
    spawn_emulator(
        "127.0.0.1:0",
        EmulatorConfig {
            n_channels: n,
            faults,
            seed,
            ..EmulatorConfig::default()
        },
    )
    .unwrap()
}

/// A wait of 1e300 s overflowed `Duration::from_secs_f64`: the emulator and the driver
/// panicked where they now refuse the config.
#[test]
fn regression_a_wait_too_long_for_a_duration_is_an_error_not_a_panic() {
    for (watchdog, tick) in [(1e300, 1e-3), (0.1, f64::INFINITY), (0.1, f64::NAN)] {
        let config = EmulatorConfig {
            watchdog_timeout_s: watchdog,
            tick_s: tick,
            ..EmulatorConfig::default()
        };
        let err = spawn_emulator("127.0.0.1:0", config).err().unwrap();
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput, "{err}");
    }
    let emu = emulator(2, FaultConfig::default(), 0);
    let mut config = TcpDriverConfig::new(emu.local_addr(), 2);
    config.link.reply_timeout_s = 1e300;
    let err = TcpDriver::connect(config).err().unwrap();
    assert!(err.to_string().contains("reply timeout"), "{err}");
    // The emulator serves a client with a sane timeout.
    client(&emu, 2);
}

/// `coil-device-emu --channels 100000000000` aborted on an 800 GB allocation, `--channels 0`
/// served a device with nothing on it, and probabilities of 2 or NaN were taken as given.
/// Each is refused, by the library and by the binary (exit status 2, `error: ...`).
#[test]
fn regression_an_emulator_outside_its_ranges_is_refused() {
    let huge = coilsys_hw::protocol::MAX_CHANNELS + 1;
    for (channels, drop) in [(0, 0.0), (huge, 0.0), (4, 2.0), (4, f64::NAN)] {
        let config = EmulatorConfig {
            n_channels: channels,
            faults: FaultConfig {
                drop_request_probability: drop,
                ..FaultConfig::default()
            },
            ..EmulatorConfig::default()
        };
        let err = spawn_emulator("127.0.0.1:0", config).err().unwrap();
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput, "{err}");
    }
    for args in [["--channels", "100000000000"], ["--drop-requests", "2"]] {
        let out = Command::new(env!("CARGO_BIN_EXE_coil-device-emu"))
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.starts_with("error: "), "{args:?}: {stderr}");
    }
}

fn client(emu: &EmulatorHandle, n: usize) -> TcpDriver {
    TcpDriver::connect(TcpDriverConfig::new(emu.local_addr(), n)).unwrap()
}

/// Waits (bounded) until `cond` holds on the emulator's state.
fn wait_for(
    emu: &EmulatorHandle,
    limit: Duration,
    cond: impl Fn(&coilsys_hw::EmulatorSnapshot) -> bool,
) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if cond(&emu.snapshot()) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    false
}

#[test]
fn commands_round_trip_through_the_channel_map() {
    let emu = emulator(4, FaultConfig::default(), 1);
    let mut cfg = TcpDriverConfig::new(emu.local_addr(), 4);
    // Coil 0 on channel 2, coil 1 on channel 0, coil 2 on channel 3, coil 3 on channel 1.
    cfg.link.channel_map = ChannelMap::new(vec![2, 0, 3, 1]).unwrap();
    let mut d = TcpDriver::connect(cfg).unwrap();
    let s = d.enable(true).unwrap();
    assert!(s.enabled);
    let coils = [0.125, -0.5, 0.75, 1e-3];
    d.apply(0.0, &coils).unwrap();
    // The device holds it in channel order.
    let snap = emu.snapshot();
    assert_eq!(snap.commanded_a, vec![-0.5, 1e-3, 0.125, 0.75]);
    // After many L/R time constants (1 ms) the measured currents, back in coil order, match.
    std::thread::sleep(Duration::from_millis(30));
    let st = d.apply(0.03, &coils).unwrap();
    for (m, c) in st.measured_a.iter().zip(coils) {
        assert!((m - c).abs() < 1e-9, "{m} vs {c}");
    }
    assert!(st.enabled);
    let stats = d.device_stats().unwrap();
    assert_eq!(stats.applied_sets, 2);
    assert_eq!((stats.frames_bad, stats.duplicates, stats.gaps), (0, 0, 0));
    d.emergency_stop().unwrap();
    let snap = emu.snapshot();
    assert!(!snap.enabled && snap.currents_a.iter().all(|&i| i == 0.0));
}

#[test]
fn corrupted_frames_are_rejected_and_counted() {
    let emu = emulator(2, FaultConfig::default(), 2);
    let mut raw = TcpStream::connect(emu.local_addr()).unwrap();
    raw.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let mut reader = BufReader::new(raw.try_clone().unwrap());
    let mut ask = |frame: &[u8]| {
        raw.write_all(frame).unwrap();
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        decode_reply(&line).unwrap()
    };
    assert!(matches!(
        ask(encode_request(0, &Request::Hello { session: 9 }).as_bytes()).1,
        Reply::Hello { n_channels: 2, .. }
    ));
    assert!(matches!(
        ask(encode_request(1, &Request::Enable(true)).as_bytes()).1,
        Reply::Status(_)
    ));
    // Flip one bit in the current: the checksum catches it and nothing is executed.
    let mut bad = encode_request(2, &Request::Set(vec![0.5, 0.25])).into_bytes();
    bad[8] ^= 0x04;
    assert_eq!(
        ask(&bad),
        (0, Reply::Nak(coilsys_hw::protocol::NakReason::Checksum))
    );
    // Garbage and a frame without a trailer are rejected too.
    assert!(matches!(ask(b"hello there\n").1, Reply::Nak(_)));
    assert!(matches!(ask(b"2 SET 2 0.5 0.25\n").1, Reply::Nak(_)));
    let snap = emu.snapshot();
    assert_eq!(snap.stats.frames_bad, 3);
    assert_eq!(snap.stats.applied_sets, 0);
    assert_eq!(snap.commanded_a, vec![0.0, 0.0]);
    // The intact frame with the same sequence number is then executed.
    assert!(matches!(
        ask(encode_request(2, &Request::Set(vec![0.5, 0.25])).as_bytes()).1,
        Reply::Status(_)
    ));
    assert_eq!(emu.snapshot().commanded_a, vec![0.5, 0.25]);
}

#[test]
fn damaged_dropped_and_delayed_replies_cost_no_command() {
    let faults = FaultConfig {
        drop_request_probability: 0.05,
        drop_reply_probability: 0.05,
        corrupt_reply_probability: 0.1,
        delay_probability: 0.05,
        delay_s: 0.01,
        disconnect_after_replies: None,
    };
    // Retries (20 ms each) must fit many times into the watchdog timeout (300 ms here), or the
    // device rightly disables itself while the host is still retrying.
    let emu = spawn_emulator(
        "127.0.0.1:0",
        EmulatorConfig {
            n_channels: 3,
            faults,
            seed: 3,
            watchdog_timeout_s: 0.3,
            ..EmulatorConfig::default()
        },
    )
    .unwrap();
    let mut d = client(&emu, 3);
    d.enable(true).unwrap();
    let mut sent_seqs = Vec::new();
    for k in 0..60 {
        let c = [k as f64 * 1e-3, -(k as f64) * 1e-3, 0.5];
        sent_seqs.push(d.next_seq());
        let st = d.apply(k as f64 * 1e-3, &c).unwrap();
        assert!(st.enabled, "watchdog tripped during retries at command {k}");
    }
    let link = d.link_stats();
    let snap = emu.snapshot();
    assert_eq!(
        snap.applied_seqs, sent_seqs,
        "each command executed once, in order"
    );
    assert_eq!(snap.stats.gaps, 0);
    assert!(
        link.bad_replies > 0,
        "corruption was injected and detected: {link:?}"
    );
    assert!(link.retransmits > 0, "{link:?}");
    assert!(
        snap.stats.duplicates > 0,
        "retransmits of executed frames were answered, not re-run"
    );
    // Bit for bit: the wire format round-trips every f64.
    assert_eq!(snap.commanded_a, vec![59.0 * 1e-3, -59.0 * 1e-3, 0.5]);
}

#[test]
fn killed_connection_drives_currents_to_zero_within_the_watchdog_timeout() {
    let emu = emulator(2, FaultConfig::default(), 4);
    let mut d = client(&emu, 2);
    d.enable(true).unwrap();
    d.apply(0.0, &[0.8, -0.8]).unwrap();
    assert!(wait_for(&emu, Duration::from_millis(500), |s| (s
        .currents_a[0]
        - 0.8)
        .abs()
        < 1e-6));
    emu.kill_connections();
    drop(d);
    // Bounded wait: zero well within 1 s, and the device says how long the silence was.
    assert!(wait_for(&emu, Duration::from_secs(1), |s| s
        .currents_a
        .iter()
        .all(|&i| i == 0.0)));
    let snap = emu.snapshot();
    assert!(!snap.enabled);
    assert_eq!(
        snap.faults & coilsys_hw::protocol::FAULT_WATCHDOG,
        coilsys_hw::protocol::FAULT_WATCHDOG
    );
    let delay = snap.last_watchdog_delay_s.unwrap();
    // Trips just after the 100 ms timeout: one 1 ms tick plus scheduling slack.
    assert!(
        delay > 0.1 && delay < 0.1 + 0.05,
        "tripped {delay} s after the last frame"
    );
}

#[test]
fn reconnect_resumes_without_duplicated_or_lost_commands() {
    let faults = FaultConfig {
        drop_reply_probability: 0.05,
        disconnect_after_replies: Some(7),
        ..FaultConfig::default()
    };
    let emu = emulator(2, faults, 5);
    let mut d = client(&emu, 2);
    d.enable(true).unwrap();
    let mut sent_seqs = Vec::new();
    for k in 0..50 {
        sent_seqs.push(d.next_seq());
        let st = d.apply(k as f64 * 1e-3, &[k as f64 * 0.01, 0.1]).unwrap();
        assert!(st.enabled);
        if k == 25 {
            // And once from the host side, as a pulled cable.
            d.drop_connection();
        }
    }
    let link = d.link_stats();
    assert!(link.reconnects >= 7, "{link:?}");
    let snap = emu.snapshot();
    assert_eq!(snap.applied_seqs, sent_seqs);
    assert_eq!(snap.stats.gaps, 0);
    assert_eq!(snap.commanded_a, vec![0.49, 0.1]);
}

#[test]
fn a_new_session_restarts_the_sequence() {
    let emu = emulator(1, FaultConfig::default(), 6);
    let mut a = client(&emu, 1);
    a.enable(true).unwrap();
    a.apply(0.0, &[0.1]).unwrap();
    drop(a);
    // A different session id: the device forgets the old numbering instead of refusing seq 1.
    let mut b = client(&emu, 1);
    b.apply(0.0, &[0.2]).unwrap();
    assert_eq!(emu.snapshot().commanded_a, vec![0.2]);
    assert_eq!(emu.snapshot().stats.stale, 0);
}

/// Kills the child process when the test ends, however it ends.
struct Reap(Child);

impl Drop for Reap {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_emulator_binary_speaks_the_protocol() {
    let child = Command::new(env!("CARGO_BIN_EXE_coil-device-emu"))
        .args([
            "--bind",
            "127.0.0.1:0",
            "--channels",
            "3",
            "--watchdog-ms",
            "80",
            "--run-for-s",
            "30",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut child = Reap(child);
    let mut out = BufReader::new(child.0.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap()
        .parse()
        .unwrap();
    let mut d = TcpDriver::connect(TcpDriverConfig::new(addr, 3)).unwrap();
    assert!(d.enable(true).unwrap().enabled);
    d.apply(0.0, &[0.3, 0.0, -0.3]).unwrap();
    std::thread::sleep(Duration::from_millis(20));
    let st = d.apply(0.02, &[0.3, 0.0, -0.3]).unwrap();
    assert!((st.measured_a[0] - 0.3).abs() < 1e-6 && (st.measured_a[2] + 0.3).abs() < 1e-6);
    // Silence past the 80 ms watchdog: the device disables itself.
    std::thread::sleep(Duration::from_millis(200));
    let st = d.device_status().unwrap();
    assert!(!st.enabled && st.measured_a.iter().all(|&i| i == 0.0));
    let mut rest = Vec::new();
    drop(d);
    let _ = child.0.kill();
    let _ = out.read_to_end(&mut rest);
}
