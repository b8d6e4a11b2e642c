//! The daemon configuration the end-to-end and daemon tests run on: the shipped DBC, T-S model
//! and gains, with the alarm thresholds of `examples/fdid.toml`.

use std::path::{Path, PathBuf};

/// The workspace root (where `examples/` and `dbc/` are).
#[must_use]
pub fn workspace_root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// The fault-free σ of the two fault estimates (as `examples/fdid.toml`).
pub const SIGMA: [f64; 2] = [21.094, 0.012211];

/// The text of a configuration on the shipped DBC, model and gains, logging under `dir/log`.
/// It ends inside its `[log]` table; append `[log]` keys or whole tables (`[bus]`, `[engine]`
/// … are not in it).
#[must_use]
pub fn shipped_config_text(dir: &Path) -> String {
    let r = workspace_root();
    format!(
        "[files]\ndbc = \"{}\"\nmodel = \"{}\"\ngains = \"{}\"\n\n[alarms]\nsigma = [{}, {}]\n\
         \n[log]\ndir = \"{}\"\n",
        r.join("dbc/turbine.dbc").display(),
        r.join("examples/turbine-ts-model.toml").display(),
        r.join("examples/turbine-gains.toml").display(),
        SIGMA[0],
        SIGMA[1],
        dir.join("log").display(),
    )
}

/// The `[diagnosis]` section of the shipped `examples/fdid.toml` (with its subtables), to
/// append to [`shipped_config_text`] for a daemon that runs the diagnosis bank.
///
/// # Panics
/// When the shipped configuration cannot be read or has no `[diagnosis]` (a test setup error).
#[must_use]
pub fn shipped_diagnosis_section() -> String {
    let path = workspace_root().join("examples/fdid.toml");
    #[allow(clippy::expect_used)] // test helper: the shipped file is part of the checkout
    let text = std::fs::read_to_string(&path).expect("examples/fdid.toml");
    let mut out = String::new();
    let mut inside = false;
    for line in text.lines() {
        if line.starts_with('[') {
            inside = line.starts_with("[diagnosis]") || line.starts_with("[diagnosis.");
        }
        if inside {
            out.push_str(line);
            out.push('\n');
        }
    }
    assert!(!out.is_empty(), "examples/fdid.toml has no [diagnosis]");
    format!("\n{out}")
}
