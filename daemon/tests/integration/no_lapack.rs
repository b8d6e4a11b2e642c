//! The daemon must run on a gateway without LAPACK or BLAS (the observer-design issue: only
//! `fdid-design` links them, through clarabel's SDP path). This checks the dependency graph
//! of `fdid` and of the estimation library it runs on: no crate that links LAPACK/BLAS, and
//! not the design crate itself.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::process::Command;

/// Crates that must not be in the daemon's build.
const FORBIDDEN: &[&str] = &[
    "clarabel",
    "blas",
    "lapack",
    "blas-src",
    "lapack-src",
    "blas-sys",
    "lapack-sys",
    "openblas-src",
    "netlib-src",
    "intel-mkl-src",
    "fdid-design",
];

/// The crate names in `cargo tree -p <package>` (normal and build dependencies, the target
/// platform's).
fn dependency_names(package: &str) -> Vec<String> {
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    let out = Command::new(env!("CARGO"))
        .args([
            "tree",
            "--locked",
            "--offline",
            "--manifest-path",
            manifest,
            "-p",
            package,
            "--edges",
            "normal,build",
            "--prefix",
            "none",
            "--format",
            "{p}",
        ])
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree -p {package} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let names: Vec<String> = text
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_owned)
        .collect();
    assert!(
        names.iter().any(|n| n == package),
        "cargo tree -p {package} did not list the package itself:\n{text}"
    );
    names
}

#[test]
fn the_daemon_and_the_estimation_library_do_not_link_lapack_or_blas() {
    for package in ["fdid", "estimation"] {
        let names = dependency_names(package);
        let bad: Vec<&String> = names
            .iter()
            .filter(|n| FORBIDDEN.contains(&n.as_str()))
            .collect();
        assert!(bad.is_empty(), "{package} depends on {bad:?}");
    }
}

#[test]
fn the_check_sees_lapack_where_it_is() {
    // The same check on the design crate finds what it must (so the test above could fail).
    let names = dependency_names("fdid-design");
    for expected in ["clarabel", "blas-src", "lapack-src"] {
        assert!(
            names.iter().any(|n| n == expected),
            "{expected} missing from fdid-design's tree: {names:?}"
        );
    }
}
