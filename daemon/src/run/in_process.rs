//! The daemon's [`Core`] behind a blocking CAN transport, in the same process: what a turbine
//! (`synth::live::LiveTurbine`) sends is stepped through the core at once and its reply is
//! there to receive, on a virtual clock. The closed-loop tests and campaigns run the daemon's
//! whole frame path (DBC decoding, tick assembly, engine, diagnosis bank, encoding) this way
//! without a CAN interface and faster than real time.
//!
//! The clock starts at 0 and moves by [`FRAME_SPACING_NS`] per frame received, and to the
//! core's next deadline when a receive would otherwise wait for it: a tick with a frame
//! missing is cut at its deadline (a stale sample), as on a bus.
//!
//! With [`InProcessBus::with_events`] the frames and steps also reach an [`Events`] sink in the
//! order [`super::serve`] gives them (the received frame, the step, the frames sent), and the
//! heartbeat runs on the virtual clock: `fdid demo` logs to MCAP through the daemon's own
//! [`super::logged::LoggedEvents`] this way.

use std::collections::VecDeque;
use std::time::Duration;

use fdid_can::{BlockingTransport, BusError, Frame};

use super::core::Core;
use super::{Events, NoEvents};

/// Virtual time between two frames sent to the core [ns] (the six input frames of a sample
/// then take 0.6 ms, well inside the default 5 ms tick deadline).
pub const FRAME_SPACING_NS: u64 = 100_000;

/// A [`Core`] as a [`BlockingTransport`] (see the module documentation).
pub struct InProcessBus<E: Events = NoEvents> {
    core: Core,
    clock_ns: u64,
    replies: VecDeque<Frame>,
    events: E,
    /// Heartbeat period and the virtual time of the next beat [ns]; `None`: no heartbeat.
    heartbeat: Option<(u64, u64)>,
}

impl InProcessBus {
    /// The transport around `core`, its clock at 0, without events or heartbeat.
    #[must_use]
    pub fn new(core: Core) -> Self {
        Self::with_events(core, NoEvents, None)
    }
}

impl<E: Events> InProcessBus<E> {
    /// The transport around `core` telling `events` of every frame and step, with the heartbeat
    /// every `heartbeat` of virtual time (`None`: none).
    #[must_use]
    pub fn with_events(core: Core, events: E, heartbeat: Option<Duration>) -> Self {
        let heartbeat = heartbeat
            .map(|period| u64::try_from(period.as_nanos()).unwrap_or(u64::MAX).max(1))
            .map(|period| (period, period));
        Self {
            core,
            clock_ns: 0,
            replies: VecDeque::with_capacity(32),
            events,
            heartbeat,
        }
    }

    /// The core (its counters and last report).
    #[must_use]
    pub fn core(&self) -> &Core {
        &self.core
    }

    /// The events sink.
    #[must_use]
    pub fn events(&self) -> &E {
        &self.events
    }

    /// The events sink, mutable.
    pub fn events_mut(&mut self) -> &mut E {
        &mut self.events
    }

    /// The core and the events sink, taken apart.
    #[must_use]
    pub fn into_parts(self) -> (Core, E) {
        (self.core, self.events)
    }

    /// The virtual clock [ns].
    #[must_use]
    pub fn clock_ns(&self) -> u64 {
        self.clock_ns
    }

    /// Beats the heartbeats that fell due up to the clock.
    fn beat(&mut self) {
        while let Some((period, next)) = self.heartbeat {
            if next > self.clock_ns {
                break;
            }
            self.core.on_heartbeat(next);
            self.heartbeat = Some((period, next.saturating_add(period)));
        }
    }

    /// Takes the core's output frames into the replies (and to the events), after the step
    /// (if `stepped`) that made them.
    fn collect(&mut self, stepped: bool) {
        self.beat();
        if stepped {
            self.events.step(&self.core);
        }
        let start = self.replies.len();
        self.replies.extend(self.core.take_output());
        for frame in self.replies.range(start..) {
            self.events.frame(false, frame, self.clock_ns);
        }
    }
}

impl<E: Events> BlockingTransport for InProcessBus<E> {
    fn interface(&self) -> &str {
        "in-process"
    }

    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        self.clock_ns = self.clock_ns.saturating_add(FRAME_SPACING_NS);
        let stepped = self.core.on_frame(frame, self.clock_ns);
        self.events.frame(true, frame, self.clock_ns);
        self.collect(stepped);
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
                let stepped = self.core.on_clock(self.clock_ns);
                self.collect(stepped);
            }
            _ => self.clock_ns = until,
        }
        Ok(self.replies.pop_front())
    }
}
