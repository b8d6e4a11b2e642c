//! `fdid analyze` on the daemon's own MCAP log: the daemon's [`Core`] re-run on the frames it
//! received (`/can/rx`), decoded with the configuration's DBC, so that a log a gateway left
//! behind can be asked what other gains or thresholds would have said.
//!
//! The re-run gives the core what the daemon's loop gave it, in the log's order:
//! - every received frame at the time it was handled (its `time_ns`), through
//!   [`Core::on_frame`];
//! - every step the log holds that no frame made (a tick cut at its deadline, or the input
//!   timeout on a silent bus), through [`Core::on_clock`] at the step's logged time. The
//!   steps are those of `/inputs`, the first topic of every step: each step's record starts
//!   with it. A step a frame made has that frame's time and is not given twice.
//!
//! With the daemon's own configuration the re-run's estimates, alarms, diagnosis and frames
//! sent are the daemon's, sample for sample (a test runs `fdid demo`'s log through it); with
//! another configuration they are what that one would have said on the same bus traffic.
//! Not re-run: the heartbeat (its frames carry the uptime only) and what the log itself lost
//! (records dropped because its queue was full are counted in the log's `/events`; a frame
//! the log dropped is missing here too).
//!
//! The re-run's own log (`--out`) is written by the daemon's log writer, in the daemon's
//! topics, so everything that reads a daemon log reads it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use fdid_can::Frame;

use crate::config::Config;
use crate::mcap_log::{CAN_FRAME_SCHEMA, CAN_RX_TOPIC, LogConfig, LogError, LogSummary, McapLog};
use crate::run::logged::LoggedEvents;
use crate::run::timeline::{AlarmChange, AlarmTimeline};
use crate::run::{Core, Counters, Events, Setup, SetupError};
use crate::service::Service;

/// The topic whose records mark the daemon's steps (the first of every step).
pub const STEP_TOPIC: &str = "/inputs";

/// Why a daemon log could not be re-run.
#[derive(Debug, thiserror::Error)]
pub enum DaemonLogError {
    /// A file or folder could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
    /// The input holds no daemon log.
    #[error("{}: {detail}", path.display())]
    NotALog {
        /// The file or folder.
        path: PathBuf,
        /// What was found instead.
        detail: String,
    },
    /// A message of the log could not be decoded.
    #[error("{}: message {index} on {topic}: {detail}", path.display())]
    Message {
        /// The file.
        path: PathBuf,
        /// The message's position in the file (from 0).
        index: u64,
        /// Its topic.
        topic: String,
        /// What is wrong.
        detail: String,
    },
    /// The configuration.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The daemon could not be set up from the configuration.
    #[error("the daemon's setup: {0}")]
    Setup(#[from] SetupError),
    /// The re-run's log.
    #[error("the re-run's log: {0}")]
    Log(#[from] LogError),
    /// The daemon's log could not be read.
    #[error(transparent)]
    Read(#[from] crate::mcap_log::read::ReadError),
}

/// What to re-run.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The daemon's log: one `.mcap` (or `.mcap.partial`) file, or the folder of its files
    /// (all of them, in their sequence order).
    pub input: PathBuf,
    /// The daemon configuration to re-run with (its DBC, model, gains, thresholds, bank).
    pub config: PathBuf,
    /// Folder for the re-run's own log (`None`: none written).
    pub out_dir: Option<PathBuf>,
}

/// What a re-run found.
#[derive(Debug)]
pub struct ReplayOutcome {
    /// The log files read, in order.
    pub files: Vec<PathBuf>,
    /// Files that ended before their summary (`.mcap.partial`, cut off by a crash): read up to
    /// their last readable chunk.
    pub cut_off: Vec<PathBuf>,
    /// Received frames given to the core.
    pub frames: u64,
    /// Steps of the log that no frame made, given to the core's clock.
    pub clock_steps: u64,
    /// Of those, steps the core did not take at that time (another configuration's tick
    /// deadline or input timeout).
    pub clock_steps_not_taken: u64,
    /// The re-run core's counters.
    pub counters: Counters,
    /// Every rise and clear of the re-run, in time order.
    pub alarms: Vec<AlarmChange>,
    /// The re-run's own log, when one was written.
    pub log: Option<LogSummary>,
    /// Time of the first and the last frame of the log [ns of the daemon's clock].
    pub span_ns: Option<(u64, u64)>,
    /// Wall time of the re-run [s].
    pub wall_s: f64,
}

/// Whether `path` is a daemon log (a folder holding `.mcap` files, or a file with the
/// daemon's `/can/rx` channel) rather than a `synth` recording.
#[must_use]
pub fn is_daemon_log(path: &Path) -> bool {
    path.is_dir() || crate::mcap_log::read::names_frames(path)
}

/// The sink of the re-run: the daemon's log events (when a log is written) and the timeline.
struct ReplayEvents {
    logged: Option<LoggedEvents>,
    timeline: AlarmTimeline,
}

impl Events for ReplayEvents {
    fn frame(&mut self, rx: bool, frame: &Frame, time_ns: u64) {
        if let Some(l) = &mut self.logged {
            l.frame(rx, frame, time_ns);
        }
    }

    fn step(&mut self, core: &Core) {
        if let Some(l) = &mut self.logged {
            l.step(core);
        }
        self.timeline.step(core);
    }
}

/// The core, its sink and what the re-run has counted.
struct Replay {
    core: Core,
    events: ReplayEvents,
    outputs: Vec<Frame>,
    last_step_ns: Option<u64>,
    frames: u64,
    clock_steps: u64,
    clock_steps_not_taken: u64,
    span_ns: Option<(u64, u64)>,
}

impl Replay {
    /// After the core ran at `time_ns`: the log's order of one loop turn (the received frame,
    /// the step, the frames sent).
    fn after(&mut self, received: Option<&Frame>, stepped: bool, time_ns: u64) {
        self.outputs.extend(self.core.take_output());
        if let Some(frame) = received {
            self.events.frame(true, frame, time_ns);
        }
        if stepped {
            self.last_step_ns = Some(time_ns);
            self.events.step(&self.core);
        }
        for frame in self.outputs.drain(..) {
            self.events.frame(false, &frame, time_ns);
        }
    }

    fn frame(&mut self, frame: &Frame, time_ns: u64) {
        self.frames += 1;
        self.span_ns = Some(match self.span_ns {
            Some((first, _)) => (first, time_ns),
            None => (time_ns, time_ns),
        });
        let stepped = self.core.on_frame(frame, time_ns);
        self.after(Some(frame), stepped, time_ns);
    }

    fn logged_step(&mut self, time_ns: u64) {
        if self.last_step_ns == Some(time_ns) {
            return;
        }
        self.clock_steps += 1;
        let stepped = self.core.on_clock(time_ns);
        if !stepped {
            self.clock_steps_not_taken += 1;
        }
        self.after(None, stepped, time_ns);
    }
}

/// Re-runs the daemon on the log at `options.input` (see the module documentation).
///
/// # Errors
/// [`DaemonLogError`] naming the file, the message or the configuration.
pub fn replay(options: &ReplayOptions) -> Result<ReplayOutcome, DaemonLogError> {
    let started = Instant::now();
    let files = crate::mcap_log::read::log_files(&options.input)?;
    let config = Config::load(&options.config)?;
    let sample_time_s = config.engine.sample_time_ms as f64 * 1e-3;
    let log_section = config.log.clone();
    let core = Core::new(Setup::load(config)?)?;
    let n_states = core.state_names().len();
    let log = match &options.out_dir {
        Some(dir) => {
            if files.iter().any(|f| f.parent() == Some(dir.as_path())) {
                return Err(DaemonLogError::NotALog {
                    path: dir.clone(),
                    detail: "--out is the folder of the log being re-run; choose another".into(),
                });
            }
            std::fs::create_dir_all(dir).map_err(|source| DaemonLogError::Io {
                path: dir.clone(),
                source,
            })?;
            let topics = crate::run::logged::topics_of(&core);
            let mut metadata = BTreeMap::new();
            metadata.insert("config".to_owned(), options.config.display().to_string());
            metadata.insert("replay_of".to_owned(), options.input.display().to_string());
            let log_config = LogConfig {
                dir: dir.clone(),
                ..LogConfig::of(&log_section, "replay")
            };
            Some(McapLog::start(log_config, "replay", &topics, metadata)?)
        }
        None => None,
    };
    let (log, logged) = match log {
        Some((log, sender)) => {
            let ids = log.topic_ids().to_vec();
            (
                Some(log),
                // An analysis keeps everything, the residuals too.
                Some(
                    LoggedEvents::new(sender.waiting(), ids, Service::detached(), n_states)
                        .with_residuals(true),
                ),
            )
        }
        None => (None, None),
    };
    let timeline = AlarmTimeline::new(&core, sample_time_s);
    let mut replay = Replay {
        core,
        events: ReplayEvents { logged, timeline },
        outputs: Vec::with_capacity(16),
        last_step_ns: None,
        frames: 0,
        clock_steps: 0,
        clock_steps_not_taken: 0,
        span_ns: None,
    };
    let mut cut_off = Vec::new();
    let mut saw_frames_channel = false;
    for path in &files {
        // One file at a time (a file holds at most `log.max_file_mib`): its received frames
        // and its step records, merged in time order, a frame before a step of the same time
        // (the log's order of one loop turn).
        let part =
            crate::mcap_log::read::read_topics(path, |t| t == CAN_RX_TOPIC || t == STEP_TOPIC)?;
        if part.unfinished > 0 {
            cut_off.push(path.clone());
        }
        saw_frames_channel |= !part.rx.is_empty();
        let steps: &[u64] = part.topic(STEP_TOPIC).map_or(&[], |t| &t.log_times);
        let mut steps = steps.iter().copied().peekable();
        for record in &part.rx {
            while let Some(s) = steps.next_if(|&s| s < record.time_ns) {
                replay.logged_step(s);
            }
            replay.frame(&record.frame, record.time_ns);
        }
        for s in steps {
            replay.logged_step(s);
        }
    }
    if !saw_frames_channel {
        return Err(DaemonLogError::NotALog {
            path: options.input.clone(),
            detail: format!(
                "no {CAN_RX_TOPIC} frames ({CAN_FRAME_SCHEMA}): not a log of `fdid run`"
            ),
        });
    }
    let Replay {
        core,
        events,
        frames,
        clock_steps,
        clock_steps_not_taken,
        span_ns,
        ..
    } = replay;
    let ReplayEvents { logged, timeline } = events;
    drop(logged);
    let log = log.map(McapLog::finish).transpose()?;
    Ok(ReplayOutcome {
        files,
        cut_off,
        frames,
        clock_steps,
        clock_steps_not_taken,
        counters: core.counters(),
        alarms: timeline.into_changes(),
        log,
        span_ns,
        wall_s: started.elapsed().as_secs_f64(),
    })
}
