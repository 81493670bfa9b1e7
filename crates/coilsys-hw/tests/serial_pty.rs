//! End to end over a pseudo-terminal: the emulator on the master end, the `SerialDriver` on
//! the slave end opened by path, as it would open `/dev/ttyUSB0`. Run with
//! `cargo test -p coilsys-hw --features serial --test serial_pty`.
#![cfg(all(feature = "serial", target_os = "linux"))]
#![allow(clippy::unwrap_used)]

use std::cell::RefCell;
use std::io::{BufRead, BufReader, Write};
use std::time::{Duration, Instant};

use coilsys_hw::protocol::{
    FAULT_WATCHDOG, NakReason, Reply, Request, decode_reply, encode_request,
};
use coilsys_hw::{
    ChannelMap, EmulatorConfig, EmulatorHandle, EmulatorSnapshot, FaultConfig, SerialDriver,
    SerialDriverConfig, Transport,
};
use magnav_core::CoilDriver;
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, TestRunner};
use serialport::{SerialPort, TTYPort};

/// An emulator serving the master end of a fresh pty, the slave end kept open (so the master
/// never sees a hang-up between driver sessions) and its path.
struct Bench {
    emu: EmulatorHandle,
    _slave: TTYPort,
    path: String,
}

fn bench(config: EmulatorConfig) -> Bench {
    // The TCP side is unused here; it costs a loopback socket.
    let mut emu = coilsys_hw::spawn_emulator("127.0.0.1:0", config).unwrap();
    let (master, slave) = TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    emu.serve_stream(master).unwrap();
    Bench {
        emu,
        _slave: slave,
        path,
    }
}

fn emulator_config(n: usize, faults: FaultConfig, seed: u64) -> EmulatorConfig {
    EmulatorConfig {
        n_channels: n,
        faults,
        seed,
        ..EmulatorConfig::default()
    }
}

fn driver(b: &Bench, n: usize) -> SerialDriver {
    SerialDriver::open(SerialDriverConfig::new(b.path.clone(), n)).unwrap()
}

/// Waits (bounded) until `cond` holds on the emulator's state.
fn wait_for(
    emu: &EmulatorHandle,
    limit: Duration,
    cond: impl Fn(&EmulatorSnapshot) -> bool,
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
fn commands_round_trip_over_a_pty() {
    let b = bench(emulator_config(4, FaultConfig::default(), 11));
    let mut cfg = SerialDriverConfig::new(b.path.clone(), 4);
    cfg.link.channel_map = ChannelMap::new(vec![2, 0, 3, 1]).unwrap();
    let mut d = SerialDriver::open(cfg).unwrap();
    assert!(d.enable(true).unwrap().enabled);
    let coils = [0.125, -0.5, 0.75, 1e-3];
    d.apply(0.0, &coils).unwrap();
    assert_eq!(b.emu.snapshot().commanded_a, vec![-0.5, 1e-3, 0.125, 0.75]);
    // Many 1 ms time constants later the measured currents, in coil order, match.
    std::thread::sleep(Duration::from_millis(30));
    let st = d.apply(0.03, &coils).unwrap();
    for (m, c) in st.measured_a.iter().zip(coils) {
        assert!((m - c).abs() < 1e-9, "{m} vs {c}");
    }
    let stats = d.device_stats().unwrap();
    assert_eq!(stats.applied_sets, 2);
    // The resynchronising newline sent on open is not a bad frame.
    assert_eq!((stats.frames_bad, stats.duplicates, stats.gaps), (0, 0, 0));
    assert_eq!(d.link_stats().bad_replies, 0);
    d.emergency_stop().unwrap();
    let snap = b.emu.snapshot();
    assert!(!snap.enabled && snap.currents_a.iter().all(|&i| i == 0.0));
}

#[test]
fn corrupted_requests_are_rejected_and_counted() {
    let b = bench(emulator_config(2, FaultConfig::default(), 12));
    // The host side written by hand, to damage frames on their way to the device.
    let mut raw = serialport::new(b.path.as_str(), 115_200)
        .timeout(Duration::from_secs(2))
        .open_native()
        .unwrap();
    let mut reader = BufReader::new(raw.try_clone_native().unwrap());
    let mut ask = |frame: &[u8]| {
        raw.write_all(frame).unwrap();
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        decode_reply(&line).unwrap()
    };
    assert!(matches!(
        ask(encode_request(0, &Request::Hello { session: 3 }).as_bytes()).1,
        Reply::Hello { n_channels: 2, .. }
    ));
    assert!(matches!(
        ask(encode_request(1, &Request::Enable(true)).as_bytes()).1,
        Reply::Status(_)
    ));
    let mut bad = encode_request(2, &Request::Set(vec![0.5, 0.25])).into_bytes();
    bad[8] ^= 0x04;
    assert_eq!(ask(&bad), (0, Reply::Nak(NakReason::Checksum)));
    // Line noise glued to a good frame is one damaged line.
    let mut noisy = b"\x00\xff~".to_vec();
    noisy.extend_from_slice(encode_request(2, &Request::Set(vec![0.5, 0.25])).as_bytes());
    assert_eq!(ask(&noisy), (0, Reply::Nak(NakReason::Checksum)));
    let snap = b.emu.snapshot();
    assert_eq!(snap.stats.frames_bad, 2);
    assert_eq!(snap.stats.applied_sets, 0);
    assert_eq!(snap.commanded_a, vec![0.0, 0.0]);
    // Intact, with the same sequence number: executed once.
    assert!(matches!(
        ask(encode_request(2, &Request::Set(vec![0.5, 0.25])).as_bytes()).1,
        Reply::Status(_)
    ));
    assert_eq!(b.emu.snapshot().commanded_a, vec![0.5, 0.25]);
    assert_eq!(b.emu.snapshot().applied_seqs, vec![2]);
}

#[test]
fn regression_blank_line_is_ignored_not_nakked() {
    // SerialTransport sends "\n" on open to end a stale partial frame; were it answered with
    // `0 NAK checksum`, that NAK would be taken as the reply to HELLO and every open would
    // need a second attempt.
    let b = bench(emulator_config(1, FaultConfig::default(), 13));
    let mut raw = serialport::new(b.path.as_str(), 115_200)
        .timeout(Duration::from_secs(2))
        .open_native()
        .unwrap();
    let mut reader = BufReader::new(raw.try_clone_native().unwrap());
    raw.write_all(b"\n\r\n").unwrap();
    raw.write_all(encode_request(0, &Request::Hello { session: 1 }).as_bytes())
        .unwrap();
    let mut line = String::new();
    reader.read_line(&mut line).unwrap();
    assert!(matches!(
        decode_reply(&line).unwrap(),
        (0, Reply::Hello { .. })
    ));
    let stats = b.emu.snapshot().stats;
    assert_eq!((stats.frames_ok, stats.frames_bad), (1, 0));
}

#[test]
fn corrupted_and_dropped_replies_cost_no_command() {
    let faults = FaultConfig {
        drop_request_probability: 0.05,
        drop_reply_probability: 0.05,
        corrupt_reply_probability: 0.15,
        ..FaultConfig::default()
    };
    let b = bench(EmulatorConfig {
        watchdog_timeout_s: 0.5,
        ..emulator_config(3, faults, 14)
    });
    let mut d = driver(&b, 3);
    d.enable(true).unwrap();
    let mut sent_seqs = Vec::new();
    for k in 0..60 {
        let c = [k as f64 * 1e-3, -(k as f64) * 1e-3, 0.5];
        sent_seqs.push(d.next_seq());
        assert!(d.apply(k as f64 * 1e-3, &c).unwrap().enabled);
    }
    let link = d.link_stats();
    let snap = b.emu.snapshot();
    assert_eq!(snap.applied_seqs, sent_seqs, "each command once, in order");
    assert_eq!(snap.stats.gaps, 0);
    assert!(link.bad_replies > 0, "damaged replies detected: {link:?}");
    assert!(link.retransmits > 0, "{link:?}");
    assert!(
        snap.stats.duplicates > 0,
        "retransmits answered, not re-run"
    );
    assert_eq!(snap.commanded_a, vec![59.0 * 1e-3, -59.0 * 1e-3, 0.5]);
}

#[test]
fn watchdog_zeroes_currents_when_commands_stop() {
    let b = bench(emulator_config(2, FaultConfig::default(), 15));
    let mut d = driver(&b, 2);
    d.enable(true).unwrap();
    // Taken before the last frame leaves, so it is no later than the device's record of it.
    let silent_since = Instant::now();
    d.apply(0.0, &[0.8, -0.8]).unwrap();
    // From here the host is silent with the port still open: only the device's watchdog acts.
    assert!(wait_for(&b.emu, Duration::from_millis(500), |s| (s
        .currents_a[0]
        - 0.8)
        .abs()
        < 1e-6));
    assert!(wait_for(&b.emu, Duration::from_secs(1), |s| s
        .currents_a
        .iter()
        .all(|&i| i == 0.0)));
    assert!(silent_since.elapsed() >= Duration::from_millis(100));
    let snap = b.emu.snapshot();
    assert!(!snap.enabled);
    assert_eq!(snap.faults & FAULT_WATCHDOG, FAULT_WATCHDOG);
    let delay = snap.last_watchdog_delay_s.unwrap();
    assert!(
        delay > 0.1 && delay < 0.15,
        "tripped {delay} s after the last frame"
    );
    // The host sees it too, and re-enabling clears the latch.
    let st = d.device_status().unwrap();
    assert!(!st.enabled && st.faults & FAULT_WATCHDOG != 0);
    assert_eq!(d.enable(true).unwrap().faults, 0);
    drop(d);
}

#[test]
fn reopening_the_port_resumes_the_session() {
    let b = bench(emulator_config(2, FaultConfig::default(), 16));
    let mut d = driver(&b, 2);
    d.enable(true).unwrap();
    let mut sent_seqs = Vec::new();
    for k in 0..10 {
        sent_seqs.push(d.next_seq());
        d.apply(0.0, &[k as f64 * 0.1, 0.0]).unwrap();
        if k % 3 == 2 {
            // A pulled and replugged USB adapter: the port is closed and opened again by path
            // (which also shows the exclusive lock is released on close).
            d.drop_connection();
        }
    }
    assert_eq!(d.link_stats().reconnects, 3);
    let snap = b.emu.snapshot();
    assert_eq!(snap.applied_seqs, sent_seqs);
    assert_eq!(
        (snap.stats.gaps, snap.stats.stale, snap.stats.frames_bad),
        (0, 0, 0)
    );
    assert_eq!(snap.commanded_a, vec![0.9, 0.0]);
}

#[test]
fn the_port_is_locked_against_a_second_host() {
    let b = bench(emulator_config(1, FaultConfig::default(), 17));
    let _d = driver(&b, 1);
    // flock is refused even to root, so a second program cannot command the coils.
    assert!(SerialDriver::open(SerialDriverConfig::new(b.path.clone(), 1)).is_err());
}

#[test]
fn wire_time_follows_the_baud_rate() {
    let t = coilsys_hw::SerialTransport {
        path: String::new(),
        baud_rate: 115_200,
        exclusive: true,
    };
    // 8N1: ten bits a byte.
    assert!((t.byte_time_s() - 10.0 / 115_200.0).abs() < 1e-15);
    assert!(
        SerialDriver::open(SerialDriverConfig {
            baud_rate: 0,
            ..SerialDriverConfig::new("/dev/null", 1)
        })
        .is_err()
    );
}

#[test]
fn currents_cross_the_serial_line_bit_for_bit() {
    let b = bench(emulator_config(3, FaultConfig::default(), 18));
    let d = RefCell::new(driver(&b, 3));
    d.borrow_mut().enable(true).unwrap();
    let mut runner = TestRunner::new(ProptestConfig::with_cases(64));
    let current = prop_oneof![
        -2.0f64..2.0,
        any::<f64>().prop_filter("finite", |v| v.is_finite())
    ];
    runner
        .run(&proptest::collection::vec(current, 3), |c| {
            let mut d = d.borrow_mut();
            d.apply(0.0, &c).unwrap();
            prop_assert_eq!(b.emu.snapshot().commanded_a, c);
            Ok(())
        })
        .unwrap();
}

/// Kills the child process when the test ends, however it ends.
struct Reap(std::process::Child);

impl Drop for Reap {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_emulator_binary_serves_a_pty() {
    use std::process::{Command, Stdio};
    let child = Command::new(env!("CARGO_BIN_EXE_coil-device-emu"))
        .args([
            "--channels",
            "2",
            "--watchdog-ms",
            "80",
            "--pty",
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
    assert!(line.starts_with("listening on "), "{line}");
    line.clear();
    out.read_line(&mut line).unwrap();
    let path = line.trim().strip_prefix("serial on ").unwrap().to_owned();
    let mut d = SerialDriver::open(SerialDriverConfig::new(path, 2)).unwrap();
    assert!(d.enable(true).unwrap().enabled);
    d.apply(0.0, &[0.3, -0.3]).unwrap();
    std::thread::sleep(Duration::from_millis(20));
    let st = d.apply(0.02, &[0.3, -0.3]).unwrap();
    assert!((st.measured_a[0] - 0.3).abs() < 1e-6 && (st.measured_a[1] + 0.3).abs() < 1e-6);
    // Silence past the 80 ms watchdog: the device disables itself.
    std::thread::sleep(Duration::from_millis(200));
    let st = d.device_status().unwrap();
    assert!(!st.enabled && st.measured_a.iter().all(|&i| i == 0.0));
}
