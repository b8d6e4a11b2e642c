//! An in-process CAN bus: every frame sent by one endpoint reaches every other endpoint, in
//! order, as on a real bus (and, as on SocketCAN with the default options, not the sender).
//! Unlike a socket it has no filters: an endpoint receives every frame the others send.

use std::sync::{Arc, Mutex};

use tokio::sync::mpsc;

use crate::frame::Frame;
use crate::transport::{BusError, Connect, Transport};

/// Endpoint queues are bounded like a socket's receive buffer; a full one drops (and counts)
/// the frame, as the kernel does.
const QUEUE_FRAMES: usize = 65_536;

#[derive(Default)]
struct Shared {
    endpoints: Vec<(usize, mpsc::Sender<Frame>)>,
    next_id: usize,
    dropped: u64,
}

/// The bus; [`MemoryBus::endpoint`] attaches a new endpoint.
#[derive(Clone, Default)]
pub struct MemoryBus {
    shared: Arc<Mutex<Shared>>,
    name: Arc<str>,
}

impl MemoryBus {
    /// A bus called `name` (the interface name its endpoints report).
    #[must_use]
    pub fn new(name: &str) -> Self {
        Self {
            shared: Arc::default(),
            name: name.into(),
        }
    }

    /// A new endpoint on the bus.
    #[must_use]
    pub fn endpoint(&self) -> MemoryEndpoint {
        let (tx, rx) = mpsc::channel(QUEUE_FRAMES);
        let mut shared = self
            .shared
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let id = shared.next_id;
        shared.next_id += 1;
        shared.endpoints.push((id, tx));
        MemoryEndpoint {
            bus: self.clone(),
            id,
            rx,
        }
    }

    /// Frames dropped because an endpoint's queue was full.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.shared
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .dropped
    }

    fn deliver(&self, from: usize, frame: &Frame) {
        let mut shared = self
            .shared
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let mut dropped = 0;
        shared.endpoints.retain(|(id, tx)| {
            if *id == from {
                return true;
            }
            match tx.try_send(*frame) {
                Ok(()) => true,
                Err(mpsc::error::TrySendError::Full(_)) => {
                    dropped += 1;
                    true
                }
                // The endpoint was dropped.
                Err(mpsc::error::TrySendError::Closed(_)) => false,
            }
        });
        shared.dropped += dropped;
    }
}

/// One endpoint of a [`MemoryBus`].
pub struct MemoryEndpoint {
    bus: MemoryBus,
    id: usize,
    rx: mpsc::Receiver<Frame>,
}

impl MemoryEndpoint {
    /// Sends a frame without waiting (the in-process bus never blocks a sender).
    pub fn send_now(&self, frame: &Frame) {
        self.bus.deliver(self.id, frame);
    }

    /// The next frame if one is queued.
    pub fn try_recv(&mut self) -> Option<Frame> {
        self.rx.try_recv().ok()
    }
}

impl Transport for MemoryEndpoint {
    fn interface(&self) -> &str {
        &self.bus.name
    }

    async fn recv(&mut self) -> Result<Frame, BusError> {
        self.rx.recv().await.ok_or_else(|| BusError::Closed {
            interface: self.bus.name.to_string(),
        })
    }

    async fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        self.send_now(frame);
        Ok(())
    }
}

/// Connects a loop that reconnects (the daemon's `run::serve`) to one in-process endpoint; a
/// second connection (after the endpoint failed) finds the bus closed.
pub struct MemoryConnector(pub Option<MemoryEndpoint>);

impl Connect for MemoryConnector {
    type Bus = MemoryEndpoint;
    fn connect(&mut self) -> Result<MemoryEndpoint, BusError> {
        self.0.take().ok_or_else(|| BusError::Closed {
            interface: "memory".into(),
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[tokio::test]
    async fn every_other_endpoint_hears_a_frame_the_sender_not() {
        let bus = MemoryBus::new("mem0");
        let mut a = bus.endpoint();
        let mut b = bus.endpoint();
        let mut c = bus.endpoint();
        let frame = Frame::fd(0x123, true, &[7; 20]);
        a.send(&frame).await.unwrap();
        assert_eq!(b.recv().await.unwrap(), frame);
        assert_eq!(c.try_recv(), Some(frame));
        assert_eq!(a.try_recv(), None);
        assert_eq!(a.interface(), "mem0");
        let mut connector = MemoryConnector(Some(b));
        assert!(connector.connect().is_ok());
        assert!(matches!(connector.connect(), Err(BusError::Closed { .. })));
    }
}
