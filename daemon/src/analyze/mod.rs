//! `fdid analyze`: the estimation engine over a `synth` recording, offline; and the daemon
//! re-run on its own MCAP log ([`daemon_log`]).
//!
//! [`recording`] reads the recording; [`feed`] gives its samples to the plant interface by
//! name, and the engine runs sample by sample on the model's vectors exactly as the daemon
//! does on the bus.

pub mod daemon_log;
pub mod diagnosis;
pub mod feed;
pub mod output;
pub mod recording;
pub mod run;
pub mod score;
