//! Python virtual environments for the tests that check our files with the reference Python
//! tools (cantools for DBC frames, `mcap` for logs), installed from PyPI on first use.
//!
//! A venv lives in `target/python/<name>/`, and is reused while its package list is the same.
//! Creating one is serialised across test processes by a lock directory beside it. A failure
//! (no `python3`, no network to PyPI) is an error with pip's output: the tests that need the
//! venv fail rather than skip.

use std::io;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The workspace's `target/` folder (`CARGO_TARGET_DIR` if set at build time).
fn target_dir() -> PathBuf {
    match option_env!("CARGO_TARGET_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../target"),
    }
}

/// Holds the lock directory while alive.
struct Lock(PathBuf);

impl Lock {
    fn acquire(path: PathBuf) -> io::Result<Self> {
        let started = Instant::now();
        loop {
            match std::fs::create_dir(&path) {
                Ok(()) => return Ok(Self(path)),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
                    // A crashed holder leaves the directory behind: take it over after 10 min.
                    if started.elapsed() > Duration::from_secs(600) {
                        std::fs::remove_dir(&path).ok();
                    }
                    std::thread::sleep(Duration::from_millis(200));
                }
                Err(e) => return Err(e),
            }
        }
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        std::fs::remove_dir(&self.0).ok();
    }
}

fn run(command: &mut Command, what: &str) -> io::Result<()> {
    let output = command
        .output()
        .map_err(|e| io::Error::new(e.kind(), format!("{what}: {e}")))?;
    if output.status.success() {
        Ok(())
    } else {
        Err(io::Error::other(format!(
            "{what} failed ({}):\n{}\n{}",
            output.status,
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        )))
    }
}

/// The Python interpreter of the venv `name` with `packages` (pip requirement strings, e.g.
/// `"cantools==39.4.5"`) installed, creating or updating it if needed.
///
/// # Errors
/// When `python3 -m venv` or `pip install` fails (the message carries their output).
pub fn venv(name: &str, packages: &[&str]) -> io::Result<PathBuf> {
    let root = target_dir().join("python");
    std::fs::create_dir_all(&root)?;
    let dir = root.join(name);
    let python = dir.join("bin/python");
    let marker = dir.join("fdid-requirements.txt");
    let wanted = packages.join("\n");
    let _lock = Lock::acquire(root.join(format!("{name}.lock")))?;
    if python.exists() && std::fs::read_to_string(&marker).is_ok_and(|m| m == wanted) {
        return Ok(python);
    }
    if dir.exists() {
        std::fs::remove_dir_all(&dir)?;
    }
    run(
        Command::new("python3").args(["-m", "venv"]).arg(&dir),
        "python3 -m venv",
    )?;
    run(
        Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
            ])
            .args(packages),
        &format!("pip install {}", packages.join(" ")),
    )?;
    std::fs::write(&marker, wanted)?;
    Ok(python)
}
