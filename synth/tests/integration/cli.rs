//! The `synth` command line, end to end: output files, determinism, errors, interruption.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn synth(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_synth"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn generate(dir: &Path, file: &str, extra: &[&str]) -> Output {
    let out = dir.join(file);
    let mut args = vec!["generate", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    synth(&args)
}

/// Topic → message count of an MCAP file, read back with the `mcap` crate.
fn topic_counts(path: &Path) -> std::collections::BTreeMap<String, usize> {
    let bytes = std::fs::read(path).unwrap();
    let mut counts = std::collections::BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        *counts.entry(message.channel.topic.clone()).or_insert(0) += 1;
    }
    counts
}

#[test]
fn generate_writes_a_complete_mcap_and_prints_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let output = generate(
        dir.path(),
        "thesis.mcap",
        &["--scenario", "thesis", "--duration", "30"],
    );
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert!(stdout.contains("scenario   thesis"), "{stdout}");
    assert!(stdout.contains("real time"), "{stdout}");
    // Not a terminal: no progress indicator.
    assert!(
        output.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let mut counts = topic_counts(&dir.path().join("thesis.mcap"));
    assert_eq!(counts.remove("/faults/declared"), Some(1));
    let topics: Vec<_> = counts.keys().cloned().collect();
    assert_eq!(
        topics,
        [
            "/controller/commands",
            "/faults/truth",
            "/sensors/measured",
            "/truth/signals",
            "/truth/state"
        ]
    );
    assert!(counts.values().all(|&n| n == 3000), "{counts:?}");
    // Only the output file is left in the folder.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["thesis.mcap"]);
}

#[test]
fn csv_output_has_one_row_per_sample() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let output = generate(
        dir.path(),
        "run.mcap",
        &[
            "--scenario",
            "benchmark",
            "--duration",
            "5",
            "--csv",
            csv.to_str().unwrap(),
        ],
    );
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let columns = header.split(',').count();
    assert!(header.starts_with("time_s"), "{header}");
    let rows: Vec<_> = lines.collect();
    assert_eq!(rows.len(), 500);
    assert!(rows.iter().all(|r| r.split(',').count() == columns));
}

#[test]
fn the_same_seed_gives_byte_identical_files_and_another_seed_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let args = |seed: &'static str| {
        [
            "--scenario",
            "benchmark",
            "--duration",
            "20",
            "--seed",
            seed,
        ]
    };
    for (file, seed) in [("a.mcap", "3"), ("b.mcap", "3"), ("c.mcap", "4")] {
        let output = generate(dir.path(), file, &args(seed));
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
    let read = |f: &str| std::fs::read(dir.path().join(f)).unwrap();
    assert_eq!(read("a.mcap"), read("b.mcap"), "same seed, different bytes");
    assert_ne!(
        read("a.mcap"),
        read("c.mcap"),
        "different seeds, same bytes"
    );
}

#[test]
fn a_bad_scenario_file_is_reported_with_file_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.toml");
    std::fs::write(
        &file,
        "duration = 100\n[wind]\nkind = \"constant\"\nspeed = 12\n[[faults]]\nname = \"x\"\nkind = \"actuator_loss\"\ntarget = \"generator_torque\"\nstart = 10\nend = 20\nloss = 1.5\n",
    )
    .unwrap();
    let output = generate(
        dir.path(),
        "out.mcap",
        &["--scenario", file.to_str().unwrap()],
    );
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert!(stderr.contains("bad.toml:11:"), "{stderr}");
    assert!(stderr.contains("loss"), "{stderr}");
    assert!(!dir.path().join("out.mcap").exists());
}

#[test]
fn an_unknown_scenario_name_lists_the_built_ins() {
    let output = synth(&[
        "generate",
        "--scenario",
        "no-such-scenario",
        "--out",
        "/nonexistent/x.mcap",
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8(output.stderr).unwrap();
    for name in ["thesis", "benchmark", "fault-free", "drivetrain-stochastic"] {
        assert!(stderr.contains(name), "{stderr}");
    }
}

#[test]
fn an_interrupted_run_leaves_no_output_file() {
    for signal in ["INT", "KILL"] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run.mcap");
        let child = Command::new(env!("CARGO_BIN_EXE_synth"))
            .args([
                "generate",
                "--scenario",
                "benchmark",
                "--out",
                out.to_str().unwrap(),
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Wait until the run is writing (its temporary file exists), then signal it.
        let deadline = Instant::now() + Duration::from_secs(30);
        while std::fs::read_dir(dir.path()).unwrap().next().is_none() {
            assert!(Instant::now() < deadline, "synth never started writing");
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(300));
        let status = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
        let output = child.wait_with_output().unwrap();
        assert!(
            !output.status.success(),
            "SIG{signal}: the run was not interrupted"
        );
        assert!(!out.exists(), "SIG{signal} left {}", out.display());
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        if signal == "INT" {
            assert!(left.is_empty(), "SIGINT left {left:?}");
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert!(stderr.contains("interrupted"), "{stderr}");
        } else {
            // A killed process cannot clean up: what remains is marked as partial.
            assert!(
                left.iter().all(|name| name.contains(".partial")),
                "SIGKILL left {left:?}"
            );
        }
    }
}
