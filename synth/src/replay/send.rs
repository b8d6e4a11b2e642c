//! The send loop of `synth replay`.
//!
//! Frame `i` of pass `p` is due at `t0 + Schedule::offset(ts_i, p)`, `t0` being the start
//! instant plus a short lead. The loop sleeps until [`SPIN`] before the deadline (in slices of
//! at most [`SLEEP_SLICE`], checking for cancellation), then spins until the deadline; frames
//! of one timestamp go out back to back. The timing error of a frame is the instant just
//! before its write minus its deadline. Nothing is allocated per frame (a failed send builds
//! its error message).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use fdid_can::{BlockingTransport, BusError, Frame};

use super::{Origin, Recording, ReplayError, Schedule, TimingStats};

/// How long before a deadline the loop stops sleeping and spins.
pub const SPIN: Duration = Duration::from_micros(300);
/// Longest single sleep, so that a cancellation is seen during long gaps.
pub const SLEEP_SLICE: Duration = Duration::from_millis(100);
/// Send errors are reported at most this often.
const ERROR_REPORT_EVERY: Duration = Duration::from_secs(1);

/// How fast to replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// The recorded spacing divided by this factor (> 0; 2 is twice as fast).
    Speed(f64),
    /// No pacing: as fast as the sockets take the frames.
    Max,
}

/// Options of [`replay`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayOptions {
    /// Pacing.
    pub pace: Pace,
    /// Repeat the recording until cancelled.
    pub looped: bool,
    /// Time from the call to the first deadline.
    pub lead: Duration,
    /// How often [`Observer::progress`] is called.
    pub progress_every: Duration,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            pace: Pace::Speed(1.0),
            looped: false,
            lead: Duration::from_millis(20),
            progress_every: Duration::from_secs(5),
        }
    }
}

/// Where frames are written: one output per routed interface.
pub trait SendTo {
    /// Writes `frame` on output `interface`.
    ///
    /// # Errors
    /// The bus error.
    fn send(&mut self, interface: usize, frame: &Frame) -> Result<(), BusError>;
}

impl<T: BlockingTransport> SendTo for [T] {
    fn send(&mut self, interface: usize, frame: &Frame) -> Result<(), BusError> {
        match self.get_mut(interface) {
            Some(bus) => bus.send(frame),
            None => Ok(()),
        }
    }
}

/// A progress report during the replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Time since the first deadline [s].
    pub elapsed_s: f64,
    /// Frames sent.
    pub frames: u64,
    /// Current pass, from 1.
    pub pass: u64,
    /// Send errors so far.
    pub send_errors: u64,
    /// Largest timing error so far [ms] (`None` without pacing).
    pub max_error_ms: Option<f64>,
}

/// Who hears of the replay's progress and of send errors.
pub trait Observer {
    /// Called every [`ReplayOptions::progress_every`].
    fn progress(&mut self, progress: &Progress);
    /// A send failed; called for the first failure, then at most once a second. `errors` is
    /// the count so far.
    fn send_error(&mut self, error: &BusError, errors: u64);
}

/// What a replay achieved (`--report-json`'s fields).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Report {
    /// Frames sent.
    pub frames: u64,
    /// Passes started.
    pub passes: u64,
    /// From the first deadline (first send for `--max`) to the end [s].
    pub duration_s: f64,
    /// Speed factor (`None` for `--max`).
    pub speed: Option<f64>,
    /// Mean timing error [ms] (`None` for `--max` or no frame).
    pub mean_error_ms: Option<f64>,
    /// 99th percentile of the timing error [ms], to 1 µs.
    pub p99_error_ms: Option<f64>,
    /// Largest timing error [ms].
    pub max_error_ms: Option<f64>,
    /// Frames later than 1 ms.
    pub late_over_1ms: u64,
    /// Frames sent per second of `duration_s`.
    pub frames_per_s: f64,
    /// Frames that could not be sent.
    pub send_errors: u64,
}

/// Sends the frames of `rec` on `sink`, frame `f` on output `route[f.interface]` (0 when
/// out of range), paced and repeated as `options` say, until the end or until `cancel` is set.
/// For an MCAP run, passes after the first continue the sample index (hence the counters):
/// each sample is re-encoded, before its deadline, with its index advanced by the samples of
/// the previous passes.
///
/// # Errors
/// [`ReplayError::Encode`] if a re-encoded sample fails (not for one that encoded at load).
pub fn replay<S: SendTo + ?Sized>(
    rec: &mut Recording,
    route: &[usize],
    sink: &mut S,
    options: &ReplayOptions,
    cancel: &AtomicBool,
    observer: &mut dyn Observer,
) -> Result<Report, ReplayError> {
    let speed = match options.pace {
        Pace::Speed(s) if s.is_finite() && s > 0.0 => Some(s),
        Pace::Speed(_) => Some(1.0),
        Pace::Max => None,
    };
    let (first, last) = rec.span_ns();
    let schedule = Schedule::new(first, last, rec.pass_gap_ns(), speed.unwrap_or(1.0));
    let Recording {
        name,
        frames,
        origin,
        ..
    } = rec;
    let (per_sample, sample_count) = match origin {
        Origin::Mcap(m) => (m.frames_per_sample(), m.samples.len() as u64),
        Origin::Candump => (0, 0),
    };
    let mut buf = vec![Frame::default(); per_sample];
    let mut stats = TimingStats::new();
    let (mut sent, mut send_errors, mut passes) = (0_u64, 0_u64, 0_u64);
    let mut last_error_report: Option<Instant> = None;
    let t0 = Instant::now() + options.lead;
    let mut first_send: Option<Instant> = None;
    let mut last_progress = t0;

    'passes: for pass in 0_u64.. {
        if frames.is_empty() || cancel.load(Ordering::Relaxed) {
            break;
        }
        passes = pass + 1;
        for i in 0..frames.len() {
            if cancel.load(Ordering::Relaxed) {
                break 'passes;
            }
            if pass > 0
                && per_sample > 0
                && i % per_sample == 0
                && let Origin::Mcap(m) = origin
            {
                let offset = pass.wrapping_mul(sample_count);
                m.encode(i / per_sample, offset, &mut buf)
                    .map_err(|error| ReplayError::Encode {
                        path: name.clone(),
                        error,
                    })?;
                if let Some(chunk) = frames.get_mut(i..i + per_sample) {
                    for (f, b) in chunk.iter_mut().zip(&buf) {
                        f.frame = *b;
                    }
                }
            }
            let Some(f) = frames.get(i) else {
                break;
            };
            let deadline = speed.map(|_| t0 + schedule.offset(f.time_ns, pass));
            if let Some(d) = deadline
                && !wait_until(d, cancel)
            {
                break 'passes;
            }
            let before = Instant::now();
            if let Some(d) = deadline {
                stats.record(signed_ns(before, d));
            }
            first_send.get_or_insert(before);
            let out = route.get(usize::from(f.interface)).copied().unwrap_or(0);
            match sink.send(out, &f.frame) {
                Ok(()) => sent += 1,
                Err(error) => {
                    send_errors += 1;
                    if last_error_report.is_none_or(|t| before - t >= ERROR_REPORT_EVERY) {
                        last_error_report = Some(before);
                        observer.send_error(&error, send_errors);
                    }
                }
            }
            if before.saturating_duration_since(last_progress) >= options.progress_every {
                last_progress = before;
                observer.progress(&Progress {
                    elapsed_s: before.saturating_duration_since(t0).as_secs_f64(),
                    frames: sent,
                    pass: passes,
                    send_errors,
                    max_error_ms: stats.max_ns().map(ms),
                });
            }
        }
        if !options.looped {
            break;
        }
    }

    let end = Instant::now();
    let start = if speed.is_some() {
        t0
    } else {
        first_send.unwrap_or(end)
    };
    let duration_s = end.saturating_duration_since(start).as_secs_f64();
    let paced = speed.is_some();
    Ok(Report {
        frames: sent,
        passes,
        duration_s,
        speed,
        mean_error_ms: stats.mean_ns().filter(|_| paced).map(|ns| ns / 1e6),
        p99_error_ms: stats.quantile_ns(0.99).filter(|_| paced).map(ms),
        max_error_ms: stats.max_ns().filter(|_| paced).map(ms),
        late_over_1ms: stats.late_over_1ms(),
        frames_per_s: if duration_s > 0.0 {
            sent as f64 / duration_s
        } else {
            0.0
        },
        send_errors,
    })
}

/// Nanoseconds to milliseconds.
fn ms(ns: i64) -> f64 {
    ns as f64 / 1e6
}

/// `at − deadline` [ns], negative when early.
fn signed_ns(at: Instant, deadline: Instant) -> i64 {
    match at.checked_duration_since(deadline) {
        Some(late) => i64::try_from(late.as_nanos()).unwrap_or(i64::MAX),
        None => -i64::try_from((deadline - at).as_nanos()).unwrap_or(i64::MAX),
    }
}

/// Sleeps until [`SPIN`] before `deadline`, then spins until it; `false` if `cancel` was set
/// meanwhile.
fn wait_until(deadline: Instant, cancel: &AtomicBool) -> bool {
    loop {
        let now = Instant::now();
        let Some(left) = deadline
            .checked_duration_since(now)
            .filter(|d| !d.is_zero())
        else {
            return true;
        };
        if left > SPIN {
            if cancel.load(Ordering::Relaxed) {
                return false;
            }
            std::thread::sleep((left - SPIN).min(SLEEP_SLICE));
        } else {
            std::hint::spin_loop();
        }
    }
}
