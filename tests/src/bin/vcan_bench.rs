//! `vcan-bench`: latency and throughput of `fdid run` on a real vcan0, side by side with a
//! minimal echo program (`can-echo`) as the baseline, in the same run (issue 6, point 5).
//!
//! 1. Latency: samples of the steady fixture at 100 Hz; from the write of a sample's last
//!    input frame (the one that completes it) to the arrival of `Fdid_Commands` of that
//!    sample; p50, p99 and max.
//! 2. The same for `can-echo`, which reads every frame and answers the one that completes a
//!    sample: from the write of that frame to the arrival of its echo.
//! 3. Throughput: the input rate raised step by step (a fresh daemon per step, 2 s each); a
//!    rate is sustained without drops when every frame sent was received and logged and every
//!    sample was answered (a sample cut by a stall of the emulated CPU gives one step more:
//!    shown, not a drop).
//!
//! Prints the figures and the ratios daemon/baseline. Run by `tests/vcan/run.sh` after the
//! tests, with the same environment (`FDID_BIN`, `CAN_ECHO_BIN`, `VCAN_FIXTURES`).

#![allow(clippy::print_stdout)]

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use fdid_e2e::vcan::{BusFrame, COMMANDS_ID, CanBus, Daemon, Env, VM_BUS, candump_samples, signal};

/// Samples per latency run (15 s at 100 Hz).
const LATENCY_SAMPLES: usize = 1500;
/// Input rates tried for the throughput [frames/s].
const RATES: [u32; 6] = [2_000, 4_000, 8_000, 12_000, 16_000, 24_000];
/// Target of issue 6: sustained input rate [frames/s].
const TARGET_RATE: u32 = 8_000;
/// Target of issue 6: p99 latency ratio daemon/baseline.
const TARGET_RATIO: f64 = 1.5;

struct Percentiles {
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
    missing: usize,
}

fn percentiles(mut us: Vec<f64>, expected: usize) -> Percentiles {
    us.sort_by(f64::total_cmp);
    let at = |q: f64| {
        if us.is_empty() {
            f64::NAN
        } else {
            us[((us.len() - 1) as f64 * q).round() as usize]
        }
    };
    Percentiles {
        p50_us: at(0.5),
        p99_us: at(0.99),
        max_us: us.last().copied().unwrap_or(f64::NAN),
        missing: expected - us.len(),
    }
}

/// Sends each sample at 100 Hz and measures, per sample, the time from the write of its last
/// frame to the first frame with `reply_id` after it.
fn latency(iface: &str, samples: &[Vec<BusFrame>], reply_id: u32) -> Result<Percentiles> {
    let tx = CanBus::open(iface)?;
    let rx = CanBus::open(iface)?;
    rx.receive_only(&[reply_id])?;
    while rx.recv_timeout(Duration::from_millis(50))?.is_some() {}
    let start = Instant::now();
    let mut us = Vec::with_capacity(samples.len());
    for (k, sample) in samples.iter().enumerate() {
        let due = start + Duration::from_millis(10 * k as u64);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let Some((last, first)) = sample.split_last() else {
            continue;
        };
        for f in first {
            tx.send(f)?;
        }
        let sent = Instant::now();
        tx.send(last)?;
        if rx.recv_timeout(Duration::from_millis(100))?.is_some() {
            us.push(sent.elapsed().as_secs_f64() * 1e6);
        }
    }
    Ok(percentiles(us, samples.len()))
}

/// One throughput step: a fresh daemon, `rate` input frames/s for 2 s. Returns whether every
/// frame was received and logged and every sample stepped, with the figures.
fn throughput_step(env: &Env, samples: &[Vec<BusFrame>], rate: u32) -> Result<(bool, String)> {
    let dir = tempfile::Builder::new().prefix("vcan-bench-").tempdir()?;
    let mut daemon = Daemon::start(env, dir.path(), VM_BUS).map_err(anyhow::Error::msg)?;
    let rx = CanBus::open(&env.iface)?;
    rx.receive_only(&[COMMANDS_ID])?;
    let tx = CanBus::open(&env.iface)?;
    let per_sample = samples.first().map_or(6, Vec::len).max(1);
    let samples_per_s = f64::from(rate) / per_sample as f64;
    let n = (2.0 * samples_per_s) as usize;
    let start = Instant::now();
    let mut frames = 0_u64;
    let mut outputs = 0_u64;
    for (k, sample) in samples.iter().cycle().take(n).enumerate() {
        let due = start + Duration::from_secs_f64(k as f64 / samples_per_s);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        for f in sample {
            tx.send(f)?;
            frames += 1;
        }
        while rx.recv_timeout(Duration::ZERO)?.is_some() {
            outputs += 1;
        }
    }
    let achieved = frames as f64 / start.elapsed().as_secs_f64();
    while rx.recv_timeout(Duration::from_millis(300))?.is_some() {
        outputs += 1;
    }
    let code = daemon.terminate().map_err(anyhow::Error::msg)?;
    let summary = daemon
        .stopped_summary()
        .context("the daemon's `stopped:` line")?;
    // No drop: every frame received and logged, every sample answered. A sample that a stall
    // of the emulated CPU cut at its tick deadline gives one step more (counted, not a drop).
    let ok = code == Some(0)
        && summary.frames_received == frames
        && summary.log_dropped == 0
        && summary.steps >= n as u64
        && outputs >= n as u64;
    Ok((
        ok,
        format!(
            "{rate:>6} frames/s asked, {achieved:>7.0} sent: received {}/{frames}, log drops {}, \
             steps {} and outputs {outputs} for {n} samples → {}",
            summary.frames_received,
            summary.log_dropped,
            summary.steps,
            if ok { "sustained" } else { "NOT sustained" }
        ),
    ))
}

fn main() -> Result<()> {
    let env = Env::get()?;
    let samples = candump_samples(&env.fixtures.join("steady.log")).map_err(anyhow::Error::msg)?;
    if samples.len() < LATENCY_SAMPLES {
        bail!("the steady fixture has {} samples", samples.len());
    }
    let latency_samples = &samples[..LATENCY_SAMPLES];
    println!(
        "vcan-bench on {}: {LATENCY_SAMPLES} samples at 100 Hz per latency run",
        env.iface
    );

    let dir = tempfile::Builder::new().prefix("vcan-bench-").tempdir()?;
    let mut daemon = Daemon::start(&env, dir.path(), VM_BUS).map_err(anyhow::Error::msg)?;
    let fdid = latency(&env.iface, latency_samples, COMMANDS_ID)?;
    daemon.terminate().map_err(anyhow::Error::msg)?;

    // The echo reads every frame and answers the one that completes a sample, as the daemon.
    let last_id = latency_samples[0].last().map_or(0, |f| f.id);
    let mut echo = Command::new(&env.echo)
        .arg(&env.iface)
        .arg(format!("{last_id:x}"))
        .stdin(Stdio::null())
        .spawn()
        .with_context(|| env.echo.display().to_string())?;
    std::thread::sleep(Duration::from_millis(300));
    let baseline = latency(&env.iface, latency_samples, (last_id + 0x300) & 0x7ff);
    let _ = signal(echo.id(), "TERM");
    let _ = echo.wait();
    let baseline = baseline?;

    println!("latency, last input frame of sample k → its output [µs]:");
    println!("                       p50       p99       max   missing");
    for (name, p) in [("fdid run", &fdid), ("can-echo (baseline)", &baseline)] {
        println!(
            "  {name:<20}{:>6.0}    {:>6.0}    {:>6.0}   {:>4}",
            p.p50_us, p.p99_us, p.max_us, p.missing
        );
    }
    let ratio = fdid.p99_us / baseline.p99_us;
    println!(
        "  ratio daemon/baseline: p50 {:.2}, p99 {ratio:.2}, max {:.2} (target p99 ≤ {TARGET_RATIO}: {})",
        fdid.p50_us / baseline.p50_us,
        fdid.max_us / baseline.max_us,
        if ratio <= TARGET_RATIO {
            "met"
        } else {
            "MISSED"
        }
    );

    println!("throughput, a fresh daemon per rate, 2 s each:");
    // The highest rate sustained with every lower one sustained too; two failures in a row
    // end the ramp.
    let (mut highest, mut failures, mut all_below) = (0, 0, true);
    for rate in RATES {
        let (ok, line) = throughput_step(&env, &samples, rate)?;
        println!("  {line}");
        if ok && all_below {
            highest = rate;
        }
        all_below &= ok;
        failures = if ok { 0 } else { failures + 1 };
        if failures == 2 {
            break;
        }
    }
    println!(
        "  highest sustained: {highest} frames/s (target {TARGET_RATE}: {})",
        if highest >= TARGET_RATE {
            "met"
        } else {
            "MISSED"
        }
    );
    Ok(())
}
