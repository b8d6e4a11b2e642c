//! The integration tests of `fdid`, one module per former test file, linked into one
//! test binary (one link instead of 9; issue 12). Run one module with
//! `cargo test -p fdid --test integration <module>::`.

#[path = "../common/mod.rs"]
mod common;

mod analyze;
mod analyze_daemon_log;
mod config;
mod daemon_core;
mod daemon_io;
mod demo;
mod diagnosis;
mod mcap_log;
mod no_lapack;
mod recording;
mod report;
mod systemd;
mod thesis_acceptance;
