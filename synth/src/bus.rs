//! The simulator on a SocketCAN interface (a real `can0` or a `vcan0`): a blocking socket for
//! `synth replay` and `synth turbine`, one frame type for both.
//!
//! As with SocketCAN's defaults, a socket does not receive the frames it sent itself.

use std::time::Duration;

use socketcan::{
    CanFilter, EmbeddedFrame as _, ExtendedId, Frame as _, Id, Socket as _, SocketOptions as _,
    StandardId,
};

/// One classic CAN data frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BusFrame {
    /// Identifier (11 or 29 bits).
    pub id: u32,
    /// A 29-bit identifier.
    pub extended: bool,
    /// Payload length, 0..=8.
    pub len: u8,
    /// Payload; bytes past `len` are zero.
    pub data: [u8; 8],
}

impl BusFrame {
    /// A standard-ID frame with `payload` (at most 8 bytes; more are cut).
    #[must_use]
    pub fn new(id: u32, payload: &[u8]) -> Self {
        let mut data = [0_u8; 8];
        let len = payload.len().min(8);
        data[..len].copy_from_slice(&payload[..len]);
        Self {
            id,
            extended: id > STANDARD_ID_MASK,
            // `len ≤ 8`.
            len: len as u8,
            data,
        }
    }

    /// The payload.
    #[must_use]
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len.min(8))]
    }
}

/// What went wrong on the bus.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The interface cannot be opened (no such interface, no CAN support in the kernel …).
    #[error("cannot open CAN interface `{interface}`: {error}")]
    Open {
        /// Interface name.
        interface: String,
        /// The OS error (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// A frame could not be sent, after retries of a full transmit queue.
    #[error("cannot send frame {id:#x} on `{interface}`: {error}")]
    Send {
        /// Interface name.
        interface: String,
        /// The frame's identifier.
        id: u32,
        /// The OS error (in the message, so not also a `source`).
        error: std::io::Error,
    },
    /// Reading failed (the interface went down …).
    #[error("cannot receive on `{interface}`: {error}")]
    Receive {
        /// Interface name.
        interface: String,
        /// The OS error (in the message, so not also a `source`).
        error: std::io::Error,
    },
}

/// The 11 bits of a standard identifier.
const STANDARD_ID_MASK: u32 = 0x7ff;
/// The 29 bits of an extended identifier.
const EXTENDED_ID_MASK: u32 = 0x1fff_ffff;
/// `ENOBUFS` on Linux: the interface's transmit queue is full.
const ENOBUFS: i32 = 105;
/// Sends of one frame while the transmit queue is full, before giving up.
const SEND_ATTEMPTS: u32 = 200;
/// Pause between those sends.
const SEND_RETRY_DELAY: Duration = Duration::from_micros(100);

/// A blocking CAN_RAW socket bound to one interface.
pub struct CanBus {
    interface: String,
    socket: socketcan::CanSocket,
}

impl std::fmt::Debug for CanBus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CanBus")
            .field("interface", &self.interface)
            .finish_non_exhaustive()
    }
}

impl CanBus {
    /// Opens `interface`, receiving every frame (narrow it with [`CanBus::receive_only`]).
    ///
    /// # Errors
    /// [`BusError::Open`].
    pub fn open(interface: &str) -> Result<Self, BusError> {
        let socket = socketcan::CanSocket::open(interface).map_err(|error| BusError::Open {
            interface: interface.to_owned(),
            error,
        })?;
        Ok(Self {
            interface: interface.to_owned(),
            socket,
        })
    }

    /// The interface name.
    #[must_use]
    pub fn interface(&self) -> &str {
        &self.interface
    }

    /// Receives only the standard identifiers `ids` from now on (kernel filters).
    ///
    /// # Errors
    /// [`BusError::Open`] if the kernel refuses the filters.
    pub fn receive_only(&self, ids: &[u32]) -> Result<(), BusError> {
        let filters: Vec<CanFilter> = ids
            .iter()
            .map(|&id| CanFilter::new(id, STANDARD_ID_MASK))
            .collect();
        self.socket
            .set_filters(&filters)
            .map_err(|error| BusError::Open {
                interface: self.interface.clone(),
                error,
            })
    }

    /// Sends `frame`; a full transmit queue (`ENOBUFS`) is retried for up to about 20 ms.
    ///
    /// # Errors
    /// [`BusError::Send`] when the frame could not be sent.
    pub fn send(&self, frame: &BusFrame) -> Result<(), BusError> {
        let send_error = |error| BusError::Send {
            interface: self.interface.clone(),
            id: frame.id,
            error,
        };
        let id: Option<Id> = if frame.extended {
            ExtendedId::new(frame.id & EXTENDED_ID_MASK).map(Into::into)
        } else {
            u16::try_from(frame.id)
                .ok()
                .and_then(StandardId::new)
                .map(Into::into)
        };
        let Some(raw) = id.and_then(|id| socketcan::CanFrame::new(id, frame.payload())) else {
            return Err(send_error(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("identifier {:#x} out of range", frame.id),
            )));
        };
        let mut attempt = 1;
        loop {
            match self.socket.write_frame(&raw) {
                Ok(()) => return Ok(()),
                Err(e) if e.raw_os_error() == Some(ENOBUFS) && attempt < SEND_ATTEMPTS => {
                    attempt += 1;
                    std::thread::sleep(SEND_RETRY_DELAY);
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(send_error(e)),
            }
        }
    }

    /// The next data frame, waiting at most `timeout`; `None` when none came. Error and remote
    /// frames are skipped.
    ///
    /// # Errors
    /// [`BusError::Receive`].
    pub fn recv_timeout(&self, timeout: Duration) -> Result<Option<BusFrame>, BusError> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            match self.socket.read_frame_timeout(left) {
                Ok(frame) => {
                    if frame.is_error_frame() || frame.is_remote_frame() {
                        continue;
                    }
                    let mut f = BusFrame::new(frame.raw_id() & EXTENDED_ID_MASK, frame.data());
                    f.extended = frame.is_extended();
                    return Ok(Some(f));
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(error) => {
                    return Err(BusError::Receive {
                        interface: self.interface.clone(),
                        error,
                    });
                }
            }
        }
    }
}
