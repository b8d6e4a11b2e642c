//! The fault-monitoring daemon `fdid`: bus I/O, tick assembly, the estimation step, alarms and
//! MCAP logging (the CAN-daemon issue), and the offline analysis of recordings
//! ([`analyze`]).
//!
//! The estimation itself is the pure `estimation` crate; this crate does the I/O around it and
//! must not link LAPACK or BLAS (`tests/no_lapack.rs`).

pub mod analyze;
