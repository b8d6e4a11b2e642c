//! The fault-monitoring daemon `fdid`: bus I/O, tick assembly, the estimation step, alarms and
//! MCAP logging, and the offline analysis of recordings ([`analyze`]).
//!
//! Data flow at run time: frame in (the `fdid-can` crate's transports) → decode (DBC, `fdid-dbc`) → tick assembly
//! ([`run::ticks`]) → estimation engine (the pure `estimation` crate) → encode → frames out,
//! every stage also feeding the MCAP log. [`run::core`] is that path without I/O (so the tests
//! drive it with a clock of their own); [`run`] puts it on tokio and a socket.
//!
//! This crate must not link LAPACK or BLAS (`tests/no_lapack.rs`).

pub mod analyze;
pub mod config;
pub mod demo;
pub mod logging;
pub mod mcap_log;
pub mod plant;
pub mod report;
pub mod run;
pub mod service;
