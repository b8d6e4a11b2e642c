//! The daemon's [`Core`] behind a blocking CAN transport, in the same process: what a turbine
//! (`synth::live::LiveTurbine`) sends is stepped through the core at once and its reply is
//! there to receive, on a virtual clock. The closed-loop tests and campaigns run the daemon's
//! whole frame path (DBC decoding, tick assembly, engine, diagnosis bank, encoding) this way
//! without a CAN interface and faster than real time.
//!
//! The clock starts at 0 and moves by [`FRAME_SPACING_NS`] per frame received, and to the
//! core's next deadline when a receive would otherwise wait for it: a tick with a frame
//! missing is cut at its deadline (a stale sample), as on a bus.

use std::collections::VecDeque;
use std::time::Duration;

use fdid_can::{BlockingTransport, BusError, Frame};

use super::core::Core;

/// Virtual time between two frames sent to the core [ns] (the six input frames of a sample
/// then take 0.6 ms, well inside the default 5 ms tick deadline).
pub const FRAME_SPACING_NS: u64 = 100_000;

/// A [`Core`] as a [`BlockingTransport`] (see the module documentation).
pub struct InProcessBus {
    core: Core,
    clock_ns: u64,
    replies: VecDeque<Frame>,
}

impl InProcessBus {
    /// The transport around `core`, its clock at 0.
    #[must_use]
    pub fn new(core: Core) -> Self {
        Self {
            core,
            clock_ns: 0,
            replies: VecDeque::with_capacity(32),
        }
    }

    /// The core (its counters and last report).
    #[must_use]
    pub fn core(&self) -> &Core {
        &self.core
    }

    /// The virtual clock [ns].
    #[must_use]
    pub fn clock_ns(&self) -> u64 {
        self.clock_ns
    }

    fn collect(&mut self) {
        self.replies.extend(self.core.take_output());
    }
}

impl BlockingTransport for InProcessBus {
    fn interface(&self) -> &str {
        "in-process"
    }

    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        self.clock_ns = self.clock_ns.saturating_add(FRAME_SPACING_NS);
        self.core.on_frame(frame, self.clock_ns);
        self.collect();
        Ok(())
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        if let Some(frame) = self.replies.pop_front() {
            return Ok(Some(frame));
        }
        let until = self
            .clock_ns
            .saturating_add(u64::try_from(timeout.as_nanos()).unwrap_or(u64::MAX));
        match self.core.next_deadline() {
            Some(deadline) if deadline <= until => {
                self.clock_ns = self.clock_ns.max(deadline);
                self.core.on_clock(self.clock_ns);
                self.collect();
            }
            _ => self.clock_ns = until,
        }
        Ok(self.replies.pop_front())
    }
}
