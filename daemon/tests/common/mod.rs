//! Helpers shared by the daemon's integration tests: a configuration on the shipped files,
//! the input frames of a steady operating point, and the `fdid` binary run from the
//! repository's root.

#![allow(dead_code, clippy::unwrap_used)]

pub mod recordings;

use std::path::Path;
use std::process::{Command, Output};

use fdid::config::{Config, SignalRef};
use fdid::run::Setup;
use fdid_can::Frame;
use fdid_dbc::Dbc;

#[allow(unused_imports)] // each test crate uses some of them
pub use fdid_e2e::daemon_config::{
    SIGMA, shipped_config_text as config_text, shipped_diagnosis_section, workspace_root as root,
};

/// The `fdid` binary under test, run from the repository's root.
pub fn fdid_binary() -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_fdid"));
    command.current_dir(root());
    command
}

/// Runs `command`; its stdout, or the test's failure with both its outputs when it failed.
pub fn succeeds(command: &mut Command) -> String {
    let output = command.output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "{command:?} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

/// Runs `command`, which must fail; its stderr.
pub fn fails(command: &mut Command) -> String {
    let Output { status, stderr, .. } = command.output().unwrap();
    assert!(!status.success(), "{command:?} succeeded");
    String::from_utf8_lossy(&stderr).into_owned()
}

/// 120 s in full load (16 m/s) with a stuck pitch sensor and a converter offset, so that the
/// bank isolates a sensor and the observer's torque channel alarms.
pub const FAULTS_IN_FULL_LOAD: &str = r#"
name = "faults-in-full-load"
duration = "120 s"
seed = 4
sample_time = "10 ms"
plant_step = "1 ms"

[wind]
kind = "constant"
speed = "16 m/s"

[noise]
enabled = true
anemometer_bias = "1.5 m/s"

[[faults]]
name = "pitch1-m1-stuck"
kind = "sensor_fixed"
target = "pitch1_m1"
start = 40
end = 70
value = "5 deg"

[[faults]]
name = "torque-offset"
kind = "actuator_offset"
target = "generator_torque"
start = 60
end = 100
offset = "2000 N*m"
"#;

/// That configuration with `extra` appended, written to `dir/fdid.toml` and loaded.
pub fn config(dir: &Path, extra: &str) -> Config {
    let path = dir.join("fdid.toml");
    std::fs::write(&path, format!("{}{extra}", config_text(dir))).unwrap();
    Config::load(&path).unwrap()
}

/// Every bus input of `config`'s plant interface with its signal (as the daemon binds them).
pub fn inputs(config: &Config) -> Vec<(String, SignalRef)> {
    Setup::load(config.clone()).unwrap().inputs
}

/// The input messages of `config`, each once.
pub fn input_messages(config: &Config) -> Vec<String> {
    let mut names: Vec<String> = inputs(config).into_iter().map(|(_, r)| r.message).collect();
    names.sort_unstable();
    names.dedup();
    names
}

/// The input frames of sample `k` at a steady full-load operating point, one per input
/// message of `messages` ([`input_messages`]), with rolling counter `k mod 16`.
pub fn steady_inputs(dbc: &Dbc, messages: &[String], k: u64) -> Vec<Frame> {
    messages
        .iter()
        .map(|name| {
            let m = dbc.message(name).unwrap();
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
            Frame::classic(m.id, m.extended, &data[..dlc])
        })
        .collect()
}
