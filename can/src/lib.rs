//! One CAN layer for the daemon (`fdid`), the simulator (`synth`) and the end-to-end tests.
//!
//! - [`Frame`] ([`frame`]): one frame type, classic CAN or CAN FD (up to 64 bytes), data,
//!   remote or error, with the extended flag always explicit (the rule is in [`frame`]).
//! - The transports behind traits ([`transport`]): [`Transport`] (async) and [`Connect`]
//!   (reopen after a failure) for the daemon's tokio loop, [`BlockingTransport`] for threads;
//!   [`BusError`] for all of them.
//! - SocketCAN ([`socket`]): [`TokioSocket`] and [`BlockingSocket`], kernel filters, error
//!   frames, the retry of a full transmit queue.
//! - An in-process bus ([`memory`]) for tests: [`MemoryBus`], its endpoints and a connector.
//! - candump logs ([`candump`]): read and written in can-utils' format.
//!
//! The modules depend one way: `frame` ← `transport` ← `socket`, `memory`; `frame` ←
//! `candump`.

pub mod candump;
pub mod frame;
pub mod memory;
pub mod socket;
pub mod transport;

pub use frame::{
    CLASSIC_MAX_LEN, EXTENDED_ID_MASK, FD_LENGTHS, FD_MAX_LEN, Frame, STANDARD_ID_MASK,
};
pub use memory::{MemoryBus, MemoryConnector, MemoryEndpoint};
pub use socket::{BlockingSocket, TokioSocket};
pub use transport::{BlockingTransport, BusError, Connect, Transport};
