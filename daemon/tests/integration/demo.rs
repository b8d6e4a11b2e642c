//! `fdid demo` through the binary: the virtual turbine and the daemon in one process, the
//! alarms on the terminal, the score, a finished MCAP log; and Ctrl-C ending it cleanly.

// Test helpers: a failed step is the test's failure.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead as _, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{fdid_binary, succeeds};

/// Per topic, the messages of the finished MCAP files in `dir` (each must have its summary).
fn topic_counts(dir: &Path) -> std::collections::BTreeMap<String, u64> {
    let mut counts = std::collections::BTreeMap::new();
    let mut files = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        assert_eq!(
            path.extension().and_then(|e| e.to_str()),
            Some("mcap"),
            "{} left unfinished",
            path.display()
        );
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes)
            .unwrap()
            .unwrap_or_else(|| panic!("{}: no summary", path.display()));
        let stats = summary.stats.unwrap();
        for (id, n) in stats.channel_message_counts {
            let topic = summary.channels[&id].topic.clone();
            *counts.entry(topic).or_insert(0) += n;
        }
        files += 1;
    }
    assert!(files > 0, "no log in {}", dir.display());
    counts
}

#[test]
fn demo_runs_the_benchmark_in_process_with_the_alarms_the_score_and_a_finished_log() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    // The benchmark's first 1200 s: fault 5 (both speed sensors m2, 1000–1100 s).
    let stdout = succeeds(
        fdid_binary()
            .args(["demo", "--duration", "1200", "--out"])
            .arg(&out),
    );
    eprintln!("{stdout}");

    // The alarms: the two faulty sensors isolated at the onset, cleared after the window, and
    // nothing else raised.
    let alarms = fdid_e2e::demo_output::alarm_lines(&stdout);
    for name in ["generator_speed_m2", "rotor_speed_m2"] {
        let raise = alarms
            .iter()
            .find(|(_, raised, n)| *raised && n == name)
            .unwrap_or_else(|| panic!("{name} not raised:\n{stdout}"));
        assert!((1000.0..1010.0).contains(&raise.0), "{raise:?}");
        let clear = alarms
            .iter()
            .find(|(_, raised, n)| !*raised && n == name)
            .unwrap_or_else(|| panic!("{name} not cleared:\n{stdout}"));
        assert!((1100.0..1120.0).contains(&clear.0), "{clear:?}");
    }
    assert!(
        alarms.iter().all(|(t, _, _)| (1000.0..1120.0).contains(t)),
        "an alarm outside the fault:\n{stdout}"
    );

    // The turbine ran on the daemon's replies throughout.
    assert!(
        stdout.contains("ran 120000 samples")
            && stdout.contains("the daemon's commands to 120000 samples")
            && stdout.contains(" 0 reply timeouts"),
        "{stdout}"
    );
    // The score table: the fault found and isolated (the `fdid analyze` table).
    let row = stdout
        .lines()
        .find(|l| l.starts_with("f5-generator-speed-m2-gain"))
        .unwrap_or_else(|| panic!("no score row:\n{stdout}"));
    assert!(row.contains(" yes "), "{row}");
    assert!(stdout.contains("no false alarm"), "{stdout}");

    // The daemon's log: finished files with every received frame (six input frames per
    // sample) and a step record per sample.
    assert!(!stdout.contains("dropped)"), "{stdout}");
    let counts = topic_counts(&out.join("log"));
    assert_eq!(counts["/can/rx"], 6 * 120_000, "{counts:?}");
    assert_eq!(counts["/diagnosis/state"], 120_000, "{counts:?}");
    assert!(counts["/can/tx"] >= 2 * 120_000, "{counts:?}");
    // The setup it wrote is a valid daemon configuration.
    let config = out.join("setup/examples/fdid.toml");
    succeeds(fdid_binary().args(["check", "--config"]).arg(&config));
    assert!(out.join("turbine.mcap").is_file());
}

#[test]
fn demo_ends_cleanly_on_ctrl_c_with_a_finished_log() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let mut child = Command::new(env!("CARGO_BIN_EXE_fdid"))
        .args(["demo", "--realtime", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the run to start (its header is out), let it run 2 s, then SIGINT.
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut header = String::new();
    while !header.starts_with("alarms") {
        header.clear();
        assert!(stdout.read_line(&mut header).unwrap() > 0, "no header");
    }
    std::thread::sleep(Duration::from_secs(2));
    let sent = Instant::now();
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut rest).unwrap();
    let status = child.wait().unwrap();
    let took = sent.elapsed();
    assert!(status.success(), "{status:?}\n{rest}");
    assert!(
        took < Duration::from_secs(10),
        "ended {took:?} after SIGINT"
    );
    assert!(rest.contains("interrupted at t = "), "{rest}");
    // What ran is in a finished log: its frames, six per sample.
    let counts = topic_counts(&out.join("log"));
    let samples = counts["/diagnosis/state"];
    assert!(samples >= 100, "{counts:?}");
    assert_eq!(counts["/can/rx"], 6 * samples, "{counts:?}");
}

/// The bank's verdicts (component, raised, time [s]) of a library demo run of the two-fault
/// scenario, every `drop_frame_every`-th sample losing a frame.
fn bank_verdicts(drop_frame_every: Option<u64>) -> (Vec<(String, bool, f64)>, u64) {
    let dir = tempfile::tempdir().unwrap();
    let scenario =
        synth::scenario::parse_scenario(crate::common::FAULTS_IN_FULL_LOAD, "faults.toml", None)
            .unwrap();
    let outcome = fdid::demo::run(
        &fdid::demo::DemoOptions {
            scenario,
            out_dir: dir.path().to_path_buf(),
            speed: None,
            drop_frame_every,
            iface: None,
        },
        &std::sync::atomic::AtomicBool::new(false),
        |_| {},
    )
    .unwrap();
    let verdicts = outcome
        .alarms
        .iter()
        .filter(|a| !a.name.starts_with("alarm "))
        .map(|a| (a.name.clone(), a.raised, a.time_s))
        .collect();
    (verdicts, outcome.counters.stale_ticks)
}

#[test]
fn a_lossy_bus_changes_no_verdict_of_the_diagnosis_bank() {
    // One sample in 25 loses a frame (its tick is cut by the clock, stale): the bank's models
    // move on through the stale samples as the plant does, so they raise nothing more and
    // isolate the two faults as without losses.
    let (lossless, none) = bank_verdicts(None);
    let (lossy, stale) = bank_verdicts(Some(25));
    assert_eq!(none, 0);
    assert!(stale >= 470, "{stale} stale ticks");
    let names = |v: &[(String, bool, f64)]| {
        v.iter()
            .map(|(n, r, _)| (n.clone(), *r))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        names(&lossy),
        names(&lossless),
        "lossy {lossy:?}\nlossless {lossless:?}"
    );
    for (a, b) in lossy.iter().zip(&lossless) {
        assert!((a.2 - b.2).abs() <= 0.5, "{a:?} against {b:?}");
    }
}
