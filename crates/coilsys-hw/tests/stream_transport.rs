//! The protocol session over a transport of the caller's own (Unix socket pairs), with the
//! emulator serving the other ends: no network, no serial port, default features.
#![cfg(unix)]
#![allow(clippy::unwrap_used)]

use std::os::unix::net::UnixStream;
use std::time::Duration;

use coilsys_hw::{
    EmulatorConfig, EmulatorHandle, FaultConfig, LinkConfig, ProtocolDriver, Transport,
    spawn_emulator,
};
use magnav_core::CoilDriver;

/// Every open makes a socket pair and gives one end to the emulator: a reconnect is a new
/// stream to the same device, as with TCP.
struct PairTransport {
    emu: EmulatorHandle,
    byte_time_s: f64,
    opened: u32,
}

impl Transport for PairTransport {
    type Stream = UnixStream;

    fn open(&mut self, _timeout: Duration) -> std::io::Result<UnixStream> {
        let (host, device) = UnixStream::pair()?;
        self.emu.serve_stream(device)?;
        self.opened += 1;
        Ok(host)
    }

    fn byte_time_s(&self) -> f64 {
        self.byte_time_s
    }

    fn describe(&self) -> String {
        "unix socket pair".into()
    }
}

fn transport(faults: FaultConfig, byte_time_s: f64) -> PairTransport {
    let emu = spawn_emulator(
        "127.0.0.1:0",
        EmulatorConfig {
            n_channels: 2,
            faults,
            seed: 21,
            ..EmulatorConfig::default()
        },
    )
    .unwrap();
    PairTransport {
        emu,
        byte_time_s,
        opened: 0,
    }
}

#[test]
fn any_byte_stream_carries_the_session_exactly_once() {
    let mut d =
        ProtocolDriver::connect_with(transport(FaultConfig::default(), 0.0), LinkConfig::new(2))
            .unwrap();
    d.enable(true).unwrap();
    let mut sent = Vec::new();
    for k in 0..6 {
        sent.push(d.next_seq());
        d.apply(0.0, &[0.1 * k as f64, -0.25]).unwrap();
        if k == 2 {
            d.drop_connection();
        }
    }
    assert_eq!(d.transport().opened, 2);
    assert_eq!(d.link_stats().reconnects, 1);
    let snap = d.transport().emu.snapshot();
    assert_eq!(snap.applied_seqs, sent);
    assert_eq!(snap.commanded_a, vec![0.5, -0.25]);
}

/// Replies come 50 ms late with a 20 ms reply timeout. Counted as wire time (a slow serial
/// line), the delay fits the budget and nothing is sent twice; without it (the same run's
/// baseline) every frame is retransmitted, though still executed once.
#[test]
fn wire_time_extends_the_reply_budget() {
    let slow = FaultConfig {
        delay_probability: 1.0,
        delay_s: 0.05,
        ..FaultConfig::default()
    };
    let run = |byte_time_s: f64| {
        let mut d = ProtocolDriver::connect_with(
            transport(FaultConfig::default(), byte_time_s),
            LinkConfig::new(2),
        )
        .unwrap();
        d.transport().emu.set_faults(slow);
        d.enable(true).unwrap();
        for _ in 0..2 {
            d.apply(0.0, &[0.2, 0.2]).unwrap();
        }
        let snap = d.transport().emu.snapshot();
        assert_eq!(snap.stats.applied_sets, 2, "executed once each either way");
        d.link_stats().retransmits
    };
    // 2 channels: a ~40-byte frame plus a reply bounded at 196 bytes, 250 us a byte: ~59 ms.
    assert_eq!(run(250e-6), 0);
    assert!(run(0.0) >= 3);
}
