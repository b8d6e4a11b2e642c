//! The integration tests of `fdid-design`, one module per former test file, linked into one
//! test binary (one link instead of 6; issue 12). Run one module with
//! `cargo test -p fdid-design --test integration <module>::`.

mod cli;
mod drivetrain_stochastic;
mod lmi;
mod model_file_roundtrip;
mod thesis_lmis;
mod turbine_design;
mod turbine_ts;
