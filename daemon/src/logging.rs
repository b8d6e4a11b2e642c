//! Log output: `tracing` events go to the systemd journal when the daemon runs as a systemd
//! service, and to the terminal (stderr) otherwise.
//!
//! "Under systemd" is decided as `systemd.exec(5)` documents it: systemd connects the
//! service's stderr to the journal and sets `JOURNAL_STREAM` to that stream's
//! `device:inode`; if stderr is still that stream (not redirected by the user), the daemon
//! writes native journal entries (priority, target, fields) through `tracing-journald`
//! instead of text lines. If the journal socket cannot be opened, logs go to stderr, which
//! systemd still forwards to the journal as plain lines.
//!
//! Which events are kept: `RUST_LOG` (`tracing_subscriber::EnvFilter` syntax, e.g.
//! `fdid=debug,info`) when it is set and valid, else the level the caller passes (the
//! command line's). Levels keep the meanings of STYLE.md: ERROR unrecoverable, WARN
//! recoverable with a fallback, INFO rare events an operator cares about, DEBUG steps, TRACE
//! anything per frame.

use std::io::IsTerminal as _;
use std::os::fd::AsFd as _;
use std::os::unix::fs::MetadataExt as _;

use tracing::level_filters::LevelFilter;
use tracing_subscriber::EnvFilter;
use tracing_subscriber::layer::SubscriberExt as _;
use tracing_subscriber::util::SubscriberInitExt as _;

/// The environment variable systemd sets to the `device:inode` of the journal stream it
/// connected to the service's stdout/stderr.
pub const JOURNAL_STREAM: &str = "JOURNAL_STREAM";

/// The journal's identifier for the daemon's entries (`journalctl -t fdid`).
pub const SYSLOG_IDENTIFIER: &str = "fdid";

/// Where log events go.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Destination {
    /// Native entries in the systemd journal.
    Journald,
    /// Text lines on stderr (coloured when stderr is a terminal).
    Terminal,
}

/// Logging could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum LoggingError {
    /// A global `tracing` subscriber was already installed (by an earlier [`init`]).
    #[error("cannot install the log subscriber: {0}")]
    AlreadyInitialised(#[from] tracing_subscriber::util::TryInitError),
}

/// Installs the global `tracing` subscriber: the journal when stderr is systemd's journal
/// stream, the terminal otherwise; filtered by `RUST_LOG`, else by `default_level`.
///
/// Fallbacks (journal unavailable, `RUST_LOG` invalid) are not errors: they are logged as
/// warnings through the subscriber just installed, and the returned [`Destination`] says
/// where the logs really go. Fails only when a subscriber is already installed.
pub fn init(default_level: LevelFilter) -> Result<Destination, LoggingError> {
    let rust_log = std::env::var(EnvFilter::DEFAULT_ENV).ok();
    let (filter, filter_problem) = filter(default_level, rust_log.as_deref());

    let mut journal_problem = None;
    let journald = if stderr_is_journal_stream() {
        match tracing_journald::layer() {
            Ok(layer) => Some(layer.with_syslog_identifier(SYSLOG_IDENTIFIER.to_owned())),
            Err(error) => {
                journal_problem = Some(error);
                None
            }
        }
    } else {
        None
    };

    let destination = if let Some(layer) = journald {
        tracing_subscriber::registry()
            .with(filter)
            .with(layer)
            .try_init()?;
        Destination::Journald
    } else {
        let terminal = tracing_subscriber::fmt::layer()
            .with_writer(std::io::stderr)
            .with_ansi(std::io::stderr().is_terminal());
        tracing_subscriber::registry()
            .with(filter)
            .with(terminal)
            .try_init()?;
        Destination::Terminal
    };

    if let Some(error) = journal_problem {
        tracing::warn!(%error, "cannot open the systemd journal socket; logging to stderr");
    }
    if let Some(problem) = filter_problem {
        tracing::warn!(
            "ignoring {}: {problem}; logging at {default_level}",
            EnvFilter::DEFAULT_ENV
        );
    }
    Ok(destination)
}

/// The event filter: `rust_log` when it is given, non-blank and valid, else `default_level`.
/// The second value says why a given `rust_log` was not used.
pub fn filter(default_level: LevelFilter, rust_log: Option<&str>) -> (EnvFilter, Option<String>) {
    let builder = EnvFilter::builder().with_default_directive(default_level.into());
    match rust_log.map(str::trim).filter(|text| !text.is_empty()) {
        None => (builder.parse_lossy(""), None),
        Some(text) => match builder.clone().parse(text) {
            Ok(filter) => (filter, None),
            Err(error) => (builder.parse_lossy(""), Some(format!("{text:?}: {error}"))),
        },
    }
}

/// Whether stderr is the journal stream systemd set up for this service: `JOURNAL_STREAM`
/// is set and names stderr's device and inode (`systemd.exec(5)`, "$JOURNAL_STREAM").
pub fn stderr_is_journal_stream() -> bool {
    let Some(value) = std::env::var_os(JOURNAL_STREAM) else {
        return false;
    };
    let Some(value) = value.to_str() else {
        return false;
    };
    let Some((device, inode)) = stderr_device_inode() else {
        return false;
    };
    journal_stream_matches(value, device, inode)
}

/// Whether a `JOURNAL_STREAM` value (`device:inode`, both decimal) names the file with this
/// device and inode number.
pub fn journal_stream_matches(journal_stream: &str, device: u64, inode: u64) -> bool {
    let Some((stream_device, stream_inode)) = journal_stream.trim().split_once(':') else {
        return false;
    };
    stream_device.parse() == Ok(device) && stream_inode.parse() == Ok(inode)
}

/// The device and inode number of stderr (`fstat` on a duplicate of descriptor 2), or `None`
/// when stderr is closed.
fn stderr_device_inode() -> Option<(u64, u64)> {
    let stderr = std::io::stderr();
    let fd = stderr.as_fd().try_clone_to_owned().ok()?;
    let metadata = std::fs::File::from(fd).metadata().ok()?;
    Some((metadata.dev(), metadata.ino()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn journal_stream_must_name_both_device_and_inode() {
        assert!(journal_stream_matches("8:1234", 8, 1234));
        assert!(journal_stream_matches("8:1234\n", 8, 1234));
        assert!(!journal_stream_matches("8:1235", 8, 1234));
        assert!(!journal_stream_matches("9:1234", 8, 1234));
        assert!(!journal_stream_matches("8", 8, 1234));
        assert!(!journal_stream_matches("", 8, 1234));
        assert!(!journal_stream_matches("a:b", 8, 1234));
    }

    #[test]
    fn stderr_has_a_device_and_inode() {
        // The test harness keeps descriptor 2 open.
        assert!(stderr_device_inode().is_some());
    }

    #[test]
    fn rust_log_overrides_the_default_level_unless_invalid() {
        let (env_filter, problem) = filter(LevelFilter::INFO, Some("fdid=debug,warn"));
        assert!(problem.is_none());
        assert_eq!(env_filter.max_level_hint(), Some(LevelFilter::DEBUG));

        let (env_filter, problem) = filter(LevelFilter::INFO, None);
        assert!(problem.is_none());
        assert_eq!(env_filter.max_level_hint(), Some(LevelFilter::INFO));

        let (env_filter, problem) = filter(LevelFilter::WARN, Some("  "));
        assert!(problem.is_none());
        assert_eq!(env_filter.max_level_hint(), Some(LevelFilter::WARN));

        let (env_filter, problem) = filter(LevelFilter::INFO, Some("fdid=loud"));
        let problem = problem.unwrap();
        assert!(problem.contains("fdid=loud"), "{problem}");
        assert_eq!(env_filter.max_level_hint(), Some(LevelFilter::INFO));
    }
}
