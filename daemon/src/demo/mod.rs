//! `fdid demo`: the daemon at work without a CAN interface. `synth`'s virtual turbine (plant,
//! sensors, faults, baseline controller) and the daemon exchange their frames in process, the
//! daemon through the same [`Core`] as `fdid run` (DBC decoding, tick assembly, engine,
//! diagnosis bank, encoding) and the same MCAP log ([`LoggedEvents`]), on the virtual clock of
//! [`InProcessBus`]. The turbine applies the daemon's commands and its substituted readings,
//! as a controller wired to the gateway would.
//!
//! Everything the run needs is built in: the shipped configuration, model, gains and DBC are
//! written into `<out>/setup/` (so that `fdid run --config <out>/setup/examples/fdid.toml` is
//! the same daemon on a bus), the daemon's log goes to `<out>/log/`, and the turbine's own
//! recording, with the truth, to `<out>/turbine.mcap` (for `fdid analyze` and the score).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use fdid_can::Frame;
use synth::live::{LiveConfig, LiveReport, LiveTurbine};
use synth::output::mcap::McapRunWriter;
use synth::output::{OutputError, RunWriter};
use synth::record::Sample;
use synth::scenario::Scenario;
use synth::sim::Simulation;

use crate::config::Config;
use crate::mcap_log::{LogConfig, LogSummary, McapLog};
use crate::run::logged::LoggedEvents;
pub use crate::run::timeline::AlarmChange;
use crate::run::timeline::AlarmTimeline;
use crate::run::{Core, Counters, Events, InProcessBus, IoTiming, Setup, SocketConnector};
use crate::service::Service;

/// The shipped daemon configuration (`examples/fdid.toml`).
const SHIPPED_CONFIG: &str = include_str!("../../../examples/fdid.toml");
/// The shipped T-S model and its gains.
const SHIPPED_MODEL: &str = include_str!("../../../examples/turbine-ts-model.toml");
const SHIPPED_GAINS: &str = include_str!("../../../examples/turbine-gains.toml");
/// The shipped DBC.
const SHIPPED_DBC: &str = include_str!("../../../dbc/turbine.dbc");

/// How long the turbine waits for the daemon's reply to a sample before applying the
/// controller's own command (on the virtual clock the reply is there at once; this only bounds
/// a daemon that does not answer).
const REPLY_TIMEOUT: Duration = Duration::from_millis(20);
/// Least wall time between two progress notices.
const PROGRESS_INTERVAL: Duration = Duration::from_secs(1);

/// What to run.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    /// The scenario (with its faults).
    pub scenario: Scenario,
    /// The folder for the setup, the logs and the recording (created if missing).
    pub out_dir: PathBuf,
    /// Simulated seconds per wall-clock second; `None`: as fast as the daemon answers.
    pub speed: Option<f64>,
    /// A lossy bus: every n-th sample loses one input frame on its way to the daemon, whose
    /// tick is then cut at its deadline (`None`: no frame is lost, as `fdid demo` runs).
    pub drop_frame_every: Option<u64>,
    /// A CAN interface to run over (`vcan0`, `can0`): the daemon's loop of `fdid run` and the
    /// turbine exchange their frames through the kernel, on the wall clock; `None`: in
    /// process, on a virtual clock.
    pub iface: Option<String>,
}

/// What the demo tells its caller while it runs.
#[derive(Debug, Clone, PartialEq)]
pub enum DemoNotice {
    /// Progress: turbine time so far and in all [s], wall time so far [s].
    Progress {
        /// Turbine time simulated [s].
        simulated_s: f64,
        /// The scenario's duration [s].
        total_s: f64,
        /// Wall time since the start [s].
        wall_s: f64,
    },
    /// An alarm rose or cleared.
    Alarm(AlarmChange),
}

/// What a finished (or interrupted) demo leaves.
#[derive(Debug)]
pub struct DemoOutcome {
    /// The configuration written for the run (`<out>/setup/examples/fdid.toml`).
    pub config: PathBuf,
    /// The turbine's recording with the truth (`<out>/turbine.mcap`).
    pub recording: PathBuf,
    /// The daemon's MCAP log and its counts.
    pub log: LogSummary,
    /// The turbine's side: commands applied, reply timeouts, substituted readings used.
    pub live: LiveReport,
    /// The daemon's counters.
    pub counters: Counters,
    /// Every rise and clear, in time order.
    pub alarms: Vec<AlarmChange>,
    /// Wall time of the run [s].
    pub wall_s: f64,
}

/// Why the demo could not run.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// A file of the setup or the folder could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
    /// The built-in configuration did not load (a defect of this build).
    #[error("the built-in configuration: {0}")]
    Config(#[from] crate::config::ConfigError),
    /// The daemon could not be set up from it.
    #[error("the daemon's setup: {0}")]
    Setup(#[from] crate::run::SetupError),
    /// The daemon's MCAP log.
    #[error("the daemon's log: {0}")]
    Log(#[from] crate::mcap_log::LogError),
    /// The simulation could not start.
    #[error("the simulation: {0}")]
    Simulation(#[from] synth::sim::SimError),
    /// The turbine's side of the bus (its DBC, or the run).
    #[error("the virtual turbine: {0}")]
    Live(#[from] synth::live::LiveError),
    /// The turbine's recording.
    #[error("the turbine's recording: {0}")]
    Recording(#[from] OutputError),
    /// The scenario's duration or the speed is not usable.
    #[error("{0}")]
    Options(String),
    /// The CAN interface of `--iface`.
    #[error("the bus: {0}")]
    Bus(String),
}

/// Writes the built-in setup into `dir/setup/` and returns the configuration's path; its log
/// folder is `dir/log/` and its interface `can0` (for `fdid run` on a bus later).
///
/// # Errors
/// [`DemoError::Io`] when a file cannot be written.
pub fn write_setup(dir: &Path) -> Result<PathBuf, DemoError> {
    let setup = dir.join("setup");
    let log_dir = absolute(&dir.join("log"))?;
    // The demo's log keeps the residuals too, for its report.
    let config = SHIPPED_CONFIG
        .replacen(
            "dir = \"/var/log/fdid\"",
            &format!("dir = {}", toml_string(&log_dir.display().to_string())),
            1,
        )
        .replacen("residuals = false", "residuals = true", 1);
    for (path, text) in [
        (setup.join("examples/fdid.toml"), config.as_str()),
        (setup.join("examples/turbine-ts-model.toml"), SHIPPED_MODEL),
        (setup.join("examples/turbine-gains.toml"), SHIPPED_GAINS),
        (setup.join("dbc/turbine.dbc"), SHIPPED_DBC),
    ] {
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|source| DemoError::Io {
                path: parent.to_owned(),
                source,
            })?;
        }
        std::fs::write(&path, text).map_err(|source| DemoError::Io {
            path: path.clone(),
            source,
        })?;
    }
    Ok(setup.join("examples/fdid.toml"))
}

fn absolute(path: &Path) -> Result<PathBuf, DemoError> {
    std::path::absolute(path).map_err(|source| DemoError::Io {
        path: path.to_owned(),
        source,
    })
}

/// `text` as a TOML basic string.
fn toml_string(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    out.push('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => out.push_str(&format!("\\u{:04X}", u32::from(c))),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// Runs the demo (see the module documentation) until the scenario ends or `cancel` is set
/// (checked after every sample), telling `notice` of its progress and of every alarm.
///
/// # Errors
/// [`DemoError`] naming what could not be set up or written; the daemon's own problems during
/// the run are in its counters and log, as on a bus.
pub fn run(
    options: &DemoOptions,
    cancel: &AtomicBool,
    mut notice: impl FnMut(&DemoNotice),
) -> Result<DemoOutcome, DemoError> {
    if let Some(speed) = options.speed
        && !(speed.is_finite() && speed > 0.0)
    {
        return Err(DemoError::Options(format!(
            "the speed must be a positive factor, got {speed}"
        )));
    }
    let config_path = write_setup(&options.out_dir)?;
    let config = Config::load(&config_path)?;
    let log_config = LogConfig::of(&config.log, "fdid");
    let residuals = config.log.residuals;
    let timing = IoTiming::of(&config.bus);
    let dbc_path = config.files.dbc.clone();
    let core = Core::new(Setup::load(config)?)?;
    std::fs::create_dir_all(&log_config.dir).map_err(|source| DemoError::Io {
        path: log_config.dir.clone(),
        source,
    })?;
    let topics = crate::run::logged::topics_of(&core);
    let mut metadata = BTreeMap::new();
    metadata.insert("config".to_owned(), config_path.display().to_string());
    metadata.insert("demo_scenario".to_owned(), options.scenario.name.clone());
    metadata.insert("demo_seed".to_owned(), options.scenario.seed.to_string());
    let interface = options.iface.as_deref().unwrap_or("in-process");
    let (log, sender) = McapLog::start(log_config, interface, &topics, metadata)?;
    let timeline = Arc::new(Mutex::new(AlarmTimeline::new(
        &core,
        options.scenario.sample_time_s,
    )));
    let events = DemoEvents {
        logged: LoggedEvents::new(
            // On the virtual clock waiting slows only the simulation; on a bus the daemon
            // must not wait for its log, as `fdid run` does not.
            if options.iface.is_some() {
                sender
            } else {
                sender.waiting()
            },
            log.topic_ids().to_vec(),
            Service::detached(),
            core.state_names().len(),
        )
        .with_residuals(residuals),
        timeline: Arc::clone(&timeline),
    };
    let dbc = fdid_dbc::Dbc::parse(SHIPPED_DBC, &dbc_path.display().to_string())
        .map_err(|e| DemoError::Options(format!("the built-in DBC: {e}")))?;
    let mut sim = Simulation::new(&options.scenario)?;
    let recording = options.out_dir.join("turbine.mcap");
    let file = std::fs::File::create(&recording).map_err(|source| DemoError::Io {
        path: recording.clone(),
        source,
    })?;
    let started = Instant::now();
    let mut writer = DemoWriter {
        recording: McapRunWriter::new(std::io::BufWriter::new(file), &options.scenario)?,
        timeline: Arc::clone(&timeline),
        reported: 0,
        speed: options.speed,
        started,
        last_progress: started,
        total_s: options.scenario.duration_s,
        notice: &mut notice,
    };
    let (result, core) = match &options.iface {
        None => {
            let bus = InProcessBus::with_events(core, events, Some(timing.heartbeat));
            let live = LiveConfig {
                lockstep: true,
                reply_timeout: REPLY_TIMEOUT,
                drop_frame_every: options.drop_frame_every,
                apply_replies: true,
            };
            let mut turbine = LiveTurbine::new(bus, dbc, live)?;
            let result = synth::live::run(&mut sim, &mut turbine, &mut writer, cancel, |_| {});
            let (core, events) = turbine.into_bus().into_parts();
            drop(events);
            (result, core)
        }
        Some(iface) => on_bus(
            iface,
            BusRun {
                core,
                events,
                timing,
                dbc,
                drop_frame_every: options.drop_frame_every,
            },
            &mut sim,
            &mut writer,
            cancel,
        )?,
    };
    let DemoWriter { recording: w, .. } = writer;
    let finished = w.finish().map(drop);
    let summary = log.finish()?;
    let live = result?;
    finished?;
    notice(&DemoNotice::Progress {
        simulated_s: live.samples as f64 * options.scenario.sample_time_s,
        total_s: options.scenario.duration_s,
        wall_s: started.elapsed().as_secs_f64(),
    });
    let alarms = timeline.lock().map_or_else(
        |e| e.into_inner().changes().to_vec(),
        |t| t.changes().to_vec(),
    );
    Ok(DemoOutcome {
        config: config_path,
        recording,
        log: summary,
        live,
        counters: core.counters(),
        alarms,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// What the daemon's side of a run on a bus needs.
struct BusRun {
    core: Core,
    events: DemoEvents,
    timing: IoTiming,
    dbc: fdid_dbc::Dbc,
    drop_frame_every: Option<u64>,
}

/// How long the turbine waits for the daemon's reply to a sample on a bus (the daemon answers
/// within a millisecond; this bounds a loaded machine's scheduling).
const BUS_REPLY_TIMEOUT: Duration = Duration::from_millis(250);
/// How long the turbine waits for the daemon to open the interface.
const BUS_OPEN_TIMEOUT: Duration = Duration::from_secs(10);

/// The demo over a real CAN interface: the daemon's loop (`fdid run`'s `serve`, on tokio, on
/// the interface with its kernel filters) in a thread of its own, the turbine on a blocking
/// socket of the same interface in this one. Returns the turbine's result and the daemon's
/// core once the daemon has stopped.
fn on_bus<W: RunWriter>(
    iface: &str,
    run: BusRun,
    sim: &mut Simulation,
    writer: &mut W,
    cancel: &AtomicBool,
) -> Result<(Result<LiveReport, synth::live::LiveError>, Core), DemoError> {
    let BusRun {
        mut core,
        mut events,
        timing,
        dbc,
        drop_frame_every,
    } = run;
    let stop = Arc::new(AtomicBool::new(false));
    let (opened_tx, opened_rx) = std::sync::mpsc::channel();
    let daemon = {
        let stop = Arc::clone(&stop);
        let mut connector = OpenedConnector {
            inner: SocketConnector {
                interface: iface.to_owned(),
                ids: core.input_ids(),
            },
            opened: Some(opened_tx),
        };
        std::thread::Builder::new()
            .name("fdid-demo-daemon".into())
            .spawn(move || -> Result<Core, DemoError> {
                let runtime = tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                    .map_err(|e| DemoError::Options(format!("tokio runtime: {e}")))?;
                let shutdown = async {
                    while !stop.load(Ordering::Relaxed) {
                        tokio::time::sleep(Duration::from_millis(5)).await;
                    }
                };
                let served = runtime.block_on(crate::run::serve(
                    &mut core,
                    &mut connector,
                    timing,
                    &mut events,
                    shutdown,
                ));
                drop(events);
                served.map_err(|e| DemoError::Bus(e.to_string()))?;
                Ok(core)
            })
            .map_err(|e| DemoError::Options(format!("the daemon's thread: {e}")))?
    };
    // The turbine starts once the daemon listens (a frame sent before would be lost).
    let opened = opened_rx.recv_timeout(BUS_OPEN_TIMEOUT).is_ok();
    let result = if opened {
        let bus = fdid_can::socket::BlockingSocket::open(iface)
            .map_err(|e| DemoError::Bus(e.to_string()))?;
        let live = LiveConfig {
            lockstep: true,
            reply_timeout: BUS_REPLY_TIMEOUT,
            drop_frame_every,
            apply_replies: true,
        };
        let mut turbine = LiveTurbine::new(bus, dbc, live)?;
        Some(synth::live::run(sim, &mut turbine, writer, cancel, |_| {}))
    } else {
        None
    };
    stop.store(true, Ordering::Relaxed);
    let core = daemon
        .join()
        .map_err(|_| DemoError::Options("the daemon's thread panicked".into()))??;
    match result {
        Some(result) => Ok((result, core)),
        None => Err(DemoError::Bus(format!(
            "the daemon did not open {iface} within {BUS_OPEN_TIMEOUT:?}"
        ))),
    }
}

/// A connector that says when the interface was first opened.
struct OpenedConnector {
    inner: SocketConnector,
    opened: Option<std::sync::mpsc::Sender<()>>,
}

impl fdid_can::Connect for OpenedConnector {
    type Bus = <SocketConnector as fdid_can::Connect>::Bus;
    fn connect(&mut self) -> Result<Self::Bus, fdid_can::BusError> {
        let bus = self.inner.connect()?;
        if let Some(tx) = self.opened.take() {
            // The demo's thread may have given up waiting; then nobody listens.
            let _ = tx.send(());
        }
        Ok(bus)
    }
}

/// The daemon's log events, and the rises and clears for the terminal.
struct DemoEvents {
    logged: LoggedEvents,
    timeline: Arc<Mutex<AlarmTimeline>>,
}

impl Events for DemoEvents {
    fn frame(&mut self, rx: bool, frame: &Frame, time_ns: u64) {
        self.logged.frame(rx, frame, time_ns);
    }

    fn step(&mut self, core: &Core) {
        self.logged.step(core);
        if let Ok(mut t) = self.timeline.lock() {
            t.step(core);
        }
    }
}

/// The turbine's recording, the pacing, and the notices.
struct DemoWriter<'a, W: std::io::Write + std::io::Seek, N: FnMut(&DemoNotice)> {
    recording: McapRunWriter<W>,
    timeline: Arc<Mutex<AlarmTimeline>>,
    reported: usize,
    speed: Option<f64>,
    started: Instant,
    last_progress: Instant,
    total_s: f64,
    notice: &'a mut N,
}

impl<W: std::io::Write + std::io::Seek, N: FnMut(&DemoNotice)> RunWriter for DemoWriter<'_, W, N> {
    fn write_sample(&mut self, s: &Sample) -> Result<(), OutputError> {
        self.recording.write_sample(s)?;
        let new: Vec<AlarmChange> = match self.timeline.lock() {
            Ok(t) => t.changes().iter().skip(self.reported).cloned().collect(),
            Err(_) => Vec::new(),
        };
        self.reported += new.len();
        for change in &new {
            (self.notice)(&DemoNotice::Alarm(change.clone()));
        }
        if let Some(speed) = self.speed {
            let due = self.started + Duration::from_secs_f64(s.time_s.max(0.0) / speed);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        let now = Instant::now();
        if now - self.last_progress >= PROGRESS_INTERVAL {
            self.last_progress = now;
            (self.notice)(&DemoNotice::Progress {
                simulated_s: s.time_s,
                total_s: self.total_s,
                wall_s: (now - self.started).as_secs_f64(),
            });
        }
        Ok(())
    }
}
