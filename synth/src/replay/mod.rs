//! `synth replay`: a recording's input frames sent onto CAN interfaces with their recorded
//! spacing, and the timing error achieved.
//!
//! - Input ([`Recording::from_bytes`]), told apart by content: an MCAP run (magic
//!   `\x89MCAP0\r\n`), whose measured sensors and controller references are encoded per sample
//!   exactly as `synth generate --candump` does ([`SampleFrames`]), at the samples' log times;
//!   or a candump log ([`candump`]), whose frames are sent raw.
//! - Everything is loaded into one preallocated list of [`ReplayFrame`]s before sending;
//!   [`Recording::cut`] keeps a time window.
//! - Interfaces ([`Routes`]): as canplayer's `OLD=NEW`, frames logged on `OLD` go to `NEW`,
//!   the others to the default interface; an MCAP run has no interface, all its frames go to the
//!   default.
//! - Sending ([`replay`]): against an absolute monotonic clock ([`Schedule`]), sleeping until
//!   shortly before each deadline and spinning the rest; errors in fixed memory
//!   ([`TimingStats`]).
//!
//! [`SampleFrames`]: crate::output::candump::SampleFrames

pub mod candump;
pub mod mcap;
pub mod schedule;
pub mod send;

use std::str::FromStr;

use fdid_can::Frame;

use crate::output::candump::{CandumpError, SampleFrames};

pub use candump::CandumpProblem;
pub use mcap::McapSamples;
pub use schedule::{Schedule, TimingStats};
pub use send::{Observer, Pace, Progress, ReplayOptions, Report, SendTo, replay};

/// The first bytes of an MCAP file.
pub const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// The gap between passes of a candump log without two distinct timestamps [ns].
const DEFAULT_GAP_NS: u64 = 10_000_000;

/// Why a recording cannot be replayed. Each message names the file and includes its cause
/// (so the causes are not also [`source`](std::error::Error::source)s, which would print them
/// twice in a chain).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file cannot be read.
    #[error("cannot read {path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        error: std::io::Error,
    },
    /// A candump line is not a classic CAN data frame.
    #[error("{path}:{line}: {problem}; the line is `{text}`")]
    Candump {
        /// The file.
        path: String,
        /// Line number, from 1.
        line: usize,
        /// What is wrong.
        problem: CandumpProblem,
        /// The line (at most 80 characters).
        text: String,
    },
    /// The MCAP structure is broken.
    #[error("{path}: not a readable MCAP file: {error}")]
    Mcap {
        /// The file.
        path: String,
        /// The reader's error.
        error: ::mcap::McapError,
    },
    /// A channel's schema lacks a field replay needs, or is not CDR/ros2msg.
    #[error("{path}: channel {topic}: {error}")]
    Schema {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// What is wrong.
        error: logformat::SchemaError,
    },
    /// A message does not decode by its schema.
    #[error("{path}: message {sequence} on {topic}: {error}")]
    Message {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// The message's sequence number.
        sequence: u32,
        /// What is wrong.
        error: logformat::DecodeError,
    },
    /// A sample has measured sensors but no controller commands.
    #[error("{path}: the sample at log time {log_time_ns} ns has no /controller/commands message")]
    Incomplete {
        /// The file.
        path: String,
        /// Its log time.
        log_time_ns: u64,
    },
    /// An MCAP file without measured sensors.
    #[error("{path}: no /sensors/measured messages: is this a synth run?")]
    Empty {
        /// The file.
        path: String,
    },
    /// The DBC does not fit the samples.
    #[error(transparent)]
    Dbc(#[from] CandumpError),
    /// A sample's frames cannot be encoded.
    #[error("{path}: encoding a sample's frames: {error}")]
    Encode {
        /// The file.
        path: String,
        /// The codec's error.
        error: fdid_dbc::EncodeError,
    },
    /// The time window holds no frame.
    #[error("{path}: no frame in the window [{from_s} s, {to_s} s) of recording time")]
    EmptyWindow {
        /// The file.
        path: String,
        /// Start of the window [s].
        from_s: f64,
        /// End of the window [s].
        to_s: f64,
    },
    /// Two `--map`s for one logged interface.
    #[error(transparent)]
    Map(#[from] MapError),
}

/// One frame to send.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReplayFrame {
    /// Recording time [ns].
    pub time_ns: u64,
    /// Index into [`Recording::interfaces`] of the interface it was logged on.
    pub interface: u16,
    /// The frame.
    pub frame: Frame,
}

/// What a recording is.
#[derive(Debug)]
pub enum Origin {
    /// A candump log: frames sent raw.
    Candump,
    /// An MCAP run: frames encoded from its samples.
    Mcap(McapSamples),
}

/// A loaded recording.
#[derive(Debug)]
pub struct Recording {
    /// The file's name, for messages.
    pub name: String,
    /// The frames, in time order.
    pub frames: Vec<ReplayFrame>,
    /// Interfaces the frames were logged on (one empty name for an MCAP run).
    pub interfaces: Vec<String>,
    /// Where the frames come from.
    pub origin: Origin,
}

impl Recording {
    /// Reads and loads `path` (see [`from_bytes`](Self::from_bytes)).
    ///
    /// # Errors
    /// [`ReplayError::Io`], or those of [`from_bytes`](Self::from_bytes).
    pub fn load(path: &std::path::Path, encoder: SampleFrames) -> Result<Self, ReplayError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|error| ReplayError::Io {
            path: name.clone(),
            error,
        })?;
        Self::from_bytes(&bytes, &name, encoder)
    }

    /// The recording in `bytes` (named `name` in messages): an MCAP run if it starts with
    /// [`MCAP_MAGIC`], its frames encoded by `encoder`; otherwise a candump log.
    ///
    /// # Errors
    /// A [`ReplayError`] naming the file: a bad candump line, an unreadable MCAP file or one
    /// without the sensor and command topics.
    pub fn from_bytes(
        bytes: &[u8],
        name: &str,
        encoder: SampleFrames,
    ) -> Result<Self, ReplayError> {
        if bytes.starts_with(MCAP_MAGIC) {
            let (frames, samples) = mcap::read(bytes, name, encoder)?;
            Ok(Self {
                name: name.to_owned(),
                frames,
                interfaces: vec![String::new()],
                origin: Origin::Mcap(samples),
            })
        } else {
            let (frames, interfaces) = candump::parse(bytes, name)?;
            Ok(Self {
                name: name.to_owned(),
                frames,
                interfaces,
                origin: Origin::Candump,
            })
        }
    }

    /// Keeps the frames with recording time in `[from_s, to_s)` (absolute recording time in
    /// seconds, as in the candump timestamps or the MCAP log times; `None`: unbounded).
    ///
    /// # Errors
    /// [`ReplayError::EmptyWindow`] when no frame is left.
    pub fn cut(&mut self, from_s: Option<f64>, to_s: Option<f64>) -> Result<(), ReplayError> {
        if from_s.is_none() && to_s.is_none() {
            return Ok(());
        }
        let ns = |s: f64| (s * 1e9).round();
        let from = from_s.map_or(f64::NEG_INFINITY, ns);
        let to = to_s.map_or(f64::INFINITY, ns);
        let inside = |t: u64| (t as f64) >= from && (t as f64) < to;
        self.frames.retain(|f| inside(f.time_ns));
        if let Origin::Mcap(m) = &mut self.origin {
            // Frames of a sample share its time: the frames left are still those of the
            // samples left, in order.
            m.samples.retain(|s| inside(s.time_ns));
        }
        if self.frames.is_empty() {
            return Err(ReplayError::EmptyWindow {
                path: self.name.clone(),
                from_s: from_s.unwrap_or(0.0),
                to_s: to_s.unwrap_or(f64::INFINITY),
            });
        }
        Ok(())
    }

    /// Recording time of the first and last frames [ns].
    #[must_use]
    pub fn span_ns(&self) -> (u64, u64) {
        let first = self.frames.first().map_or(0, |f| f.time_ns);
        let last = self.frames.last().map_or(0, |f| f.time_ns);
        (first, last)
    }

    /// The gap between the last frame of a pass and the first of the next when looping [ns]:
    /// the sample period for an MCAP run, the median spacing of distinct timestamps for a
    /// candump log (10 ms when there are not two).
    #[must_use]
    pub fn pass_gap_ns(&self) -> u64 {
        match &self.origin {
            Origin::Mcap(m) => m.sample_period_ns,
            Origin::Candump => {
                let mut gaps: Vec<u64> = self
                    .frames
                    .windows(2)
                    .filter_map(|w| match w {
                        [a, b] if b.time_ns > a.time_ns => Some(b.time_ns - a.time_ns),
                        _ => None,
                    })
                    .collect();
                if gaps.is_empty() {
                    return DEFAULT_GAP_NS;
                }
                let mid = gaps.len() / 2;
                *gaps.select_nth_unstable(mid).1
            }
        }
    }
}

/// One `--map OLD=NEW`: frames logged on `OLD` are sent on `NEW`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InterfaceMap {
    /// Interface in the recording.
    pub from: String,
    /// Interface to send on.
    pub to: String,
}

/// A bad `--map`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MapError {
    /// Not `OLD=NEW` with two interface names.
    #[error(
        "`{0}`: expected OLD=NEW, two interface names (at most 15 characters, no spaces, `/` or `=`), e.g. can0=vcan0"
    )]
    Syntax(String),
    /// Two maps for one logged interface.
    #[error("interface `{0}` is mapped twice")]
    Duplicate(String),
}

/// A Linux interface name: 1 to 15 bytes, no whitespace, `/`, `=` or `:`.
fn interface_name(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 15
        && s != "."
        && s != ".."
        && !s
            .chars()
            .any(|c| c.is_whitespace() || matches!(c, '/' | '=' | ':'))
}

impl FromStr for InterfaceMap {
    type Err = MapError;

    fn from_str(s: &str) -> Result<Self, MapError> {
        match s.split_once('=') {
            Some((from, to)) if interface_name(from) && interface_name(to) => Ok(Self {
                from: from.to_owned(),
                to: to.to_owned(),
            }),
            _ => Err(MapError::Syntax(s.to_owned())),
        }
    }
}

/// Where the frames go: the interfaces to open (the default first, each once) and, per logged
/// interface, the index of the one its frames are sent on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Routes {
    /// Interfaces to open; `[0]` is the default.
    pub interfaces: Vec<String>,
    /// Per logged interface (as [`Recording::interfaces`]), an index into `interfaces`.
    pub route: Vec<usize>,
    /// `--map`s whose `OLD` the recording does not log.
    pub unused: Vec<String>,
}

impl Routes {
    /// The routes of frames logged on `logged` with `maps`, the others to `default`.
    ///
    /// # Errors
    /// [`MapError::Duplicate`] for two maps of one interface.
    pub fn new(logged: &[String], default: &str, maps: &[InterfaceMap]) -> Result<Self, MapError> {
        for (i, m) in maps.iter().enumerate() {
            if maps.iter().skip(i + 1).any(|n| n.from == m.from) {
                return Err(MapError::Duplicate(m.from.clone()));
            }
        }
        let mut interfaces = vec![default.to_owned()];
        let mut route = Vec::with_capacity(logged.len());
        for name in logged {
            let target = maps
                .iter()
                .find(|m| !name.is_empty() && m.from == *name)
                .map_or(default, |m| m.to.as_str());
            let index = match interfaces.iter().position(|i| i == target) {
                Some(i) => i,
                None => {
                    interfaces.push(target.to_owned());
                    interfaces.len() - 1
                }
            };
            route.push(index);
        }
        let unused = maps
            .iter()
            .filter(|m| !logged.contains(&m.from))
            .map(|m| m.from.clone())
            .collect();
        Ok(Self {
            interfaces,
            route,
            unused,
        })
    }
}
