//! Write throughput of the run writers (MCAP and CSV) on a real run, beside the simulation's
//! own speed on the same samples (the baseline: a writer slower than the simulation would
//! dominate `synth generate`). Figures only, nothing asserted: machines differ. The writers'
//! correctness is tested in `tests/output.rs`.
//!
//! Run with `cargo bench -p synth --bench write`.

use std::io::Cursor;
use std::time::Instant;

use synth::output::{CsvRunWriter, McapRunWriter};
use synth::record::Sample;
use synth::scenario::builtin;
use synth::sim::Simulation;

/// Simulated time written per measurement [s] (100 Hz).
const DURATION_S: f64 = 200.0;
/// Samples of a full 4400 s run, to say what a run costs.
const FULL_RUN: f64 = 440_000.0;
const RUNS: usize = 3;

/// Best of `RUNS` wall times of `f` [s], and what its last call returned.
fn best<T>(mut f: impl FnMut() -> anyhow::Result<T>) -> anyhow::Result<(f64, T)> {
    let mut times = Vec::with_capacity(RUNS);
    let mut last = None;
    for _ in 0..RUNS {
        let started = Instant::now();
        let out = f()?;
        times.push(started.elapsed().as_secs_f64());
        last = Some(out);
    }
    let time = times.into_iter().fold(f64::INFINITY, f64::min);
    let out = last.ok_or_else(|| anyhow::anyhow!("no run"))?;
    Ok((time, out))
}

fn main() -> anyhow::Result<()> {
    let mut scenario = builtin::resolve("thesis")?;
    scenario.duration_s = DURATION_S;

    let (sim_s, samples) = best(|| Ok(Simulation::new(&scenario)?.collect()))?;
    let n = samples.len() as f64;
    let (mcap_s, mcap) = best(|| {
        let mut w = McapRunWriter::new(Cursor::new(Vec::with_capacity(64 << 20)), &scenario)?;
        for s in &samples {
            w.write_sample(s)?;
        }
        Ok(w.finish()?.into_inner().len())
    })?;
    let (csv_s, csv) = best(|| {
        let mut w = CsvRunWriter::new(Vec::with_capacity(64 << 20), &scenario)?;
        for s in &samples {
            w.write_sample(s)?;
        }
        Ok(w.finish()?.len())
    })?;
    std::hint::black_box(samples.iter().map(|s: &Sample| s.time_s).sum::<f64>());

    println!(
        "run writers on {n:.0} samples of `thesis` ({DURATION_S:.0} s), best of {RUNS}; \
         per 4400 s run in brackets"
    );
    let line = |what: &str, s: f64, bytes: Option<usize>| {
        let size = bytes.map_or(String::new(), |b| {
            format!(", {b} bytes ({:.0} bytes/sample)", b as f64 / n)
        });
        println!(
            "  {what:<22} {s:>7.3} s  {:>9.0} samples/s  [{:>6.2} s]{size}",
            n / s,
            s * FULL_RUN / n
        );
    };
    line("simulation (baseline)", sim_s, None);
    line("MCAP writer", mcap_s, Some(mcap));
    line("CSV writer", csv_s, Some(csv));
    println!(
        "  MCAP costs {:.2}× the simulation, CSV {:.2}×",
        mcap_s / sim_s,
        csv_s / sim_s
    );
    Ok(())
}
