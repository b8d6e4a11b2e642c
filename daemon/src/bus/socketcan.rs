//! SocketCAN (a real `can0` or a `vcan0`) through the `socketcan` crate's tokio socket.
//!
//! The socket receives only the configured input IDs (kernel filters) and the kernel's error
//! frames (all classes enabled, so that bus-off and controller problems are counted). As with
//! SocketCAN's defaults, a socket does not receive the frames it sent itself; the daemon also
//! never maps an output ID as an input.

use socketcan::{
    CanFilter, EmbeddedFrame as _, ExtendedId, Frame as _, Id, SocketOptions as _, StandardId,
};

use super::{BusError, CanFrame, Transport};

/// A SocketCAN endpoint.
pub struct SocketCan {
    interface: String,
    socket: socketcan::tokio::CanSocket,
}

/// Whether a send error is worth retrying (a full transmit queue, an interrupted call).
fn retryable(e: &std::io::Error) -> bool {
    e.raw_os_error() == Some(libc_enobufs())
        || matches!(
            e.kind(),
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
        )
}

/// The 11 bits of a standard identifier (`CAN_SFF_MASK`).
const STANDARD_ID_MASK: u32 = 0x7ff;
/// The 29 bits of an extended identifier (`CAN_EFF_MASK`).
const EXTENDED_ID_MASK: u32 = 0x1fff_ffff;

/// `ENOBUFS` on Linux.
const fn libc_enobufs() -> i32 {
    105
}

impl SocketCan {
    /// Opens `interface`, receiving only `input_ids` (standard IDs) and error frames.
    ///
    /// # Errors
    /// [`BusError::Open`] (no such interface, no CAN support in the kernel …).
    pub fn open(interface: &str, input_ids: &[u32]) -> Result<Self, BusError> {
        let open = |error| BusError::Open {
            interface: interface.to_owned(),
            error,
        };
        let socket = socketcan::tokio::CanSocket::open(interface).map_err(open)?;
        let filters: Vec<CanFilter> = input_ids
            .iter()
            .map(|&id| CanFilter::new(id, STANDARD_ID_MASK))
            .collect();
        socket.set_filters(&filters).map_err(open)?;
        socket.set_error_filter_accept_all().map_err(open)?;
        Ok(Self {
            interface: interface.to_owned(),
            socket,
        })
    }
}

/// Our frame from the crate's.
fn from_socketcan(frame: &socketcan::CanFrame) -> CanFrame {
    let mut data = [0_u8; 8];
    let payload = frame.data();
    let n = payload.len().min(8);
    data[..n].copy_from_slice(&payload[..n]);
    CanFrame {
        id: frame.raw_id() & EXTENDED_ID_MASK,
        extended: frame.is_extended(),
        rtr: frame.is_remote_frame(),
        error: frame.is_error_frame(),
        // `n ≤ 8`.
        dlc: n as u8,
        data,
    }
}

/// The crate's frame from ours (`None` for an ID out of range).
fn to_socketcan(frame: &CanFrame) -> Option<socketcan::CanFrame> {
    let id: Id = if frame.extended {
        ExtendedId::new(frame.id)?.into()
    } else {
        StandardId::new(u16::try_from(frame.id).ok()?)?.into()
    };
    socketcan::CanFrame::new(id, frame.payload())
}

impl Transport for SocketCan {
    fn interface(&self) -> &str {
        &self.interface
    }

    async fn recv(&mut self) -> Result<CanFrame, BusError> {
        let frame = self
            .socket
            .read_frame()
            .await
            .map_err(|error| BusError::Receive {
                interface: self.interface.clone(),
                error,
            })?;
        Ok(from_socketcan(&frame))
    }

    async fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let Some(frame) = to_socketcan(frame) else {
            return Err(BusError::Send {
                interface: self.interface.clone(),
                error: std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!("identifier {:#x} out of range", frame.id),
                ),
                retryable: false,
            });
        };
        self.socket
            .write_frame(frame)
            .await
            .map_err(|error| BusError::Send {
                interface: self.interface.clone(),
                retryable: retryable(&error),
                error,
            })
    }
}
