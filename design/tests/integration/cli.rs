//! The `fdid-design` binary on the thesis's example models (`examples/`): a successful design
//! writes a gains file that loads back against the model (hash included); a bad model file
//! fails naming the file and the matrix; a `Ts` too large for the observer's poles is refused
//! with the spectral radius in the message and nothing is written.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use estimation::Model;
use estimation::gains_file::{GainsFile, Value, model_hash};

const ROBOT: &str = "thesis-3.3.2-flexible-joint-robot.toml";

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples")
        .join(name)
}

/// A fresh directory for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{test}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fdid-design"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .env("RUST_LIB_BACKTRACE", "0")
        .output()
        .unwrap()
}

fn text(output: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn robot_design_writes_a_gains_file_that_loads_back() {
    let dir = scratch("robot");
    let out = dir.join("robot-gains.toml");
    let model_path = example(ROBOT);
    let output = run(&[
        "--model",
        model_path.to_str().unwrap(),
        "--minimize-gamma",
        "--disk=-100,200",
        "--ts",
        "0.01",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&output);
    assert!(
        output.status.success(),
        "stdout:\n{stdout}\nstderr:\n{stderr}"
    );
    for needle in [
        "existence analysis:",
        "[pass] theorem 3.1.1 (i)",
        "[pass] theorem 3.1.1 (iii)",
        "LMI (3-42)",
        "unknowns",
        "iterations",
        "clarabel: ",
        "minimum γ found",
        "certified γ =",
        "verification (passed)",
        "error time constants",
        "rule 1: ρ(Φ) = ",
        "solve time",
        "wrote",
    ] {
        assert!(stdout.contains(needle), "missing {needle:?} in\n{stdout}");
    }
    let model = Model::load(&model_path).unwrap();
    let gains_text = std::fs::read_to_string(&out).unwrap();
    let file = GainsFile::load_for(&gains_text, "robot-gains.toml", &model).unwrap();
    assert_eq!(file.model.hash, model_hash(&model));
    assert!(stdout.contains(&model_hash(&model).to_string()));
    assert_eq!(file.rules.len(), 1);
    assert_eq!(file.h.shape(), (6, 2));
    let gamma = file.gamma.unwrap();
    assert!(gamma > 0.0 && gamma.is_finite());
    let discrete = file.discrete.as_ref().unwrap();
    assert_eq!(discrete.ts, 0.01);
    assert!(discrete.spectral_radius[0] < 1.0);
    let rule = &file.rules[0];
    assert_eq!(rule.phi.as_ref().unwrap().shape(), (6, 6));
    assert_eq!(rule.gamma.as_ref().unwrap().shape(), (6, 3));
    assert_eq!(
        file.options.get("disk"),
        Some(&Value::Numbers(vec![-100.0, 200.0]))
    );
    assert_eq!(file.verification.get("passed"), Some(&Value::Bool(true)));
    assert!(file.tool.starts_with("fdid-design "));
    // No temporary file is left beside the output.
    let entries: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(entries.len(), 1, "{entries:?}");
}

#[test]
fn bad_model_file_names_the_file_and_the_matrix() {
    let dir = scratch("bad-model");
    let original = std::fs::read_to_string(example(ROBOT)).unwrap();
    let broken = original.replace(
        "B = [[0.0], [21.6], [0.0], [0.0]]",
        "B = [[0.0], [21.6], [0.0]]",
    );
    assert_ne!(broken, original);
    let model = dir.join("broken-robot.toml");
    std::fs::write(&model, broken).unwrap();
    let out = dir.join("gains.toml");
    let output = run(&[
        "--model",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let (_, stderr) = text(&output);
    assert!(!output.status.success());
    assert!(stderr.contains("broken-robot.toml"), "{stderr}");
    assert!(stderr.contains("`B`") && stderr.contains("3×1"), "{stderr}");
    assert!(!out.exists());
    // A missing file.
    let output = run(&[
        "--model",
        dir.join("nowhere.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let (_, stderr) = text(&output);
    assert!(!output.status.success());
    assert!(stderr.contains("nowhere.toml"), "{stderr}");
}

#[test]
fn too_large_ts_is_refused_with_the_spectral_radius() {
    let dir = scratch("large-ts");
    let out = dir.join("gains.toml");
    let output = run(&[
        "--model",
        example(ROBOT).to_str().unwrap(),
        "--disk=-100,200",
        "--ts",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&output);
    assert!(!output.status.success(), "stdout:\n{stdout}");
    assert!(stderr.contains("Ts = 0.1 s is too large"), "{stderr}");
    assert!(stderr.contains("spectral radius"), "{stderr}");
    assert!(stderr.contains("ρ(Φ) = 0."), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn bad_options_fail() {
    let dir = scratch("bad-options");
    let out = dir.join("gains.toml");
    let output = run(&[
        "--model",
        example(ROBOT).to_str().unwrap(),
        "--gamma",
        "1",
        "--minimize-gamma",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    let output = run(&[
        "--model",
        example(ROBOT).to_str().unwrap(),
        "--disk=1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    let output = run(&[
        "--model",
        example(ROBOT).to_str().unwrap(),
        "--ts=0",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (_, stderr) = text(&output);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("--ts 0"), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn allow_unresolved_accepts_a_coarse_ts() {
    let dir = scratch("allow-unresolved");
    let out = dir.join("gains.toml");
    let output = run(&[
        "--model",
        example(ROBOT).to_str().unwrap(),
        "--disk=-100,200",
        "--ts",
        "0.1",
        "--allow-unresolved",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, stderr) = text(&output);
    assert!(
        output.status.success(),
        "stdout:\n{stdout}\nstderr:\n{stderr}"
    );
    assert!(stdout.contains("every convex blend"), "{stdout}");
    let model = Model::load(example(ROBOT)).unwrap();
    let file = GainsFile::load_for(&std::fs::read_to_string(&out).unwrap(), "g", &model).unwrap();
    assert_eq!(file.discrete.unwrap().ts, 0.1);
}
