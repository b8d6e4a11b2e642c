//! The analysis itself: the engine over every sample of a recording, the estimates file and
//! the score.

use std::collections::BTreeMap;
use std::path::PathBuf;

use estimation::Model;
use estimation::gains_file::GainsFile;
use estimation::runtime::alarm::{AlarmConfig, RAISE_SIGMAS, estimate_noise};
use estimation::runtime::compensation::HealthIssue;
use estimation::runtime::engine::{AppliedCommand, Engine, EngineConfig, EngineStep, TickInputs};

use estimation::diagnosis::{DiagnosisBank, DiagnosisConfig, SENSOR_COUNT, SENSOR_NAMES};

use super::diagnosis::{DiagnosisScore, DiagnosisSeries};
use super::feed::PlantFeed;
use super::output::EstimatesWriter;
use super::recording::{RecordedSample, Recording};
use super::score::{ChannelScore, ChannelSeries, score_channel};
use crate::plant::PlantInterface;

/// The plant interface of an analysis: `--plant`, else the configuration's `[files] plant`,
/// else the built-in benchmark turbine; checked against `model`.
///
/// # Errors
/// [`AnalyzeError`] naming the file.
pub fn plant_of(options: &AnalyzeOptions, model: &Model) -> Result<PlantInterface, AnalyzeError> {
    let path = match (&options.plant, &options.config) {
        (Some(p), _) => Some(p.clone()),
        (None, Some(c)) => crate::config::Config::load(c)?.files.plant,
        (None, None) => None,
    };
    Ok(PlantInterface::load(path.as_deref(), model)?)
}

/// The plant interface of the daemon configuration at `path`, checked against its model.
///
/// # Errors
/// [`AnalyzeError`] naming the file.
pub fn plant_of_config(path: &std::path::Path) -> Result<PlantInterface, AnalyzeError> {
    let config = crate::config::Config::load(path)?;
    let model = Model::load(&config.files.model).map_err(|source| AnalyzeError::Model {
        path: config.files.model.clone(),
        source,
    })?;
    Ok(PlantInterface::load(config.files.plant.as_deref(), &model)?)
}

/// What the analysis needs.
#[derive(Debug, Clone)]
pub struct AnalyzeOptions {
    /// The recording.
    pub input: PathBuf,
    /// The model file.
    pub model: PathBuf,
    /// The gains file.
    pub gains: PathBuf,
    /// The plant interface file (none: the configuration's `[files] plant`, else the built-in
    /// benchmark turbine, `examples/turbine-plant.toml`).
    pub plant: Option<PathBuf>,
    /// The estimates file to write (none: score only).
    pub out: Option<PathBuf>,
    /// The daemon configuration whose `[alarms]` σ and `[diagnosis]` section are the
    /// defaults, and whose DBC gives the sensors' bus resolutions (none: both must come from
    /// a calibration or the options).
    pub config: Option<PathBuf>,
    /// Fault-free recordings whose estimates set the alarm thresholds
    /// ([`AlarmConfig::from_noise`], from the first) and whose residuals calibrate the
    /// diagnosis bank (all of them); they replace the configuration's values.
    pub calibration: Vec<PathBuf>,
    /// Fault-free standard deviation of each `f̂_j` (instead of a calibration run or the
    /// configuration).
    pub alarm_sigma: Option<Vec<f64>>,
    /// The diagnosis bank to run beside the engine (set by [`analyze`] from the configuration
    /// or the calibration; `None`: the engine only).
    pub diagnosis: Option<DiagnosisConfig>,
    /// Time after a fault's onset that the RMS inside the window skips [s].
    pub settling_s: f64,
    /// Time constant of the engine's low-pass on `f̂` [s] (`None`: raw estimate).
    pub fault_filter_s: Option<f64>,
}

/// The result of an analysis.
#[derive(Debug, Clone)]
pub struct AnalyzeReport {
    /// Samples analysed.
    pub samples: usize,
    /// Sample time [s].
    pub sample_time_s: f64,
    /// Fault channel names (the model's).
    pub fault_names: Vec<String>,
    /// The `σ` per channel the thresholds came from.
    pub alarm_sigma: Vec<f64>,
    /// The alarm configurations used.
    pub alarms: Vec<AlarmConfig>,
    /// Samples the observer refused.
    pub refused: usize,
    /// Samples in pass-through, by reason (reason name, count).
    pub pass_through: Vec<(String, usize)>,
    /// Per fault channel, the score (when the recording carries the truth).
    pub scores: Option<Vec<ChannelScore>>,
    /// The diagnosis bank's result, when it ran.
    pub diagnosis: Option<DiagnosisReport>,
    /// Wall time of the engine loop (without reading and writing) [s].
    pub engine_s: f64,
    /// Wall time of loading the model and the gains [s] (0 for [`analyze_recording`]).
    pub load_s: f64,
    /// Wall time of reading the recording (and the calibration run) [s] (0 for
    /// [`analyze_recording`]).
    pub read_s: f64,
    /// Wall time of writing the estimates file [s] (inside the engine loop's span but not in
    /// [`AnalyzeReport::engine_s`]).
    pub write_s: f64,
}

/// What the diagnosis bank did over the recording.
#[derive(Debug, Clone)]
pub struct DiagnosisReport {
    /// The bank's configuration.
    pub config: DiagnosisConfig,
    /// The score per injected fault (when the recording carries the truth).
    pub score: Option<DiagnosisScore>,
    /// Samples with a component alarmed.
    pub alarmed_samples: usize,
    /// Wall time of the bank's steps [s].
    pub bank_s: f64,
    /// When the bank was calibrated by this analysis: its `[diagnosis]` section as TOML.
    pub calibrated: Option<String>,
}

/// Why an analysis failed.
#[derive(Debug, thiserror::Error)]
pub enum AnalyzeError {
    /// The model file.
    #[error("model {path}: {source}")]
    Model {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: estimation::ModelError,
    },
    /// The gains file.
    #[error("gains {path}: {detail}")]
    Gains {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A recording.
    #[error(transparent)]
    Recording(#[from] super::recording::RecordingError),
    /// The engine.
    #[error(transparent)]
    Engine(#[from] estimation::runtime::engine::EngineError),
    /// The estimates file.
    #[error(transparent)]
    Output(#[from] super::output::OutputError),
    /// Options that do not fit.
    #[error("{0}")]
    Options(String),
    /// The configuration file, or the plant interface's (the same error type).
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The DBC the configuration names.
    #[error("DBC {path}: {detail}")]
    Dbc {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// The diagnosis bank's configuration.
    #[error("diagnosis: {0}")]
    Diagnosis(#[from] estimation::diagnosis::DiagnosisConfigError),
    /// The diagnosis bank's calibration.
    #[error("diagnosis calibration: {0}")]
    Calibration(#[from] estimation::diagnosis::CalibrationError),
    /// The plant interface over the recording.
    #[error(transparent)]
    Feed(#[from] super::feed::FeedError),
    /// The diagnosis bank over a recording.
    #[error(transparent)]
    Bank(#[from] super::diagnosis::BankRunError),
}

fn load_inputs(options: &AnalyzeOptions) -> Result<(Model, GainsFile), AnalyzeError> {
    let model = Model::load(&options.model).map_err(|source| AnalyzeError::Model {
        path: options.model.clone(),
        source,
    })?;
    let text = std::fs::read_to_string(&options.gains).map_err(|e| AnalyzeError::Gains {
        path: options.gains.clone(),
        detail: e.to_string(),
    })?;
    let origin = options.gains.display().to_string();
    let gains = GainsFile::load_for(&text, &origin, &model).map_err(|e| AnalyzeError::Gains {
        path: options.gains.clone(),
        detail: e.to_string(),
    })?;
    Ok((model, gains))
}

/// Runs the engine over `recording`, calling `each` with every sample and its result.
fn run_engine(
    engine: &mut Engine,
    feed: &mut PlantFeed<'_>,
    recording: &Recording,
    mut each: impl FnMut(&RecordedSample, &PlantFeed<'_>, &EngineStep) -> Result<(), AnalyzeError>,
) -> Result<(), AnalyzeError> {
    let ts = recording.sample_time_s;
    for s in &recording.samples {
        feed.load(s);
        let step = engine.step(&feed.u, &feed.y, &feed.premises, TickInputs::Fresh, ts);
        each(s, feed, step)?;
    }
    Ok(())
}

/// The fault-free `σ` of each `f̂_j` on a calibration recording (the thresholds are not used
/// there), for [`AlarmConfig::from_noise`]: the MAD of the estimates after
/// [`AnalyzeOptions::settling_s`], and at least the largest excursion × 1.25 / 6.
///
/// # Errors
/// [`AnalyzeError`].
pub fn calibration_sigma(
    model: &Model,
    gains: &GainsFile,
    recording: &Recording,
    options: &AnalyzeOptions,
) -> Result<Vec<f64>, AnalyzeError> {
    calibration_sigma_on(&plant_of(options, model)?, model, gains, recording, options)
}

/// [`calibration_sigma`] on the plant interface `plant` already loaded.
fn calibration_sigma_on(
    plant: &PlantInterface,
    model: &Model,
    gains: &GainsFile,
    recording: &Recording,
    options: &AnalyzeOptions,
) -> Result<Vec<f64>, AnalyzeError> {
    let mut feed = PlantFeed::new(plant)?;
    let settling_s = options.settling_s;
    let l_f = model.faults.len();
    let config = EngineConfig {
        compensation: plant.compensation(),
        alarms: vec![
            AlarmConfig::from_noise(1.0, 100.0)
                .map_err(|e| AnalyzeError::Options(e.to_string()))?;
            l_f
        ],
        residual_bound: Vec::new(),
        applied: AppliedCommand::Raw,
        fault_filter_s: options.fault_filter_s,
        alarm_startup_samples: (ALARM_STARTUP_S / recording.sample_time_s).round() as u64,
    };
    let mut engine = Engine::new(model, gains, config)?;
    let skip = (settling_s / recording.sample_time_s).ceil() as usize;
    let recording = &recording;
    let mut series = vec![Vec::with_capacity(recording.samples.len()); l_f];
    let mut k = 0;
    run_engine(&mut engine, &mut feed, recording, |_, _, step| {
        if k >= skip && step.observer_ok {
            for (s, f) in series.iter_mut().zip(&step.fault) {
                s.push(*f);
            }
        }
        k += 1;
        Ok(())
    })?;
    // The thresholds must hold over the whole fault-free run, not only for its Gaussian
    // core: the MAD ignores the excursions at gusts and region switches, which are what
    // raises a false alarm. So the σ behind the thresholds is at least the largest
    // excursion / (6 / 1.25): the raise threshold then clears the worst fault-free
    // excursion by 25 %.
    series
        .iter()
        .enumerate()
        .map(|(j, s)| {
            let noise = estimate_noise(s).ok_or_else(|| {
                AnalyzeError::Options(format!(
                    "calibration: no valid estimate of fault channel {j} after {settling_s} s"
                ))
            })?;
            let peak = s
                .iter()
                .fold(0.0_f64, |m, v| m.max((v - noise.median).abs()));
            Ok(noise.sigma.max(PEAK_MARGIN * peak / RAISE_SIGMAS))
        })
        .collect()
}

/// Alarms are not evaluated during the first seconds of a run: the observer starts from
/// `z = 0` (slowest error mode of the shipped design 0.9 s), the fault filter from its first
/// estimate, and the simulated plant from an approximate operating point. The calibration skips
/// the same time ([`AnalyzeOptions::settling_s`] there).
const ALARM_STARTUP_S: f64 = 10.0;

/// Margin of the raise threshold over the largest fault-free excursion of the calibration.
const PEAK_MARGIN: f64 = 1.25;

/// Runs the analysis (see the crate's README section on `fdid analyze`): loads the model,
/// the gains and the recordings named in `options`, then [`analyze_recording`].
///
/// # Errors
/// [`AnalyzeError`] naming the file or option.
pub fn analyze(options: &AnalyzeOptions) -> Result<AnalyzeReport, AnalyzeError> {
    let started = std::time::Instant::now();
    let (model, gains) = load_inputs(options)?;
    let plant = plant_of(options, &model)?;
    let settings = options
        .config
        .as_deref()
        .map(|c| Settings::load(c, &plant))
        .transpose()?;
    let load_s = started.elapsed().as_secs_f64();
    let l_f = model.faults.len();
    let calibrations = options
        .calibration
        .iter()
        .map(|p| Recording::load(p))
        .collect::<Result<Vec<_>, _>>()?;
    let configured_sigma = settings.as_ref().map(|s| s.config.alarms.sigma.clone());
    let sigma = match (
        calibrations.first(),
        &options.alarm_sigma,
        &configured_sigma,
    ) {
        (Some(calibration), _, _) => {
            calibration_sigma_on(&plant, &model, &gains, calibration, options)?
        }
        (None, Some(s), _) | (None, None, Some(s)) if s.len() == l_f => s.clone(),
        (None, Some(s), _) | (None, None, Some(s)) => {
            return Err(AnalyzeError::Options(format!(
                "{} alarm σ values for {l_f} fault channels",
                s.len()
            )));
        }
        (None, None, None) => {
            return Err(AnalyzeError::Options(
                "the alarm thresholds need the fault-free noise level: give a configuration \
                 with [alarms] sigma (--config), a fault-free recording (--calibrate) or σ per \
                 channel (--alarm-sigma)"
                    .to_owned(),
            ));
        }
    };
    let recording = Recording::load(&options.input)?;
    let read_s = started.elapsed().as_secs_f64() - load_s;
    let ts = recording.sample_time_s;
    if let Some(s) = &settings {
        let configured = s.config.engine.sample_time_ms as f64 * 1e-3;
        if (configured - ts).abs() > 1e-6 * ts.max(configured) {
            return Err(s
                .config
                .error(
                    "engine.sample_time_ms",
                    format!(
                        "{} ms, but the recording {} is sampled every {:.3} ms",
                        s.config.engine.sample_time_ms,
                        options.input.display(),
                        ts * 1e3
                    ),
                )
                .into());
        }
    }
    let quantum = settings
        .as_ref()
        .map_or([0.0; SENSOR_COUNT], |s| s.sensor_quantum);
    let section = settings.as_ref().and_then(|s| s.config.diagnosis.clone());
    let (diagnosis, calibrated) = if calibrations.is_empty() {
        (section.map(|d| d.bank_config(ts, quantum)), None)
    } else {
        let (constants, warm_up_s, clear_after_s) = match &section {
            Some(d) => (d.constants(ts), d.warm_up_s, d.clear_after_s),
            None => (
                estimation::diagnosis::PlantConstants {
                    sample_time_s: ts,
                    ..estimation::diagnosis::PlantConstants::benchmark()
                },
                1.0,
                3.0,
            ),
        };
        let config = super::diagnosis::calibrate(
            constants,
            &plant,
            &calibrations,
            quantum,
            warm_up_s,
            clear_after_s,
        )?;
        let text = crate::config::DiagnosisSection::to_toml(&config);
        (Some(config), Some(text))
    };
    let options = AnalyzeOptions {
        diagnosis,
        ..options.clone()
    };
    let mut report = analyze_recording_on(&plant, &model, &gains, &recording, sigma, &options)?;
    report.load_s = load_s;
    report.read_s = read_s;
    if let Some(d) = report.diagnosis.as_mut() {
        d.calibrated = calibrated;
    }
    Ok(report)
}

/// The diagnosis bank of the daemon configuration at `path` (its `[diagnosis]` section with
/// the sensors' resolutions from its DBC) at `sample_time_s`; `None` when it has no
/// `[diagnosis]`.
///
/// # Errors
/// The configuration or its DBC cannot be read.
pub fn diagnosis_of_config(
    path: &std::path::Path,
    sample_time_s: f64,
) -> Result<Option<DiagnosisConfig>, AnalyzeError> {
    let plant = plant_of_config(path)?;
    let settings = Settings::load(path, &plant)?;
    Ok(settings
        .config
        .diagnosis
        .as_ref()
        .map(|d| d.bank_config(sample_time_s, settings.sensor_quantum)))
}

/// What `fdid analyze` takes from a daemon configuration.
struct Settings {
    config: crate::config::Config,
    /// The DBC resolution of each sensor's input signal.
    sensor_quantum: [f64; SENSOR_COUNT],
}

impl Settings {
    fn load(path: &std::path::Path, plant: &PlantInterface) -> Result<Self, AnalyzeError> {
        let config = crate::config::Config::load(path)?;
        let dbc_path = &config.files.dbc;
        let dbc = fdid_dbc::Dbc::load(dbc_path).map_err(|e| AnalyzeError::Dbc {
            path: dbc_path.clone(),
            detail: e.to_string(),
        })?;
        let mut sensor_quantum = [0.0; SENSOR_COUNT];
        let inputs = config.bound(
            "inputs",
            plant.inputs.iter().map(crate::plant::BusQuantity::pair),
        )?;
        let sensors = plant.bank.as_ref().map(|b| b.sensors);
        for (k, slot) in sensor_quantum.iter_mut().enumerate() {
            // The bank's sensor k is the plant's input `name`, on its bound signal.
            let input = sensors.and_then(|s| s.get(k).copied());
            let Some((name, r)) = input.and_then(|i| inputs.get(i)) else {
                return Err(AnalyzeError::Options(format!(
                    "the plant interface {} binds no diagnosis sensor `{}`",
                    plant.origin,
                    SENSOR_NAMES.get(k).copied().unwrap_or_default()
                )));
            };
            let key = format!("inputs.{name}");
            let signal = dbc.message(&r.message).and_then(|message| {
                let index = message.signal_index(&r.signal)?;
                message.signals().get(index)
            });
            let Some(signal) = signal else {
                return Err(config
                    .error(&key, format!("no such signal in {}", dbc_path.display()))
                    .into());
            };
            *slot = signal.step();
        }
        Ok(Self {
            config,
            sensor_quantum,
        })
    }
}

/// The analysis of a recording already in memory, with the alarm thresholds from `sigma` (one
/// per fault channel, see [`calibration_sigma`]); writes [`AnalyzeOptions::out`] if given
/// (the other paths of `options` are not used).
///
/// # Errors
/// [`AnalyzeError`].
pub fn analyze_recording(
    model: &Model,
    gains: &GainsFile,
    recording: &Recording,
    sigma: Vec<f64>,
    options: &AnalyzeOptions,
) -> Result<AnalyzeReport, AnalyzeError> {
    let plant = plant_of(options, model)?;
    analyze_recording_on(&plant, model, gains, recording, sigma, options)
}

/// [`analyze_recording`] on the plant interface `plant` already loaded.
#[allow(clippy::too_many_lines)]
fn analyze_recording_on(
    plant: &PlantInterface,
    model: &Model,
    gains: &GainsFile,
    recording: &Recording,
    sigma: Vec<f64>,
    options: &AnalyzeOptions,
) -> Result<AnalyzeReport, AnalyzeError> {
    let mut feed = if options.diagnosis.is_some() {
        PlantFeed::with_bank(plant)?
    } else {
        PlantFeed::new(plant)?
    };
    let l_f = model.faults.len();
    if sigma.len() != l_f {
        return Err(AnalyzeError::Options(format!(
            "the model has {l_f} fault channels and {} σ values were given",
            sigma.len()
        )));
    }
    let rate = 1.0 / recording.sample_time_s;
    let alarms: Vec<AlarmConfig> = sigma
        .iter()
        .map(|&s| AlarmConfig::from_noise(s, rate))
        .collect::<Result<_, _>>()
        .map_err(|e| AnalyzeError::Options(format!("alarm thresholds: {e}")))?;
    // The compensated commands are those the daemon sends by default
    // (`compensation.engage = "while_diagnosed"`), engaged here by the channels' alarms; the
    // bank, which runs after the engine here, does not engage them.
    let mut compensation = plant.compensation();
    compensation.engagement = estimation::runtime::compensation::Engagement::WhileDiagnosed;
    let config = EngineConfig {
        compensation,
        alarms: alarms.clone(),
        residual_bound: Vec::new(),
        applied: AppliedCommand::Raw,
        fault_filter_s: options.fault_filter_s,
        alarm_startup_samples: (ALARM_STARTUP_S / recording.sample_time_s).round() as u64,
    };
    let mut engine = Engine::new(model, gains, config)?;
    let fault_names = engine.observer().fault_names().to_vec();
    let state_names = engine.observer().state_names().to_vec();

    let mut writer = match &options.out {
        Some(path) => {
            let mut metadata = BTreeMap::new();
            metadata.insert("input".to_owned(), options.input.display().to_string());
            metadata.insert("model".to_owned(), options.model.display().to_string());
            metadata.insert("gains".to_owned(), options.gains.display().to_string());
            metadata.insert("alarm_sigma".to_owned(), format!("{sigma:?}"));
            // What `fdid report` needs beside the file: the channels' targets (for the truth)
            // and the configuration (the bank's warm-up).
            let targets: Vec<&str> = plant.faults.iter().map(|f| f.target.as_str()).collect();
            metadata.insert("fault_targets".to_owned(), targets.join(","));
            if let Some(config) = &options.config {
                metadata.insert("config".to_owned(), config.display().to_string());
            }
            Some(EstimatesWriter::create(
                path,
                &state_names,
                &fault_names,
                options.diagnosis.is_some(),
                metadata,
            )?)
        }
        None => None,
    };

    let n = recording.samples.len();
    let mut truth = vec![Vec::with_capacity(n); l_f];
    let mut active = vec![Vec::with_capacity(n); l_f];
    let mut estimate = vec![Vec::with_capacity(n); l_f];
    let mut alarm = vec![Vec::with_capacity(n); l_f];
    let mut bank = options
        .diagnosis
        .clone()
        .map(DiagnosisBank::new)
        .transpose()?;
    let mut diagnosis_series = DiagnosisSeries::with_capacity(if bank.is_some() { n } else { 0 });
    let mut bank_s = 0.0;
    let mut refused = 0;
    let mut reasons = [0_usize; HealthIssue::ALL.len()];
    let mut engine_s = 0.0;
    let mut write_s = 0.0;
    // Per fault channel, the recording's faults on its target.
    let channel_faults: Vec<Vec<usize>> = (0..l_f)
        .map(|j| {
            let target = plant.faults.get(j).map_or("", |f| f.target.as_str());
            recording
                .faults
                .iter()
                .enumerate()
                .filter(|(_, f)| f.target == target)
                .map(|(i, _)| i)
                .collect()
        })
        .collect();
    let started = std::time::Instant::now();
    run_engine(&mut engine, &mut feed, recording, |s, feed, step| {
        if !step.observer_ok {
            refused += 1;
        }
        for (count, issue) in reasons.iter_mut().zip(HealthIssue::ALL) {
            if step.pass_through.contains(issue) {
                *count += 1;
            }
        }
        for (j, of_channel) in channel_faults.iter().enumerate() {
            let (value, on) = of_channel
                .iter()
                .filter_map(|&i| s.faults.get(i))
                .fold((0.0, false), |(v, a), f| {
                    (v + if f.active { f.magnitude } else { 0.0 }, a || f.active)
                });
            push(&mut truth, j, value);
            push(&mut active, j, on);
            push(
                &mut estimate,
                j,
                step.fault.get(j).copied().unwrap_or(f64::NAN),
            );
            push(&mut alarm, j, step.alarms.get(j).is_some_and(|a| a.active));
        }
        if let Some(bank) = bank.as_mut() {
            let t0 = std::time::Instant::now();
            if let Some(sample) = feed.bank_sample() {
                diagnosis_series.push(bank.step(&sample));
            }
            bank_s += t0.elapsed().as_secs_f64();
        }
        if let Some(w) = writer.as_mut() {
            let t0 = std::time::Instant::now();
            w.write_step(s.log_time_ns, step)?;
            if let Some(bank) = bank.as_ref() {
                w.write_diagnosis(s.log_time_ns, bank)?;
            }
            write_s += t0.elapsed().as_secs_f64();
        }
        Ok(())
    })?;
    engine_s += started.elapsed().as_secs_f64() - write_s - bank_s;
    if let Some(w) = writer {
        let t0 = std::time::Instant::now();
        w.finish()?;
        write_s += t0.elapsed().as_secs_f64();
    }
    let scores = recording.has_truth.then(|| {
        (0..l_f)
            .map(|j| {
                score_channel(
                    &ChannelSeries {
                        truth: &truth[j],
                        active: &active[j],
                        estimate: &estimate[j],
                        alarm: &alarm[j],
                    },
                    recording.sample_time_s,
                    options.settling_s,
                )
            })
            .collect()
    });
    diagnosis_series.bank_s = bank_s;
    let diagnosis = options.diagnosis.clone().map(|config| DiagnosisReport {
        config,
        score: recording
            .has_truth
            .then(|| super::diagnosis::score(recording, &diagnosis_series)),
        alarmed_samples: diagnosis_series.faulty.iter().filter(|&&f| f != 0).count(),
        bank_s,
        calibrated: None,
    });
    Ok(AnalyzeReport {
        samples: n,
        sample_time_s: recording.sample_time_s,
        fault_names,
        alarm_sigma: sigma,
        alarms,
        refused,
        pass_through: HealthIssue::ALL
            .iter()
            .zip(reasons)
            .filter(|(_, c)| *c > 0)
            .map(|(i, c)| (format!("{i:?}"), c))
            .collect(),
        scores,
        diagnosis,
        engine_s,
        load_s: 0.0,
        read_s: 0.0,
        write_s,
    })
}

fn push<T>(series: &mut [Vec<T>], j: usize, value: T) {
    if let Some(s) = series.get_mut(j) {
        s.push(value);
    }
}
