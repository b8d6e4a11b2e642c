//! The CAN bus behind a transport trait: SocketCAN on a real or virtual interface
//! ([`socketcan`]), or an in-process bus for tests ([`memory`]).

pub mod memory;
pub mod socketcan;

/// A classic CAN frame as the daemon sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CanFrame {
    /// Identifier (11 or 29 bits).
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Remote transmission request.
    pub rtr: bool,
    /// An error frame (the kernel's error report; `id` holds its class bits).
    pub error: bool,
    /// Data length code (0–8).
    pub dlc: u8,
    /// Payload (the first `dlc` bytes are valid).
    pub data: [u8; 8],
}

impl CanFrame {
    /// A data frame with a standard identifier.
    #[must_use]
    pub fn data(id: u32, payload: &[u8]) -> Self {
        let mut data = [0_u8; 8];
        let n = payload.len().min(8);
        data[..n].copy_from_slice(&payload[..n]);
        Self {
            id,
            extended: false,
            rtr: false,
            error: false,
            // `n ≤ 8`.
            dlc: n as u8,
            data,
        }
    }

    /// The valid payload bytes.
    #[must_use]
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.dlc.min(8))]
    }
}

/// Why a bus operation failed.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// Opening or configuring the interface failed.
    #[error("CAN interface {interface}: {error}")]
    Open {
        /// The interface.
        interface: String,
        /// The OS error.
        error: std::io::Error,
    },
    /// Reading failed (e.g. the interface went down).
    #[error("CAN interface {interface}: receive: {error}")]
    Receive {
        /// The interface.
        interface: String,
        /// The OS error.
        error: std::io::Error,
    },
    /// Sending failed; `retryable` for a full transmit queue (ENOBUFS) and the like.
    #[error("CAN interface {interface}: send: {error}")]
    Send {
        /// The interface.
        interface: String,
        /// The OS error.
        error: std::io::Error,
        /// Whether trying again later may succeed.
        retryable: bool,
    },
    /// The bus is gone (the in-process bus was dropped).
    #[error("CAN interface {interface}: closed")]
    Closed {
        /// The interface.
        interface: String,
    },
}

/// A CAN bus endpoint.
pub trait Transport {
    /// The interface name (for logs).
    fn interface(&self) -> &str;

    /// Waits for the next frame.
    fn recv(&mut self) -> impl Future<Output = Result<CanFrame, BusError>> + Send;

    /// Sends one frame.
    fn send(&mut self, frame: &CanFrame) -> impl Future<Output = Result<(), BusError>> + Send;
}
