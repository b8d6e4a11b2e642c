//! How long `fdid report` takes on a 4400 s log, beside its floor measured in the same run:
//! reading the log's files and decompressing every chunk without decoding a message (what any
//! reader of the log pays). Runs `fdid demo` on the benchmark scenario first (about half a
//! minute here) unless a demo folder is given:
//! `cargo run -p fdid --example report_speed [-- fdid-demo]`.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use fdid::report::{ReportOptions, generate};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn main() -> anyhow::Result<()> {
    let kept;
    let dir = match std::env::args_os().nth(1) {
        Some(d) => PathBuf::from(d),
        None => {
            kept = tempfile::tempdir()?;
            let out = kept.path().join("demo");
            eprintln!("running the 4400 s benchmark demo into {}", out.display());
            let scenario = synth::scenario::builtin::resolve("benchmark")?;
            fdid::demo::run(
                &fdid::demo::DemoOptions {
                    scenario,
                    out_dir: out.clone(),
                    speed: None,
                    drop_frame_every: None,
                    iface: None,
                },
                &AtomicBool::new(false),
                |_| {},
            )?;
            out
        }
    };
    let log = dir.join("log");
    let options = ReportOptions {
        log: log.clone(),
        recording: Some(dir.join("turbine.mcap")),
        config: Some(dir.join("setup/examples/fdid.toml")),
        out: dir.join("report-speed.html"),
    };
    let (mut report, mut floor) = (Vec::new(), Vec::new());
    let mut samples = 0;
    for _ in 0..3 {
        let started = Instant::now();
        let outcome = generate(&options)?;
        report.push(started.elapsed().as_secs_f64());
        samples = outcome.samples;
        let started = Instant::now();
        fdid::mcap_log::read::read_topics(&log, |_| false)?;
        floor.push(started.elapsed().as_secs_f64());
    }
    let (report, floor) = (median(report), median(floor));
    println!(
        "fdid report, {samples} samples ({:.0} s at 100 Hz): {report:.2} s (median of 3; \
         target 5 s); reading and decompressing the log alone: {floor:.2} s; ratio {:.2}",
        samples as f64 * 0.01,
        report / floor
    );
    Ok(())
}
