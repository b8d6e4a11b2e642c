//! Helpers shared by the daemon's integration tests: a configuration on the shipped files,
//! and the input frames of a steady operating point.

#![allow(dead_code, clippy::unwrap_used)]

pub mod recordings;

use std::path::Path;

use fdid::config::Config;
use fdid_can::Frame;
use fdid_dbc::Dbc;

#[allow(unused_imports)] // each test crate uses some of them
pub use fdid_e2e::daemon_config::{
    SIGMA, shipped_config_text as config_text, shipped_diagnosis_section, workspace_root as root,
};

/// That configuration with `extra` appended, written to `dir/fdid.toml` and loaded.
pub fn config(dir: &Path, extra: &str) -> Config {
    let path = dir.join("fdid.toml");
    std::fs::write(&path, format!("{}{extra}", config_text(dir))).unwrap();
    Config::load(&path).unwrap()
}

/// The input frames of sample `k` at a steady full-load operating point, one per input
/// message, with rolling counter `k mod 16`.
pub fn steady_inputs(dbc: &Dbc, config: &Config, k: u64) -> Vec<Frame> {
    let mut names: Vec<&str> = config.inputs.values().map(|r| r.message.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    names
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
