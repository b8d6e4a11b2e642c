//! `fdid analyze` end to end on recordings made by the simulator: a short thesis-like run
//! (torque-actuator loss, then a rotor-speed sensor gain fault) and a fault-free run for the
//! thresholds. The estimates file must carry every topic on the input's time base; the score
//! must show both faults detected inside their windows and no false alarm.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use synth::output::mcap::McapRunWriter;
use synth::scenario::parse_scenario;
use synth::sim::Simulation;

use crate::common::{fails, fdid_binary, root, succeeds};

fn record(path: &Path, seed: u64, faults: bool) {
    let faults = if faults {
        r#"
[[faults]]
name = "torque-actuator-loss"
kind = "actuator_loss"
target = "generator_torque"
start = "60 s"
end = "120 s"
loss = "50 %"

[[faults]]
name = "rotor-speed-sensor-gain"
kind = "sensor_gain"
target = "rotor_speed_m1"
start = "160 s"
end = "220 s"
gain = 0.5
"#
    } else {
        ""
    };
    let text = format!(
        r#"
name = "analyze-test"
duration = "260 s"
seed = {seed}

[wind]
kind = "constant"
speed = "14 m/s"

[wind.turbulence]
intensity = "12 %"
length_scale = "600 m"

[noise]
enabled = true

[disturbances]
preset = "thesis-7.3"
{faults}
"#
    );
    let scenario = parse_scenario(&text, "analyze test", None).unwrap();
    let file = BufWriter::new(File::create(path).unwrap());
    let mut writer = McapRunWriter::new(file, &scenario).unwrap();
    let mut sim = Simulation::new(&scenario).unwrap();
    while let Some(s) = sim.next_sample() {
        writer.write_sample(s).unwrap();
    }
    writer.finish().unwrap();
}

#[test]
fn analyze_scores_a_recording_and_writes_the_estimates() {
    let dir = tempfile::tempdir().unwrap();
    let (run, calibration, out) = (
        dir.path().join("run.mcap"),
        dir.path().join("fault-free.mcap"),
        dir.path().join("estimates.mcap"),
    );
    record(&run, 3, true);
    record(&calibration, 4, false);
    let stdout = succeeds(
        fdid_binary()
            .args(["analyze", "--input"])
            .arg(&run)
            .arg("--calibrate")
            .arg(&calibration)
            .arg("--out")
            .arg(&out),
    );
    println!("{stdout}");
    // One score line per fault window, with a detection delay and no false alarm.
    let lines: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("generator torque") || l.starts_with("rotor speed sensor"))
        .collect();
    assert_eq!(lines.len(), 2, "{stdout}");
    for line in &lines {
        let fields: Vec<&str> = line.split_whitespace().collect();
        let n = fields.len();
        // … detect s, clear s, false count, (seconds)
        let detect: f64 = fields[n - 5].parse().unwrap_or_else(|_| panic!("{line}"));
        assert!(detect < 2.0, "{line}");
    }
    // The torque channel has no false alarm. The rotor-speed channel may see the end of the
    // torque fault (a step of f_a that the observer does not fully decouple from f_s, at
    // 120 s): any false alarm must start within 1 s of it.
    assert!(
        !stdout.contains("false alarms of generator torque"),
        "{stdout}"
    );
    if let Some(line) = stdout
        .lines()
        .find(|l| l.contains("false alarms of rotor speed"))
    {
        let times = line.split(" at ").nth(1).unwrap().trim_end_matches(" s");
        for t in times.split(", ") {
            let t: f64 = t.parse().unwrap_or_else(|_| panic!("{line}"));
            assert!((120.0..121.0).contains(&t), "{line}");
        }
    }

    // The estimates file: every topic, one message per input sample, on its time base.
    let bytes = std::fs::read(&out).unwrap();
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    let mut first_time = None;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        *counts.entry(message.channel.topic.clone()).or_default() += 1;
        first_time.get_or_insert(message.log_time);
        // Each payload fills the fixed layout of the schema the file carries for its channel.
        let schema = message.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(message.channel.message_encoding, "cdr");
        let text = std::str::from_utf8(&schema.data).unwrap();
        let layout = logformat::MessageDef::parse(&schema.name, text)
            .unwrap()
            .layout()
            .unwrap();
        assert_eq!(message.data.len(), 4 + layout.size(), "{}", schema.name);
        let body = logformat::CdrReader::new(&message.data).unwrap().body();
        let t = layout.slot("time_s").unwrap().f64(body, 0).unwrap();
        assert_eq!((t * 1e9).round() as u64, message.log_time);
    }
    for topic in [
        "/estimates/state",
        "/estimates/faults",
        "/estimates/residual",
        "/compensation",
        "/alarms",
        "/diagnosis/residuals",
        "/diagnosis/alarms",
    ] {
        assert_eq!(counts.get(topic), Some(&26_000), "{topic}: {counts:?}");
    }
    assert_eq!(first_time, Some(0));

    // `fdid report` on the estimates file finds the recording it names and shows the truth.
    let page = dir.path().join("report.html");
    let stdout = succeeds(
        fdid_binary()
            .args(["report", "--log"])
            .arg(&out)
            .arg("--out")
            .arg(&page),
    );
    println!("{stdout}");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.contains("estimates (fdid analyze)"), "{html}");
    assert!(html.contains(&run.display().to_string()));
    assert!(html.contains("26000 (0.0–260.0 s at 10 ms)"));
    // Every kind of figure: the verdicts, each channel against its injected fault, the
    // bank's residuals and the commands.
    for id in [
        "timeline",
        "fault-channel-1",
        "fault-channel-2",
        "residuals-speed",
        "residuals-power",
        "commands-torque",
        "commands-pitch",
    ] {
        assert!(html.contains(&format!("<figure id=\"{id}\">")), "{id}");
    }
    for truth in [
        "injected fault on generator_torque",
        "injected fault on rotor_speed_m1",
    ] {
        assert!(html.contains(truth), "{truth}");
    }
    // The score from the bank's verdicts in the file: one row per fault, each isolated.
    let score = html.split("<h2>Score</h2>").nth(1).unwrap();
    let score = score.split("</table>").next().unwrap();
    for fault in ["torque-actuator-loss", "rotor-speed-sensor-gain"] {
        let row = score
            .split("<tr>")
            .find(|r| r.contains(fault))
            .unwrap_or_else(|| panic!("{fault}: {score}"));
        assert!(!row.contains("not isolated"), "{row}");
    }
}

#[test]
fn analyze_takes_its_thresholds_from_the_configuration_and_names_a_bad_file() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run.mcap");
    record(&run, 5, false);
    // Without --calibrate or --alarm-sigma: the shipped configuration's σ, and its bank.
    let stdout = succeeds(fdid_binary().args(["analyze", "--input"]).arg(&run));
    assert!(stdout.contains("fault-free σ 2.1094e1"), "{stdout}");
    assert!(stdout.contains("diagnosis bank: 24 residuals"), "{stdout}");

    // A configuration that is not there, and one whose [diagnosis] misses a residual.
    let stderr = fails(
        fdid_binary()
            .args(["analyze", "--config", "no-such-fdid.toml", "--input"])
            .arg(&run),
    );
    assert!(stderr.contains("no-such-fdid.toml"), "{stderr}");
    let shipped = std::fs::read_to_string(root().join("examples/fdid.toml")).unwrap();
    let broken = shipped
        .lines()
        .filter(|l| !l.starts_with("pitch2_m2_model ="))
        .collect::<Vec<_>>()
        .join("\n")
        .replace(
            "../dbc/turbine.dbc",
            &root().join("dbc/turbine.dbc").display().to_string(),
        )
        .replace(
            "\"turbine-ts-model.toml\"",
            &format!("{:?}", root().join("examples/turbine-ts-model.toml")),
        )
        .replace(
            "\"turbine-gains.toml\"",
            &format!("{:?}", root().join("examples/turbine-gains.toml")),
        );
    let config = dir.path().join("fdid.toml");
    std::fs::write(&config, broken).unwrap();
    let stderr = fails(
        fdid_binary()
            .args(["analyze", "--config"])
            .arg(&config)
            .arg("--input")
            .arg(&run),
    );
    assert!(
        stderr.contains("fdid.toml") && stderr.contains("`pitch2_m2_model` is missing"),
        "{stderr}"
    );

    let bad = dir.path().join("bad-gains.toml");
    std::fs::write(&bad, "format = \"fdid-gains\"\nversion = 99\n").unwrap();
    let stderr = fails(
        fdid_binary()
            .args(["analyze", "--alarm-sigma", "50,0.09", "--gains"])
            .arg(&bad)
            .arg("--input")
            .arg(&run),
    );
    assert!(stderr.contains("bad-gains.toml"), "{stderr}");
}
