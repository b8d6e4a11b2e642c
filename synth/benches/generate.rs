//! Wall time of `synth generate --scenario benchmark` (4400 s simulated) beside the simulated
//! time. Target: at least 1000× faster than real time on the project's machine.
//!
//! Run with `cargo bench -p synth --bench generate`. It times the release binary end to end
//! (scenario parsing, simulation, MCAP writing, atomic rename), three times, and the simulation
//! alone in process, so that the share of the output is visible.

use std::process::Command;
use std::time::Instant;

use synth::scenario::builtin;
use synth::sim::Simulation;

const RUNS: usize = 3;
const TARGET_SPEEDUP: f64 = 1000.0;

fn main() -> anyhow::Result<()> {
    let scenario = builtin::resolve("benchmark")?;
    let simulated_s = scenario.duration_s;
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("benchmark.mcap");

    let mut wall = Vec::with_capacity(RUNS);
    for _ in 0..RUNS {
        let started = Instant::now();
        let status = Command::new(env!("CARGO_BIN_EXE_synth"))
            .args(["generate", "--scenario", "benchmark", "--quiet", "--out"])
            .arg(&out)
            .status()?;
        anyhow::ensure!(status.success(), "synth generate failed: {status}");
        wall.push(started.elapsed().as_secs_f64());
    }
    wall.sort_by(f64::total_cmp);
    let size_mb = std::fs::metadata(&out)?.len() as f64 / 1e6;

    let started = Instant::now();
    let mut sim = Simulation::new(&scenario)?;
    let mut checksum = 0.0;
    while let Some(sample) = sim.next_sample() {
        checksum += sample.signals.generator_power_w;
    }
    let sim_only = started.elapsed().as_secs_f64();
    std::hint::black_box(checksum);

    let best = wall[0];
    let median = wall[RUNS / 2];
    println!(
        "synth generate --scenario benchmark ({simulated_s:.0} s simulated, 100 Hz, {size_mb:.1} MB MCAP)"
    );
    println!(
        "  end to end, {RUNS} runs: best {best:.2} s, median {median:.2} s  →  {:.0}× real time (median {:.0}×); target ≥ {TARGET_SPEEDUP:.0}×",
        simulated_s / best,
        simulated_s / median
    );
    println!(
        "  simulation alone (no output): {sim_only:.2} s  →  {:.0}× real time",
        simulated_s / sim_only
    );
    println!(
        "  verdict: {}",
        if simulated_s / median >= TARGET_SPEEDUP {
            "target met"
        } else {
            "TARGET MISSED"
        }
    );
    Ok(())
}
