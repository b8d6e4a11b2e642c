//! Configuration errors, one test per class: each message names the file, the key (or line)
//! and the problem. And `fdid check` on the shipped configuration.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use fdid::config::Config;
use fdid::run::Setup;

use crate::common;

use crate::common::{fails, fdid_binary, root, succeeds};

/// A valid configuration's text, with `[files]` pointing at the shipped files.
fn base(dir: &Path) -> String {
    common::config_text(dir).replace("[21.094, 0.012211]", "[21.0, 0.012]")
}

/// The error of loading `text` (config and files), as a string.
fn error(dir: &Path, text: &str) -> String {
    let path = dir.join("fdid.toml");
    std::fs::write(&path, text).unwrap();
    match Config::load(&path) {
        Err(e) => e.to_string(),
        Ok(c) => match Setup::load(c) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("no error for:\n{text}"),
        },
    }
}

fn assert_mentions(err: &str, parts: &[&str]) {
    for p in parts {
        assert!(err.contains(p), "`{p}` missing in: {err}");
    }
}

#[test]
fn config_valid_base_loads() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fdid.toml");
    std::fs::write(&path, base(dir.path())).unwrap();
    let setup = Setup::load(Config::load(&path).unwrap()).unwrap();
    assert_eq!(setup.config.bus.interface, "can0", "default");
}

#[test]
fn config_syntax_error_names_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!(
        "{}\n[bus]\ninterface = \"vcan0\nheartbeat_ms = 100\n",
        base(dir.path())
    );
    let err = error(dir.path(), &text);
    assert_mentions(
        &err,
        &[
            "fdid.toml:13:",
            "not valid TOML",
            "13 | interface = \"vcan0",
        ],
    );
}

#[test]
fn config_unknown_key_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let err = error(
        dir.path(),
        &format!("{}\n[bus]\ninterfce = \"vcan0\"\n", base(dir.path())),
    );
    assert_mentions(
        &err,
        &[
            "fdid.toml:13:1: bus.interfce: unknown key `interfce`",
            "did you mean `interface`?",
        ],
    );
}

#[test]
fn config_wrong_type_names_the_key_line() {
    let dir = tempfile::tempdir().unwrap();
    let err = error(
        dir.path(),
        &format!("{}\n[bus]\ntick_deadline_ms = \"5\"\n", base(dir.path())),
    );
    assert_mentions(
        &err,
        &[
            "fdid.toml:13:20: bus.tick_deadline_ms: expected a non-negative integer, \
             found string \"5\"",
            "13 | tick_deadline_ms = \"5\"",
        ],
    );
}

#[test]
fn config_missing_section_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let err = error(dir.path(), "[alarms]\nsigma = [1.0, 1.0]\n");
    assert_mentions(
        &err,
        &["fdid.toml", "files: missing (this key is required)"],
    );
}

#[test]
fn config_bad_values_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let b = base(dir.path());
    for (extra, key, problem) in [
        (
            "[bus]\ninterface = \"a-very-long-interface-name\"\n",
            "bus.interface",
            "not an interface name",
        ),
        (
            "[bus]\nheartbeat_ms = 0\n",
            "bus.heartbeat_ms",
            "at least 1",
        ),
        (
            "[bus]\ntick_deadline_ms = 50\n",
            "bus.tick_deadline_ms",
            "shorter than the input timeout bus.input_timeout_ms = 50 ms",
        ),
        (
            "[engine]\nfault_filter_s = -1.0\n",
            "engine.fault_filter_s",
            "≥ 0",
        ),
        (
            "[engine]\nplant_receives = \"both\"\n",
            "engine.plant_receives",
            "unknown value `both`",
        ),
        (
            "[compensation]\nstale_hold_ms = 1500\n",
            "compensation.stale_hold_ms",
            "longer than 1000 ms",
        ),
        (
            "[compensation]\nengage = \"sometimes\"\n",
            "compensation.engage",
            "unknown value `sometimes`",
        ),
    ] {
        let err = error(dir.path(), &format!("{b}\n{extra}"));
        assert_mentions(&err, &["fdid.toml", key, problem]);
    }
    let text = b.replace("sigma = [21.0, 0.012]", "sigma = [21.0, -0.5]");
    assert_mentions(
        &error(dir.path(), &text),
        &["alarms.sigma", "entry 2 = -0.5"],
    );
    let text = b.replace("sigma = [21.0, 0.012]", "sigma = [21.0]");
    assert_mentions(
        &error(dir.path(), &text),
        &["alarms.sigma", "1 values for the model's 2 fault channels"],
    );
}

#[test]
fn config_diagnosis_plant_and_wind_calibration_errors_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let b = format!(
        "{}\n{}",
        base(dir.path()),
        common::shipped_diagnosis_section()
    );
    // The shipped section loads; then one bad value at a time.
    let path = dir.path().join("fdid.toml");
    std::fs::write(&path, &b).unwrap();
    Setup::load(Config::load(&path).unwrap()).unwrap();
    let gain = b
        .lines()
        .find(|l| l.starts_with("wind_gain"))
        .unwrap()
        .to_owned();
    for (text, key, problem) in [
        (
            b.replace(&gain, "wind_gain = 0.0"),
            "diagnosis.wind_gain",
            "> 0",
        ),
        (
            format!("{b}\n[diagnosis.plant]\nrotor_radius_m = -57.5\n"),
            "diagnosis.plant.rotor_radius_m",
            "> 0",
        ),
        (
            format!("{b}\n[diagnosis.plant]\nrotor_damping_nms_per_rad = -1.0\n"),
            "diagnosis.plant.rotor_damping_nms_per_rad",
            "≥ 0",
        ),
        (b.replace(&gain, ""), "wind_gain", "missing"),
    ] {
        assert_mentions(&error(dir.path(), &text), &["fdid.toml", key, problem]);
    }
}

#[test]
fn config_signal_mapping_errors_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let b = base(dir.path());
    for (extra, key, problem) in [
        (
            "[inputs]\nwind = \"X.y\"\n",
            "inputs.wind",
            "unknown inputs signal",
        ),
        (
            "[inputs]\nwind_speed = \"wind_speed\"\n",
            "inputs.wind_speed",
            "not `Message.Signal`",
        ),
        (
            "[inputs]\nwind_speed = \"Anemometer.wind\"\n",
            "inputs.wind_speed",
            "message `Anemometer` is not in",
        ),
        (
            "[inputs]\nwind_speed = \"Sensors_Speed_M1.wind\"\n",
            "inputs.wind_speed",
            "has no signal `wind`",
        ),
        (
            "[inputs]\nwind_speed = \"Sensors_Speed_M1.counter\"\n",
            "inputs.wind_speed",
            "counter or checksum",
        ),
        (
            "[outputs]\nrotor_speed_corrected = \"Sensors_Speed_M1.rotor_speed_m1\"\n",
            "outputs.rotor_speed_corrected",
            "would read its own frames back",
        ),
    ] {
        let err = error(dir.path(), &format!("{b}\n{extra}"));
        assert_mentions(&err, &["fdid.toml", key, problem]);
    }
}

#[test]
fn config_named_files_that_are_wrong_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let b = base(dir.path());
    let r = root();
    let missing = b.replace(
        &r.join("dbc/turbine.dbc").display().to_string(),
        "/nonexistent/turbine.dbc",
    );
    assert_mentions(&error(dir.path(), &missing), &["/nonexistent/turbine.dbc"]);
    // Gains of another model: the hash check.
    let other = b.replace(
        &r.join("examples/turbine-gains.toml").display().to_string(),
        &r.join("examples/drivetrain-stochastic-gains.toml")
            .display()
            .to_string(),
    );
    assert_mentions(
        &error(dir.path(), &other),
        &["drivetrain-stochastic-gains.toml"],
    );
    // A log folder under a file.
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let log = b.replace(
        &dir.path().join("log").display().to_string(),
        &file.join("log").display().to_string(),
    );
    assert_mentions(&error(dir.path(), &log), &["log.dir", "is not a folder"]);
    // A plant file: missing, and one that does not bind the model's names.
    let with_plant = |path: &Path| {
        b.replacen(
            "[files]\n",
            &format!("[files]\nplant = \"{}\"\n", path.display()),
            1,
        )
    };
    assert_mentions(
        &error(
            dir.path(),
            &with_plant(Path::new("/nonexistent/plant.toml")),
        ),
        &["/nonexistent/plant.toml"],
    );
    let plant = dir.path().join("plant.toml");
    std::fs::write(
        &plant,
        fdid::plant::BENCHMARK_PLANT.replace("beta_ref = { from", "beta_rf = { from"),
    )
    .unwrap();
    assert_mentions(
        &error(dir.path(), &with_plant(&plant)),
        &[
            "plant.toml:",
            "unknown model input `beta_rf`",
            "did you mean `beta_ref`",
            "the model's input `beta_ref` is not bound",
        ],
    );
}

#[test]
fn config_plant_fault_component_must_be_a_diagnosis_component() {
    let dir = tempfile::tempdir().unwrap();
    let plant = dir.path().join("plant.toml");
    std::fs::write(
        &plant,
        fdid::plant::BENCHMARK_PLANT
            .replace("component = \"converter\"", "component = \"convertor\""),
    )
    .unwrap();
    let text = base(dir.path()).replacen(
        "[files]\n",
        &format!("[files]\nplant = \"{}\"\n", plant.display()),
        1,
    );
    assert_mentions(
        &error(dir.path(), &text),
        &[
            "plant.toml:",
            "fault[1].component",
            "unknown diagnosis component `convertor`",
            "did you mean `converter`",
        ],
    );
}

#[test]
fn config_check_command_accepts_the_shipped_configuration_and_explains_a_bad_one() {
    let stdout = succeeds(
        fdid_binary()
            .args(["check", "--config"])
            .arg(root().join("examples/fdid.toml")),
    );
    assert!(
        stdout.contains("ok. Plant benchmark wind turbine")
            && stdout.contains("interface can0, 6 input messages"),
        "{stdout}"
    );

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fdid.toml");
    std::fs::write(
        &path,
        format!("{}\n[bus]\nheartbeat_ms = 0\n", base(dir.path())),
    )
    .unwrap();
    let stderr = fails(fdid_binary().args(["check", "--config"]).arg(&path));
    assert!(
        stderr.contains("bus.heartbeat_ms: must be at least 1"),
        "{stderr}"
    );
}
