//! `vcan-probe`: how fast this machine runs a fixed piece of the simulator, for the vcan suite's
//! slowness factor (`tests/vcan/run.sh` runs it on the host and inside the VM).
//!
//! The work: the first [`SAMPLES`] samples of the built-in `fault-free` scenario (plant RK4,
//! wind, sensors, controller: pure CPU, no I/O), [`RUNS`] times. Prints the median time of one
//! run in milliseconds, alone on a line, so that a shell script can read it.

#![allow(clippy::print_stdout)]

use std::time::Instant;

use anyhow::{Context as _, Result};

/// Samples per run (10 s of simulated time at 100 Hz).
const SAMPLES: usize = 1000;
/// Runs; the median is printed.
const RUNS: usize = 5;

fn main() -> Result<()> {
    let scenario = synth::scenario::builtin::builtin("fault-free")
        .context("the built-in scenario `fault-free`")?
        .context("the built-in scenario `fault-free` does not load")?;
    let mut times_ms = Vec::with_capacity(RUNS);
    for _ in 0..RUNS {
        let mut sim = synth::sim::Simulation::new(&scenario)?;
        let start = Instant::now();
        for _ in 0..SAMPLES {
            if sim.next_sample().is_none() {
                break;
            }
        }
        times_ms.push(start.elapsed().as_secs_f64() * 1e3);
    }
    times_ms.sort_by(f64::total_cmp);
    let median = times_ms.get(RUNS / 2).copied().unwrap_or(f64::NAN);
    println!("{median:.1}");
    Ok(())
}
