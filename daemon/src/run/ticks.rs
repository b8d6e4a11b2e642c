//! Tick assembly: which input frames belong to sample `k`.
//!
//! The turbine sends every input message once per sample, all with the same rolling counter.
//! A tick is complete when every input message has arrived with the tick's counter. It is cut
//! short, with the missing messages stale, when a frame with another counter arrives (the next
//! sample started) or when the deadline after the tick's first frame passes.

/// What the assembler says about a frame or the clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickEvent {
    /// Nothing to do yet.
    Pending,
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
        let other_sample = match (self.counter, counter) {
            (Some(a), Some(b)) => a != b,
            // Without counters, a repeated message means the next sample.
            _ => self.arrived & bit != 0,
        };
        if self.started_ns.is_some() && other_sample {
            let missing = self.all() & !self.arrived;
            self.reset();
            return TickEvent::Cut { missing };
        }
        if self.started_ns.is_none() {
            self.started_ns = Some(now_ns);
            self.counter = counter;
        }
        self.arrived |= bit;
        if self.arrived == self.all() {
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
            Some(d) if now_ns >= d => {
                let missing = self.all() & !self.arrived;
                self.reset();
                TickEvent::Cut { missing }
            }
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
}
