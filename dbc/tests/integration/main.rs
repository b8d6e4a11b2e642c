//! The integration tests of `fdid-dbc`, one module per former test file, linked into one
//! test binary (one link instead of 3; issue 12). Run one module with
//! `cargo test -p fdid-dbc --test integration <module>::`.

mod codec;
mod roundtrip;
mod turbine;
