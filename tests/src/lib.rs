//! End-to-end tests of the workspace's binaries live in `tests/tests/`; this library holds their
//! shared helpers.

pub mod alloc;
pub mod daemon_config;
pub mod demo_output;
pub mod python;
#[cfg(feature = "vcan")]
pub mod vcan;
