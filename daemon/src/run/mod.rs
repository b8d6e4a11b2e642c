//! `fdid run`: the daemon on a bus. [`core`] is the logic without I/O; [`serve`] drives it
//! with tokio: frames from the transport, the tick deadlines and the heartbeat on a monotonic
//! clock, output frames sent right after each step (a full transmit queue retried a bounded
//! number of times, then the frame dropped and counted), the interface reopened after it
//! fails, and a clean end on the shutdown signal.

pub mod core;
pub mod in_process;
pub mod logged;
pub mod ticks;
pub mod timeline;

use std::time::{Duration, Instant};

pub use self::core::{Core, Counters, DaemonState, Setup, SetupError, StepReport};
pub use self::in_process::InProcessBus;
use fdid_can::{BusError, Connect, Frame, Transport};

/// Counters of the I/O around the core.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IoCounters {
    /// Frames sent.
    pub sent: u64,
    /// Sends retried (transmit queue full).
    pub retries: u64,
    /// Frames dropped after the last attempt.
    pub dropped: u64,
    /// Times the interface was reopened.
    pub reconnects: u64,
}

/// Timing of the I/O.
#[derive(Debug, Clone, Copy)]
pub struct IoTiming {
    /// Send attempts per frame.
    pub tx_attempts: u32,
    /// Pause between attempts.
    pub tx_retry_delay: Duration,
    /// Pause before reopening a failed interface.
    pub reconnect: Duration,
    /// Heartbeat period.
    pub heartbeat: Duration,
}

impl IoTiming {
    /// The timing of the configuration's `[bus]`.
    #[must_use]
    pub fn of(bus: &crate::config::BusConfig) -> Self {
        Self {
            tx_attempts: bus.tx_attempts,
            tx_retry_delay: Duration::from_micros(bus.tx_retry_delay_us),
            reconnect: Duration::from_millis(bus.reconnect_ms),
            heartbeat: Duration::from_millis(bus.heartbeat_ms),
        }
    }
}

/// Opens a SocketCAN interface for the daemon, with kernel filters on its input identifiers.
#[derive(Debug, Clone)]
pub struct SocketConnector {
    /// The interface (`can0`, `vcan0`).
    pub interface: String,
    /// The identifiers the daemon reads ([`Core::input_ids`]).
    pub ids: Vec<u32>,
}

impl Connect for SocketConnector {
    type Bus = fdid_can::socket::TokioSocket;
    fn connect(&mut self) -> Result<Self::Bus, BusError> {
        fdid_can::socket::TokioSocket::open(&self.interface, &self.ids)
    }
}

/// Callbacks of the loop, for logging and the service manager.
pub trait Events {
    /// A frame received (`rx`) or sent, at monotonic `time_ns`.
    fn frame(&mut self, _rx: bool, _frame: &Frame, _time_ns: u64) {}
    /// A step ran.
    fn step(&mut self, _core: &Core) {}
    /// A bus problem (already counted).
    fn bus_error(&mut self, _error: &BusError) {}
    /// The interface could not be opened (it is missing, or it failed and is being reopened):
    /// the loop waits and tries again; waiting since `since_ns`, now `time_ns` (monotonic).
    fn bus_waiting(&mut self, _error: &BusError, _since_ns: u64, _time_ns: u64) {}
    /// The interface is open, at start or again after [`Events::bus_waiting`].
    fn bus_open(&mut self, _interface: &str, _time_ns: u64) {}
    /// The heartbeat went out: a turn of the loop that runs whether the turbine sends or not.
    fn heartbeat(&mut self, _core: &Core, _time_ns: u64) {}
}

/// No callbacks.
pub struct NoEvents;
impl Events for NoEvents {}

/// Sends `frame` with the bounded retry.
async fn send<T: Transport>(
    bus: &mut T,
    frame: &Frame,
    timing: &IoTiming,
    counters: &mut IoCounters,
) -> Result<(), BusError> {
    let mut attempt = 1;
    loop {
        match bus.send(frame).await {
            Ok(()) => {
                counters.sent += 1;
                return Ok(());
            }
            Err(BusError::Send {
                retryable: true, ..
            }) if attempt < timing.tx_attempts => {
                counters.retries += 1;
                attempt += 1;
                tokio::time::sleep(timing.tx_retry_delay).await;
            }
            Err(e @ BusError::Send { .. }) => {
                counters.dropped += 1;
                tracing::warn!("frame {:#x} dropped: {e}", frame.id);
                return Ok(());
            }
            Err(e) => return Err(e),
        }
    }
}

/// Opens the bus through `connect`, trying again every `timing.reconnect` while it cannot be
/// opened (first after a pause, unless `at_start`), until it opens
/// (`Some`) or `shutdown` resolves first (`None`). Every failed
/// attempt goes to [`Events::bus_waiting`] with the time the wait began. At start, an
/// error that waiting cannot mend (anything but a missing interface,
/// [`BusError::is_missing_interface`]) is returned at once: at start, a wrong name or missing
/// permissions are the operator's to fix, not to wait out.
async fn open_bus<C: Connect, S: Future<Output = ()>>(
    connect: &mut C,
    timing: &IoTiming,
    events: &mut impl Events,
    mut shutdown: std::pin::Pin<&mut S>,
    now_ns: &impl Fn() -> u64,
    at_start: bool,
) -> Result<Option<C::Bus>, BusError> {
    let since_ns = now_ns();
    // After a failure the interface is given `timing.reconnect` first: reopened at once, a
    // down interface would open and fail again in a tight loop.
    let mut wait = !at_start;
    loop {
        if wait {
            tokio::select! {
                biased;
                () = &mut shutdown => return Ok(None),
                () = tokio::time::sleep(timing.reconnect) => {}
            }
        }
        wait = true;
        match connect.connect() {
            Ok(bus) => {
                events.bus_open(bus.interface(), now_ns());
                return Ok(Some(bus));
            }
            Err(e) if at_start && !e.is_missing_interface() => return Err(e),
            Err(e) => {
                events.bus_waiting(&e, since_ns, now_ns());
                tracing::warn!("{e}; trying again in {:?}", timing.reconnect);
            }
        }
    }
}

/// Runs the daemon until `shutdown` completes. Returns the I/O counters.
///
/// The interface is opened first, waited for while it is missing (a hot-plugged adapter);
/// after it fails it is reopened every `timing.reconnect`. `shutdown` ends the loop in every
/// state: waiting for the interface, reconnecting, or running.
///
/// # Errors
/// Only when the interface cannot be opened at start for a reason other than its absence
/// ([`BusError::is_missing_interface`]); later bus failures are retried.
pub async fn serve<C: Connect>(
    core: &mut Core,
    connect: &mut C,
    timing: IoTiming,
    events: &mut impl Events,
    shutdown: impl Future<Output = ()>,
) -> Result<IoCounters, BusError> {
    let started = Instant::now();
    let now_ns = || u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX);
    let mut counters = IoCounters::default();
    tokio::pin!(shutdown);
    let Some(mut bus) =
        open_bus(connect, &timing, events, shutdown.as_mut(), &now_ns, true).await?
    else {
        return Ok(counters);
    };
    let mut heartbeat = tokio::time::interval(timing.heartbeat);
    heartbeat.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut outgoing: Vec<Frame> = Vec::with_capacity(8);
    let mut sent: Vec<Frame> = Vec::with_capacity(8);
    loop {
        let mut received: Option<(Frame, u64)> = None;
        let mut stepped = false;
        let mut failed = false;
        let mut beat = false;
        // The time of this turn's event: the frame's, the clock's cut, the heartbeat's.
        let mut turn_ns = 0;
        let deadline = core
            .next_deadline()
            .map(|ns| tokio::time::Instant::from_std(started + Duration::from_nanos(ns)));
        let sleep = async {
            match deadline {
                Some(d) => tokio::time::sleep_until(d).await,
                None => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            biased;
            () = &mut shutdown => break,
            frame = bus.recv() => match frame {
                Ok(frame) => {
                    let t = now_ns();
                    turn_ns = t;
                    stepped = core.on_frame(&frame, t);
                    received = Some((frame, t));
                }
                Err(e) => {
                    events.bus_error(&e);
                    tracing::error!("{e}; reopening in {:?}", timing.reconnect);
                    failed = true;
                }
            },
            () = sleep => {
                turn_ns = now_ns();
                stepped = core.on_clock(turn_ns);
            }
            _ = heartbeat.tick() => {
                turn_ns = now_ns();
                core.on_heartbeat(turn_ns);
                beat = true;
            }
        }
        // The outputs go on the bus first; the log hears of this turn's frame, step and sent
        // frames afterwards (in that order), off the latency path. A sent frame is logged at
        // the time of the event it answers, as a re-run of the log (`fdid analyze`) gives it
        // again; one per frame would cost 25 MB per hour of log on a bus (timestamps do not
        // compress) for microseconds of send time, which vcan-bench measures.
        outgoing.extend(core.take_output());
        for frame in outgoing.drain(..) {
            match send(&mut bus, &frame, &timing, &mut counters).await {
                Ok(()) => sent.push(frame),
                Err(e) => {
                    // The interface failed while sending: the receive side reconnects.
                    counters.dropped += 1;
                    events.bus_error(&e);
                }
            }
        }
        if let Some((frame, t)) = received {
            events.frame(true, &frame, t);
        }
        if stepped {
            events.step(core);
        }
        for frame in sent.drain(..) {
            events.frame(false, &frame, turn_ns);
        }
        if beat {
            events.heartbeat(core, turn_ns);
        }
        if failed {
            // Reopened outside the select above, so that shutdown is still heard meanwhile.
            match open_bus(connect, &timing, events, shutdown.as_mut(), &now_ns, false).await? {
                Some(b) => {
                    bus = b;
                    counters.reconnects += 1;
                    tracing::info!("{} reopened", bus.interface());
                }
                None => break,
            }
        }
    }
    Ok(counters)
}
