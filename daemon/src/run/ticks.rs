//! Tick assembly: which input frames belong to sample `k`.
//!
//! The turbine sends every input message once per sample, all with the same rolling counter.
//! A tick is complete when every input message has arrived with the tick's counter. It is cut
//! short, with the missing messages stale, when a frame with another counter arrives (the next
//! sample started) or when the deadline after the tick's first frame passes. A frame that
//! arrives after its tick was cut (its counter is the cut tick's) is late: it opens no tick of
//! its own, which would step a sample that is not there.

/// What the assembler says about a frame or the clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickEvent {
    /// Nothing to do yet.
    Pending,
    /// The frame belongs to the tick cut last (its counter): it is late, the step has run.
    Late,
    /// The tick is complete: run the step with every input fresh.
    Complete,
    /// The tick ended with the messages whose bit is set in `missing` not received: run the
    /// step with those stale.
    Cut {
        /// Bit `i` set: input message `i` missing.
        missing: u64,
    },
}

/// The state of the current tick.
#[derive(Debug, Clone)]
pub struct TickAssembler {
    messages: usize,
    /// Bit `i`: input message `i` arrived in this tick.
    arrived: u64,
    counter: Option<u8>,
    /// Monotonic time of the tick's first frame [ns].
    started_ns: Option<u64>,
    deadline_ns: u64,
    /// What the last [`TickAssembler::arrive`] returned.
    last: TickEvent,
    /// The counter of the tick cut last, while no later tick has ended.
    cut_counter: Option<u8>,
}

impl TickAssembler {
    /// An assembler for `messages` input messages (at most 64), cutting ticks `deadline_ns`
    /// after their first frame.
    #[must_use]
    pub fn new(messages: usize, deadline_ns: u64) -> Self {
        Self {
            messages: messages.min(64),
            arrived: 0,
            counter: None,
            started_ns: None,
            deadline_ns,
            last: TickEvent::Pending,
            cut_counter: None,
        }
    }

    fn all(&self) -> u64 {
        if self.messages >= 64 {
            u64::MAX
        } else {
            (1_u64 << self.messages) - 1
        }
    }

    fn reset(&mut self) {
        self.arrived = 0;
        self.counter = None;
        self.started_ns = None;
    }

    /// Ends the current tick as cut: what is missing.
    fn cut(&mut self) -> TickEvent {
        let missing = self.all() & !self.arrived;
        self.cut_counter = self.counter;
        self.reset();
        TickEvent::Cut { missing }
    }

    /// Input message `index` arrived at `now_ns` with rolling counter `counter` (`None` if the
    /// message has none). Returns the end of the *previous* tick when this frame starts a new
    /// one ([`TickEvent::Cut`]), or [`TickEvent::Complete`] when this frame completes the tick.
    /// After a `Cut`, call [`TickAssembler::arrive`] again for the same frame.
    pub fn arrive(&mut self, index: usize, counter: Option<u8>, now_ns: u64) -> TickEvent {
        self.last = self.register(index, counter, now_ns);
        self.last
    }

    /// What the last [`TickAssembler::arrive`] returned.
    #[must_use]
    pub fn last_event(&self) -> TickEvent {
        self.last
    }

    fn register(&mut self, index: usize, counter: Option<u8>, now_ns: u64) -> TickEvent {
        if index >= self.messages {
            return TickEvent::Pending;
        }
        let bit = 1_u64 << index;
        if counter.is_some() && counter == self.cut_counter {
            return TickEvent::Late;
        }
        let other_sample = match (self.counter, counter) {
            (Some(a), Some(b)) => a != b,
            // Without counters, a repeated message means the next sample.
            _ => self.arrived & bit != 0,
        };
        if self.started_ns.is_some() && other_sample {
            return self.cut();
        }
        if self.started_ns.is_none() {
            self.started_ns = Some(now_ns);
            self.counter = counter;
        }
        self.arrived |= bit;
        if self.arrived == self.all() {
            self.cut_counter = None;
            self.reset();
            TickEvent::Complete
        } else {
            TickEvent::Pending
        }
    }

    /// When the current tick must be cut, if one is open [ns].
    #[must_use]
    pub fn deadline(&self) -> Option<u64> {
        self.started_ns.map(|t| t.saturating_add(self.deadline_ns))
    }

    /// Cuts the current tick if its deadline has passed at `now_ns`.
    pub fn check_deadline(&mut self, now_ns: u64) -> TickEvent {
        match self.deadline() {
            Some(d) if now_ns >= d => self.cut(),
            _ => TickEvent::Pending,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_complete_cut_by_counter_and_by_deadline() {
        let mut t = TickAssembler::new(3, 5_000_000);
        assert_eq!(t.arrive(0, Some(1), 0), TickEvent::Pending);
        assert_eq!(t.arrive(2, Some(1), 100), TickEvent::Pending);
        assert_eq!(t.arrive(1, Some(1), 200), TickEvent::Complete);
        assert_eq!(t.deadline(), None);
        // Message 1 of sample 2 is lost: sample 3's first frame cuts sample 2.
        assert_eq!(t.arrive(0, Some(2), 10_000_000), TickEvent::Pending);
        assert_eq!(t.arrive(2, Some(2), 10_000_100), TickEvent::Pending);
        assert_eq!(
            t.arrive(0, Some(3), 20_000_000),
            TickEvent::Cut { missing: 0b010 }
        );
        assert_eq!(t.arrive(0, Some(3), 20_000_000), TickEvent::Pending);
        assert_eq!(t.check_deadline(24_999_999), TickEvent::Pending);
        assert_eq!(
            t.check_deadline(25_000_000),
            TickEvent::Cut { missing: 0b110 }
        );
        // Without counters a repeated message starts the next sample.
        assert_eq!(t.arrive(1, None, 30_000_000), TickEvent::Pending);
        assert_eq!(
            t.arrive(1, None, 40_000_000),
            TickEvent::Cut { missing: 0b101 }
        );
        assert_eq!(
            t.arrive(7, None, 0),
            TickEvent::Pending,
            "unknown index ignored"
        );
    }

    #[test]
    fn a_frame_after_its_tick_was_cut_is_late_and_opens_no_tick() {
        let mut t = TickAssembler::new(3, 5_000_000);
        assert_eq!(t.arrive(0, Some(4), 0), TickEvent::Pending);
        assert_eq!(t.arrive(1, Some(4), 100), TickEvent::Pending);
        assert_eq!(
            t.check_deadline(5_000_000),
            TickEvent::Cut { missing: 0b100 }
        );
        // Message 2 of sample 4 comes 1 ms after the cut: late, no tick opened.
        assert_eq!(t.arrive(2, Some(4), 6_000_000), TickEvent::Late);
        assert_eq!(t.deadline(), None);
        // Sample 5 assembles as usual, with no cut of a tick of one late frame.
        assert_eq!(t.arrive(0, Some(5), 10_000_000), TickEvent::Pending);
        assert_eq!(t.arrive(2, Some(4), 10_000_100), TickEvent::Late);
        assert_eq!(t.arrive(1, Some(5), 10_000_200), TickEvent::Pending);
        assert_eq!(t.arrive(2, Some(5), 10_000_300), TickEvent::Complete);
        // Once a later tick has ended, the counter is an ordinary one again (it wraps).
        assert_eq!(t.arrive(0, Some(4), 20_000_000), TickEvent::Pending);
    }
}
