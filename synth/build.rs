//! Fingerprint of what makes a simulation's output, for the shared test recordings
//! (`src/fixture.rs`, feature `test-fixtures`): a hash of this crate's sources and built-in
//! scenarios, of the `turbine` crate's sources, of `Cargo.lock` (the random-number crates'
//! versions) and of the build's target and profile. A change to any of them makes every stored
//! recording stale.

use std::hash::Hasher as _;
use std::path::{Path, PathBuf};

/// FNV-1a, 64 bits: stable across Rust versions (the fingerprint only has to be equal for equal
/// inputs within one build, but a stable hash keeps it explainable).
struct Fnv(u64);

impl std::hash::Hasher for Fnv {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

/// Every file under `dir`, sorted, recursively (an absent folder has none).
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            files(&path, out);
        } else {
            out.push(path);
        }
    }
}

fn main() {
    let Some(manifest) = std::env::var_os("CARGO_MANIFEST_DIR").map(PathBuf::from) else {
        return;
    };
    let inputs = [
        manifest.join("src"),
        manifest.join("scenarios"),
        manifest.join("build.rs"),
        manifest.join("Cargo.toml"),
        manifest.join("../turbine/src"),
        manifest.join("../turbine/Cargo.toml"),
        manifest.join("../Cargo.lock"),
    ];
    let mut hash = Fnv(0xcbf2_9ce4_8422_2325);
    for input in &inputs {
        println!("cargo:rerun-if-changed={}", input.display());
        let mut all = Vec::new();
        if input.is_dir() {
            files(input, &mut all);
        } else {
            all.push(input.clone());
        }
        all.sort();
        for path in all {
            let relative = path.strip_prefix(&manifest).unwrap_or(&path);
            hash.write(relative.to_string_lossy().as_bytes());
            hash.write(&std::fs::read(&path).unwrap_or_default());
        }
    }
    for var in [
        "TARGET",
        "PROFILE",
        "OPT_LEVEL",
        "DEBUG",
        "CARGO_PKG_VERSION",
    ] {
        hash.write(var.as_bytes());
        hash.write(std::env::var(var).unwrap_or_default().as_bytes());
    }
    println!(
        "cargo:rustc-env=SYNTH_OUTPUT_FINGERPRINT={:016x}",
        hash.finish()
    );
}
