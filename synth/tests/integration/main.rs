//! The integration tests of `synth`, one module per former test file, linked into one
//! test binary (one link instead of 9; issue 12). Run one module with
//! `cargo test -p synth --test integration <module>::`.

mod candump;
mod cli;
mod closed_loop;
mod faults;
mod live;
mod output;
mod plant;
mod replay;
mod scenario_files;
