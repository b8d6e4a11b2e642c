//! Reads a daemon log (a file, or the folder of its rotated files) with
//! `fdid::mcap_log::read` and prints the messages per topic and the time it took:
//! `cargo run -p fdid --example read_log -- fdid-demo/log`.

use std::path::PathBuf;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let path: PathBuf = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .ok_or_else(|| anyhow::anyhow!("usage: read_log <file or folder>"))?;
    let started = Instant::now();
    let log = fdid::mcap_log::read(&path)?;
    let elapsed = started.elapsed();
    for (topic, n) in log.counts() {
        println!("{topic:24} {n:>10}");
    }
    println!(
        "{} file(s), {} unfinished, read in {:.2} s",
        log.files.len(),
        log.unfinished,
        elapsed.as_secs_f64()
    );
    Ok(())
}
