//! Wall time of `fdid analyze` over the 4400 s `benchmark` recording, beside the simulated
//! time (target: the whole run in under 1 s on the project's machine), split into the engine
//! loop and the rest (reading the recording, writing the estimates).
//!
//! Run with `cargo bench -p fdid --bench analyze`. The recording is generated first with the
//! simulator (release, about 4 s; not timed). The alarm thresholds are given (`σ` of the
//! fault-free estimates), so no calibration run is timed.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

use fdid::analyze::run::{AnalyzeOptions, analyze};
use synth::output::mcap::McapRunWriter;
use synth::scenario::builtin;
use synth::sim::Simulation;

const RUNS: usize = 3;
const TARGET_S: f64 = 1.0;

fn main() -> anyhow::Result<()> {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let scenario = builtin::resolve("benchmark")?;
    let dir = tempfile::tempdir()?;
    let input = dir.path().join("benchmark.mcap");
    let mut writer = McapRunWriter::new(BufWriter::new(File::create(&input)?), &scenario)?;
    let mut sim = Simulation::new(&scenario)?;
    while let Some(s) = sim.next_sample() {
        writer.write_sample(s)?;
    }
    writer.finish()?;

    let options = |out: Option<PathBuf>| AnalyzeOptions {
        input: input.clone(),
        model: root.join("examples/turbine-ts-model.toml"),
        gains: root.join("examples/turbine-gains.toml"),
        out,
        calibration: None,
        alarm_sigma: Some(vec![21.0, 0.012]),
        settling_s: 10.0,
        fault_filter_s: Some(1.0),
    };
    for (label, out) in [
        ("score only", None),
        (
            "with the estimates file",
            Some(dir.path().join("estimates.mcap")),
        ),
    ] {
        let mut wall = Vec::with_capacity(RUNS);
        let mut engine = Vec::with_capacity(RUNS);
        for _ in 0..RUNS {
            let started = Instant::now();
            let report = analyze(&options(out.clone()))?;
            wall.push(started.elapsed().as_secs_f64());
            engine.push(report.engine_s);
        }
        wall.sort_by(f64::total_cmp);
        engine.sort_by(f64::total_cmp);
        let (w, e) = (wall[RUNS / 2], engine[RUNS / 2]);
        println!(
            "fdid analyze, benchmark scenario ({:.0} s simulated), {label}: median of {RUNS} \
             {w:.3} s = {:.0}× real time (target < {TARGET_S} s: {}); engine loop {e:.3} s \
             ({:.0}× real time), reading/writing {:.3} s",
            scenario.duration_s,
            scenario.duration_s / w,
            if w < TARGET_S { "met" } else { "missed" },
            scenario.duration_s / e,
            w - e
        );
    }
    Ok(())
}
