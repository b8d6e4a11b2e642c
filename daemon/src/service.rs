//! The systemd service-manager protocol (`sd_notify(3)`): readiness, status, stopping and the
//! watchdog, as `systemd/fdid.service` (`Type=notify`, `WatchdogSec=`) expects them.
//!
//! Every call is a no-op when `NOTIFY_SOCKET` is unset, i.e. when the daemon runs from a
//! terminal, so the daemon calls them unconditionally. Errors are typed and never panic; a
//! failed notification is not fatal to the daemon (systemd notices the missing `READY=1` or
//! `WATCHDOG=1` on its own), so callers log it once as a warning and go on.
//!
//! The watchdog is to be pinged from turns of the control loop only — after a sample went
//! through the engine, a heartbeat, or an attempt to reopen a failed interface — never from a
//! timer task of its own: a hung loop must stop the pings so that systemd restarts the daemon,
//! and only after `READY=1` (systemd arms the watchdog then). [`Service::watchdog_if_due`] lets
//! the loop call it every turn while sending at most one datagram per [`watchdog_interval`].

use std::time::{Duration, Instant};

use sd_notify::NotifyState;

/// The environment variable naming the service manager's notification socket.
pub const NOTIFY_SOCKET: &str = "NOTIFY_SOCKET";
/// The environment variable with the watchdog period in microseconds.
pub const WATCHDOG_USEC: &str = "WATCHDOG_USEC";
/// The environment variable with the PID the watchdog period applies to.
pub const WATCHDOG_PID: &str = "WATCHDOG_PID";

/// A notification the service manager could not be sent.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// Sending the datagram to `NOTIFY_SOCKET` failed.
    #[error("cannot notify the service manager of {state} through NOTIFY_SOCKET: {source}")]
    Notify {
        /// The notification, as sent (`READY=1`, `STATUS=…`, …).
        state: String,
        /// The socket error.
        #[source]
        source: std::io::Error,
    },
}

/// The daemon's side of the notify protocol.
///
/// Created once at start ([`Service::from_env`]) and kept by the control loop; it remembers
/// the watchdog interval and when the watchdog was last pinged.
#[derive(Debug, Clone)]
pub struct Service {
    /// Whether `NOTIFY_SOCKET` was set at start (only for [`Service::under_service_manager`];
    /// the sends themselves read the environment, as `sd_notify(3)` does).
    notify_socket_set: bool,
    /// Half of `WATCHDOG_USEC`, if the watchdog applies to this process.
    watchdog_interval: Option<Duration>,
    /// When [`Service::watchdog_if_due`] last sent `WATCHDOG=1`.
    last_watchdog: Option<Instant>,
    /// Whether notifications are sent at all ([`Service::detached`]: never).
    notifies: bool,
}

impl Service {
    /// Reads `NOTIFY_SOCKET`, `WATCHDOG_USEC` and `WATCHDOG_PID` from the environment.
    pub fn from_env() -> Self {
        Self {
            notify_socket_set: std::env::var_os(NOTIFY_SOCKET).is_some(),
            watchdog_interval: watchdog_interval(),
            last_watchdog: None,
            notifies: true,
        }
    }

    /// A service side that never notifies, whatever the environment says: for the daemon's
    /// logic run off the bus (`fdid demo`, `fdid analyze` on a daemon log), which is not the
    /// service a manager may be watching.
    pub fn detached() -> Self {
        Self {
            notify_socket_set: false,
            watchdog_interval: None,
            last_watchdog: None,
            notifies: false,
        }
    }

    /// Whether a service manager listens (`NOTIFY_SOCKET` was set at start).
    pub fn under_service_manager(&self) -> bool {
        self.notify_socket_set
    }

    /// How often the watchdog must be pinged: half of `WATCHDOG_USEC`, or `None` when no
    /// watchdog applies to this process.
    pub fn watchdog_interval(&self) -> Option<Duration> {
        self.watchdog_interval
    }

    /// `READY=1`: start-up is complete (configuration valid, bus open, the loop's first turn
    /// ran: its first heartbeat or step).
    pub fn ready(&self) -> Result<(), ServiceError> {
        self.send(&[NotifyState::Ready])
    }

    /// `STATUS=…`: a one-line human-readable state, shown by `systemctl status`.
    ///
    /// Line breaks in `status` are replaced by spaces: a newline would end the field and make
    /// the rest a (bogus) notification of its own.
    pub fn status(&self, status: &str) -> Result<(), ServiceError> {
        let line = status.replace(['\n', '\r'], " ");
        self.send(&[NotifyState::Status(&line)])
    }

    /// `EXTEND_TIMEOUT_USEC=…`: start-up needs up to `by` more from now (systemd ≥ 236; an
    /// older one ignores it and its `TimeoutStartSec=` stands). Sent while the daemon waits
    /// for a missing interface before `READY=1`.
    pub fn extend_start_timeout(&self, by: Duration) -> Result<(), ServiceError> {
        let usec = u32::try_from(by.as_micros()).unwrap_or(u32::MAX);
        self.send(&[NotifyState::ExtendTimeoutUsec(usec)])
    }

    /// `STOPPING=1`: shutdown has begun (sent on SIGTERM/SIGINT, before the log is finished).
    pub fn stopping(&self) -> Result<(), ServiceError> {
        self.send(&[NotifyState::Stopping])
    }

    /// `WATCHDOG=1`: the control loop is healthy. Sent unconditionally; see
    /// [`Service::watchdog_if_due`] for the rate-limited form.
    pub fn watchdog(&self) -> Result<(), ServiceError> {
        self.send(&[NotifyState::Watchdog])
    }

    /// Sends `WATCHDOG=1` if a watchdog applies and at least one [`Service::watchdog_interval`]
    /// has passed since the last ping sent through this method (or none was sent yet).
    /// Returns whether it sent one. Meant to be called after every healthy sample.
    pub fn watchdog_if_due(&mut self, now: Instant) -> Result<bool, ServiceError> {
        let Some(interval) = self.watchdog_interval else {
            return Ok(false);
        };
        let due = self
            .last_watchdog
            .is_none_or(|last| now.saturating_duration_since(last) >= interval);
        if !due {
            return Ok(false);
        }
        // Only a sent ping counts: after a failure the next healthy sample tries again.
        self.watchdog()?;
        self.last_watchdog = Some(now);
        Ok(true)
    }

    /// Sends one notification; a no-op when `NOTIFY_SOCKET` is unset or the service is
    /// [detached](Service::detached).
    fn send(&self, states: &[NotifyState<'_>]) -> Result<(), ServiceError> {
        if !self.notifies {
            return Ok(());
        }
        send(states)
    }
}

/// Sends one notification; a no-op when `NOTIFY_SOCKET` is unset.
fn send(states: &[NotifyState<'_>]) -> Result<(), ServiceError> {
    sd_notify::notify(states).map_err(|source| ServiceError::Notify {
        state: states
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join(" "),
        source,
    })
}

/// How often the watchdog must be pinged, from the environment: half of `WATCHDOG_USEC`
/// (the margin `sd_watchdog_enabled(3)` recommends), or `None` when it is unset, not a
/// positive integer, or `WATCHDOG_PID` names another process.
pub fn watchdog_interval() -> Option<Duration> {
    let usec = std::env::var(WATCHDOG_USEC).ok();
    let pid = std::env::var(WATCHDOG_PID).ok();
    watchdog_interval_from(usec.as_deref(), pid.as_deref(), std::process::id())
}

/// [`watchdog_interval`] on given values of `WATCHDOG_USEC` and `WATCHDOG_PID` and this
/// process's PID, without reading the environment.
pub fn watchdog_interval_from(
    watchdog_usec: Option<&str>,
    watchdog_pid: Option<&str>,
    own_pid: u32,
) -> Option<Duration> {
    let usec: u64 = watchdog_usec?.trim().parse().ok()?;
    if usec == 0 {
        return None;
    }
    if let Some(pid) = watchdog_pid {
        // A PID that does not parse cannot be ours either (sd_watchdog_enabled(3) fails then).
        let pid: u32 = pid.trim().parse().ok()?;
        if pid != own_pid {
            return None;
        }
    }
    Some(Duration::from_micros(usec / 2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_is_half_of_watchdog_usec() {
        assert_eq!(
            watchdog_interval_from(Some("2000000"), None, 42),
            Some(Duration::from_secs(1))
        );
        assert_eq!(
            watchdog_interval_from(Some("3"), Some("42"), 42),
            Some(Duration::from_micros(1))
        );
    }

    #[test]
    fn interval_honours_watchdog_pid_and_rejects_bad_values() {
        assert_eq!(
            watchdog_interval_from(Some("2000000"), Some("41"), 42),
            None
        );
        assert_eq!(watchdog_interval_from(Some("2000000"), Some("x"), 42), None);
        assert_eq!(watchdog_interval_from(Some("0"), None, 42), None);
        assert_eq!(watchdog_interval_from(Some("-5"), None, 42), None);
        assert_eq!(watchdog_interval_from(Some("2s"), None, 42), None);
        assert_eq!(watchdog_interval_from(None, Some("42"), 42), None);
    }

    #[test]
    fn watchdog_if_due_rate_limits() {
        // Built by hand, so the interval does not come from this process's environment. The
        // sends are no-ops without NOTIFY_SOCKET; were the tests run under systemd, a stray
        // WATCHDOG=1 from a process other than the main one is ignored (NotifyAccess=main).
        let mut service = Service {
            notify_socket_set: false,
            watchdog_interval: Some(Duration::from_millis(500)),
            last_watchdog: None,
            notifies: true,
        };
        let t0 = Instant::now();
        assert!(service.watchdog_if_due(t0).unwrap());
        assert!(
            !service
                .watchdog_if_due(t0 + Duration::from_millis(499))
                .unwrap()
        );
        assert!(
            service
                .watchdog_if_due(t0 + Duration::from_millis(500))
                .unwrap()
        );
        assert!(
            !service
                .watchdog_if_due(t0 + Duration::from_millis(900))
                .unwrap()
        );
        let mut off = Service {
            notify_socket_set: false,
            watchdog_interval: None,
            last_watchdog: None,
            notifies: true,
        };
        assert!(!off.watchdog_if_due(t0).unwrap());
    }

    #[test]
    fn errors_name_the_notification() {
        let error = ServiceError::Notify {
            state: "READY=1".into(),
            source: std::io::Error::from(std::io::ErrorKind::ConnectionRefused),
        };
        assert!(error.to_string().contains("READY=1"), "{error}");
    }
}
