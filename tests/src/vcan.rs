//! Helpers of the vcan suite (`tests/tests/vcan.rs`, `vcan-bench`): the binaries under test,
//! the daemon as a child process with a configuration written for the test, a capture of
//! everything on the bus, input frames of simulated samples, and the daemon's MCAP log.
//!
//! The suite runs on a real SocketCAN interface (`vcan0` inside the VM of `tests/vcan/`); it is
//! started by `tests/vcan/run.sh`, which builds the binaries and passes their paths in the
//! environment. Run any other way, a test fails at its first step, saying what is missing.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The suite's names for `fdid_can`'s frame and blocking socket.
pub use fdid_can::{BlockingSocket as CanBus, Frame as BusFrame};
use fdid_dbc::Dbc;

/// A missing or broken part of the environment the harness provides.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// An environment variable the harness sets is not set.
    #[error("{0} is not set: the vcan suite runs through tests/vcan/run.sh")]
    Missing(&'static str),
    /// `VCAN_SLOWNESS` is not a number ≥ 1.
    #[error("VCAN_SLOWNESS = `{0}`: expected a number ≥ 1")]
    Slowness(String),
    /// A file the harness names does not exist.
    #[error("{var} = {path}: no such file")]
    NoFile {
        /// The variable.
        var: &'static str,
        /// Its value.
        path: PathBuf,
    },
}

fn env_file(var: &'static str) -> Result<PathBuf, EnvError> {
    let path = PathBuf::from(std::env::var_os(var).ok_or(EnvError::Missing(var))?);
    if path.exists() {
        Ok(path)
    } else {
        Err(EnvError::NoFile { var, path })
    }
}

/// The binaries under test and the suite's fixtures, from the harness's environment.
#[derive(Debug, Clone)]
pub struct Env {
    /// `fdid` (`FDID_BIN`).
    pub fdid: PathBuf,
    /// `synth` (`SYNTH_BIN`).
    pub synth: PathBuf,
    /// `can-echo` (`CAN_ECHO_BIN`).
    pub echo: PathBuf,
    /// can-utils' `canplayer` (`CANPLAYER_BIN`).
    pub canplayer: PathBuf,
    /// Recordings made on the host before the VM started (`VCAN_FIXTURES`).
    pub fixtures: PathBuf,
    /// The interface (`VCAN_IFACE`, default `vcan0`).
    pub iface: String,
    /// How much slower than usual the machine running the tests is (`VCAN_SLOWNESS`, ≥ 1):
    /// `vcan-probe`'s time against the reference figure of `tests/vcan/run.sh`. The tests
    /// pace their senders and stretch their timeouts by it, so that what they check does not
    /// depend on the emulated CPU's speed.
    pub slowness: f64,
}

impl Env {
    /// Reads the environment.
    ///
    /// # Errors
    /// [`EnvError`] naming what is missing.
    pub fn get() -> Result<Self, EnvError> {
        Ok(Self {
            fdid: env_file("FDID_BIN")?,
            synth: env_file("SYNTH_BIN")?,
            echo: env_file("CAN_ECHO_BIN")?,
            canplayer: env_file("CANPLAYER_BIN")?,
            fixtures: env_file("VCAN_FIXTURES")?,
            iface: std::env::var("VCAN_IFACE").unwrap_or_else(|_| "vcan0".to_owned()),
            slowness: slowness()?,
        })
    }

    /// `base` stretched by the slowness factor (a timeout: what ends earlier returns earlier).
    #[must_use]
    pub fn scaled(&self, base: Duration) -> Duration {
        base.mul_f64(self.slowness)
    }
}

/// `VCAN_SLOWNESS`, a number ≥ 1.
fn slowness() -> Result<f64, EnvError> {
    let text = std::env::var("VCAN_SLOWNESS").map_err(|_| EnvError::Missing("VCAN_SLOWNESS"))?;
    match text.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 1.0 => Ok(x),
        _ => Err(EnvError::Slowness(text)),
    }
}

pub use crate::daemon_config::{SIGMA, workspace_root as root};

/// The shipped DBC.
///
/// # Errors
/// The DBC's load error, as text.
pub fn shipped_dbc() -> Result<Dbc, String> {
    Dbc::load(&root().join("dbc/turbine.dbc")).map_err(|e| e.to_string())
}

/// A daemon configuration on the shipped files ([`crate::daemon_config`]), on `iface`, a log
/// chunk closed every 0.5 s; `extra` is appended (whole tables).
#[must_use]
pub fn config_text(dir: &Path, iface: &str, extra: &str) -> String {
    format!(
        "{}flush_interval_s = 0.5\n\n{extra}\n",
        crate::daemon_config::shipped_config_text(dir)
    )
    .replace("[bus]\n", &format!("[bus]\ninterface = \"{iface}\"\n"))
}

/// The `[bus]` table the suite uses unless a test says otherwise, suited to an emulator: the
/// processes of the VM stall now and then for 10–40 ms, for hundreds of milliseconds when the
/// host is busy, and a stalled sender spreads one sample's frames. A tick is given 400 ms to
/// complete (a sample is then also cut by the first frame of the next, so a lost frame still
/// ends its sample), and the input timeout is 3 s: no test here is about how soon a stale input
/// is noticed (the shipped 5 ms and 50 ms suit a real gateway).
pub const VM_BUS: &str = "[bus]\ntick_deadline_ms = 400\ninput_timeout_ms = 3000\n";

/// `fdid run` as a child process.
#[derive(Debug)]
pub struct Daemon {
    child: Option<Child>,
    /// How long a stop may take (20 s, stretched by the slowness factor).
    stop_timeout: Duration,
    /// The folder of its configuration, log folder (`log/`) and stderr (`stderr.log`).
    pub dir: PathBuf,
}

/// Sends `signal` (`TERM`, `KILL` …) to process `pid` through the shell's `kill`.
///
/// # Errors
/// The shell could not run or `kill` failed.
pub fn signal(pid: u32, signal: &str) -> std::io::Result<()> {
    let status = Command::new("/bin/sh")
        .arg("-c")
        .arg(format!("kill -{signal} {pid}"))
        .status()?;
    if status.success() {
        Ok(())
    } else {
        Err(std::io::Error::other(format!(
            "kill -{signal} {pid} failed"
        )))
    }
}

impl Daemon {
    /// Starts `fdid run` with [`config_text`]`(dir, iface, extra)` written to `dir/fdid.toml`,
    /// and waits until its first heartbeat is on the bus (at most 20 s).
    ///
    /// # Errors
    /// The daemon could not start, or sent no heartbeat (its stderr is in the message).
    pub fn start(env: &Env, dir: &Path, extra: &str) -> Result<Self, String> {
        Self::start_with(env, dir, extra, &[])
    }

    /// [`Daemon::start`] with extra environment variables.
    ///
    /// # Errors
    /// As [`Daemon::start`].
    pub fn start_with(
        env: &Env,
        dir: &Path,
        extra: &str,
        vars: &[(&str, &str)],
    ) -> Result<Self, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let config = dir.join("fdid.toml");
        std::fs::write(&config, config_text(dir, &env.iface, extra))
            .map_err(|e| format!("{}: {e}", config.display()))?;
        let stderr = std::fs::File::create(dir.join("stderr.log")).map_err(|e| e.to_string())?;
        let heartbeat = CanBus::open(&env.iface).map_err(|e| e.to_string())?;
        heartbeat
            .receive_only(&[HEARTBEAT_ID])
            .map_err(|e| e.to_string())?;
        let mut command = Command::new(&env.fdid);
        command
            .arg("run")
            .arg("--config")
            .arg(&config)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(stderr);
        for (k, v) in vars {
            command.env(k, v);
        }
        let child = command
            .spawn()
            .map_err(|e| format!("{}: {e}", env.fdid.display()))?;
        let wait = env.scaled(Duration::from_secs(20));
        let mut daemon = Self {
            child: Some(child),
            stop_timeout: wait,
            dir: dir.to_owned(),
        };
        let deadline = Instant::now() + wait;
        while Instant::now() < deadline {
            if let Ok(Some(_)) = heartbeat.recv_timeout(Duration::from_millis(100)) {
                return Ok(daemon);
            }
            if let Some(Ok(Some(status))) = daemon.child.as_mut().map(Child::try_wait) {
                return Err(format!(
                    "fdid run exited with {status} before its first heartbeat:\n{}",
                    daemon.stderr()
                ));
            }
        }
        let _ = daemon.kill();
        Err(format!(
            "no heartbeat from fdid run within {wait:.1?}:\n{}",
            daemon.stderr()
        ))
    }

    /// Whether it is still running.
    pub fn running(&mut self) -> bool {
        matches!(self.child.as_mut().map(Child::try_wait), Some(Ok(None)))
    }

    /// Its stderr so far.
    #[must_use]
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(self.dir.join("stderr.log")).unwrap_or_default()
    }

    /// The log folder.
    #[must_use]
    pub fn log_dir(&self) -> PathBuf {
        self.dir.join("log")
    }

    /// Sends `sig` and waits for the exit (at most 20 s × the slowness factor; then SIGKILL).
    /// Returns the exit code (`None`: killed by a signal).
    ///
    /// # Errors
    /// The daemon did not stop in time, or was already reaped.
    pub fn stop_with(&mut self, sig: &str) -> Result<Option<i32>, String> {
        let mut child = self.child.take().ok_or("the daemon was already stopped")?;
        signal(child.id(), sig).map_err(|e| e.to_string())?;
        let deadline = Instant::now() + self.stop_timeout;
        loop {
            match child.try_wait() {
                Ok(Some(status)) => return Ok(status.code()),
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(20));
                }
                Ok(None) => {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Err(format!(
                        "fdid did not stop within {:.1?} of SIG{sig}",
                        self.stop_timeout
                    ));
                }
                Err(e) => return Err(e.to_string()),
            }
        }
    }

    /// SIGTERM, the normal stop: returns the exit code.
    ///
    /// # Errors
    /// As [`Daemon::stop_with`].
    pub fn terminate(&mut self) -> Result<Option<i32>, String> {
        self.stop_with("TERM")
    }

    /// SIGKILL.
    ///
    /// # Errors
    /// As [`Daemon::stop_with`].
    pub fn kill(&mut self) -> Result<Option<i32>, String> {
        self.stop_with("KILL")
    }

    /// The figures of the daemon's last log line `stopped: N frames received (…)`: frames
    /// received and MCAP records dropped.
    #[must_use]
    pub fn stopped_summary(&self) -> Option<StopSummary> {
        let text = self.stderr();
        let line = text.lines().rev().find(|l| l.contains("stopped: "))?;
        let tail = &line[line.find("stopped: ")? + 9..];
        let number_before = |word: &str| -> Option<u64> {
            let i = tail.find(word)?;
            let token = tail[..i].split_whitespace().last()?;
            token
                .trim_matches(|c: char| !c.is_ascii_digit())
                .parse()
                .ok()
        };
        Some(StopSummary {
            frames_received: number_before(" frames received")?,
            malformed: number_before(" malformed")?,
            steps: number_before(" steps")?,
            log_dropped: tail
                .trim_end()
                .strip_suffix(" dropped")?
                .rsplit(", ")
                .next()?
                .parse()
                .ok()?,
        })
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// What the daemon's `stopped:` log line says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StopSummary {
    /// Every frame it received (malformed, unknown and error frames included).
    pub frames_received: u64,
    /// Of those, malformed.
    pub malformed: u64,
    /// Estimation steps.
    pub steps: u64,
    /// MCAP records dropped (queue full).
    pub log_dropped: u64,
}

/// `Fdid_Heartbeat`.
pub const HEARTBEAT_ID: u32 = 0x211;
/// `Fdid_Commands`.
pub const COMMANDS_ID: u32 = 0x200;
/// `Fdid_FaultEstimates`.
pub const FAULT_ESTIMATES_ID: u32 = 0x202;
/// `Fdid_Alarms`.
pub const ALARMS_ID: u32 = 0x203;
/// `Fdid_Status`.
pub const STATUS_ID: u32 = 0x210;

/// One captured frame, with its arrival time after the capture started.
#[derive(Debug, Clone, Copy)]
pub struct Captured {
    /// Arrival [ns] after [`Capture::start`].
    pub at_ns: u64,
    /// The frame.
    pub frame: BusFrame,
}

/// Everything on the bus, recorded by a thread.
#[derive(Debug)]
pub struct Capture {
    stop: Arc<AtomicBool>,
    frames: Arc<Mutex<Vec<Captured>>>,
    thread: Option<std::thread::JoinHandle<u64>>,
    started: Instant,
}

impl Capture {
    /// Starts capturing every frame on `iface`.
    ///
    /// # Errors
    /// The interface cannot be opened.
    pub fn start(iface: &str) -> Result<Self, String> {
        let bus = CanBus::open(iface).map_err(|e| e.to_string())?;
        let stop = Arc::new(AtomicBool::new(false));
        let frames = Arc::new(Mutex::new(Vec::with_capacity(1 << 20)));
        let started = Instant::now();
        let thread = {
            let (stop, frames) = (stop.clone(), frames.clone());
            std::thread::spawn(move || {
                let mut errors = 0;
                while !stop.load(Ordering::Relaxed) {
                    match bus.recv_timeout(Duration::from_millis(20)) {
                        Ok(Some(frame)) => {
                            let at_ns = started.elapsed().as_nanos() as u64;
                            if let Ok(mut f) = frames.lock() {
                                f.push(Captured { at_ns, frame });
                            }
                        }
                        Ok(None) => {}
                        // ENETDOWN after the interface went down and up: keep reading.
                        Err(_) => {
                            errors += 1;
                            std::thread::sleep(Duration::from_millis(5));
                        }
                    }
                }
                errors
            })
        };
        Ok(Self {
            stop,
            frames,
            thread: Some(thread),
            started,
        })
    }

    /// Time since the capture started [ns] (the clock of [`Captured::at_ns`]).
    #[must_use]
    pub fn now_ns(&self) -> u64 {
        self.started.elapsed().as_nanos() as u64
    }

    /// The frames so far.
    #[must_use]
    pub fn snapshot(&self) -> Vec<Captured> {
        self.frames.lock().map(|f| f.clone()).unwrap_or_default()
    }

    /// How many frames with `id` were captured so far.
    #[must_use]
    pub fn count(&self, id: u32) -> usize {
        self.frames
            .lock()
            .map(|f| f.iter().filter(|c| c.frame.id == id).count())
            .unwrap_or(0)
    }

    /// Waits until `n` frames with `id` were captured (at most `timeout`); returns whether.
    pub fn wait_for(&self, id: u32, n: usize, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.count(id) >= n {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.count(id) >= n
    }

    /// Stops, after `settle` for the last frames, and returns everything captured and the
    /// number of receive errors seen.
    #[must_use]
    pub fn finish(mut self, settle: Duration) -> (Vec<Captured>, u64) {
        std::thread::sleep(settle);
        self.stop.store(true, Ordering::Relaxed);
        let errors = self.thread.take().and_then(|t| t.join().ok()).unwrap_or(0);
        let frames = std::mem::take(&mut *self.frames.lock().unwrap_or_else(|e| e.into_inner()));
        (frames, errors)
    }
}

/// Decodes `frame` with message `id` of `dbc` into its signal values (by name).
#[must_use]
pub fn decode(dbc: &Dbc, frame: &BusFrame) -> Option<Vec<(String, f64)>> {
    let m = dbc.message_by_id(frame.id, frame.extended)?;
    let mut values = vec![0.0; m.signals().len()];
    m.decode(frame.payload(), &mut values).ok()?;
    Some(
        m.signals()
            .iter()
            .map(|s| s.name.clone())
            .zip(values)
            .collect(),
    )
}

/// The value of signal `name` in a decoded frame.
#[must_use]
pub fn value(decoded: &[(String, f64)], name: &str) -> Option<f64> {
    decoded.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
}

/// The input frames of each sample of a candump log (`synth generate --candump`), grouped by
/// sample (one group per timestamp), in order.
///
/// # Errors
/// The file cannot be read or a line is not a candump line.
pub fn candump_samples(path: &Path) -> Result<Vec<Vec<BusFrame>>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let (frames, _) = synth::replay::candump::parse(text.as_bytes(), &path.display().to_string())
        .map_err(|e| e.to_string())?;
    let mut samples: Vec<Vec<BusFrame>> = Vec::new();
    let mut last_time = None;
    for f in frames {
        if last_time != Some(f.time_ns) {
            samples.push(Vec::with_capacity(6));
            last_time = Some(f.time_ns);
        }
        if let Some(s) = samples.last_mut() {
            s.push(f.frame);
        }
    }
    Ok(samples)
}

/// Every message (topic, payload) of an MCAP file that can be read, in file order: a file
/// cut short (SIGKILL) yields the messages before the cut.
#[must_use]
pub fn read_messages(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let Ok(stream) = mcap::MessageStream::new(bytes) else {
        return out;
    };
    for m in stream {
        match m {
            Ok(m) => out.push((m.channel.topic.clone(), m.data.into_owned())),
            Err(_) => break,
        }
    }
    out
}

/// Whether an MCAP file is finished: it has a summary with statistics (read by the mcap
/// crate's summary reader).
#[must_use]
pub fn mcap_finished(bytes: &[u8]) -> bool {
    matches!(mcap::Summary::read(bytes), Ok(Some(s)) if s.stats.is_some())
}

/// Runs `program args…` to its end (at most `timeout`), with stdout and stderr into
/// `dir/<name>.log`; returns that log.
///
/// # Errors
/// It could not start, failed, or ran out of time; with its log.
pub fn run_to_end(
    program: &Path,
    args: &[&str],
    dir: &Path,
    name: &str,
    timeout: Duration,
) -> Result<String, String> {
    let log_path = dir.join(format!("{name}.log"));
    let log = std::fs::File::create(&log_path).map_err(|e| e.to_string())?;
    let err = log.try_clone().map_err(|e| e.to_string())?;
    let mut child = Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(err)
        .spawn()
        .map_err(|e| format!("{}: {e}", program.display()))?;
    let deadline = Instant::now() + timeout;
    let status = loop {
        match child.try_wait().map_err(|e| e.to_string())? {
            Some(status) => break status,
            None if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(20)),
            None => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!(
                    "{name} did not finish within {timeout:?}:\n{}",
                    std::fs::read_to_string(&log_path).unwrap_or_default()
                ));
            }
        }
    };
    let text = std::fs::read_to_string(&log_path).unwrap_or_default();
    if status.success() {
        Ok(text)
    } else {
        Err(format!("{name} failed ({status}):\n{text}"))
    }
}

/// Groups input frames (decodable, standard IDs below 0x200) into samples by their rolling
/// counter: a new sample starts when the counter changes. Returns each sample's decoded
/// values by signal name.
#[must_use]
pub fn input_samples(dbc: &Dbc, frames: &[Captured]) -> Vec<Vec<(String, f64)>> {
    let mut samples: Vec<Vec<(String, f64)>> = Vec::new();
    let mut counter = None;
    for c in frames.iter().filter(|c| c.frame.id < 0x200) {
        let Some(values) = decode(dbc, &c.frame) else {
            continue;
        };
        let k = value(&values, "counter");
        if k != counter || samples.is_empty() {
            samples.push(Vec::with_capacity(16));
            counter = k;
        }
        if let Some(s) = samples.last_mut() {
            s.extend(
                values
                    .into_iter()
                    .filter(|(n, _)| n != "counter" && n != "checksum"),
            );
        }
    }
    samples
}

/// One step of an estimates file (`fdid analyze --out`).
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatedStep {
    /// The fault estimates, in the model's order.
    pub fault: [f64; 2],
    /// The alarms' active bits, in the model's order.
    pub active: [bool; 2],
}

/// The steps of an estimates file: `/estimates/faults` and `/alarms`, in order.
///
/// # Panics
/// On a file that is not an estimates file of the two-fault turbine model (test helper).
#[must_use]
#[allow(clippy::expect_used, clippy::panic)]
pub fn estimates(bytes: &[u8]) -> Vec<EstimatedStep> {
    use logformat::{CdrReader, FieldType, MessageDef};
    let mut faults = Vec::new();
    let mut alarms = Vec::new();
    for m in mcap::MessageStream::new(bytes).expect("an MCAP file") {
        let m = m.expect("a message");
        let topic = m.channel.topic.as_str();
        if topic != "/estimates/faults" && topic != "/alarms" {
            continue;
        }
        let schema = m.channel.schema.as_ref().expect("a schema");
        let def = MessageDef::parse(
            &schema.name,
            std::str::from_utf8(&schema.data).expect("UTF-8"),
        )
        .expect("a ros2msg schema");
        let mut r = CdrReader::new(&m.data).expect("CDR");
        let mut numbers = Vec::new();
        let mut bools = Vec::new();
        for f in &def.fields {
            match f.ty {
                FieldType::Float64 => numbers.push((f.name.clone(), r.f64(&f.name).expect("f64"))),
                FieldType::Bool => bools.push((f.name.clone(), r.bool(&f.name).expect("bool"))),
                FieldType::Uint8 => {
                    r.u8(&f.name).expect("u8");
                }
                other => panic!("field type {other:?}"),
            }
        }
        if topic == "/alarms" {
            let active: Vec<bool> = bools
                .iter()
                .filter(|(n, _)| n.ends_with("_active"))
                .map(|(_, v)| *v)
                .collect();
            alarms.push([active[0], active[1]]);
        } else {
            let f: Vec<f64> = numbers
                .iter()
                .filter(|(n, _)| n != "time_s")
                .map(|(_, v)| *v)
                .collect();
            faults.push([f[0], f[1]]);
        }
    }
    faults
        .into_iter()
        .zip(alarms)
        .map(|(fault, active)| EstimatedStep { fault, active })
        .collect()
}
