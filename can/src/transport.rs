//! The transport traits and their error: [`Transport`] (async, the daemon's loop),
//! [`Connect`] (a fresh transport after one failed) and [`BlockingTransport`] (the simulator's
//! threads).

use std::time::Duration;

use crate::frame::Frame;

/// Why a bus operation failed.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// Opening or configuring the interface failed (no such interface, no CAN support in the
    /// kernel, filters refused …).
    #[error("cannot open CAN interface `{interface}`: {error}")]
    Open {
        /// The interface.
        interface: String,
        /// The OS error (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// Reading failed (e.g. the interface went down: `ENETDOWN`).
    #[error("cannot receive on `{interface}`: {error}")]
    Receive {
        /// The interface.
        interface: String,
        /// The OS error (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// A frame could not be sent; `retryable` for a full transmit queue (`ENOBUFS`) and the
    /// like.
    #[error("cannot send frame {id:#x} on `{interface}`: {error}")]
    Send {
        /// The interface.
        interface: String,
        /// The frame's identifier.
        id: u32,
        /// The OS error (in the message, so not also a `source`).
        error: std::io::Error,
        /// Whether trying again later may succeed.
        retryable: bool,
    },
    /// The bus is gone (the in-process bus was dropped).
    #[error("CAN interface `{interface}` is closed")]
    Closed {
        /// The interface.
        interface: String,
    },
}

/// `ENODEV` on Linux: no such device.
const ENODEV: i32 = 19;
/// `ENETDOWN` on Linux: the interface is down.
const ENETDOWN: i32 = 100;

impl BusError {
    /// Whether opening failed because the interface is not there or not up (yet): a USB or
    /// hot-plugged adapter that appears late, an interface still being set up. Waiting may
    /// mend that, unlike a name that cannot be an interface, missing permissions, or a kernel
    /// without CAN.
    #[must_use]
    pub fn is_missing_interface(&self) -> bool {
        matches!(
            self,
            Self::Open { error, .. } if matches!(error.raw_os_error(), Some(ENODEV | ENETDOWN))
        )
    }
}

/// An async CAN bus endpoint (the daemon's loop).
pub trait Transport {
    /// The interface name (for logs).
    fn interface(&self) -> &str;

    /// Waits for the next frame.
    fn recv(&mut self) -> impl Future<Output = Result<Frame, BusError>> + Send;

    /// Sends one frame.
    fn send(&mut self, frame: &Frame) -> impl Future<Output = Result<(), BusError>> + Send;
}

/// Something that gives a fresh transport (reopening the interface after it went down).
pub trait Connect {
    /// The transport type.
    type Bus: Transport + Send;

    /// Opens the bus.
    ///
    /// # Errors
    /// [`BusError`].
    fn connect(&mut self) -> Result<Self::Bus, BusError>;
}

/// A blocking CAN bus endpoint (the simulator's replay and live turbine, the tests).
pub trait BlockingTransport {
    /// The interface name (for messages).
    fn interface(&self) -> &str;

    /// Sends one frame (a full transmit queue is retried a bounded number of times).
    ///
    /// # Errors
    /// [`BusError::Send`].
    fn send(&mut self, frame: &Frame) -> Result<(), BusError>;

    /// The next received frame, waiting at most `timeout`; `None` when none came. A zero
    /// `timeout` returns a frame already received, if any, without waiting longer than a
    /// poll.
    ///
    /// # Errors
    /// [`BusError::Receive`].
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError>;
}
