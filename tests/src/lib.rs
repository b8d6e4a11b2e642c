//! End-to-end tests of the workspace's binaries live in `tests/tests/`; this library holds their
//! shared helpers.

pub mod alloc;
pub mod python;
