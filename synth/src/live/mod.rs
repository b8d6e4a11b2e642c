//! The simulated turbine live on a CAN bus (`synth turbine`): the plant and its baseline
//! controller run tick by tick, the sensors and the controller's commands go onto the bus as
//! the DBC's input frames, and the daemon's compensated commands come back to the actuators.
//!
//! [`LiveTurbine`] is a [`LoopElement`](crate::closed_loop::LoopElement); at tick `k`:
//!
//! 1. [`correct_sensors`](crate::closed_loop::LoopElement::correct_sensors): every sensor the
//!    daemon publishes a corrected value of (a signal `<sensor>_corrected` in an `Fdid`
//!    message; `rotor_speed_corrected` corrects `rotor_speed_m1`) is overwritten with the value
//!    of the daemon's reply to sample `k − 1`: **a one-sample delay**, since the daemon can only
//!    answer sample `k` once the controller of tick `k` has produced its commands. Without a
//!    reply to `k − 1` the measured value stays. The benchmark's baseline controller reads the
//!    generator speed and power only, so a corrected rotor speed reaches the controller's input
//!    array without changing its output.
//! 2. [`compensate`](crate::closed_loop::LoopElement::compensate): frames already received
//!    (late replies) are drained (the status is kept, nothing is applied); the sample's input
//!    frames are sent (every message of the `Turbine` and `Controller` nodes, counter
//!    `k mod 16`); then the turbine waits for the reply: one commands, one corrected and one
//!    status message received after the send. The reply's commands (torque, and the
//!    collective pitch on all three blades) become the setpoints, as decoded, that is
//!    quantised by the DBC (0.01 N·m, 0.01°); without them the raw controller command is
//!    applied. Commands that came in an incomplete reply are applied too (and the wait still
//!    counts as a timeout).
//!
//! [`run`] drives the ticks: in lockstep ([`LiveConfig::lockstep`]) as fast as the daemon
//! answers, waiting up to [`LiveConfig::reply_timeout`]; after
//! [`GONE_AFTER_TIMEOUTS`] consecutive timeouts the daemon is taken as gone and the turbine
//! only looks for frames already there (replies that do arrive are still applied; the next late
//! command makes it wait again). Lockstep is deterministic on the turbine's side: against a
//! daemon whose replies depend on the frames only, the same run gives the same samples. In
//! real time, tick `k` is due at `t0 + k·Ts` on the monotonic
//! clock (sleep, then spin the last millisecond; a late tick runs at once and is counted, none
//! is skipped), and the wait for a reply ends at the earlier of the reply timeout and the next
//! tick's deadline minus 1 ms.
//!
//! `fdid` is such a daemon: its compensation steps in sample time, not wall-clock time, so a
//! lockstep run against it depends on the frames only (as long as no sample is cut by its
//! tick deadline, which a stalled sender can cause).
//!
//! A bus error (interface down …) is counted, reported once a second and treated like a
//! missing reply. The per-tick path allocates nothing (buffers are planned at start) except on
//! errors.
//!
//! The bus is behind [`BlockingTransport`], implemented by `fdid_can::BlockingSocket` and by
//! in-memory fakes in tests.

mod element;
pub mod frames;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use fdid_can::{BlockingTransport, BusError};
use fdid_dbc::Dbc;

pub use element::{GONE_AFTER_TIMEOUTS, LiveTurbine};

use crate::output::{OutputError, RunWriter};
use crate::sim::Simulation;

/// How the live turbine runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LiveConfig {
    /// No real-time pacing: each tick waits for the daemon's reply (up to `reply_timeout`).
    pub lockstep: bool,
    /// Longest wait for a reply.
    pub reply_timeout: Duration,
    /// Every this many samples (from sample `n` on), the sample's last input frame is not sent:
    /// a lost frame on purpose, for the daemon's ride-through (`synth turbine
    /// --drop-frame-every`). `None`: every frame is sent.
    pub drop_frame_every: Option<u64>,
    /// Whether the daemon's replies drive the turbine (its commands to the actuators, its
    /// substitutes to the controller and pitch loops); `false`: the turbine runs on its own
    /// readings and commands, the daemon only monitors (`synth turbine --monitor`).
    pub apply_replies: bool,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            lockstep: false,
            reply_timeout: Duration::from_millis(200),
            drop_frame_every: None,
            apply_replies: true,
        }
    }
}

/// Why the live turbine cannot start or stopped.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The DBC lacks what the live turbine needs.
    #[error("DBC: {0}")]
    Dbc(String),
    /// Writing the run failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// Counts kept while running.
#[derive(Debug, Clone, Default)]
pub(crate) struct Stats {
    pub samples: u64,
    pub daemon_commands_applied: u64,
    pub raw_commands_applied: u64,
    pub reply_timeouts: u64,
    pub first_timeout_sample: Option<u64>,
    pub last_reply_sample: Option<u64>,
    pub bus_errors: u64,
    pub late_ticks: u64,
    pub replies: u64,
    pub latency_sum_s: f64,
    pub latency_max_s: f64,
    pub frames_dropped: u64,
    pub substituted_samples: u64,
}

impl Stats {
    fn add_latency(&mut self, latency: Duration) {
        let s = latency.as_secs_f64();
        self.replies += 1;
        self.latency_sum_s += s;
        self.latency_max_s = self.latency_max_s.max(s);
    }
}

/// The daemon's last status frame, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusReport {
    /// `state` (0 starting, 1 compensating, 2 pass-through, 3 fault).
    pub state: u8,
    /// Every `reason_*` bit of the status message, by signal name, in DBC order.
    pub reasons: Vec<(String, bool)>,
}

impl serde::Serialize for StatusReport {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap as _;
        let mut map = serializer.serialize_map(Some(1 + self.reasons.len()))?;
        map.serialize_entry("state", &self.state)?;
        for (name, bit) in &self.reasons {
            map.serialize_entry(name, bit)?;
        }
        map.end()
    }
}

/// What a live run did (printed at the end; `--report-json` writes it as JSON).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LiveReport {
    /// Samples simulated.
    pub samples: u64,
    /// Samples whose setpoints were the daemon's commands.
    pub daemon_commands_applied: u64,
    /// Samples whose setpoints were the raw controller commands (no reply).
    pub raw_commands_applied: u64,
    /// Waits for a reply that expired (while the daemon is taken as gone, the turbine does not
    /// wait, and samples without a reply are not counted here but as raw commands).
    pub reply_timeouts: u64,
    /// The sample of the first expired wait.
    pub first_timeout_sample: Option<u64>,
    /// The last sample whose setpoints were the daemon's.
    pub last_reply_sample: Option<u64>,
    /// Mean time from the send of a sample to its complete reply [ms] (0 without replies).
    pub mean_reply_latency_ms: f64,
    /// Longest such time [ms].
    pub max_reply_latency_ms: f64,
    /// The last status frame received.
    pub last_status: Option<StatusReport>,
    /// Bus errors (send or receive).
    pub bus_errors: u64,
    /// In real time: ticks that started more than 1 ms after their deadline.
    pub late_ticks: u64,
    /// Reply frames that did not decode (wrong length, bad checksum).
    pub malformed_replies: u64,
    /// Input values sent clamped to their signal's range.
    pub clamped_values: u64,
    /// Input frames left out on purpose (`drop_frame_every`).
    pub frames_dropped: u64,
    /// Samples whose controller or pitch loops read at least one of the daemon's substitutes.
    pub substituted_samples: u64,
    /// Whether the run was stopped by a signal before its end.
    pub interrupted: bool,
    /// The MCAP file written, if any (set by the caller).
    pub out: Option<String>,
}

impl LiveReport {
    fn new(
        stats: &Stats,
        dbc: &Dbc,
        decoder: &frames::ReplyDecoder,
        encoder: &frames::InputEncoder,
    ) -> Self {
        let last_status = decoder.status_values().map(|values| {
            let mut state = 0;
            let mut reasons = Vec::new();
            if let Some(m) = dbc.messages().get(decoder.status_message()) {
                for (s, v) in m.signals().iter().zip(values) {
                    if s.name == "state" {
                        state = v.round().clamp(0.0, 255.0) as u8;
                    } else if s.name.starts_with("reason_") {
                        reasons.push((s.name.clone(), *v != 0.0));
                    }
                }
            }
            StatusReport { state, reasons }
        });
        let mean = if stats.replies == 0 {
            0.0
        } else {
            1e3 * stats.latency_sum_s / stats.replies as f64
        };
        Self {
            samples: stats.samples,
            daemon_commands_applied: stats.daemon_commands_applied,
            raw_commands_applied: stats.raw_commands_applied,
            reply_timeouts: stats.reply_timeouts,
            first_timeout_sample: stats.first_timeout_sample,
            last_reply_sample: stats.last_reply_sample,
            mean_reply_latency_ms: mean,
            max_reply_latency_ms: 1e3 * stats.latency_max_s,
            last_status,
            bus_errors: stats.bus_errors,
            late_ticks: stats.late_ticks,
            malformed_replies: decoder.malformed(),
            clamped_values: encoder.clamped(),
            frames_dropped: stats.frames_dropped,
            substituted_samples: stats.substituted_samples,
            interrupted: false,
            out: None,
        }
    }
}

/// State names of the status frame's `state`.
fn state_name(state: u8) -> &'static str {
    match state {
        0 => "starting",
        1 => "compensating",
        2 => "pass-through",
        3 => "fault",
        _ => "unknown",
    }
}

impl std::fmt::Display for LiveReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} samples{}: the daemon's commands applied to {}, the raw controller command to {}; \
             {} reply timeouts",
            self.samples,
            if self.interrupted {
                " (interrupted)"
            } else {
                ""
            },
            self.daemon_commands_applied,
            self.raw_commands_applied,
            self.reply_timeouts,
        )?;
        if let Some(first) = self.first_timeout_sample {
            write!(f, " (first at sample {first})")?;
        }
        match self.last_reply_sample {
            Some(last) => write!(f, ", last reply applied at sample {last}")?,
            None => write!(f, ", no reply applied")?,
        }
        write!(
            f,
            "; reply latency mean {:.3} ms, max {:.3} ms",
            self.mean_reply_latency_ms, self.max_reply_latency_ms
        )?;
        match &self.last_status {
            Some(status) => {
                write!(
                    f,
                    "; last status {} ({})",
                    status.state,
                    state_name(status.state)
                )?;
                let set: Vec<&str> = status
                    .reasons
                    .iter()
                    .filter(|(_, bit)| *bit)
                    .map(|(name, _)| name.as_str())
                    .collect();
                if set.is_empty() {
                    write!(f, " with no reason bit set")?;
                } else {
                    write!(f, " with {}", set.join(", "))?;
                }
            }
            None => write!(f, "; no status received")?,
        }
        if self.bus_errors > 0 {
            write!(f, "; {} bus errors", self.bus_errors)?;
        }
        if self.late_ticks > 0 {
            write!(f, "; {} ticks started late", self.late_ticks)?;
        }
        if self.malformed_replies > 0 {
            write!(f, "; {} malformed reply frames", self.malformed_replies)?;
        }
        if self.clamped_values > 0 {
            write!(f, "; {} input values sent clamped", self.clamped_values)?;
        }
        if self.substituted_samples > 0 {
            write!(
                f,
                "; substitutes for faulty sensors read in {} samples",
                self.substituted_samples
            )?;
        }
        if self.frames_dropped > 0 {
            write!(
                f,
                "; {} input frames left out on purpose",
                self.frames_dropped
            )?;
        }
        match &self.out {
            Some(out) => write!(f, "; run written to {out}."),
            None => write!(f, "."),
        }
    }
}

/// Something worth telling the user during a run (rate limited by [`run`]).
#[derive(Debug)]
pub enum Notice<'a> {
    /// The first wait for a reply expired.
    FirstTimeout {
        /// Sample index.
        sample: u64,
    },
    /// Waits that expired since the last notice (at most one a second).
    Timeouts {
        /// Since the last notice.
        since_last: u64,
        /// In all.
        total: u64,
    },
    /// The daemon is taken as gone (lockstep): the turbine stops waiting.
    DaemonGone {
        /// Sample index.
        sample: u64,
    },
    /// A reply came again after the daemon was taken as gone.
    DaemonBack {
        /// Sample index.
        sample: u64,
    },
    /// A bus error (the first of a second; the others are counted).
    BusError {
        /// Sample index.
        sample: u64,
        /// The error.
        error: &'a BusError,
        /// Bus errors in all.
        total: u64,
    },
    /// Progress, every few seconds.
    Progress {
        /// Samples done.
        samples: u64,
        /// Samples of the run.
        total: u64,
        /// Simulated time [s].
        simulated_s: f64,
        /// Samples with the daemon's commands applied.
        daemon_commands_applied: u64,
        /// Expired waits.
        reply_timeouts: u64,
    },
}

/// Interval of [`Notice::Progress`].
const PROGRESS_INTERVAL: Duration = Duration::from_secs(5);
/// Least interval between two summaries of timeouts or bus errors.
const SUMMARY_INTERVAL: Duration = Duration::from_secs(1);
/// The last stretch before a deadline that is spun rather than slept.
const SPIN: Duration = Duration::from_millis(1);
/// A tick that starts this much after its deadline is late (counted; it runs at once, no tick
/// is skipped).
const LATE: Duration = Duration::from_millis(1);

/// Runs `sim` to its end (or until `cancel` is set, at the end of a tick) with `turbine` in
/// the loop, writing every sample to `writer` and telling `notice` what happened.
///
/// # Errors
/// [`LiveError::Output`] when the writer fails.
pub fn run<B: BlockingTransport>(
    sim: &mut Simulation,
    turbine: &mut LiveTurbine<B>,
    writer: &mut dyn RunWriter,
    cancel: &AtomicBool,
    mut notice: impl FnMut(&Notice<'_>),
) -> Result<LiveReport, LiveError> {
    let ts = sim.scenario().sample_time_s;
    let total = sim.total_samples();
    let lockstep = turbine.config().lockstep;
    let t0 = Instant::now();
    let due = |k: u64| t0 + Duration::from_secs_f64(k as f64 * ts);
    let mut last_progress = t0;
    let mut last_summary = t0;
    let mut timeouts_reported = 0;
    let mut bus_errors_reported = 0;
    let mut interrupted = false;
    loop {
        let k = sim.next_index();
        if k >= total {
            break;
        }
        if !lockstep {
            let due_k = due(k);
            sleep_until(due_k);
            if Instant::now().saturating_duration_since(due_k) > LATE {
                turbine.stats.late_ticks += 1;
            }
            turbine.set_next_deadline(Some(due(k + 1)));
        }
        let Some(sample) = sim.next_sample_with(turbine) else {
            break;
        };
        writer.write_sample(sample)?;

        let events = std::mem::take(&mut turbine.events);
        let stats = &turbine.stats;
        if events.timeout && stats.reply_timeouts == 1 {
            notice(&Notice::FirstTimeout { sample: k });
            timeouts_reported = 1;
        }
        if events.gone {
            notice(&Notice::DaemonGone { sample: k });
        }
        if events.back {
            notice(&Notice::DaemonBack { sample: k });
        }
        let now = Instant::now();
        if let Some(error) = &events.bus_error {
            if bus_errors_reported == 0 || now - last_summary >= SUMMARY_INTERVAL {
                notice(&Notice::BusError {
                    sample: k,
                    error,
                    total: stats.bus_errors,
                });
                bus_errors_reported = stats.bus_errors;
                last_summary = now;
            }
        }
        if stats.reply_timeouts > timeouts_reported && now - last_summary >= SUMMARY_INTERVAL {
            notice(&Notice::Timeouts {
                since_last: stats.reply_timeouts - timeouts_reported,
                total: stats.reply_timeouts,
            });
            timeouts_reported = stats.reply_timeouts;
            last_summary = now;
        }
        if now - last_progress >= PROGRESS_INTERVAL {
            notice(&Notice::Progress {
                samples: k + 1,
                total,
                simulated_s: (k + 1) as f64 * ts,
                daemon_commands_applied: stats.daemon_commands_applied,
                reply_timeouts: stats.reply_timeouts,
            });
            last_progress = now;
        }
        if cancel.load(Ordering::Relaxed) {
            interrupted = k + 1 < total;
            break;
        }
    }
    let stats = &turbine.stats;
    if stats.reply_timeouts > timeouts_reported && timeouts_reported > 0 {
        notice(&Notice::Timeouts {
            since_last: stats.reply_timeouts - timeouts_reported,
            total: stats.reply_timeouts,
        });
    }
    let mut report = turbine.report();
    report.interrupted = interrupted;
    Ok(report)
}

/// Sleeps until close to `deadline`, then spins to it.
fn sleep_until(deadline: Instant) {
    let now = Instant::now();
    if deadline > now + SPIN {
        std::thread::sleep(deadline - now - SPIN);
    }
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}
