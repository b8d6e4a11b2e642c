//! `fdid analyze` on the daemon's own MCAP log: the daemon re-run on the frames it received
//! gives back its estimates, alarms, diagnosis and replies sample for sample; with other
//! thresholds it says something else on the same traffic.

// Test helpers: a failed step is the test's failure.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use fdid::analyze::daemon_log::{ReplayOptions, replay};
use fdid::demo::{DemoOptions, run};

use crate::common::{FAULTS_IN_FULL_LOAD, fdid_binary, succeeds};

/// Id of `Fdid_Heartbeat` (its frames carry the uptime and are not re-run).
const HEARTBEAT_ID: u32 = 529;

/// What a log says, topic by topic, in order: every numeric record (sample, log time and
/// every value, bit for bit), each frame sent (id, payload, time; the heartbeat left out),
/// each event but the log writer's own.
#[derive(Debug, Default, PartialEq)]
struct LogContent {
    numbers: BTreeMap<String, Vec<(u64, u64, Vec<u64>)>>,
    sent: Vec<(u32, u64, Vec<u8>)>,
    received: u64,
    events: Vec<String>,
}

fn read_log(dir: &Path) -> LogContent {
    let log = fdid::mcap_log::read::read(dir).unwrap();
    assert!(!log.files.is_empty(), "no log in {}", dir.display());
    let mut content = LogContent {
        received: log.rx.len() as u64,
        ..LogContent::default()
    };
    for t in &log.topics {
        let rows = (0..t.len())
            .map(|k| {
                let bits = t.row(k).unwrap().iter().map(|v| v.to_bits()).collect();
                (t.samples[k], t.log_times[k], bits)
            })
            .collect();
        content.numbers.insert(t.topic.clone(), rows);
    }
    content.sent = log
        .tx
        .iter()
        .filter(|r| r.frame.id != HEARTBEAT_ID)
        .map(|r| (r.frame.id, r.time_ns, r.frame.payload().to_vec()))
        .collect();
    content.events = log
        .events
        .iter()
        .filter(|e| !e.name.starts_with("log"))
        .map(|e| format!("{} {}: {}", e.time_ns, e.name, e.message))
        .collect();
    content
}

/// Runs the demo on the test scenario (every `drop_frame_every`-th sample losing a frame)
/// into `out`; returns its configuration.
fn demo(out: &Path, drop_frame_every: Option<u64>) -> PathBuf {
    let scenario =
        synth::scenario::parse_scenario(FAULTS_IN_FULL_LOAD, "replay-test.toml", None).unwrap();
    let outcome = run(
        &DemoOptions {
            scenario,
            out_dir: out.to_path_buf(),
            speed: None,
            drop_frame_every,
            iface: None,
        },
        &AtomicBool::new(false),
        |_| {},
    )
    .unwrap();
    assert!(outcome.log.is_complete(), "{:?}", outcome.log);
    outcome.config
}

fn assert_same(daemon: &LogContent, rerun: &LogContent) {
    assert_eq!(daemon.received, rerun.received);
    assert_eq!(
        daemon.numbers.keys().collect::<Vec<_>>(),
        rerun.numbers.keys().collect::<Vec<_>>()
    );
    for (topic, records) in &daemon.numbers {
        let again = &rerun.numbers[topic];
        assert_eq!(records.len(), again.len(), "{topic}");
        if let Some(k) = (0..records.len()).find(|&k| records[k] != again[k]) {
            panic!(
                "{topic}, record {k}:\n daemon  {:?}\n re-run  {:?}",
                records[k], again[k]
            );
        }
    }
    assert_eq!(daemon.sent.len(), rerun.sent.len());
    if let Some(k) = (0..daemon.sent.len()).find(|&k| daemon.sent[k] != rerun.sent[k]) {
        panic!(
            "frame sent {k}: daemon {:?}, re-run {:?}",
            daemon.sent[k], rerun.sent[k]
        );
    }
    assert_eq!(daemon.events, rerun.events);
}

#[test]
fn analyze_re_runs_a_daemon_log_to_the_daemons_own_estimates_alarms_and_replies() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let config = demo(&out, None);
    // A log file is told from a recording by the records before its first chunk.
    let log_files = fdid::mcap_log::read::log_files(&out.join("log")).unwrap();
    assert!(
        log_files
            .iter()
            .all(|f| fdid::mcap_log::read::names_frames(f))
    );
    assert!(!fdid::mcap_log::read::names_frames(
        &out.join("turbine.mcap")
    ));
    let rerun_dir = dir.path().join("rerun");
    let stdout = succeeds(
        fdid_binary()
            .args(["analyze", "--input"])
            .arg(out.join("log"))
            .arg("--config")
            .arg(&config)
            .arg("--out")
            .arg(&rerun_dir),
    );
    eprintln!("{stdout}");
    assert!(stdout.contains("72000 received frames"), "{stdout}");
    assert!(stdout.contains("12000 steps (0 by the clock"), "{stdout}");
    // The verdicts the test scenario must give, printed by the re-run as the demo does.
    assert!(stdout.contains("RAISED   pitch1_m1"), "{stdout}");
    assert!(stdout.contains("RAISED   alarm"), "{stdout}");

    let daemon = read_log(&out.join("log"));
    let rerun = read_log(&rerun_dir);
    assert_eq!(daemon.received, 72_000);
    assert_eq!(daemon.numbers["/inputs"].len(), 12_000);
    assert!(
        daemon.events.iter().any(|e| e.contains("alarm")),
        "{:?}",
        daemon.events
    );
    assert_same(&daemon, &rerun);
}

#[test]
fn a_re_run_cuts_the_ticks_of_lost_frames_where_the_daemon_did() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    // One sample in 25 loses a frame: 480 ticks cut at their deadline by the clock.
    let config = demo(&out, Some(25));
    let rerun_dir = dir.path().join("rerun");
    let outcome = replay(&ReplayOptions {
        input: out.join("log"),
        config: config.clone(),
        out_dir: Some(rerun_dir.clone()),
    })
    .unwrap();
    assert!(outcome.clock_steps >= 470, "{outcome:?}");
    assert_eq!(outcome.clock_steps_not_taken, 0, "{outcome:?}");
    assert_eq!(outcome.counters.stale_ticks, outcome.clock_steps);
    assert_same(&read_log(&out.join("log")), &read_log(&rerun_dir));

    // Other thresholds on the same traffic: alarm σ a hundred times larger keep the observer's
    // alarms down, and the re-run says so.
    let text = std::fs::read_to_string(&config).unwrap();
    let (head, tail) = text.split_once("[alarms]").unwrap();
    let sigma_line = tail
        .lines()
        .find(|l| l.trim_start().starts_with("sigma"))
        .unwrap();
    let values: Vec<f64> = sigma_line
        .split_once('[')
        .unwrap()
        .1
        .split(']')
        .next()
        .unwrap()
        .split(',')
        .map(|v| v.trim().parse::<f64>().unwrap() * 100.0)
        .collect();
    let wider = format!(
        "sigma = [{}]",
        values
            .iter()
            .map(f64::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    );
    let other = config.with_file_name("wider-alarms.toml");
    std::fs::write(
        &other,
        format!("{head}[alarms]{}", tail.replacen(sigma_line, &wider, 1)),
    )
    .unwrap();
    let retuned = replay(&ReplayOptions {
        input: out.join("log"),
        config: other,
        out_dir: None,
    })
    .unwrap();
    let observer_alarms = |o: &fdid::analyze::daemon_log::ReplayOutcome| {
        o.alarms
            .iter()
            .filter(|a| a.raised && a.name.starts_with("alarm"))
            .count()
    };
    assert!(observer_alarms(&outcome) > 0, "{:?}", outcome.alarms);
    assert_eq!(observer_alarms(&retuned), 0, "{:?}", retuned.alarms);
}
