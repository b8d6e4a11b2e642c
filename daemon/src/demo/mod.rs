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

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use estimation::diagnosis::{COMPONENT_NAMES, Components};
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
use crate::run::{Core, Counters, Events, InProcessBus, Setup};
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
}

/// A diagnosis or alarm that rose or cleared during the run.
#[derive(Debug, Clone, PartialEq)]
pub struct AlarmChange {
    /// Turbine time [s].
    pub time_s: f64,
    /// What: a component of the diagnosis bank (`pitch1_m1`, `converter`, …) or a fault channel
    /// of the observer (`alarm <channel>`).
    pub name: String,
    /// Raised (`true`) or cleared.
    pub raised: bool,
    /// The fault class and size the bank gives, or the estimate's magnitude; may be empty.
    pub detail: String,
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
}

/// Writes the built-in setup into `dir/setup/` and returns the configuration's path; its log
/// folder is `dir/log/` and its interface `can0` (for `fdid run` on a bus later).
///
/// # Errors
/// [`DemoError::Io`] when a file cannot be written.
pub fn write_setup(dir: &Path) -> Result<PathBuf, DemoError> {
    let setup = dir.join("setup");
    let log_dir = absolute(&dir.join("log"))?;
    let config = SHIPPED_CONFIG.replacen(
        "dir = \"/var/log/fdid\"",
        &format!("dir = {}", toml_string(&log_dir.display().to_string())),
        1,
    );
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
    let heartbeat = Duration::from_millis(config.bus.heartbeat_ms);
    let dbc_path = config.files.dbc.clone();
    let core = Core::new(Setup::load(config)?)?;
    std::fs::create_dir_all(&log_config.dir).map_err(|source| DemoError::Io {
        path: log_config.dir.clone(),
        source,
    })?;
    let topics = crate::run::logged::topics(
        &core.input_names(),
        &core.state_names(),
        &core.fault_names(),
        core.residual_sigma().as_ref(),
    );
    let mut metadata = BTreeMap::new();
    metadata.insert("config".to_owned(), config_path.display().to_string());
    metadata.insert("demo_scenario".to_owned(), options.scenario.name.clone());
    metadata.insert("demo_seed".to_owned(), options.scenario.seed.to_string());
    let (log, sender) = McapLog::start(log_config, "in-process", &topics, metadata)?;
    let changes = Rc::new(RefCell::new(Vec::new()));
    let events = DemoEvents {
        logged: LoggedEvents::new(
            sender.waiting(),
            log.topic_ids().to_vec(),
            Service::from_env(),
            core.state_names().len(),
        ),
        fault_names: core.fault_names(),
        sample_time_s: options.scenario.sample_time_s,
        last_faulty: 0,
        last_alarms: Vec::new(),
        changes: Rc::clone(&changes),
    };
    let bus = InProcessBus::with_events(core, events, Some(heartbeat));
    let dbc = fdid_dbc::Dbc::parse(SHIPPED_DBC, &dbc_path.display().to_string())
        .map_err(|e| DemoError::Options(format!("the built-in DBC: {e}")))?;
    let live = LiveConfig {
        lockstep: true,
        reply_timeout: REPLY_TIMEOUT,
        drop_frame_every: None,
        apply_replies: true,
    };
    let mut turbine = LiveTurbine::new(bus, dbc, live)?;
    let mut sim = Simulation::new(&options.scenario)?;

    let recording = options.out_dir.join("turbine.mcap");
    let file = std::fs::File::create(&recording).map_err(|source| DemoError::Io {
        path: recording.clone(),
        source,
    })?;
    let started = Instant::now();
    let mut writer = DemoWriter {
        recording: McapRunWriter::new(std::io::BufWriter::new(file), &options.scenario)?,
        changes: Rc::clone(&changes),
        reported: 0,
        speed: options.speed,
        started,
        last_progress: started,
        total_s: options.scenario.duration_s,
        notice: &mut notice,
    };
    let result = synth::live::run(&mut sim, &mut turbine, &mut writer, cancel, |_| {});
    let DemoWriter { recording: w, .. } = writer;
    let finished = w.finish().map(drop);
    let (core, events) = turbine.into_bus().into_parts();
    drop(events);
    let summary = log.finish()?;
    let live = result?;
    finished?;
    notice(&DemoNotice::Progress {
        simulated_s: live.samples as f64 * options.scenario.sample_time_s,
        total_s: options.scenario.duration_s,
        wall_s: started.elapsed().as_secs_f64(),
    });
    let alarms = changes.borrow().clone();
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

/// The daemon's log events, and the rises and clears for the terminal.
struct DemoEvents {
    logged: LoggedEvents,
    fault_names: Vec<String>,
    sample_time_s: f64,
    last_faulty: Components,
    last_alarms: Vec<bool>,
    changes: Rc<RefCell<Vec<AlarmChange>>>,
}

impl Events for DemoEvents {
    fn frame(&mut self, rx: bool, frame: &Frame, time_ns: u64) {
        self.logged.frame(rx, frame, time_ns);
    }

    fn step(&mut self, core: &Core) {
        self.logged.step(core);
        let Some(report) = core.last_report() else {
            return;
        };
        let time_s = report.sample as f64 * self.sample_time_s;
        let mut changes = self.changes.borrow_mut();
        if let Some(d) = &report.diagnosis {
            let faulty = d.step.faulty;
            for (c, name) in COMPONENT_NAMES.iter().enumerate() {
                let bit = 1 << c;
                if (faulty ^ self.last_faulty) & bit == 0 {
                    continue;
                }
                let raised = faulty & bit != 0;
                let detail = d
                    .step
                    .estimates
                    .get(c)
                    .filter(|_| raised)
                    .map(describe)
                    .unwrap_or_default();
                changes.push(AlarmChange {
                    time_s,
                    name: (*name).to_owned(),
                    raised,
                    detail,
                });
            }
            self.last_faulty = faulty;
        }
        let alarms = &report.step.alarms;
        self.last_alarms.resize(alarms.len(), false);
        for (i, a) in alarms.iter().enumerate() {
            if a.active != self.last_alarms[i] {
                let channel = self.fault_names.get(i).map_or("?", String::as_str);
                changes.push(AlarmChange {
                    time_s,
                    name: format!("alarm {channel}"),
                    raised: a.active,
                    detail: if a.active {
                        format!("|f̂| {:.4}", a.magnitude)
                    } else {
                        String::new()
                    },
                });
                self.last_alarms[i] = a.active;
            }
        }
    }
}

/// The class and size of an isolated fault as far as the bank knows them at its raise.
fn describe(e: &estimation::diagnosis::FaultEstimate) -> String {
    use estimation::diagnosis::FaultClass;
    let v = e.value;
    match e.class {
        FaultClass::Unknown => String::new(),
        _ if !v.is_finite() => e.class.name().to_owned(),
        FaultClass::FixedValue => format!("fixed at {v:.4}"),
        FaultClass::Dynamics => format!("dynamics: ω_n {v:.2} rad/s, ζ {:.2}", e.damping_ratio),
        FaultClass::Efficiency => format!("efficiency {v:.3}"),
        class => format!("{} {v:.4}", class.name()),
    }
}

/// The turbine's recording, the pacing, and the notices.
struct DemoWriter<'a, W: std::io::Write + std::io::Seek, N: FnMut(&DemoNotice)> {
    recording: McapRunWriter<W>,
    changes: Rc<RefCell<Vec<AlarmChange>>>,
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
        let changes = self.changes.borrow();
        for change in changes.iter().skip(self.reported) {
            (self.notice)(&DemoNotice::Alarm(change.clone()));
        }
        self.reported = changes.len();
        drop(changes);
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
