//! The daemon's per-sample path (decode the input frames, assemble the tick, step the engine,
//! encode the output frames, heartbeat) allocates nothing after start-up: a counting global
//! allocator over 2000 samples of a simulated run, including stale and malformed inputs.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use fdid::bus::CanFrame;
use fdid::config::Config;
use fdid::run::{Core, Setup};
use fdid_dbc::Dbc;
use fdid_e2e::alloc::{Counting, allocations_in};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn daemon_sample_path_allocates_nothing() {
    let root = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fdid.toml");
    std::fs::write(
        &path,
        format!(
            "[files]\ndbc = \"{}\"\nmodel = \"{}\"\ngains = \"{}\"\n[alarms]\nsigma = [21.0, 0.012]\n[log]\ndir = \"{}\"\n",
            root.join("dbc/turbine.dbc").display(),
            root.join("examples/turbine-ts-model.toml").display(),
            root.join("examples/turbine-gains.toml").display(),
            dir.path().display()
        ),
    )
    .unwrap();
    let config = Config::load(&path).unwrap();
    let dbc = Dbc::load(&config.files.dbc).unwrap();
    let mut core = Core::new(Setup::load(config.clone()).unwrap()).unwrap();

    // Frames of 2000 samples of a plausible operating point, built before counting.
    let messages: Vec<&fdid_dbc::Message> = config
        .inputs
        .values()
        .map(|r| dbc.message(&r.message).unwrap())
        .fold(Vec::new(), |mut v, m| {
            if !v.iter().any(|x: &&fdid_dbc::Message| x.id == m.id) {
                v.push(m);
            }
            v
        });
    let mut frames = Vec::new();
    for k in 0..2000_u64 {
        for m in &messages {
            let values: Vec<f64> = m
                .signals()
                .iter()
                .map(|s| match s.name.as_str() {
                    "wind_speed" => 12.0 + (k as f64 * 0.01).sin(),
                    n if n.starts_with("rotor_speed") => 1.6,
                    n if n.starts_with("generator_speed") => 153.0,
                    "generator_torque" | "generator_torque_ref" => 30_000.0,
                    "generator_power" => 4.6e6,
                    _ => 2.0,
                })
                .collect();
            let mut data = [0_u8; 8];
            let dlc = m.encode(&values, (k % 16) as u8, &mut data).unwrap();
            let mut f = CanFrame::data(m.id, &data[..dlc]);
            if k % 101 == 0 {
                f.data[7] ^= 1; // a bad checksum now and then
            }
            frames.push((k, f));
        }
    }
    let mut out = Vec::with_capacity(16);
    // Start-up: the first samples fill the report and the buffers.
    for (k, f) in frames.iter().take(60) {
        core.on_frame(f, k * 10_000_000);
        out.extend(core.take_output());
        out.clear();
    }
    let mut steps = 0;
    let count = allocations_in(|| {
        for (i, (k, f)) in frames.iter().enumerate().skip(60) {
            if core.on_frame(f, k * 10_000_000 + 1) {
                steps += 1;
            }
            // After a sample's last frame: the clock (cuts a tick short of a bad frame), and a
            // heartbeat every 10 samples.
            if i % messages.len() == messages.len() - 1 {
                if core.on_clock(k * 10_000_000 + 6_000_000) {
                    steps += 1;
                }
                if k % 10 == 0 {
                    core.on_heartbeat(k * 10_000_000);
                }
            }
            out.extend(core.take_output());
            out.clear();
        }
    });
    println!("{count} allocations in {steps} steps");
    assert!(steps > 1900, "{steps}");
    assert!(core.counters().malformed > 10);
    assert_eq!(count, 0, "the sample path allocated");
    // The counter works.
    assert_eq!(
        allocations_in(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(8)))),
        1
    );
}
