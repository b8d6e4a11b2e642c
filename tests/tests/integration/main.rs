//! The integration tests of `fdid-e2e`, one module per former test file, linked into one
//! test binary (one link instead of 5; issue 12). Run one module with
//! `cargo test -p fdid-e2e --test integration <module>::`.

mod closed_loop_daemon;
mod closed_loop_engine;
mod dbc_cantools;
mod drivetrain_stochastic;
mod mcap_log_python;
mod module_cycles;
