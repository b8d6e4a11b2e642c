//! `fdid analyze`: the estimation engine over a `synth` recording, offline.
//!
//! [`recording`] reads the recording; the engine runs sample by sample on the measured
//! sensors and the controller's commands exactly as the daemon would on the bus.

pub mod diagnosis;
pub mod output;
pub mod recording;
pub mod run;
pub mod score;
