//! The integration tests of `estimation`, one module per former test file, linked into one
//! test binary (one link instead of 9; issue 12). Run one module with
//! `cargo test -p estimation --test integration <module>::`.

mod analysis;
mod discrete;
mod gains_file;
mod gains_file_roundtrip;
mod golden;
mod model_errors;
mod runtime_alarm;
mod runtime_compensation;
mod runtime_engine;
mod runtime_observer;
