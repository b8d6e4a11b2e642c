//! `synth`: a simulator of the 4.8 MW benchmark wind turbine (DESIGN.md §3, thesis chapter 7).
//!
//! Data flow of one run, module by module:
//! [`scenario`] (what to simulate) → [`wind`] (hub and per-blade wind) → [`plant`] (continuous
//! turbine, fixed-step RK4) ⇄ [`sensors`] and [`controller`] (sampled at 100 Hz) with [`faults`]
//! applied on the way → [`record`] (one [`record::Sample`] per tick) → [`output`] (MCAP, CSV).
//! [`sim`] ties them together; [`closed_loop`] lets an element (a fault-tolerant estimator) sit in
//! the loop between the sensors, the controller and the actuators.
//!
//! On a CAN bus (the `fdid-can` crate's blocking socket): [`replay`] sends a recording's input
//! frames (an MCAP run encoded as [`output::candump`] does, or a candump log) with their
//! recorded spacing and measures the timing error; [`live`] runs the simulation live against
//! the daemon, which is then the loop element (`synth turbine`).
//!
//! For the tests of every crate, feature `test-fixtures` adds `fixture`: a scenario's whole run
//! simulated once per build and shared between test binaries.

pub mod closed_loop;
pub mod controller;
pub mod faults;
#[cfg(feature = "test-fixtures")]
pub mod fixture;
pub mod live;
pub mod output;
pub mod plant;
pub mod record;
pub mod replay;
pub mod rng;
pub mod run;
pub mod scenario;
pub mod sensors;
pub mod sim;
pub mod summary;
pub mod wind;

pub use closed_loop::{ActuatorSetpoints, LoopElement, PassThrough, Tick};
