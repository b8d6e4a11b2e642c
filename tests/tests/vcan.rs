//! The end-to-end suite on a real SocketCAN interface (issue 6): `fdid run`, `synth replay` and
//! `synth turbine` as separate processes with the kernel's CAN stack between them.
//!
//! Run by `tests/vcan/run.sh` (the README's test command calls it): on the host's vcan0 when
//! the kernel has vcan, else inside the VM of `tests/vcan/`. The tests share the one
//! interface, so the harness runs them one at a time (`--test-threads=1`). Without the
//! harness's environment (binaries, fixtures), every test fails at its first line.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use fdid_e2e::vcan::{
    ALARMS_ID, BusFrame, COMMANDS_ID, CanBus, Capture, Captured, Daemon, Env, FAULT_ESTIMATES_ID,
    STATUS_ID, VM_BUS, candump_samples, decode, mcap_finished, read_messages, shipped_dbc, value,
};

fn env() -> Env {
    Env::get().unwrap_or_else(|e| panic!("{e}"))
}

/// The frames of `/can/rx` (received) in the daemon's MCAP files in `dir` (finished `.mcap` and
/// unfinished `.mcap.partial` alike, an unfinished file read up to its last complete chunk,
/// by `fdid::mcap_log::read_frames`), in file order, as standard-ID frames of their payload;
/// and how many files were unfinished.
fn logged_rx_frames(dir: &std::path::Path) -> Result<(Vec<BusFrame>, usize), String> {
    let log = fdid::mcap_log::read_topics(dir, |t| t == fdid::mcap_log::CAN_RX_TOPIC)
        .map_err(|e| e.to_string())?;
    let frames = log
        .rx
        .iter()
        .map(|r| BusFrame::new(r.frame.id, r.frame.payload()))
        .collect();
    Ok((frames, log.unfinished))
}

/// The input frames of the steady fault-free fixture (`steady.log`, 120 s at 100 Hz).
fn steady_samples(env: &Env) -> Vec<Vec<BusFrame>> {
    let samples = candump_samples(&env.fixtures.join("steady.log")).unwrap();
    assert!(samples.len() >= 6000, "{} samples", samples.len());
    assert!(samples.iter().all(|s| s.len() == 6));
    samples
}

/// The input-ID frames (below 0x200: inputs and their malformed copies) that the capture
/// received, in the order the kernel delivered them. Every socket gets a frame in the same
/// delivery, so this is the order in which the daemon received them too; it may differ from
/// the order they were sent in: with two vCPUs, a sender that moves from one to the other
/// between two frames can have them delivered out of order (each CPU has its own receive
/// backlog), which happened here under load.
fn delivered(frames: &[Captured]) -> Vec<BusFrame> {
    frames
        .iter()
        .map(|c| c.frame)
        .filter(|f| f.id < 0x200)
        .collect()
}

/// The same frames, whatever their order.
fn same_frames(a: &[BusFrame], b: &[BusFrame]) -> bool {
    let key = |f: &BusFrame| (f.id, f.payload().to_vec());
    let mut a: Vec<_> = a.iter().map(key).collect();
    let mut b: Vec<_> = b.iter().map(key).collect();
    a.sort();
    b.sort();
    a == b
}

/// Is `small` a subsequence of `big` (in order, gaps allowed)?
fn is_subsequence(small: &[BusFrame], big: &[BusFrame]) -> bool {
    let mut it = big.iter();
    small.iter().all(|f| it.any(|g| g == f))
}

/// The sample period of the tests' senders: 10 ms (100 Hz) stretched by the slowness factor,
/// so that the load stays what the VM carries on a normal day.
fn sample_period(env: &Env) -> Duration {
    env.scaled(Duration::from_millis(10))
}

/// A sender thread: the samples every `period` (absolute clock), each sample's frames back to
/// back, and with `junk(k)` extra frames after sample `k`; returns every frame sent
/// successfully, in order, and the number of failed sends.
fn send_samples(
    iface: &str,
    period: Duration,
    samples: Vec<Vec<BusFrame>>,
    junk: impl Fn(usize) -> Vec<BusFrame> + Send + 'static,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<(Vec<BusFrame>, u64)> {
    let bus = CanBus::open(iface).unwrap();
    std::thread::spawn(move || {
        let start = Instant::now();
        let mut sent = Vec::new();
        let mut errors = 0;
        for (k, sample) in samples.iter().enumerate() {
            if stop.load(Ordering::Relaxed) {
                break;
            }
            let due = start + period.mul_f64(k as f64);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            for f in sample.iter().copied().chain(junk(k)) {
                match bus.send(&f) {
                    Ok(()) => sent.push(f),
                    Err(_) => errors += 1,
                }
            }
        }
        (sent, errors)
    })
}

fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("vcan-").tempdir().unwrap()
}

/// The `Fdid_Status` states of the captured frames.
fn states(dbc: &fdid_dbc::Dbc, frames: &[Captured]) -> Vec<f64> {
    frames
        .iter()
        .filter(|c| c.frame.id == STATUS_ID)
        .map(|c| value(&decode(dbc, &c.frame).unwrap(), "state").unwrap())
        .collect()
}

/// How many steps ran on fresh inputs: `Fdid_Status` frames without `reason_input_stale` (the
/// daemon also steps, stale, when the inputs stop for the input timeout).
fn fresh_steps(dbc: &fdid_dbc::Dbc, frames: &[Captured]) -> usize {
    frames
        .iter()
        .filter(|c| c.frame.id == STATUS_ID)
        .filter(|c| value(&decode(dbc, &c.frame).unwrap(), "reason_input_stale") == Some(0.0))
        .count()
}

/// Sends `samples` on the bus, each sample's inputs followed by `extra(k)`, paced by the
/// slowness factor, without a send error; prints the rate that `frames_per_sample` frames per
/// sample make at that pace (the test's load: its junk, or its whole flood). Returns every frame
/// sent, in order.
fn send_with_extra(
    env: &Env,
    samples: Vec<Vec<BusFrame>>,
    extra: impl Fn(usize) -> Vec<BusFrame> + Send + 'static,
    frames_per_sample: f64,
    what: &str,
) -> Vec<BusFrame> {
    let period = sample_period(env);
    let stop = Arc::new(AtomicBool::new(false));
    let (sent, errors) = send_samples(&env.iface, period, samples, extra, stop)
        .join()
        .unwrap();
    eprintln!(
        "{what}: {:.0} frames/s on the bus ({} ms per sample)",
        frames_per_sample / period.as_secs_f64(),
        period.as_millis()
    );
    assert_eq!(errors, 0);
    sent
}

/// Starts a capture and a daemon; returns them and the first `n` steady samples.
fn started(env: &Env, dir: &std::path::Path, n: usize) -> (Capture, Daemon, Vec<Vec<BusFrame>>) {
    let capture = Capture::start(&env.iface).unwrap();
    let daemon = Daemon::start(env, dir, VM_BUS).unwrap();
    let samples = steady_samples(env).into_iter().take(n).collect();
    (capture, daemon, samples)
}

/// Starts a capture and a daemon, sends the first `n` steady samples at 100 Hz and waits for
/// the daemon's `n` outputs. Returns both and every frame sent.
fn steady_run(env: &Env, dir: &std::path::Path, n: usize) -> (Capture, Daemon, Vec<BusFrame>) {
    let (capture, daemon, samples) = started(env, dir, n);
    let (sent, errors) = send_samples(
        &env.iface,
        sample_period(env),
        samples,
        |_| Vec::new(),
        Arc::new(AtomicBool::new(false)),
    )
    .join()
    .unwrap();
    assert_eq!(errors, 0);
    assert!(
        capture.wait_for(COMMANDS_ID, n, env.scaled(Duration::from_secs(10))),
        "{n} samples in, {} Fdid_Commands out",
        capture.count(COMMANDS_ID)
    );
    (capture, daemon, sent)
}

/// The name and bytes of the one file in the daemon's log folder.
fn only_log_file(daemon: &Daemon) -> (String, Vec<u8>) {
    let names: Vec<_> = std::fs::read_dir(daemon.log_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
    let bytes = std::fs::read(daemon.log_dir().join(&names[0])).unwrap();
    (names[0].clone(), bytes)
}

#[test]
fn sigterm_finishes_the_mcap_log_with_every_received_frame() {
    let env = env();
    let dir = scratch();
    let (capture, mut daemon, sent) = steady_run(&env, dir.path(), 300);
    assert_eq!(daemon.terminate().unwrap(), Some(0), "{}", daemon.stderr());
    let (frames, _) = capture.finish(Duration::from_millis(50));
    // Each sample gave a step (a sample that a stall of the emulated CPU delayed past the
    // tick deadline gives two, both stale: counted, not an error).
    let fresh = fresh_steps(&shipped_dbc().unwrap(), &frames);
    eprintln!("{fresh} of 300 samples complete within the tick deadline");
    assert!(frames.iter().filter(|c| c.frame.id == COMMANDS_ID).count() >= 300);
    let summary = daemon.stopped_summary().expect("the `stopped:` line");
    assert_eq!(summary.frames_received, sent.len() as u64);
    let (name, bytes) = only_log_file(&daemon);
    assert!(name.ends_with(".mcap"), "finished, renamed: {name}");
    assert!(mcap_finished(&bytes), "summary section and statistics");
    let (logged, partial) = logged_rx_frames(&daemon.log_dir()).unwrap();
    assert_eq!(partial, 0);
    assert!(
        same_frames(&logged, &sent),
        "every frame sent is in the log"
    );
    assert_eq!(
        logged,
        delivered(&frames),
        "in the order the kernel delivered them"
    );
}

#[test]
fn sigkill_leaves_the_mcap_log_readable_up_to_its_last_flush() {
    let env = env();
    let dir = scratch();
    let (capture, mut daemon, sent) = steady_run(&env, dir.path(), 200);
    // The log closes a chunk every 0.5 s (flush interval): wait until the unfinished file holds
    // every frame received (how soon depends on the emulated CPU; printed), then kill.
    let last_frame = Instant::now();
    let limit = env.scaled(Duration::from_secs(10));
    while logged_rx_frames(&daemon.log_dir()).unwrap().0.len() < sent.len() {
        assert!(
            last_frame.elapsed() < limit,
            "the log did not show every frame within {limit:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    eprintln!(
        "every received frame readable in the unfinished log {:.2} s after the last one \
         (flush interval 0.5 s)",
        last_frame.elapsed().as_secs_f64()
    );
    assert_eq!(daemon.kill().unwrap(), None, "killed by the signal");
    let (frames, _) = capture.finish(Duration::from_millis(50));
    let (name, bytes) = only_log_file(&daemon);
    assert!(name.ends_with(".mcap.partial"), "left unfinished: {name}");
    assert!(!mcap_finished(&bytes));
    let messages = read_messages(&bytes);
    assert!(
        messages.iter().any(|(t, _)| t == "/estimates/faults"),
        "estimates are readable"
    );
    let (logged, partial) = logged_rx_frames(&daemon.log_dir()).unwrap();
    assert_eq!(partial, 1);
    assert!(
        same_frames(&logged, &sent),
        "everything before the last flush is readable"
    );
    assert_eq!(logged, delivered(&frames), "in the order delivered");
}

#[test]
fn interface_down_and_up_the_daemon_recovers_within_one_second() {
    let env = env();
    let dir = scratch();
    let dbc = shipped_dbc().unwrap();
    let (capture, mut daemon, samples) = started(&env, dir.path(), 600);
    let stop = Arc::new(AtomicBool::new(false));
    let sender = send_samples(
        &env.iface,
        sample_period(&env),
        samples,
        |_| Vec::new(),
        stop.clone(),
    );
    std::thread::sleep(Duration::from_secs(2));
    let interface = socketcan::CanInterface::open(&env.iface).unwrap();
    interface.bring_down().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    interface.bring_up().unwrap();
    let up_ns = capture.now_ns();
    let (sent, errors) = sender.join().unwrap();
    assert!(errors > 0, "sends failed while the interface was down");
    assert!(daemon.running(), "the daemon survived: {}", daemon.stderr());
    assert_eq!(daemon.terminate().unwrap(), Some(0), "{}", daemon.stderr());
    let (frames, _) = capture.finish(Duration::from_millis(100));
    let first_after_up = frames
        .iter()
        .find(|c| c.at_ns > up_ns && c.frame.id == COMMANDS_ID)
        .expect("outputs after the interface came back");
    let recovery_s = (first_after_up.at_ns - up_ns) as f64 * 1e-9;
    // Within 1 s (the reconnect pause is 0.5 s), stretched by the slowness factor.
    let bound_s = env.scaled(Duration::from_secs(1)).as_secs_f64();
    eprintln!(
        "recovery after the interface came up: {recovery_s:.3} s (bound {bound_s:.2} s at \
         slowness {:.2})",
        env.slowness
    );
    assert!(recovery_s < bound_s, "recovered in {recovery_s} s");
    // After the recovery: one output per sample, compensating again.
    let later = frames
        .iter()
        .filter(|c| c.at_ns > first_after_up.at_ns + 500_000_000)
        .copied()
        .collect::<Vec<_>>();
    let inputs = later.iter().filter(|c| c.frame.id == 0x110).count();
    let outputs = later.iter().filter(|c| c.frame.id == COMMANDS_ID).count();
    assert!(inputs > 100, "{inputs}");
    assert!(
        outputs + 1 >= inputs,
        "{outputs} outputs for {inputs} samples"
    );
    // The gap was a pass-through (stale inputs); after the re-engage hold-off the daemon
    // compensates again, to the end.
    let after = states(&dbc, &later);
    assert!(
        after.contains(&1.0),
        "compensating again after the hold-off: {after:?}"
    );
    let summary = daemon.stopped_summary().unwrap();
    let (logged, _) = logged_rx_frames(&daemon.log_dir()).unwrap();
    assert_eq!(logged.len() as u64, summary.frames_received);
    assert!(is_subsequence(&logged, &sent));
    assert!(summary.log_dropped == 0);
}

/// Malformed copies of a valid input frame: a wrong checksum and a short payload.
fn malformed(f: &BusFrame, k: usize) -> BusFrame {
    let mut bad = *f;
    if k % 2 == 0 {
        bad.data[7] ^= 0x5a;
    } else {
        bad.len = 4;
        bad.data[4..].fill(0);
    }
    bad
}

/// The stopped daemon received exactly `received` (its count and its MCAP log, in order), of
/// which `malformed` were malformed, and its log dropped nothing.
fn every_frame_counted_and_logged(
    daemon: &Daemon,
    frames: &[Captured],
    received: &[BusFrame],
    malformed: u64,
) {
    let samples = frames.iter().filter(|c| c.frame.id == COMMANDS_ID).count();
    eprintln!(
        "{} of {samples} steps on complete samples",
        fresh_steps(&shipped_dbc().unwrap(), frames)
    );
    let summary = daemon.stopped_summary().unwrap();
    assert_eq!(
        summary.malformed, malformed,
        "every malformed frame counted"
    );
    assert_eq!(summary.frames_received, received.len() as u64);
    assert_eq!(summary.log_dropped, 0);
    let (logged, _) = logged_rx_frames(&daemon.log_dir()).unwrap();
    assert!(
        same_frames(&logged, received),
        "every received frame logged"
    );
    assert_eq!(
        logged,
        delivered(frames),
        "in the order the kernel delivered them"
    );
}

#[test]
fn junk_and_malformed_frames_at_high_rate_are_counted_and_logged() {
    let env = env();
    let dir = scratch();
    let (capture, mut daemon, samples) = started(&env, dir.path(), 500);
    let template = samples.clone();
    // 40 junk frames per sample (4000 frames/s at 100 Hz; the senders are slowed by the
    // slowness factor): 20 malformed on input IDs, 20 on IDs the daemon does not read (the
    // kernel filters those out of its socket).
    let junk = move |k: usize| {
        let mut out = Vec::with_capacity(40);
        for j in 0..20 {
            let f = template[k][j % 6];
            out.push(malformed(&f, k + j));
            out.push(BusFrame::new(0x300 + (j as u32), &[j as u8; 8]));
        }
        out
    };
    let sent = send_with_extra(&env, samples, junk, 40.0, "junk");
    assert!(capture.wait_for(COMMANDS_ID, 500, env.scaled(Duration::from_secs(10))));
    assert!(daemon.running());
    assert_eq!(daemon.terminate().unwrap(), Some(0));
    let received: Vec<BusFrame> = sent.iter().filter(|f| f.id < 0x200).copied().collect();
    let (frames, _) = capture.finish(Duration::from_millis(50));
    every_frame_counted_and_logged(&daemon, &frames, &received, 500 * 20);
}

#[test]
fn flood_at_the_bus_limit_the_daemon_keeps_up_and_logs_every_frame() {
    let env = env();
    let dir = scratch();
    let dbc = shipped_dbc().unwrap();
    let (capture, mut daemon, samples) = started(&env, dir.path(), 600);
    let template = samples.clone();
    // Samples 100..400 (3 s at 100 Hz): 74 extra frames per sample, 8000 frames/s on the bus
    // with the inputs at 100 Hz (the senders are slowed by the slowness factor, to keep the
    // load what the VM carries on a normal day): malformed copies of input frames (the daemon
    // receives, rejects and logs each).
    let junk = move |k: usize| {
        if (100..400).contains(&k) {
            (0..74).map(|j| malformed(&template[k][j % 6], j)).collect()
        } else {
            Vec::new()
        }
    };
    let sent = send_with_extra(&env, samples, junk, 80.0, "flood");
    assert!(
        capture.wait_for(COMMANDS_ID, 600, env.scaled(Duration::from_secs(20))),
        "{} outputs",
        capture.count(COMMANDS_ID)
    );
    assert!(daemon.running());
    assert_eq!(daemon.terminate().unwrap(), Some(0));
    let (frames, _) = capture.finish(Duration::from_millis(50));
    // A second of samples after the flood's end (sample 500 on, counted in samples, not in
    // wall time): one output per sample, and the daemon compensating (no pass-through).
    let valid = |c: &&Captured| c.frame.id == 0x110 && decode(&dbc, &c.frame).is_some();
    let second_after = frames.iter().filter(valid).nth(500).unwrap().at_ns;
    let later: Vec<Captured> = frames
        .iter()
        .filter(|c| c.at_ns >= second_after)
        .copied()
        .collect();
    let inputs = later.iter().filter(valid).count();
    let outputs = later.iter().filter(|c| c.frame.id == COMMANDS_ID).count();
    assert!(
        (95..=100).contains(&inputs),
        "{inputs} of samples 500..600 captured"
    );
    assert!(
        outputs + 1 >= inputs,
        "{outputs} outputs for {inputs} samples"
    );
    let after = states(&dbc, &later);
    assert!(
        after.iter().all(|&s| s == 1.0),
        "compensating after the flood: {after:?}"
    );
    every_frame_counted_and_logged(&daemon, &frames, &sent, 300 * 74);
}

#[test]
fn notify_protocol_with_a_fake_notify_socket_on_the_bus() {
    let env = env();
    let dir = scratch();
    let notify = NotifyListener::start(dir.path().join("notify.sock"));
    let capture = Capture::start(&env.iface).unwrap();
    let mut daemon = Daemon::start_with(
        &env,
        &dir.path().join("daemon"),
        VM_BUS,
        &[
            ("NOTIFY_SOCKET", notify.path.to_str().unwrap()),
            ("WATCHDOG_USEC", "1000000"),
        ],
    )
    .unwrap();
    let samples: Vec<_> = steady_samples(&env).into_iter().take(300).collect();
    send_samples(
        &env.iface,
        sample_period(&env),
        samples,
        |_| Vec::new(),
        Arc::new(AtomicBool::new(false)),
    )
    .join()
    .unwrap();
    assert!(capture.wait_for(COMMANDS_ID, 300, env.scaled(Duration::from_secs(10))));
    assert_eq!(daemon.terminate().unwrap(), Some(0));
    // Every datagram sent before the exit is in the socket: let the reader take the last ones.
    std::thread::sleep(Duration::from_millis(200));
    let messages = notify.messages();
    let first = |needle: &str| messages.iter().position(|m| m.contains(needle));
    let ready = first("READY=1").expect("READY=1");
    let watchdog = first("WATCHDOG=1").expect("WATCHDOG=1 from the running loop");
    let stopping = first("STOPPING=1").expect("STOPPING=1 on SIGTERM");
    assert!(ready < watchdog && watchdog < stopping, "{messages:?}");
    // 3 s or more of samples with a 1 s watchdog: pinged every half second or more often.
    let pings = messages.iter().filter(|m| m.contains("WATCHDOG=1")).count();
    assert!(pings >= 4, "{pings} pings: {messages:?}");
    assert!(
        messages.iter().any(|m| m.contains("STATUS=")),
        "{messages:?}"
    );
}

/// `synth replay --input input --iface … --quiet --report-json … args…` to its end; returns
/// the JSON report.
fn synth_replay(
    env: &Env,
    dir: &std::path::Path,
    input: &std::path::Path,
    args: &[&str],
) -> serde_json::Value {
    let report = dir.join("replay.json");
    let mut all = vec![
        "replay",
        "--input",
        input.to_str().unwrap(),
        "--iface",
        &env.iface,
        "--quiet",
        "--report-json",
        report.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let limit = env.scaled(Duration::from_secs(600));
    let log = fdid_e2e::vcan::run_to_end(&env.synth, &all, dir, "replay", limit).unwrap();
    eprintln!("{}", log.trim());
    serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap()
}

/// The configuration of the replay tests: as `fdid analyze`, the plant is taken to have
/// received the controller's own command (a recording is open loop).
fn monitoring() -> String {
    format!("{VM_BUS}\n[engine]\nplant_receives = \"raw\"\n")
}

/// Speed of the replays: 2 (600 frames/s recorded, 1200 frames/s on the bus) on a machine of
/// normal speed, divided by the slowness factor, so that the daemon in the VM keeps up with the
/// replay whatever the day. Below 1 (slower than recorded) is fine: the daemon steps by the
/// configured sample time, not by the clock, and at speed 0.2 the samples are still 50 ms
/// apart, far inside the input timeout.
///
/// Why 2 and not more: the slowness factor is a single-threaded probe, but the replay keeps
/// three processes busy on the VM's two vCPUs (replay, daemon, capture), and under host load
/// that work slows more than the probe does. With 6 busy loops beside the VM (factor 4.29,
/// 2026-12-20) speed 5 ÷ 4.29 = 1.17 asked 700 frames/s of replay and the VM carried 600: the
/// replay fell 17 s behind and samples were lost. Speed 2 ÷ the factor leaves about twice
/// that margin on such a day and 2.5× on a quiet one (speed 5 held there).
fn replay_speed(env: &Env) -> f64 {
    2.0 / env.slowness
}

/// The input samples the daemon received in `frames`, as a recording starting at `from_s`, for
/// `fdid analyze`'s engine and bank. `Err` when a captured sample lacks a signal: the capture's
/// socket lost a frame (its receive queue overflows when the emulated CPU stalls the capture
/// thread for a few hundred ms, seen at slowness 1.43 with the replay 356 ms behind), so the
/// attempt is replayed again like one cut by a stall.
fn received_recording(
    dbc: &fdid_dbc::Dbc,
    frames: &[Captured],
    from_s: f64,
) -> Result<fdid::analyze::recording::Recording, String> {
    use fdid::analyze::recording::{Commands, RecordedSample, Recording, SENSOR_NAMES, Sensors};
    let mut samples = Vec::new();
    for (k, values) in fdid_e2e::vcan::input_samples(dbc, frames)
        .iter()
        .enumerate()
    {
        let get = |name: &str| {
            value(values, name).ok_or_else(|| {
                format!("the capture lost a frame of input sample {k} (no {name} in it)")
            })
        };
        let mut sensors = [0.0; SENSOR_NAMES.len()];
        for (slot, name) in sensors.iter_mut().zip(SENSOR_NAMES) {
            *slot = get(name)?;
        }
        samples.push(RecordedSample {
            log_time_ns: ((from_s + k as f64 * 0.01) * 1e9).round() as u64,
            sensors: Sensors::from_array(sensors),
            commands: Commands {
                generator_torque_ref_nm: get("generator_torque_ref")?,
                pitch_ref_deg: get("pitch_ref")?,
                converter_input_nm: f64::NAN,
            },
            faults: Vec::new(),
        });
    }
    Ok(Recording {
        samples,
        has_truth: false,
        faults: Vec::new(),
        sample_time_s: 0.01,
    })
}

/// Replays `[from_s, to_s)` of the thesis recording to a fresh daemon at [`replay_speed`],
/// captures the bus, runs `fdid analyze`'s engine on the samples the daemon received, and
/// compares, sample by sample: the fault estimates on `Fdid_FaultEstimates` (within half a
/// quantisation step) and the alarms on `Fdid_Alarms` (equal). Returns, per sample, the time
/// [s] and the two alarms' active bits.
///
/// The comparison needs every sample complete at the daemon. A stall of the emulated CPU
/// between the frames of one sample (not the daemon's doing: the sender's or the guest's)
/// cuts that sample at the tick deadline, or makes the capture lose a frame; the window is
/// then replayed again, at most three times in all, and the test says so.
fn replay_thesis_window(from_s: f64, to_s: f64) -> Vec<(f64, [bool; 2])> {
    const ATTEMPTS: usize = 3;
    for attempt in 1..=ATTEMPTS {
        match replay_thesis_attempt(from_s, to_s) {
            Ok(alarms) => return alarms,
            Err(cut) => {
                eprintln!("attempt {attempt} of {ATTEMPTS}: {cut}; replaying the window again")
            }
        }
    }
    panic!("every attempt had a sample cut by a stall of the emulated CPU");
}

/// One attempt of [`replay_thesis_window`]: `Err` (what happened) when a sample was cut at
/// the tick deadline; every other failure panics.
fn replay_thesis_attempt(from_s: f64, to_s: f64) -> Result<Vec<(f64, [bool; 2])>, String> {
    use fdid::analyze::run::{AnalyzeOptions, analyze_recording};
    let env = env();
    let dir = scratch();
    let dbc = shipped_dbc().unwrap();
    let capture = Capture::start(&env.iface).unwrap();
    let mut daemon = Daemon::start(&env, &dir.path().join("daemon"), &monitoring()).unwrap();
    let (from, to) = (from_s.to_string(), to_s.to_string());
    let speed = format!("{:.2}", replay_speed(&env));
    eprintln!("replay at speed {speed} (slowness {:.2})", env.slowness);
    let thesis = env.fixtures.join("thesis.mcap");
    let report = synth_replay(
        &env,
        dir.path(),
        &thesis,
        &["--from", &from, "--to", &to, "--speed", &speed],
    );
    let n = ((to_s - from_s) * 100.0).round() as usize;
    assert_eq!(report["frames"].as_u64(), Some(6 * n as u64), "{report}");
    assert!(
        capture.wait_for(FAULT_ESTIMATES_ID, n, env.scaled(Duration::from_secs(30))),
        "{} estimates for {n} samples",
        capture.count(FAULT_ESTIMATES_ID)
    );
    assert_eq!(daemon.terminate().unwrap(), Some(0));
    let (frames, _) = capture.finish(Duration::from_millis(50));

    // What the daemon received, as a recording for the analysis.
    let recording = received_recording(&dbc, &frames, from_s)?;
    assert_eq!(recording.samples.len(), n, "samples on the bus");
    let root = fdid_e2e::vcan::root();
    let estimates = dir.path().join("estimates.mcap");
    let options = AnalyzeOptions {
        input: thesis.clone(),
        model: root.join("examples/turbine-ts-model.toml"),
        gains: root.join("examples/turbine-gains.toml"),
        plant: None,
        out: Some(estimates.clone()),
        config: None,
        calibration: Vec::new(),
        diagnosis: None,
        alarm_sigma: Some(fdid_e2e::vcan::SIGMA.to_vec()),
        settling_s: 10.0,
        fault_filter_s: Some(1.0),
    };
    let model = estimation::Model::load(&options.model).unwrap();
    let text = std::fs::read_to_string(&options.gains).unwrap();
    let gains = estimation::gains_file::GainsFile::load_for(&text, "gains", &model).unwrap();
    analyze_recording(
        &model,
        &gains,
        &recording,
        fdid_e2e::vcan::SIGMA.to_vec(),
        &options,
    )
    .unwrap();
    let analysis = fdid_e2e::vcan::estimates(&std::fs::read(&estimates).unwrap());
    assert_eq!(analysis.len(), n);

    // The daemon's outputs, in order, one per step.
    let on_bus = |id: u32| -> Vec<Vec<(String, f64)>> {
        frames
            .iter()
            .filter(|c| c.frame.id == id)
            .map(|c| decode(&dbc, &c.frame).unwrap())
            .collect()
    };
    let (faults, alarms, statuses) = (
        on_bus(FAULT_ESTIMATES_ID),
        on_bus(ALARMS_ID),
        on_bus(STATUS_ID),
    );
    let stale = statuses
        .iter()
        .filter(|s| value(s, "reason_input_stale") == Some(1.0))
        .count();
    if stale > 0 {
        return Err(format!(
            "{stale} stale steps, {} steps for {n} samples",
            faults.len()
        ));
    }
    assert_eq!(faults.len(), n, "one step per sample");
    let fault_signals = [
        ("torque_actuator_fault", 0.01),
        ("rotor_speed_sensor_fault", 0.0001),
    ];
    let estimates_message = dbc.message_by_id(FAULT_ESTIMATES_ID, false).unwrap();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        for (j, (name, step)) in fault_signals.iter().enumerate() {
            let bus = value(&faults[k], name).unwrap();
            // The bus carries the estimate clamped to its signal's range (the observer's
            // first samples, from a zero state, go beyond it).
            let signal = estimates_message
                .signals()
                .iter()
                .find(|s| s.name == *name)
                .unwrap();
            let offline = signal.clamp(analysis[k].fault[j]);
            assert!(
                (bus - offline).abs() <= 0.5 * step + 1e-9 * offline.abs(),
                "sample {k} ({:.2} s): {name} {bus} on the bus, {offline} offline",
                from_s + k as f64 * 0.01
            );
        }
        let active = [
            value(&alarms[k], "torque_actuator_active") == Some(1.0),
            value(&alarms[k], "rotor_speed_sensor_active") == Some(1.0),
        ];
        assert_eq!(active, analysis[k].active, "sample {k}: alarms");
        out.push((from_s + k as f64 * 0.01, active));
    }
    Ok(out)
}

/// Alarm channel `j` is raised somewhere in `[start, end)` and nowhere outside
/// `[start, end + clear_s)`.
fn alarms_inside(alarms: &[(f64, [bool; 2])], j: usize, window: Option<(f64, f64)>) {
    let clear_s = 10.0;
    for &(t, active) in alarms {
        let inside = window.is_some_and(|(a, b)| t >= a && t < b + clear_s);
        assert!(!active[j] || inside, "alarm {j} at {t:.2} s");
    }
    if let Some((a, b)) = window {
        assert!(
            alarms.iter().any(|&(t, act)| act[j] && t >= a && t < b),
            "alarm {j} raised in [{a}, {b})"
        );
    }
}

#[test]
fn replay_of_the_thesis_torque_fault_onset_matches_fdid_analyze() {
    // The torque actuator loses 50 % from 1000 s; the daemon starts 60 s before.
    let alarms = replay_thesis_window(940.0, 1060.0);
    alarms_inside(&alarms, 0, Some((1000.0, 2000.0)));
    alarms_inside(&alarms, 1, None);
}

#[test]
fn replay_of_the_thesis_sensor_fault_onset_matches_fdid_analyze() {
    // Rotor-speed sensor 1 reads 50 % from 2500 s.
    let alarms = replay_thesis_window(2440.0, 2560.0);
    alarms_inside(&alarms, 0, None);
    alarms_inside(&alarms, 1, Some((2500.0, 3500.0)));
}

/// Replays `tests/vcan/diagnosis.toml`'s run (benchmark faults 1, 4, 5 and 8 in 100 s of full
/// load) to a daemon with the shipped `[diagnosis]`, captures the bus, runs the bank as
/// `fdid analyze` does on the samples the daemon received, and compares, sample by sample, the
/// components alarmed on `Fdid_Diag_Alarms_1..3` with the analysis; the alarms must name the
/// five components of the four faults. `Err` when a sample was cut by a stall of the emulated
/// CPU (the comparison needs every sample complete), as in [`replay_thesis_attempt`].
fn replay_diagnosis_attempt() -> Result<Vec<estimation::diagnosis::Components>, String> {
    use estimation::diagnosis::{COMPONENT_NAMES, Components};
    let env = env();
    let dir = scratch();
    let dbc = shipped_dbc().unwrap();
    let capture = Capture::start(&env.iface).unwrap();
    let extra = format!(
        "{}{}",
        monitoring(),
        fdid_e2e::daemon_config::shipped_diagnosis_section()
    );
    let mut daemon = Daemon::start(&env, &dir.path().join("daemon"), &extra).unwrap();
    let speed = format!("{:.2}", replay_speed(&env));
    eprintln!("replay at speed {speed} (slowness {:.2})", env.slowness);
    let input = env.fixtures.join("diagnosis.mcap");
    let report = synth_replay(&env, dir.path(), &input, &["--speed", &speed]);
    let n = 10_000;
    assert_eq!(report["frames"].as_u64(), Some(6 * n as u64), "{report}");
    let alarm_ids: Vec<u32> = [
        "Fdid_Diag_Alarms_1",
        "Fdid_Diag_Alarms_2",
        "Fdid_Diag_Alarms_3",
    ]
    .iter()
    .map(|m| dbc.message(m).unwrap().id)
    .collect();
    assert!(
        capture.wait_for(alarm_ids[2], n, env.scaled(Duration::from_secs(30))),
        "{} diagnosis frames for {n} samples",
        capture.count(alarm_ids[2])
    );
    assert_eq!(daemon.terminate().unwrap(), Some(0));
    let (frames, _) = capture.finish(Duration::from_millis(50));
    let stale = frames
        .iter()
        .filter(|c| c.frame.id == STATUS_ID)
        .filter(|c| value(&decode(&dbc, &c.frame).unwrap(), "reason_input_stale") == Some(1.0))
        .count();
    if stale > 0 {
        return Err(format!("{stale} stale steps"));
    }

    // The analysis of what the daemon received.
    let recording = received_recording(&dbc, &frames, 0.0)?;
    assert_eq!(recording.samples.len(), n, "samples on the bus");
    let root = fdid_e2e::vcan::root();
    let config = fdid::analyze::run::diagnosis_of_config(&root.join("examples/fdid.toml"), 0.01)
        .unwrap()
        .unwrap();
    let series = fdid::analyze::diagnosis::run_bank(
        &config,
        &fdid::analyze::run::plant_of_config(&root.join("examples/fdid.toml")).unwrap(),
        &recording,
    )
    .unwrap();

    // The daemon's alarms, one set of three frames per step.
    let per_message: Vec<Vec<Vec<(String, f64)>>> = alarm_ids
        .iter()
        .map(|&id| {
            frames
                .iter()
                .filter(|c| c.frame.id == id)
                .map(|c| decode(&dbc, &c.frame).unwrap())
                .collect()
        })
        .collect();
    for m in &per_message {
        assert_eq!(m.len(), n, "one diagnosis frame of each kind per sample");
    }
    let mut out: Vec<Components> = Vec::with_capacity(n);
    for k in 0..n {
        let mut faulty: Components = 0;
        for (c, name) in COMPONENT_NAMES.iter().enumerate() {
            let signal = format!("{name}_active");
            let on = per_message
                .iter()
                .find_map(|m| value(&m[k], &signal))
                .unwrap_or_else(|| panic!("{signal}"));
            if on == 1.0 {
                faulty |= 1 << c;
            }
        }
        assert_eq!(
            faulty, series.faulty[k],
            "sample {k}: components alarmed on the bus vs the analysis"
        );
        out.push(faulty);
    }
    Ok(out)
}

#[test]
fn replay_of_four_benchmark_faults_the_bus_alarms_equal_fdid_analyze() {
    use estimation::diagnosis::COMPONENT_NAMES;
    const ATTEMPTS: usize = 3;
    let alarms = (1..=ATTEMPTS)
        .find_map(|attempt| match replay_diagnosis_attempt() {
            Ok(a) => Some(a),
            Err(cut) => {
                eprintln!("attempt {attempt} of {ATTEMPTS}: {cut}; replaying again");
                None
            }
        })
        .expect("every attempt had a sample cut by a stall of the emulated CPU");
    // Each fault's components alarmed inside its window, nothing before the first.
    let named = |name: &str, from_s: f64, to_s: f64| {
        let c = COMPONENT_NAMES.iter().position(|&n| n == name).unwrap();
        let (a, b) = ((from_s * 100.0) as usize, (to_s * 100.0) as usize);
        assert!(
            alarms[a..b].iter().any(|f| f & (1 << c) != 0),
            "{name} alarmed in [{from_s}, {to_s}) s"
        );
    };
    named("pitch1_m1", 15.0, 25.0);
    named("rotor_speed_m1", 35.0, 45.0);
    named("generator_speed_m2", 55.0, 65.0);
    named("rotor_speed_m2", 55.0, 65.0);
    named("converter", 75.0, 85.0);
    assert!(
        alarms[..1500].iter().all(|&f| f == 0),
        "no alarm before the first fault"
    );
}

/// A closed-loop scenario at a constant 16 m/s (full load) with turbulence, noise and the
/// thesis 7.3 disturbances; with `fault`, the torque actuator loses 50 % in
/// `[fault_start_s, duration_s − 10 s)`.
fn closed_loop_scenario(duration_s: f64, fault_start_s: Option<f64>) -> String {
    let fault = fault_start_s.map_or_else(String::new, |start| {
        format!(
            "\n[[faults]]\nname = \"torque-actuator-loss\"\nkind = \"actuator_loss\"\n\
             target = \"generator_torque\"\nstart = \"{start} s\"\nend = \"{} s\"\n\
             loss = \"50 %\"\n",
            duration_s - 10.0
        )
    });
    format!(
        "name = \"closed-loop-vcan\"\nduration = \"{duration_s} s\"\nseed = 11\n\n[wind]\n\
         kind = \"constant\"\nspeed = \"16 m/s\"\n\n[wind.turbulence]\nintensity = \"12 %\"\n\
         length_scale = \"600 m\"\n\n[noise]\nenabled = true\n\n[disturbances]\n\
         preset = \"thesis-7.3\"\n{fault}"
    )
}

/// The samples of a run recorded by `synth generate` or `synth turbine --out`.
fn recorded(path: &std::path::Path) -> Vec<fdid::analyze::recording::RecordedSample> {
    fdid::analyze::recording::Recording::from_bytes(&std::fs::read(path).unwrap(), "run")
        .unwrap()
        .samples
}

/// `synth generate` of a scenario file, into `out`.
fn generate(env: &Env, scenario: &std::path::Path, out: &std::path::Path) {
    fdid_e2e::vcan::run_to_end(
        &env.synth,
        &[
            "generate",
            "--quiet",
            "--scenario",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        out.parent().unwrap(),
        "generate",
        Duration::from_secs(300),
    )
    .unwrap();
}

/// `synth turbine --lockstep` on `scenario`, recording to `out` and reporting to `report`,
/// waiting at most `reply_timeout_ms` for each of the daemon's replies.
fn turbine_args<'a>(
    env: &'a Env,
    scenario: &'a std::path::Path,
    out: &'a std::path::Path,
    report: &'a std::path::Path,
    reply_timeout_ms: &'a str,
) -> Vec<&'a str> {
    vec![
        "turbine",
        "--iface",
        &env.iface,
        "--scenario",
        scenario.to_str().unwrap(),
        "--lockstep",
        "--reply-timeout-ms",
        reply_timeout_ms,
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--report-json",
        report.to_str().unwrap(),
    ]
}

/// One `synth turbine --lockstep` run of `scenario` against a freshly started daemon, with
/// `extra` arguments; returns the turbine's JSON report and the recorded run.
fn lockstep_run(
    env: &Env,
    d: &std::path::Path,
    scenario: &std::path::Path,
    name: &str,
    extra: &[&str],
) -> (
    serde_json::Value,
    Vec<fdid::analyze::recording::RecordedSample>,
) {
    let mut daemon = Daemon::start(env, &d.join(format!("daemon-{name}")), VM_BUS).unwrap();
    let (out, report) = (
        d.join(format!("{name}.mcap")),
        d.join(format!("{name}.json")),
    );
    // Lockstep is about what the daemon answers, not how soon: a reply may take as long as a
    // stall of the emulated CPU (the shipped 200 ms suits a real gateway).
    let reply_timeout = env.scaled(Duration::from_secs(5)).as_millis().to_string();
    let mut args = turbine_args(env, scenario, &out, &report, &reply_timeout);
    args.extend_from_slice(extra);
    let started = Instant::now();
    let log = fdid_e2e::vcan::run_to_end(&env.synth, &args, d, "turbine", Duration::from_secs(900))
        .unwrap();
    eprintln!(
        "synth turbine --lockstep {}: simulated in {:.1} s\n{}",
        extra.join(" "),
        started.elapsed().as_secs_f64(),
        log.trim()
    );
    assert_eq!(daemon.terminate().unwrap(), Some(0));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    (report, recorded(&out))
}

#[test]
fn closed_loop_in_lockstep_the_compensated_turbine_follows_the_fault_free_run_through_lost_frames()
{
    const DURATION_S: f64 = 100.0;
    const FAULT_START_S: f64 = 20.0;
    /// One input frame in this many samples is lost (the ride-through case).
    const DROP_EVERY: u64 = 50;
    let env = env();
    let dir = scratch();
    let d = dir.path();
    std::fs::write(
        d.join("healthy.toml"),
        closed_loop_scenario(DURATION_S, None),
    )
    .unwrap();
    std::fs::write(
        d.join("faulty.toml"),
        closed_loop_scenario(DURATION_S, Some(FAULT_START_S)),
    )
    .unwrap();
    generate(&env, &d.join("healthy.toml"), &d.join("healthy.mcap"));
    generate(&env, &d.join("faulty.toml"), &d.join("faulty.mcap"));
    let scenario = d.join("faulty.toml");
    let (report, compensated) = lockstep_run(&env, d, &scenario, "compensated", &[]);
    let drop_every = DROP_EVERY.to_string();
    let (dropping_report, dropping) = lockstep_run(
        &env,
        d,
        &scenario,
        "dropping",
        &["--drop-frame-every", &drop_every],
    );
    let n = (DURATION_S * 100.0) as u64;
    for report in [&report, &dropping_report] {
        assert_eq!(report["samples"].as_u64(), Some(n), "{report}");
        assert_eq!(report["reply_timeouts"].as_u64(), Some(0), "{report}");
        assert_eq!(report["daemon_commands_applied"].as_u64(), Some(n));
    }
    assert_eq!(report["frames_dropped"].as_u64(), Some(0));
    assert_eq!(
        dropping_report["frames_dropped"].as_u64(),
        Some((n - 1) / DROP_EVERY)
    );

    let (healthy, faulty) = (
        recorded(&d.join("healthy.mcap")),
        recorded(&d.join("faulty.mcap")),
    );
    assert_eq!(compensated.len(), healthy.len());
    assert_eq!(dropping.len(), healthy.len());
    // The deviation of the generator power from the fault-free run, from 10 s after the
    // fault's onset to its end (the same criterion as tests/tests/integration/closed_loop_engine.rs).
    let rms = |run: &[fdid::analyze::recording::RecordedSample]| {
        let (sum, count) = run
            .iter()
            .zip(&healthy)
            .enumerate()
            .filter(|(k, _)| {
                let t = *k as f64 * 0.01;
                (FAULT_START_S + 10.0..DURATION_S - 10.0).contains(&t)
            })
            .fold((0.0, 0), |(s, c), (_, (a, b))| {
                let e = a.sensors.generator_power - b.sensors.generator_power;
                (s + e * e, c + 1)
            });
        (sum / f64::from(count)).sqrt()
    };
    let without = rms(&faulty);
    let reduction = |run| 1.0 - rms(run) / without;
    let (clean, lossy) = (reduction(&compensated), reduction(&dropping));
    eprintln!(
        "16 m/s, 50 % torque loss, over vcan0 in lockstep: generator power RMS deviation \
         {:.1} kW without, {:.1} kW with the daemon ({:.1} % smaller), {:.1} kW with one input \
         frame in {DROP_EVERY} lost ({:.1} % smaller, {:.1} % of the reduction kept)",
        without / 1e3,
        rms(&compensated) / 1e3,
        100.0 * clean,
        rms(&dropping) / 1e3,
        100.0 * lossy,
        100.0 * lossy / clean
    );
    assert!(without > 100e3, "the fault must matter: {without} W");
    assert!(clean >= 0.8, "reduction {clean}");
    assert!(
        lossy >= 0.95 * clean,
        "with lost frames {lossy} against {clean}"
    );
}

/// A 120 s full-load scenario (16 m/s, turbulence, noise, the thesis 7.3 disturbances) with a
/// stuck pitch sensor (blade 1, sensor 1 at 5°, 20–60 s) and then a generator-speed sensor the
/// controller reads with a gain of 0.9 (70–110 s); without them, `faults` false.
fn sensor_fault_scenario(faults: bool) -> String {
    let faults = if faults {
        "\n[[faults]]\nname = \"pitch1-m1-stuck\"\nkind = \"sensor_fixed\"\ntarget = \"pitch1_m1\"\n\
         start = \"20 s\"\nend = \"60 s\"\nvalue = \"5 deg\"\n\n[[faults]]\n\
         name = \"generator-speed-m1-gain\"\nkind = \"sensor_gain\"\n\
         target = \"generator_speed_m1\"\nstart = \"70 s\"\nend = \"110 s\"\ngain = 0.9\n"
    } else {
        ""
    };
    format!(
        "name = \"sensor-faults-vcan\"\nduration = \"120 s\"\nseed = 5\n\n[wind]\n\
         kind = \"constant\"\nspeed = \"16 m/s\"\n\n[wind.turbulence]\nintensity = \"12 %\"\n\
         length_scale = \"600 m\"\n\n[noise]\nenabled = true\n\n[disturbances]\n\
         preset = \"thesis-7.3\"\n{faults}"
    )
}

/// What [`sensor_fault_reductions`] compares, per sample: time [s], the reading of blade 1's
/// healthy pitch sensor 2 [deg] and of the healthy rotor-speed sensor 1 [rad/s]. Each sensor's
/// noise is the same draw in every run of a seed, so the deviation between two runs of these
/// readings is the deviation of the real blade-1 pitch and rotor speed.
type Track = Vec<[f64; 3]>;

fn track_of_samples(run: &[synth::record::Sample]) -> Track {
    use synth::sensors::SensorId;
    run.iter()
        .map(|s| {
            [
                s.time_s,
                s.measured[SensorId::Pitch1Sensor2.index()],
                s.measured[SensorId::RotorSpeed1.index()],
            ]
        })
        .collect()
}

fn track_of_recording(run: &[fdid::analyze::recording::RecordedSample]) -> Track {
    run.iter()
        .enumerate()
        .map(|(k, s)| {
            [
                k as f64 * 0.01,
                s.sensors.pitch1_m2,
                s.sensors.rotor_speed_m1,
            ]
        })
        .collect()
}

/// Per fault of [`sensor_fault_scenario`], from 5 s after its onset to its end: how much smaller
/// the RMS deviation from the fault-free run is in `compensated` than in `faulty`, of the
/// blade-1 pitch (the stuck pitch sensor) and of the rotor speed (the speed sensor).
fn sensor_fault_reductions(healthy: &Track, faulty: &Track, compensated: &Track) -> [f64; 2] {
    let rms = |run: &Track, from: f64, to: f64, i: usize| {
        let (sum, n) = run
            .iter()
            .zip(healthy)
            .filter(|(a, _)| (from..to).contains(&a[0]))
            .fold((0.0, 0_u32), |(s, n), (a, b)| {
                (s + (a[i] - b[i]).powi(2), n + 1)
            });
        (sum / f64::from(n.max(1))).sqrt()
    };
    [(25.0, 60.0, 1), (75.0, 110.0, 2)]
        .map(|(from, to, i)| 1.0 - rms(compensated, from, to, i) / rms(faulty, from, to, i))
}

/// The same scenario with the daemon's core in process ([`fdid::run::InProcessBus`], the
/// daemon's configuration `extra`): the figure the bus must reproduce.
fn in_process_compensated(
    scenario: &synth::scenario::Scenario,
    extra: &str,
) -> Vec<synth::record::Sample> {
    let dir = scratch();
    let text = fdid_e2e::vcan::config_text(dir.path(), "in-process", extra);
    let path = dir.path().join("fdid.toml");
    std::fs::write(&path, &text).unwrap();
    let config = fdid::config::Config::parse(&text, &path).unwrap_or_else(|e| panic!("{e}"));
    let core = fdid::run::Core::new(fdid::run::Setup::load(config).unwrap()).unwrap();
    let dbc =
        fdid_dbc::Dbc::load(&fdid_e2e::daemon_config::workspace_root().join("dbc/turbine.dbc"))
            .unwrap();
    let live = synth::live::LiveConfig {
        lockstep: true,
        reply_timeout: Duration::from_millis(20),
        ..synth::live::LiveConfig::default()
    };
    let mut turbine =
        synth::live::LiveTurbine::new(fdid::run::InProcessBus::new(core), dbc, live).unwrap();
    let mut sim = synth::sim::Simulation::new(scenario).unwrap();
    struct Keep(Vec<synth::record::Sample>);
    impl synth::output::RunWriter for Keep {
        fn write_sample(
            &mut self,
            s: &synth::record::Sample,
        ) -> Result<(), synth::output::OutputError> {
            self.0.push(s.clone());
            Ok(())
        }
    }
    let mut keep = Keep(Vec::new());
    let cancel = AtomicBool::new(false);
    let report = synth::live::run(&mut sim, &mut turbine, &mut keep, &cancel, |_| {}).unwrap();
    assert_eq!(report.reply_timeouts, 0, "{report}");
    keep.0
}

#[test]
fn closed_loop_in_lockstep_sensor_faults_are_corrected_on_the_bus_as_in_process() {
    let dir = scratch();
    let d = dir.path();
    let text = sensor_fault_scenario(true);
    std::fs::write(d.join("faulty.toml"), &text).unwrap();
    std::fs::write(d.join("healthy.toml"), sensor_fault_scenario(false)).unwrap();
    let scenario = synth::scenario::parse_scenario(&text, "sensor faults", None)
        .unwrap_or_else(|e| panic!("{e}"));
    let healthy = track_of_samples(
        &synth::sim::Simulation::new(
            &synth::scenario::parse_scenario(&sensor_fault_scenario(false), "healthy", None)
                .unwrap(),
        )
        .unwrap()
        .collect(),
    );
    let faulty = track_of_samples(&synth::sim::Simulation::new(&scenario).unwrap().collect());
    let extra = format!(
        "{VM_BUS}{}",
        fdid_e2e::daemon_config::shipped_diagnosis_section()
    );
    let in_process = track_of_samples(&in_process_compensated(&scenario, &extra));
    let [pitch_local, speed_local] = sensor_fault_reductions(&healthy, &faulty, &in_process);
    eprintln!(
        "in process: blade-1 pitch deviation {:.2} % smaller, rotor speed {:.2} %",
        100.0 * pitch_local,
        100.0 * speed_local
    );
    let env = env();

    let mut daemon = Daemon::start(&env, &d.join("daemon"), &extra).unwrap();
    let (out, report) = (d.join("compensated.mcap"), d.join("turbine.json"));
    let reply_timeout = env.scaled(Duration::from_secs(5)).as_millis().to_string();
    let scenario_file = d.join("faulty.toml");
    let args = turbine_args(&env, &scenario_file, &out, &report, &reply_timeout);
    let started = Instant::now();
    let log = fdid_e2e::vcan::run_to_end(&env.synth, &args, d, "turbine", Duration::from_secs(900))
        .unwrap();
    eprintln!(
        "synth turbine --lockstep with sensor faults: 120 s simulated in {:.1} s\n{}",
        started.elapsed().as_secs_f64(),
        log.trim()
    );
    assert_eq!(daemon.terminate().unwrap(), Some(0));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(report["reply_timeouts"].as_u64(), Some(0), "{report}");
    assert!(
        report["substituted_samples"].as_u64().unwrap() > 5000,
        "{report}"
    );
    let bus = track_of_recording(&recorded(&out));
    let [pitch_bus, speed_bus] = sensor_fault_reductions(&healthy, &faulty, &bus);
    eprintln!(
        "16 m/s, pitch sensor stuck then speed sensor gain 0.9: blade-1 pitch deviation {:.2} % \
         smaller on vcan0, {:.2} % in process; rotor speed {:.2} % on vcan0, {:.2} % in process",
        100.0 * pitch_bus,
        100.0 * pitch_local,
        100.0 * speed_bus,
        100.0 * speed_local
    );
    assert!(
        pitch_local >= 0.9 && speed_local >= 0.9,
        "{pitch_local} {speed_local}"
    );
    assert!(
        (pitch_bus - pitch_local).abs() <= 0.01,
        "{pitch_bus} vs {pitch_local}"
    );
    assert!(
        (speed_bus - speed_local).abs() <= 0.01,
        "{speed_bus} vs {speed_local}"
    );
}

#[test]
fn closed_loop_daemon_stopped_mid_run_the_turbine_falls_back_to_the_raw_command() {
    const DURATION_S: f64 = 60.0;
    let env = env();
    let dir = scratch();
    let d = dir.path();
    let dbc = shipped_dbc().unwrap();
    std::fs::write(
        d.join("faulty.toml"),
        closed_loop_scenario(DURATION_S, Some(10.0)),
    )
    .unwrap();
    let capture = Capture::start(&env.iface).unwrap();
    let mut daemon = Daemon::start(&env, &d.join("daemon"), VM_BUS).unwrap();
    let (scenario, out, report) = (
        d.join("faulty.toml"),
        d.join("run.mcap"),
        d.join("turbine.json"),
    );
    // Generous while the daemon runs (a stall of the emulated CPU is no timeout); after the
    // stop, three timeouts in a row end the waiting.
    let reply_timeout = env.scaled(Duration::from_secs(2)).as_millis().to_string();
    let turbine = {
        let env = env.clone();
        let args: Vec<String> = turbine_args(&env, &scenario, &out, &report, &reply_timeout)
            .into_iter()
            .map(str::to_owned)
            .collect();
        let d = d.to_owned();
        std::thread::spawn(move || {
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            fdid_e2e::vcan::run_to_end(&env.synth, &args, &d, "turbine", Duration::from_secs(600))
        })
    };
    // 30 s into the run (20 s into the fault, compensating), the daemon stops.
    assert!(
        capture.wait_for(COMMANDS_ID, 3000, Duration::from_secs(300)),
        "{} replies",
        capture.count(COMMANDS_ID)
    );
    assert_eq!(daemon.terminate().unwrap(), Some(0));
    let log = turbine.join().unwrap().unwrap();
    eprintln!("{}", log.trim());
    let (frames, _) = capture.finish(Duration::from_millis(50));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let n = (DURATION_S * 100.0) as u64;
    assert_eq!(report["samples"].as_u64(), Some(n), "{report}");
    let timeouts = report["reply_timeouts"].as_u64().unwrap();
    assert!(timeouts >= 1, "{report}");
    let last_reply = report["last_reply_sample"].as_u64().unwrap() as usize;
    assert!((3000..5000).contains(&last_reply), "{report}");
    let raw = report["raw_commands_applied"].as_u64().unwrap();
    assert!(raw >= n - last_reply as u64 - 1, "{report}");

    // The daemon's last status on the bus is the one the turbine reports.
    let last_status = frames
        .iter()
        .rev()
        .find(|c| c.frame.id == STATUS_ID)
        .map(|c| decode(&dbc, &c.frame).unwrap())
        .unwrap();
    let state = value(&last_status, "state").unwrap();
    eprintln!("the daemon's last status: {last_status:?}");
    assert_eq!(
        report["last_status"]["state"].as_f64(),
        Some(state),
        "{report}"
    );

    // What reached the converter (after the 50 % loss): about the controller's torque while
    // the daemon compensated, half of it after the daemon stopped.
    let run = recorded(&out);
    let ratio = |s: &fdid::analyze::recording::RecordedSample| {
        s.commands.converter_input_nm / s.commands.generator_torque_ref_nm
    };
    // (A stall of the emulated CPU past a tick deadline makes a short pass-through: most, not
    // all, of the samples before the stop are compensated.)
    let before = &run[2000..last_reply];
    let compensated = before
        .iter()
        .filter(|s| (ratio(s) - 1.0).abs() < 0.1)
        .count();
    assert!(
        compensated * 10 >= before.len() * 9,
        "{compensated} of {} samples compensated before the stop",
        before.len()
    );
    for s in &run[last_reply + 1..(DURATION_S as usize - 10) * 100] {
        assert!((ratio(s) - 0.5).abs() < 1e-9, "raw command: {}", ratio(s));
    }
}

/// The first `seconds` of the steady fixture's candump log, as a file in `dir`, and its frames.
fn steady_log_head(
    env: &Env,
    dir: &std::path::Path,
    seconds: usize,
) -> (std::path::PathBuf, Vec<BusFrame>) {
    let text = std::fs::read_to_string(env.fixtures.join("steady.log")).unwrap();
    let lines: Vec<&str> = text.lines().take(seconds * 100 * 6).collect();
    let path = dir.join("head.log");
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let frames = candump_samples(&path).unwrap().concat();
    assert_eq!(frames.len(), seconds * 600);
    (path, frames)
}

#[test]
fn canplayer_plays_the_candump_log_of_synth_generate() {
    let env = env();
    let dir = scratch();
    let (log, expected) = steady_log_head(&env, dir.path(), 2);
    let capture = Capture::start(&env.iface).unwrap();
    fdid_e2e::vcan::run_to_end(
        &env.canplayer,
        &["-I", log.to_str().unwrap()],
        dir.path(),
        "canplayer",
        Duration::from_secs(60),
    )
    .unwrap();
    let (frames, _) = capture.finish(Duration::from_millis(100));
    let sent: Vec<BusFrame> = frames.iter().map(|c| c.frame).collect();
    assert_eq!(
        sent, expected,
        "canplayer sent every line of the log, in order"
    );
}

#[test]
fn replay_of_a_candump_log_at_real_time_keeps_every_frame_and_the_spacing() {
    let env = env();
    let dir = scratch();
    let (log, expected) = steady_log_head(&env, dir.path(), 5);
    let capture = Capture::start(&env.iface).unwrap();
    let report = synth_replay(&env, dir.path(), &log, &[]);
    let (frames, _) = capture.finish(Duration::from_millis(100));
    let sent: Vec<BusFrame> = frames.iter().map(|c| c.frame).collect();
    assert_eq!(sent, expected, "every frame of the log, in order");
    assert_eq!(report["frames"].as_u64(), Some(3000), "{report}");
    assert!(report["p99_error_ms"].as_f64().is_some(), "{report}");
    // Scheduled on an absolute clock, no error accumulates: the typical lateness of a frame
    // against the recorded spacing (sample k at k × 10 ms after the first) is no larger in the
    // last second than in the first, however late single frames were (a stall delays a few,
    // which the medians do not see, or a run of them, which the replay then catches up on).
    // Sleeping the recorded gap after each frame instead would add every oversleep, hundreds
    // of them in 5 s, and never catch up.
    let lateness_ms: Vec<f64> = frames
        .iter()
        .enumerate()
        .map(|(i, c)| (c.at_ns - frames[0].at_ns) as f64 * 1e-6 - (i / 6) as f64 * 10.0)
        .collect();
    let median = |part: &[f64]| {
        let mut v = part.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (first, last) = (median(&lateness_ms[..600]), median(&lateness_ms[2400..]));
    let span_s = (frames[frames.len() - 1].at_ns - frames[0].at_ns) as f64 * 1e-9;
    eprintln!(
        "median lateness {first:.2} ms in the first second, {last:.2} ms in the last; span \
         {span_s:.3} s for 4.99 s recorded"
    );
    assert!(last - first < 25.0, "drift {:.1} ms", last - first);
}

fn demo(
    env: &Env,
    scenario: &std::path::Path,
    out: &std::path::Path,
    iface: Option<&str>,
) -> String {
    // The first 40 s of the scenario: pitch1_m1 stuck from 20 s.
    let mut command = std::process::Command::new(&env.fdid);
    command
        .arg("demo")
        .arg("--scenario")
        .arg(scenario)
        .args(["--duration", "40", "--out"])
        .arg(out);
    if let Some(i) = iface {
        command.args(["--iface", i]);
    }
    let output = command.output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

#[test]
fn demo_over_vcan0_gives_the_alarms_and_the_report_of_the_in_process_demo() {
    let env = env();
    let dir = scratch();
    let d = dir.path();
    let scenario = d.join("faults.toml");
    std::fs::write(&scenario, sensor_fault_scenario(true)).unwrap();
    let on_bus = demo(&env, &scenario, &d.join("bus"), Some(&env.iface));
    let in_process = demo(&env, &scenario, &d.join("process"), None);
    eprintln!("{on_bus}");

    assert!(on_bus.contains(&format!("over {}", env.iface)), "{on_bus}");
    // Every sample went over the bus, the daemon answered each one in time and the turbine
    // applied its commands.
    assert!(
        on_bus.contains("ran 4000 samples")
            && on_bus.contains("the daemon's commands to 4000 samples")
            && on_bus.contains(" 0 reply timeouts"),
        "{on_bus}"
    );
    // The same daemon on the same frames: the same verdicts, to 0.2 s (a frame the VM delays
    // past the tick's 5 ms deadline makes a stale tick, through which the bank's models move
    // on unseen; a slower VM run before that fix showed pitch-actuator isolations here; with
    // three busy loops beside the VM, 48 stale ticks, the verdicts agree).
    let (bus_alarms, process_alarms) = (
        fdid_e2e::demo_output::alarm_lines(&on_bus),
        fdid_e2e::demo_output::alarm_lines(&in_process),
    );
    assert!(
        process_alarms
            .iter()
            .any(|(t, raised, n)| *raised && n == "pitch1_m1" && (20.0..21.0).contains(t)),
        "{in_process}"
    );
    let unmatched = |a: &[(f64, bool, String)], b: &[(f64, bool, String)]| -> Vec<String> {
        a.iter()
            .filter(|(t, raised, name)| {
                !b.iter()
                    .any(|(u, r, n)| r == raised && n == name && (u - t).abs() <= 0.2)
            })
            .map(|(t, r, n)| format!("{n} {} at {t} s", if *r { "raised" } else { "cleared" }))
            .collect()
    };
    assert_eq!(
        unmatched(&process_alarms, &bus_alarms),
        Vec::<String>::new(),
        "in process, not on the bus:\n{on_bus}"
    );
    assert_eq!(
        unmatched(&bus_alarms, &process_alarms),
        Vec::<String>::new(),
        "on the bus, not in process:\n{on_bus}\n{in_process}"
    );
    // Its log holds every frame the turbine sent, and the report was written from it.
    let log_dir = d.join("bus/log");
    let (received, _) = logged_rx_frames(&log_dir).unwrap();
    assert_eq!(received.len(), 6 * 4000);
    // The log's size on a bus (frames timed by the wall clock) beside the same run in process.
    let bytes = |dir: &str| -> u64 {
        std::fs::read_dir(d.join(dir))
            .unwrap()
            .map(|e| e.unwrap().metadata().unwrap().len())
            .sum()
    };
    eprintln!(
        "log of 40 s: {} bytes on {}, {} bytes in process",
        bytes("bus/log"),
        env.iface,
        bytes("process/log")
    );
    let report = std::fs::read_to_string(d.join("bus/report.html")).unwrap();
    assert!(report.contains("<figure id=\"timeline\">"));
}

/// The service manager's side of the notify protocol for a test: a datagram socket whose
/// messages a thread reads as they come (an unread socket holds only a few datagrams, and then
/// the daemon's next send waits), readable while the daemon runs.
struct NotifyListener {
    path: std::path::PathBuf,
    messages: Arc<std::sync::Mutex<Vec<String>>>,
    reading: Arc<AtomicBool>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl NotifyListener {
    fn start(path: std::path::PathBuf) -> Self {
        let socket = std::os::unix::net::UnixDatagram::bind(&path).unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        let messages = Arc::new(std::sync::Mutex::new(Vec::new()));
        let reading = Arc::new(AtomicBool::new(true));
        let reader = {
            let (messages, reading) = (messages.clone(), reading.clone());
            std::thread::spawn(move || {
                let mut buf = [0_u8; 4096];
                while reading.load(Ordering::Relaxed) {
                    if let Ok(n) = socket.recv(&mut buf) {
                        let text = String::from_utf8_lossy(&buf[..n]).into_owned();
                        messages.lock().unwrap().push(text);
                    }
                }
            })
        };
        Self {
            path,
            messages,
            reading,
            reader: Some(reader),
        }
    }

    fn messages(&self) -> Vec<String> {
        self.messages.lock().unwrap().clone()
    }

    fn contains(&self, needle: &str) -> bool {
        self.messages().iter().any(|m| m.contains(needle))
    }

    /// Waits until a message contains `needle`, at most `timeout`.
    fn wait_for(&self, needle: &str, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.contains(needle) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.contains(needle)
    }
}

impl Drop for NotifyListener {
    fn drop(&mut self) {
        self.reading.store(false, Ordering::Relaxed);
        if let Some(reader) = self.reader.take() {
            let _ = reader.join();
        }
    }
}

/// A vcan interface of the test's own, created and deleted through netlink (the VM runs as
/// root); deleted again when dropped.
struct OwnInterface(&'static str);

impl OwnInterface {
    fn absent(name: &'static str) -> Self {
        if let Ok(i) = socketcan::CanInterface::open(name) {
            let _ = i.delete();
        }
        Self(name)
    }

    fn create(&self) {
        let i = socketcan::CanInterface::create_vcan(self.0, None).unwrap();
        i.bring_up().unwrap();
    }

    fn set_up(&self, up: bool) {
        let i = socketcan::CanInterface::open(self.0).unwrap();
        if up {
            i.bring_up().unwrap();
        } else {
            i.bring_down().unwrap();
        }
    }
}

impl Drop for OwnInterface {
    fn drop(&mut self) {
        if let Ok(i) = socketcan::CanInterface::open(self.0) {
            let _ = i.delete();
        }
    }
}

#[test]
fn a_missing_interface_is_waited_for_an_outage_survived_and_sigterm_answered_during_one() {
    let env = env();
    let dir = scratch();
    let iface = OwnInterface::absent("vcan7");
    let notify = NotifyListener::start(dir.path().join("notify.sock"));
    let config = dir.path().join("fdid.toml");
    std::fs::write(
        &config,
        fdid_e2e::vcan::config_text(dir.path(), iface.0, VM_BUS),
    )
    .unwrap();
    let stderr = std::fs::File::create(dir.path().join("stderr.log")).unwrap();
    let stderr_text = || std::fs::read_to_string(dir.path().join("stderr.log")).unwrap();
    let mut child = std::process::Command::new(&env.fdid)
        .args(["run", "--config"])
        .arg(&config)
        .env("RUST_LOG", "info")
        .env("NOTIFY_SOCKET", &notify.path)
        .env("WATCHDOG_USEC", "2000000")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap();

    // No interface: the daemon waits, says so, extends its start-up and is not ready.
    assert!(
        notify.wait_for(
            "STATUS=waiting for the interface",
            env.scaled(Duration::from_secs(10))
        ),
        "{:?}\n{}",
        notify.messages(),
        stderr_text()
    );
    std::thread::sleep(env.scaled(Duration::from_secs(1)));
    assert!(child.try_wait().unwrap().is_none(), "{}", stderr_text());
    assert!(
        notify.contains("EXTEND_TIMEOUT_USEC="),
        "{:?}",
        notify.messages()
    );
    assert!(!notify.contains("READY=1"), "{:?}", notify.messages());

    // The adapter appears: the daemon opens it and is ready once it is on the bus (its first
    // heartbeat; the turbine sends nothing yet).
    iface.create();
    assert!(
        notify.wait_for("READY=1", env.scaled(Duration::from_secs(15))),
        "{:?}\n{}",
        notify.messages(),
        stderr_text()
    );
    let before_outage = notify.messages().len();

    // 5 s down, then up: the daemon lives through it and answers again.
    iface.set_up(false);
    std::thread::sleep(Duration::from_secs(5));
    iface.set_up(true);
    assert!(child.try_wait().unwrap().is_none(), "{}", stderr_text());
    let during: Vec<String> = notify.messages()[before_outage..].to_vec();
    assert!(
        during.iter().any(|m| m.contains("WATCHDOG=1")),
        "no watchdog during the outage: {during:?}"
    );
    let capture = Capture::start(iface.0).unwrap();
    let samples: Vec<_> = steady_samples(&env).into_iter().take(200).collect();
    send_samples(
        iface.0,
        sample_period(&env),
        samples,
        |_| Vec::new(),
        Arc::new(AtomicBool::new(false)),
    )
    .join()
    .unwrap();
    assert!(
        capture.wait_for(COMMANDS_ID, 150, env.scaled(Duration::from_secs(10))),
        "{} commands after the outage\n{}",
        capture.count(COMMANDS_ID),
        stderr_text()
    );

    // Down again, and SIGTERM meanwhile: the daemon ends within a second, its log finished.
    iface.set_up(false);
    std::thread::sleep(env.scaled(Duration::from_millis(700)));
    let asked = Instant::now();
    fdid_e2e::vcan::signal(child.id(), "TERM").unwrap();
    let limit = env.scaled(Duration::from_secs(1));
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if asked.elapsed() > env.scaled(Duration::from_secs(20)) {
            let _ = child.kill();
            panic!("no exit 20 s after SIGTERM\n{}", stderr_text());
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let took = asked.elapsed();
    eprintln!("SIGTERM during an outage: exit {status} after {took:.3?} (limit {limit:.3?})");
    assert!(status.success(), "{status}\n{}", stderr_text());
    assert!(took <= limit, "{took:.3?} > {limit:.3?}\n{}", stderr_text());
    assert!(notify.contains("STOPPING=1"), "{:?}", notify.messages());
    let files: Vec<_> = std::fs::read_dir(dir.path().join("log"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(!files.is_empty());
    for f in &files {
        assert!(
            f.extension().is_some_and(|e| e == "mcap"),
            "{} is not finished",
            f.display()
        );
        assert!(mcap_finished(&std::fs::read(f).unwrap()), "{}", f.display());
    }
}
