//! SocketCAN (a real `can0` or a `vcan0`) through the `socketcan` crate: [`TokioSocket`] for
//! the daemon's async loop, [`BlockingSocket`] for the simulator's threads and the tests.
//!
//! Both are classic CAN_RAW sockets: CAN FD frames are neither received nor sent (sending one
//! is an `InvalidInput` error). Both narrow what they receive with kernel filters on standard
//! identifiers. As with SocketCAN's defaults, a socket does not receive the frames it sent
//! itself (a second socket of the same process does: filter by identifier).
//!
//! Sending: a full transmit queue (`ENOBUFS`, which the `socketcan` crate does not retry) and
//! an interrupted call are retryable. [`TokioSocket::send`] says so in
//! [`BusError::Send::retryable`] and leaves the retry to its caller's timing;
//! [`BlockingSocket::send`] retries up to [`SEND_ATTEMPTS`] times, [`SEND_RETRY_DELAY`] apart.

use std::io;
use std::time::{Duration, Instant};

use socketcan::{
    CanFilter, EmbeddedFrame as _, ExtendedId, Frame as _, Id, Socket as _, SocketOptions as _,
    StandardId,
};

use crate::frame::{EXTENDED_ID_MASK, Frame, STANDARD_ID_MASK};
use crate::transport::{BlockingTransport, BusError, Transport};

/// `ENOBUFS` on Linux: the interface's transmit queue is full.
const ENOBUFS: i32 = 105;
/// Sends of one frame on a [`BlockingSocket`] while the transmit queue is full, before giving
/// up.
pub const SEND_ATTEMPTS: u32 = 200;
/// Pause between those sends.
pub const SEND_RETRY_DELAY: Duration = Duration::from_micros(100);
/// The shortest wait of [`BlockingSocket::recv_timeout`] (the socket reads nothing with a zero
/// timeout).
pub const POLL: Duration = Duration::from_micros(50);

/// Whether a send error is worth retrying (a full transmit queue, an interrupted call).
fn retryable(e: &io::Error) -> bool {
    e.raw_os_error() == Some(ENOBUFS)
        || matches!(
            e.kind(),
            io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
        )
}

/// Kernel filters passing the standard identifiers `ids`.
fn filters(ids: &[u32]) -> Vec<CanFilter> {
    ids.iter()
        .map(|&id| CanFilter::new(id, STANDARD_ID_MASK))
        .collect()
}

/// Our frame from the crate's (classic: data, remote or error).
fn from_socketcan(frame: &socketcan::CanFrame) -> Frame {
    let id = frame.raw_id() & EXTENDED_ID_MASK;
    let extended = frame.is_extended();
    if frame.is_error_frame() {
        Frame::error_report(id, frame.data())
    } else if frame.is_remote_frame() {
        // `dlc ≤ 8` for a classic frame.
        Frame::remote(id, extended, u8::try_from(frame.dlc()).unwrap_or(8))
    } else {
        Frame::classic(id, extended, frame.data())
    }
}

/// The crate's frame from ours: a classic data or remote frame with an identifier in range.
fn to_socketcan(frame: &Frame) -> Result<socketcan::CanFrame, io::Error> {
    let invalid = |what: String| io::Error::new(io::ErrorKind::InvalidInput, what);
    if frame.fd || frame.error {
        return Err(invalid(
            "only classic data and remote frames are sent (not CAN FD or error frames)".into(),
        ));
    }
    let id: Option<Id> = if frame.extended {
        ExtendedId::new(frame.id).map(Into::into)
    } else {
        u16::try_from(frame.id)
            .ok()
            .and_then(StandardId::new)
            .map(Into::into)
    };
    let id = id.ok_or_else(|| invalid(format!("identifier {:#x} out of range", frame.id)))?;
    let raw = if frame.rtr {
        socketcan::CanFrame::new_remote(id, usize::from(frame.len))
    } else {
        socketcan::CanFrame::new(id, frame.payload())
    };
    raw.ok_or_else(|| invalid(format!("frame {:#x}: bad length {}", frame.id, frame.len)))
}

fn open_error(interface: &str) -> impl Fn(io::Error) -> BusError + '_ {
    move |error| BusError::Open {
        interface: interface.to_owned(),
        error,
    }
}

fn send_error(interface: &str, id: u32, error: io::Error) -> BusError {
    BusError::Send {
        interface: interface.to_owned(),
        id,
        retryable: retryable(&error),
        error,
    }
}

/// An async SocketCAN endpoint (tokio): receives only the configured input identifiers and
/// the kernel's error frames (all classes, so that bus-off and controller problems are
/// counted).
#[derive(Debug)]
pub struct TokioSocket {
    interface: String,
    socket: socketcan::tokio::CanSocket,
}

impl TokioSocket {
    /// Opens `interface`, receiving only `input_ids` (standard identifiers) and error frames.
    /// Needs a tokio runtime with I/O enabled.
    ///
    /// # Errors
    /// [`BusError::Open`] (no such interface, no CAN support in the kernel …).
    pub fn open(interface: &str, input_ids: &[u32]) -> Result<Self, BusError> {
        let open = open_error(interface);
        let socket = socketcan::tokio::CanSocket::open(interface).map_err(&open)?;
        socket.set_filters(&filters(input_ids)).map_err(&open)?;
        socket.set_error_filter_accept_all().map_err(&open)?;
        Ok(Self {
            interface: interface.to_owned(),
            socket,
        })
    }
}

impl Transport for TokioSocket {
    fn interface(&self) -> &str {
        &self.interface
    }

    async fn recv(&mut self) -> Result<Frame, BusError> {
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

    /// Sends once; a full transmit queue is a [`BusError::Send`] with `retryable` set.
    async fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        let raw = to_socketcan(frame).map_err(|e| send_error(&self.interface, frame.id, e))?;
        self.socket
            .write_frame(raw)
            .await
            .map_err(|e| send_error(&self.interface, frame.id, e))
    }
}

/// A blocking SocketCAN endpoint, receiving every frame until narrowed by
/// [`BlockingSocket::receive_only`]; it delivers data frames only (remote frames are skipped,
/// error frames are off as by the kernel's default).
#[derive(Debug)]
pub struct BlockingSocket {
    interface: String,
    socket: socketcan::CanSocket,
}

impl BlockingSocket {
    /// Opens `interface`, receiving every data frame.
    ///
    /// # Errors
    /// [`BusError::Open`].
    pub fn open(interface: &str) -> Result<Self, BusError> {
        let socket = socketcan::CanSocket::open(interface).map_err(open_error(interface))?;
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
        self.socket
            .set_filters(&filters(ids))
            .map_err(open_error(&self.interface))
    }

    /// Sends `frame`; a full transmit queue (`ENOBUFS`) or an interrupted call is retried,
    /// up to [`SEND_ATTEMPTS`] sends [`SEND_RETRY_DELAY`] apart (about 20 ms).
    ///
    /// # Errors
    /// [`BusError::Send`] when the frame could not be sent.
    pub fn send(&self, frame: &Frame) -> Result<(), BusError> {
        let raw = to_socketcan(frame).map_err(|e| send_error(&self.interface, frame.id, e))?;
        let mut attempt = 1;
        loop {
            match self.socket.write_frame(&raw) {
                Ok(()) => return Ok(()),
                Err(e) if retryable(&e) && attempt < SEND_ATTEMPTS => {
                    attempt += 1;
                    std::thread::sleep(SEND_RETRY_DELAY);
                }
                Err(e) => return Err(send_error(&self.interface, frame.id, e)),
            }
        }
    }

    /// The next data frame, waiting at most `timeout` (at least [`POLL`]); `None` when none
    /// came.
    ///
    /// # Errors
    /// [`BusError::Receive`].
    pub fn recv_timeout(&self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        let deadline = Instant::now() + timeout.max(POLL);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            match self.socket.read_frame_timeout(left) {
                Ok(frame) if frame.is_error_frame() || frame.is_remote_frame() => {}
                Ok(frame) => return Ok(Some(from_socketcan(&frame))),
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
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

impl BlockingTransport for BlockingSocket {
    fn interface(&self) -> &str {
        &self.interface
    }

    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        Self::send(self, frame)
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        Self::recv_timeout(self, timeout)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn frames_to_and_from_the_socketcan_crate() {
        for frame in [
            Frame::new(0x123, &[1, 2, 3]),
            Frame::new_extended(0x123, &[]),
            Frame::new(0x7ff, &[0xff; 8]),
            Frame::remote(0x10, false, 4),
            Frame::remote(0x1abc_def0, true, 0),
        ] {
            let raw = to_socketcan(&frame).unwrap();
            assert_eq!(from_socketcan(&raw), frame);
        }
        for bad in [
            Frame::new(0x800, &[]),
            Frame::new_extended(0x2000_0000, &[]),
            Frame::fd(0x1, false, &[0; 12]),
            Frame::error_report(4, &[0; 8]),
        ] {
            let e = to_socketcan(&bad).unwrap_err();
            assert_eq!(e.kind(), io::ErrorKind::InvalidInput, "{bad:?}");
        }
        let error = socketcan::CanFrame::from(
            socketcan::CanErrorFrame::new_error(0x4, &[0, 0x0c, 0, 0, 0, 0, 0, 0]).unwrap(),
        );
        let f = from_socketcan(&error);
        assert!(f.error && f.id == 0x4 && f.payload()[1] == 0x0c, "{f:?}");
    }

    #[test]
    fn a_full_queue_is_retryable_a_down_interface_not() {
        assert!(retryable(&io::Error::from_raw_os_error(ENOBUFS)));
        assert!(retryable(&io::Error::from(io::ErrorKind::Interrupted)));
        // ENETDOWN.
        assert!(!retryable(&io::Error::from_raw_os_error(100)));
    }
}
