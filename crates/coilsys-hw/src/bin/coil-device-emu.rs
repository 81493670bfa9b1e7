//! `coil-device-emu`: a coil-device emulator speaking the magnav wire protocol over TCP.
//!
//! Prints `listening on ADDR` once bound, then serves until `--run-for-s` elapses (forever
//! without it). With the `serial` feature it also serves a serial port (`--serial PATH`,
//! `--baud`) or a fresh pseudo-terminal (`--pty`, Unix; prints `serial on PATH`, the path to
//! give `SerialDriver`). See `docs/hardware.md` for the protocol.

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use coilsys_hw::{EmulatorConfig, FaultConfig, spawn_emulator};

/// Emulates an N-channel coil driver with L/R dynamics, a watchdog and injectable faults.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Address to listen on (port 0: any free port).
    #[arg(long, default_value = "127.0.0.1:0")]
    bind: String,
    /// Number of channels.
    #[arg(long, default_value_t = 4)]
    channels: usize,
    /// Current time constant L/R, ms.
    #[arg(long, default_value_t = 1.0)]
    tau_ms: f64,
    /// Channel resistance, ohm.
    #[arg(long, default_value_t = 1.0)]
    resistance_ohm: f64,
    /// Watchdog timeout, ms.
    #[arg(long, default_value_t = 100.0)]
    watchdog_ms: f64,
    /// Probability of ignoring a received frame.
    #[arg(long, default_value_t = 0.0)]
    drop_requests: f64,
    /// Probability of not sending a reply.
    #[arg(long, default_value_t = 0.0)]
    drop_replies: f64,
    /// Probability of damaging a reply.
    #[arg(long, default_value_t = 0.0)]
    corrupt: f64,
    /// Probability of delaying a reply by `--delay-ms`.
    #[arg(long, default_value_t = 0.0)]
    delay_probability: f64,
    /// Reply delay, ms.
    #[arg(long, default_value_t = 0.0)]
    delay_ms: f64,
    /// Close each connection after this many replies.
    #[arg(long)]
    disconnect_after: Option<u64>,
    /// Seed of the fault injection.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Exit after this many seconds.
    #[arg(long)]
    run_for_s: Option<f64>,
    /// Also serve this serial port (8N1, no flow control).
    #[cfg(feature = "serial")]
    #[arg(long)]
    serial: Option<String>,
    /// Baud rate of `--serial`.
    #[cfg(feature = "serial")]
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
    /// Also serve a new pseudo-terminal and print `serial on PATH`.
    #[cfg(all(feature = "serial", unix))]
    #[arg(long)]
    pty: bool,
}

fn main() -> ExitCode {
    match serve(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn serve(args: &Args) -> std::io::Result<()> {
    let config = EmulatorConfig {
        n_channels: args.channels,
        tau_s: args.tau_ms * 1e-3,
        resistance_ohm: args.resistance_ohm,
        thermal: None,
        watchdog_timeout_s: args.watchdog_ms * 1e-3,
        tick_s: 1e-3,
        faults: FaultConfig {
            drop_request_probability: args.drop_requests,
            drop_reply_probability: args.drop_replies,
            corrupt_reply_probability: args.corrupt,
            delay_probability: args.delay_probability,
            delay_s: args.delay_ms * 1e-3,
            disconnect_after_replies: args.disconnect_after,
        },
        seed: args.seed,
    };
    #[allow(unused_mut)] // mutated only with the serial feature
    let mut handle = spawn_emulator(args.bind.as_str(), config)?;
    let mut out = std::io::stdout();
    writeln!(out, "listening on {}", handle.local_addr())?;
    #[cfg(feature = "serial")]
    if let Some(path) = &args.serial {
        use serialport::{DataBits, FlowControl, Parity, StopBits};
        let port = serialport::new(path.as_str(), args.baud)
            .data_bits(DataBits::Eight)
            .parity(Parity::None)
            .stop_bits(StopBits::One)
            .flow_control(FlowControl::None)
            .open()
            .map_err(std::io::Error::from)?;
        handle.serve_stream(port)?;
        writeln!(out, "serial on {path} at {} baud", args.baud)?;
    }
    // Held to the end: while the slave end is open the master never reads a hang-up.
    #[cfg(all(feature = "serial", unix))]
    let _pty_slave = if args.pty {
        use serialport::SerialPort;
        let (master, slave) = serialport::TTYPort::pair().map_err(std::io::Error::from)?;
        let path = slave.name().unwrap_or_default();
        handle.serve_stream(master)?;
        writeln!(out, "serial on {path}")?;
        Some(slave)
    } else {
        None
    };
    out.flush()?;
    let start = Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(20));
        if args
            .run_for_s
            .is_some_and(|s| start.elapsed().as_secs_f64() >= s)
        {
            break;
        }
    }
    let s = handle.snapshot().stats;
    writeln!(
        out,
        "frames ok {} bad {} duplicates {} applied {} watchdog trips {}",
        s.frames_ok, s.frames_bad, s.duplicates, s.applied_sets, s.watchdog_trips
    )?;
    handle.shutdown();
    Ok(())
}
