//! The daemon's I/O loop against a bus that misbehaves: a full transmit queue (ENOBUFS) is
//! retried a bounded number of times and then the frame is dropped and counted; an interface
//! that fails is reopened and the outputs resume; an interface missing at start is waited for;
//! the shutdown signal is heard in every state, waiting and reconnecting included.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use crate::common;

use fdid::config::Config;
use fdid::run::{Core, Events, IoCounters, IoTiming, NoEvents, Setup, serve};
use fdid_can::{BusError, Connect, Frame, Transport};
use fdid_can::{MemoryBus, MemoryEndpoint};
use fdid_dbc::Dbc;

/// An endpoint whose sends fail with ENOBUFS by a rule, and whose receive fails once after
/// `fail_after` frames (the interface went down).
struct Faulty {
    inner: MemoryEndpoint,
    sends: u64,
    /// Every `n`-th send attempt fails with ENOBUFS (0: never).
    enobufs_every: u64,
    /// Frames with this ID always fail (to be dropped after the last attempt).
    always_failing_id: Option<u32>,
    received: u64,
    fail_after: Option<u64>,
}

impl Transport for Faulty {
    fn interface(&self) -> &str {
        "faulty"
    }

    async fn recv(&mut self) -> Result<Frame, BusError> {
        if self.fail_after == Some(self.received) {
            self.fail_after = None;
            return Err(BusError::Receive {
                interface: "faulty".into(),
                error: std::io::Error::from_raw_os_error(100), // ENETDOWN
            });
        }
        let f = self.inner.recv().await?;
        self.received += 1;
        Ok(f)
    }

    async fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        self.sends += 1;
        let enobufs = (self.enobufs_every > 0 && self.sends % self.enobufs_every == 0)
            || self.always_failing_id == Some(frame.id);
        if enobufs {
            return Err(BusError::Send {
                interface: "faulty".into(),
                id: frame.id,
                error: std::io::Error::from_raw_os_error(105),
                retryable: true,
            });
        }
        self.inner.send(frame).await
    }
}

struct Connector {
    bus: MemoryBus,
    connects: Arc<AtomicU64>,
    enobufs_every: u64,
    always_failing_id: Option<u32>,
    fail_after: Option<u64>,
    /// The OS error of connection attempt `n` (0-based), if it fails.
    open_error: fn(u64) -> Option<i32>,
}

/// `ENODEV`: no such device (the interface is not there yet).
const ENODEV: i32 = 19;

impl Connect for Connector {
    type Bus = Faulty;
    fn connect(&mut self) -> Result<Faulty, BusError> {
        let attempt = self.connects.fetch_add(1, Ordering::Relaxed);
        if let Some(code) = (self.open_error)(attempt) {
            return Err(BusError::Open {
                interface: "faulty".into(),
                error: std::io::Error::from_raw_os_error(code),
            });
        }
        Ok(Faulty {
            inner: self.bus.endpoint(),
            sends: 0,
            enobufs_every: self.enobufs_every,
            always_failing_id: self.always_failing_id,
            received: 0,
            // Only the first connection fails.
            fail_after: self.fail_after.take(),
        })
    }
}

/// A runtime like the daemon's (current thread, time and I/O).
fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

impl Connector {
    /// A connector to a fresh in-memory bus whose sends all succeed, whose first connection
    /// fails after `fail_after` frames, and whose attempts fail by `open_error`.
    fn misbehaving(fail_after: Option<u64>, open_error: fn(u64) -> Option<i32>) -> Self {
        Self {
            bus: MemoryBus::new("memory"),
            connects: Arc::new(AtomicU64::new(0)),
            enobufs_every: 0,
            always_failing_id: None,
            fail_after,
            open_error,
        }
    }
}

fn setup() -> (Core, Dbc, Config, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let config = common::config(dir.path(), "");
    let dbc = Dbc::load(&config.files.dbc).unwrap();
    let core = Core::new(Setup::load(config.clone()).unwrap()).unwrap();
    (core, dbc, config, dir)
}

/// Runs `samples` samples through the loop with `connector`; returns the loop's counters, the
/// number of `Fdid_Commands` frames the turbine received, and the daemon's steps.
fn run(mut connector: Connector, samples: u64) -> (IoCounters, u64, u64) {
    let (mut core, dbc, config, _dir) = setup();
    let messages_in = common::input_messages(&config);
    let bus = connector.bus.clone();
    let turbine = bus.endpoint();
    let mut listener = bus.endpoint();
    let commands_id = dbc.message("Fdid_Commands").unwrap().id;
    let runtime = runtime();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let mut events = NoEvents;
    let (counters, received) = runtime.block_on(async {
        let daemon = serve(
            &mut core,
            &mut connector,
            IoTiming {
                tx_attempts: 3,
                tx_retry_delay: Duration::from_micros(50),
                reconnect: Duration::from_millis(20),
                heartbeat: Duration::from_millis(100),
            },
            &mut events,
            async {
                stop_rx.await.ok();
            },
        );
        let drive = async {
            for k in 0..samples {
                for f in common::steady_inputs(&dbc, &messages_in, k) {
                    turbine.send_now(&f);
                }
                tokio::time::sleep(Duration::from_millis(2)).await;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
            let mut received = 0;
            while let Some(f) = listener.try_recv() {
                if f.id == commands_id {
                    received += 1;
                }
            }
            stop_tx.send(()).ok();
            received
        };
        let (counters, received) = tokio::join!(daemon, drive);
        (counters.unwrap(), received)
    });
    (counters, received, core.counters().steps)
}

#[test]
fn full_transmit_queue_is_retried_then_dropped_and_counted() {
    let bus = MemoryBus::new("memory");
    let (_, dbc, _, _dir) = setup();
    let alarms_id = dbc.message("Fdid_Alarms").unwrap().id;
    let connects = Arc::new(AtomicU64::new(0));
    let (counters, commands, steps) = run(
        Connector {
            bus,
            connects: Arc::clone(&connects),
            enobufs_every: 7,
            always_failing_id: Some(alarms_id),
            fail_after: None,
            open_error: |_| None,
        },
        200,
    );
    assert_eq!(steps, 200);
    // Fdid_Alarms always fails: dropped after 3 attempts, once per step.
    assert_eq!(counters.dropped, 200, "{counters:?}");
    // Two retries for each of those, and the others' occasional ENOBUFS retried with success.
    assert!(counters.retries > 200 * 2, "{counters:?}");
    // The four other output frames of every step went out.
    assert!(counters.sent >= 200 * 4, "{counters:?}");
    assert_eq!(commands, 200, "every compensated command reached the bus");
    assert_eq!(connects.load(Ordering::Relaxed), 1);
}

#[test]
fn failed_interface_is_reopened_and_outputs_resume() {
    let bus = MemoryBus::new("memory");
    let connects = Arc::new(AtomicU64::new(0));
    let (counters, commands, steps) = run(
        Connector {
            bus,
            connects: Arc::clone(&connects),
            enobufs_every: 0,
            always_failing_id: None,
            // Down after 6 × 100 frames (100 samples).
            fail_after: Some(600),
            open_error: |_| None,
        },
        300,
    );
    assert_eq!(counters.reconnects, 1, "{counters:?}");
    assert_eq!(connects.load(Ordering::Relaxed), 2);
    // Frames sent while the interface was down (20 ms ≈ 10 samples) are lost; the rest run.
    assert!(steps >= 280, "{steps} steps");
    assert!(commands >= 280, "{commands} commands received");
}

/// The loop's callbacks in order: `waiting`, `open`, `error`, and `step` for the first step
/// after each of them.
#[derive(Default)]
struct Recorded(Vec<&'static str>);

impl Events for Recorded {
    fn step(&mut self, _core: &Core) {
        if self.0.last() != Some(&"step") {
            self.0.push("step");
        }
    }
    fn bus_error(&mut self, _error: &BusError) {
        self.0.push("error");
    }
    fn bus_waiting(&mut self, error: &BusError, since_ns: u64, time_ns: u64) {
        assert!(time_ns >= since_ns, "{error}");
        self.0.push("waiting");
    }
    fn bus_open(&mut self, _interface: &str, _time_ns: u64) {
        self.0.push("open");
    }
}

fn timing(reconnect: Duration) -> IoTiming {
    IoTiming {
        tx_attempts: 3,
        tx_retry_delay: Duration::from_micros(50),
        reconnect,
        heartbeat: Duration::from_millis(100),
    }
}

#[test]
fn an_interface_missing_at_start_is_waited_for_then_served() {
    let (mut core, dbc, config, _dir) = setup();
    let messages_in = common::input_messages(&config);
    let bus = MemoryBus::new("memory");
    let turbine = bus.endpoint();
    let connects = Arc::new(AtomicU64::new(0));
    let mut connector = Connector {
        bus,
        connects: Arc::clone(&connects),
        enobufs_every: 0,
        always_failing_id: None,
        fail_after: None,
        // The adapter appears at the fourth attempt.
        open_error: |n| (n < 3).then_some(ENODEV),
    };
    let mut events = Recorded::default();
    let runtime = runtime();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let counters = runtime.block_on(async {
        let daemon = serve(
            &mut core,
            &mut connector,
            timing(Duration::from_millis(20)),
            &mut events,
            async {
                stop_rx.await.ok();
            },
        );
        let drive = async {
            while connects.load(Ordering::Relaxed) < 4 {
                tokio::time::sleep(Duration::from_millis(5)).await;
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
            for k in 0..50 {
                for f in common::steady_inputs(&dbc, &messages_in, k) {
                    turbine.send_now(&f);
                }
                tokio::time::sleep(Duration::from_millis(2)).await;
            }
            stop_tx.send(()).ok();
        };
        tokio::join!(daemon, drive).0
    });
    let counters = counters.unwrap();
    assert_eq!(events.0, ["waiting", "waiting", "waiting", "open", "step"]);
    assert_eq!(counters.reconnects, 0, "the first opening is no reconnect");
    assert!(core.counters().steps >= 50, "{:?}", core.counters());
}

#[test]
fn an_interface_that_cannot_be_opened_ends_the_start_at_once() {
    let (mut core, _, _, _dir) = setup();
    // EACCES: waiting will not mend it.
    let mut connector = Connector::misbehaving(None, |_| Some(13));
    let runtime = runtime();
    let result = runtime.block_on(serve(
        &mut core,
        &mut connector,
        timing(Duration::from_millis(20)),
        &mut NoEvents,
        std::future::pending(),
    ));
    assert!(
        matches!(result, Err(BusError::Open { ref error, .. }) if error.raw_os_error() == Some(13)),
        "{result:?}"
    );
    assert_eq!(connector.connects.load(Ordering::Relaxed), 1);
}

/// Runs the loop with `connector` and a reconnect pause of a minute, sends `samples` samples,
/// then the shutdown signal; returns whether the loop ended within 5 s of it, and the events.
fn shutdown_heard(mut connector: Connector, samples: u64) -> (bool, Vec<&'static str>) {
    let (mut core, dbc, config, _dir) = setup();
    let messages_in = common::input_messages(&config);
    let turbine = connector.bus.endpoint();
    let mut events = Recorded::default();
    let runtime = runtime();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let ended = runtime.block_on(async {
        let daemon = serve(
            &mut core,
            &mut connector,
            // A loop that heard the signal only between attempts would take a minute.
            timing(Duration::from_secs(60)),
            &mut events,
            async {
                stop_rx.await.ok();
            },
        );
        let drive = async {
            tokio::time::sleep(Duration::from_millis(20)).await;
            for k in 0..samples {
                for f in common::steady_inputs(&dbc, &messages_in, k) {
                    turbine.send_now(&f);
                }
                tokio::time::sleep(Duration::from_millis(2)).await;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
            stop_tx.send(()).ok();
        };
        let daemon = async {
            tokio::time::timeout(Duration::from_secs(5), daemon)
                .await
                .map(Result::unwrap)
        };
        tokio::join!(daemon, drive).0.is_ok()
    });
    (ended, events.0)
}

#[test]
fn shutdown_is_heard_while_the_interface_is_missing() {
    let (ended, events) = shutdown_heard(Connector::misbehaving(None, |_| Some(ENODEV)), 0);
    assert!(
        ended,
        "the loop did not end on the shutdown signal: {events:?}"
    );
    assert_eq!(events, ["waiting"]);
}

#[test]
fn shutdown_is_heard_while_reconnecting() {
    let (ended, events) = shutdown_heard(
        Connector::misbehaving(Some(60), |n| (n > 0).then_some(ENODEV)),
        20,
    );
    assert!(
        ended,
        "the loop did not end on the shutdown signal: {events:?}"
    );
    assert_eq!(events, ["open", "step", "error"]);
}
