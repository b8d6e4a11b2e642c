//! [`LiveTurbine`]: the loop element that puts the bus (and the daemon on it) between the
//! simulated sensors, controller and actuators.

use std::time::{Duration, Instant};

use fdid_can::{BlockingTransport, BusError};
use fdid_dbc::Dbc;

use super::frames::{InputEncoder, ReplyDecoder, ReplyPart};
use super::{LiveConfig, LiveError, Stats};
use crate::closed_loop::{ActuatorSetpoints, LoopElement, Tick};
use crate::controller::ControllerOutput;
use crate::sensors::SENSOR_COUNT;

/// Consecutive reply timeouts after which, in lockstep, the daemon is taken as gone.
pub const GONE_AFTER_TIMEOUTS: u32 = 3;
/// How long a wait that is not meant to wait looks for frames already received.
const POLL: Duration = Duration::from_micros(50);
/// Margin kept before the next tick's deadline when waiting in real time.
const DEADLINE_MARGIN: Duration = Duration::from_millis(1);

/// Events of the last tick for the driver to report (rate limited there).
#[derive(Debug, Default)]
pub(crate) struct TickEvents {
    /// A wait for the reply expired.
    pub timeout: bool,
    /// The daemon was just taken as gone (lockstep).
    pub gone: bool,
    /// A reply came again after the daemon was taken as gone.
    pub back: bool,
    /// The first bus error of the tick.
    pub bus_error: Option<BusError>,
}

/// The live turbine's loop element (see the [module docs](super)): corrects the sensors with
/// the daemon's last corrected values, sends the sample's input frames, waits for the daemon's
/// reply and applies its commands.
pub struct LiveTurbine<B: BlockingTransport> {
    bus: B,
    dbc: Dbc,
    config: LiveConfig,
    encoder: InputEncoder,
    decoder: ReplyDecoder,
    /// Corrected values from the reply of the previous tick, for this tick's correction.
    fresh: [Option<f64>; SENSOR_COUNT],
    /// Deadline of the next tick (real time), set by the driver.
    next_deadline: Option<Instant>,
    consecutive_timeouts: u32,
    gone: bool,
    pub(crate) stats: Stats,
    pub(crate) events: TickEvents,
}

impl<B: BlockingTransport> std::fmt::Debug for LiveTurbine<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveTurbine")
            .field("config", &self.config)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl<B: BlockingTransport> LiveTurbine<B> {
    /// A live turbine on `bus`, with the frames of `dbc`.
    ///
    /// # Errors
    /// [`LiveError::Dbc`] when `dbc` lacks the input messages, the daemon's commands or its
    /// status (see [`InputEncoder::new`] and [`ReplyDecoder::new`]).
    pub fn new(bus: B, dbc: Dbc, config: LiveConfig) -> Result<Self, LiveError> {
        let encoder = InputEncoder::new(&dbc)?;
        let decoder = ReplyDecoder::new(&dbc)?;
        Ok(Self {
            bus,
            dbc,
            config,
            encoder,
            decoder,
            fresh: [None; SENSOR_COUNT],
            next_deadline: None,
            consecutive_timeouts: 0,
            gone: false,
            stats: Stats::default(),
            events: TickEvents::default(),
        })
    }

    /// The standard identifiers of the daemon's reply messages (for a receive filter).
    #[must_use]
    pub fn reply_ids(&self) -> Vec<u32> {
        self.decoder.ids(&self.dbc)
    }

    /// The bus.
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// The bus, the turbine ended.
    #[must_use]
    pub fn into_bus(self) -> B {
        self.bus
    }

    /// The DBC.
    #[must_use]
    pub fn dbc(&self) -> &Dbc {
        &self.dbc
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &LiveConfig {
        &self.config
    }

    /// The report so far (see [`LiveReport`](super::LiveReport)).
    #[must_use]
    pub fn report(&self) -> super::LiveReport {
        super::LiveReport::new(&self.stats, &self.dbc, &self.decoder, &self.encoder)
    }

    /// In real time: the deadline of the next tick, which bounds the wait for a reply.
    pub(crate) fn set_next_deadline(&mut self, deadline: Option<Instant>) {
        self.next_deadline = deadline;
    }

    /// Records a bus error of this tick.
    fn bus_error(&mut self, error: BusError) {
        self.stats.bus_errors += 1;
        if self.events.bus_error.is_none() {
            self.events.bus_error = Some(error);
        }
    }

    /// Reads what is already there (late replies of earlier samples): the status is kept, a
    /// command means the daemon answers again. Nothing read here is applied.
    fn drain(&mut self) {
        loop {
            match self.bus.recv_timeout(Duration::ZERO) {
                Ok(Some(frame)) => {
                    let part = self.decoder.absorb(&self.dbc, &frame);
                    if matches!(part, ReplyPart::Commands { .. }) {
                        self.answered_again();
                    }
                }
                Ok(None) => return,
                Err(error) => {
                    self.bus_error(error);
                    return;
                }
            }
        }
    }

    fn answered_again(&mut self) {
        self.consecutive_timeouts = 0;
        if self.gone {
            self.gone = false;
            self.events.back = true;
        }
    }

    /// How long to wait for this sample's reply, from now.
    fn wait_deadline(&self, sent: Instant) -> Instant {
        let by_timeout = sent + self.config.reply_timeout;
        match (self.config.lockstep, self.next_deadline) {
            (false, Some(next)) => {
                by_timeout.min(next.checked_sub(DEADLINE_MARGIN).unwrap_or(next))
            }
            _ => by_timeout,
        }
    }

    /// Waits for this sample's reply (commands, corrected readings, and the status, which the
    /// daemon sends last, received after `sent`) until `deadline`; returns the commands, if
    /// they came, and how the wait ended. A complete reply's substitutes are kept for the next
    /// sample's correction.
    fn wait_reply(&mut self, sent: Instant, deadline: Instant) -> (Option<(f64, f64)>, WaitEnd) {
        let mut commands = None;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let frame = match self.bus.recv_timeout(left) {
                Ok(Some(frame)) => frame,
                Ok(None) => return (commands, WaitEnd::TimedOut),
                Err(error) => {
                    self.bus_error(error);
                    return (commands, WaitEnd::BusError);
                }
            };
            match self.decoder.absorb(&self.dbc, &frame) {
                ReplyPart::Commands {
                    torque_nm,
                    pitch_deg,
                } => commands = Some((torque_nm, pitch_deg)),
                ReplyPart::Status if commands.is_some() => {
                    self.fresh = self.decoder.corrected();
                    let latency = Instant::now().saturating_duration_since(sent);
                    self.stats.add_latency(latency);
                    return (commands, WaitEnd::Complete);
                }
                ReplyPart::Status | ReplyPart::Corrected | ReplyPart::Other => {}
            }
        }
    }
}

/// How a wait for a reply ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WaitEnd {
    Complete,
    TimedOut,
    BusError,
}

impl<B: BlockingTransport> LoopElement for LiveTurbine<B> {
    /// Overwrites each sensor the daemon substitutes (flagged as a substitute for a faulty
    /// sensor) with the value of its reply to the previous sample (a one-sample delay: the
    /// reply to sample `k` comes after the controller of `k` has run). Every other sensor, and
    /// every sensor without such a reply, keeps its own reading.
    fn correct_sensors(
        &mut self,
        _tick: Tick,
        _measured: &[f64; SENSOR_COUNT],
        corrected: &mut [f64; SENSOR_COUNT],
    ) {
        if !self.config.apply_replies {
            return;
        }
        if self.fresh.iter().any(Option::is_some) {
            self.stats.substituted_samples += 1;
        }
        for (c, f) in corrected.iter_mut().zip(&self.fresh) {
            if let Some(v) = f {
                *c = *v;
            }
        }
    }

    /// Sends the sample's input frames and applies the daemon's commands of its reply (the raw
    /// command without one).
    fn compensate(
        &mut self,
        tick: Tick,
        controller: &ControllerOutput,
        measured: &[f64; SENSOR_COUNT],
        setpoints: &mut ActuatorSetpoints,
    ) {
        self.fresh = [None; SENSOR_COUNT];
        self.stats.samples += 1;
        self.drain();
        self.decoder.start_reply();
        let Ok(frames) = self.encoder.encode(
            tick.index,
            measured,
            controller.generator_torque_ref_nm,
            controller.pitch_ref_deg,
        ) else {
            // Not for a DBC the encoder accepted (values are clamped into range first); the
            // raw command, as without a reply.
            self.stats.raw_commands_applied += 1;
            return;
        };
        let mut sent_all = true;
        let dropped = self
            .config
            .drop_frame_every
            .is_some_and(|n| n > 0 && tick.index > 0 && tick.index % n == 0);
        let frames = match frames.split_last() {
            Some((_, rest)) if dropped => {
                self.stats.frames_dropped += 1;
                rest
            }
            _ => frames,
        };
        for frame in frames {
            if let Err(error) = self.bus.send(frame) {
                sent_all = false;
                self.bus_error(error);
                break;
            }
        }
        let sent = Instant::now();
        let mut commands = None;
        if sent_all {
            let waiting = !(self.config.lockstep && self.gone);
            let deadline = if waiting {
                self.wait_deadline(sent)
            } else {
                sent + POLL
            };
            let (got, end) = self.wait_reply(sent, deadline);
            commands = got;
            match end {
                WaitEnd::Complete => self.answered_again(),
                WaitEnd::TimedOut if waiting => {
                    self.stats.reply_timeouts += 1;
                    self.stats.first_timeout_sample.get_or_insert(tick.index);
                    self.events.timeout = true;
                    self.consecutive_timeouts += 1;
                    if self.config.lockstep && self.consecutive_timeouts == GONE_AFTER_TIMEOUTS {
                        self.gone = true;
                        self.events.gone = true;
                    }
                }
                WaitEnd::TimedOut | WaitEnd::BusError => {}
            }
        }
        match commands {
            Some((torque_nm, pitch_deg))
                if self.config.apply_replies && torque_nm.is_finite() && pitch_deg.is_finite() =>
            {
                setpoints.generator_torque_nm = torque_nm;
                setpoints.pitch_deg = [pitch_deg; 3];
                self.stats.daemon_commands_applied += 1;
                self.stats.last_reply_sample = Some(tick.index);
            }
            _ => self.stats.raw_commands_applied += 1,
        }
    }
}
