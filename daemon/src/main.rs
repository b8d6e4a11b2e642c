//! `fdid`: the fault-monitoring daemon's command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use fdid::analyze::run::{AnalyzeOptions, AnalyzeReport, analyze};
use fdid::config::Config;
use fdid::mcap_log::{LogConfig, McapLog};
use fdid::run::logged::LoggedEvents;
use fdid::run::{Core, IoTiming, Setup, serve};
use fdid::service::Service;

#[derive(Parser)]
#[command(
    name = "fdid",
    version,
    about = "Wind-turbine fault monitoring: fuzzy unknown-input observer, compensation, alarms"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
#[allow(clippy::large_enum_variant)] // parsed once at start; boxing would only obscure clap's fields
enum Command {
    /// See the daemon at work, no CAN interface needed: the virtual turbine (plant, sensors,
    /// faults, baseline controller) and the daemon in one process, exchanging their frames as
    /// on a bus; the alarms as they rise and clear, then the score. Writes the setup, the
    /// daemon's MCAP log, the turbine's recording and the report under --out. Ctrl-C ends it
    /// cleanly. With --iface, the same over a CAN interface.
    Demo {
        /// A built-in scenario (benchmark, thesis, fault-free, drivetrain-stochastic) or a
        /// scenario TOML file.
        #[arg(long, default_value = "benchmark", value_name = "NAME|FILE")]
        scenario: String,
        /// Seed of every random stream (overrides the scenario's).
        #[arg(long, value_name = "N")]
        seed: Option<u64>,
        /// Simulated duration [s] (overrides the scenario's; later faults are dropped).
        #[arg(long, value_name = "SECONDS")]
        duration: Option<f64>,
        /// Folder for the setup, the logs and the recording.
        #[arg(long, value_name = "DIR", default_value = "fdid-demo")]
        out: PathBuf,
        /// Turbine seconds per wall-clock second (default: as fast as it runs).
        #[arg(long, value_name = "FACTOR", conflicts_with = "realtime")]
        speed: Option<f64>,
        /// At the turbine's own pace (the same as --speed 1).
        #[arg(long)]
        realtime: bool,
        /// Run over this CAN interface (vcan0, can0) instead of in process: the daemon's loop
        /// of `fdid run` and the turbine exchange their frames through the kernel.
        #[arg(long, value_name = "IFACE")]
        iface: Option<String>,
    },
    /// Run the daemon on the CAN bus: read the turbine's frames, estimate, compensate, raise
    /// alarms, send the results, log everything to MCAP. Ends cleanly on SIGTERM or SIGINT.
    Run {
        /// The configuration file (TOML; every key: examples/fdid.toml).
        #[arg(long, value_name = "FILE")]
        config: PathBuf,
    },
    /// One self-contained HTML page with plots (and an SVG of each beside it) from the daemon's
    /// MCAP log or `fdid analyze`'s estimates file: the alarm timeline, fault estimates against
    /// their thresholds and truth, residuals, compensated and corrected signals, counters, and
    /// with the truth the score.
    Report {
        /// The daemon's log (the folder of its .mcap files, or one of them), or the estimates
        /// file of `fdid analyze --out`.
        #[arg(long, value_name = "FOLDER|FILE")]
        log: PathBuf,
        /// The synth recording of the same run, for the truth and the score (default for an
        /// estimates file: the recording it names, if it is still there).
        #[arg(long, value_name = "FILE")]
        recording: Option<PathBuf>,
        /// The daemon configuration, for the thresholds (default: the one the log names).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// The HTML file to write (default: report.html beside the log's folder).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Validate a configuration and the files it names (DBC, model, gains, plant) without touching
    /// the bus.
    Check {
        /// The configuration file.
        #[arg(long, value_name = "FILE")]
        config: PathBuf,
    },
    /// Run the estimation engine over a synth recording and write its estimates; with the
    /// truth in the recording, print a score per fault. Or re-run the daemon on its own MCAP
    /// log (the frames it received) with the configuration's gains and thresholds.
    Analyze {
        /// The recording (MCAP written by `synth generate`), or a daemon's log: one of its
        /// .mcap files or their folder (re-run with --config; --out is then the folder of the
        /// re-run's log).
        #[arg(long, value_name = "FILE|FOLDER")]
        input: PathBuf,
        /// The T-S model file.
        #[arg(
            long,
            value_name = "FILE",
            default_value = "examples/turbine-ts-model.toml"
        )]
        model: PathBuf,
        /// The gains file (written by fdid-design for that model).
        #[arg(
            long,
            value_name = "FILE",
            default_value = "examples/turbine-gains.toml"
        )]
        gains: PathBuf,
        /// The plant interface: the recording's quantities bound to the model's inputs,
        /// outputs, premises and fault channels (default: the configuration's [files] plant,
        /// else the built-in benchmark turbine, examples/turbine-plant.toml).
        #[arg(long, value_name = "FILE")]
        plant: Option<PathBuf>,
        /// Where to write the estimates (MCAP); omitted: score only.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// The daemon configuration: its [alarms] σ and [diagnosis] section are the
        /// thresholds used unless --calibrate or --alarm-sigma replace them, its DBC gives the
        /// sensors' resolutions.
        #[arg(long, value_name = "FILE", default_value = "examples/fdid.toml")]
        config: PathBuf,
        /// A fault-free recording that sets the thresholds instead: 6σ of each fault estimate
        /// (from the first) and the diagnosis bank's σ per residual (from all); repeat for
        /// several runs. The new [alarms] and [diagnosis] sections are printed.
        #[arg(long, value_name = "FILE", conflicts_with = "alarm_sigma")]
        calibrate: Vec<PathBuf>,
        /// The fault-free σ of each fault estimate instead, comma-separated (channel units).
        #[arg(long, value_name = "S1,S2", value_delimiter = ',')]
        alarm_sigma: Option<Vec<f64>>,
        /// Time after a fault's onset skipped by the RMS inside its window [s].
        #[arg(long, value_name = "SECONDS", default_value_t = 10.0)]
        settling: f64,
        /// Time constant of the low-pass on the fault estimates used by the compensation and
        /// the alarms [s]; 0: the raw estimates.
        #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
        fault_filter: f64,
        /// Also write the diagnosis score as JSON to this file (`faults`, `false_alarms`).
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo {
            scenario,
            seed,
            duration,
            out,
            speed,
            realtime,
            iface,
        } => run_demo(
            &scenario,
            seed,
            duration,
            out,
            if realtime { Some(1.0) } else { speed },
            iface,
        ),
        Command::Run { config } => run_daemon(&config),
        Command::Check { config } => check(&config),
        Command::Report {
            log,
            recording,
            config,
            out,
        } => {
            let out = out.unwrap_or_else(|| fdid::report::default_out(&log));
            run_report(&fdid::report::ReportOptions {
                log,
                recording,
                config,
                out,
            })
        }
        Command::Analyze {
            input,
            model,
            gains,
            plant,
            out,
            config,
            calibrate,
            alarm_sigma,
            settling,
            fault_filter,
            json,
        } => {
            if fdid::analyze::daemon_log::is_daemon_log(&input) {
                if !calibrate.is_empty()
                    || alarm_sigma.is_some()
                    || json.is_some()
                    || plant.is_some()
                {
                    eprintln!(
                        "fdid: {} is a daemon log: it is re-run with the configuration's files \
                         and thresholds (--config); --calibrate, --alarm-sigma, --plant and \
                         --json are for synth recordings",
                        input.display()
                    );
                    return ExitCode::FAILURE;
                }
                run_replay(&fdid::analyze::daemon_log::ReplayOptions {
                    input,
                    config,
                    out_dir: out,
                })
            } else {
                run_analyze(
                    &AnalyzeOptions {
                        input,
                        model,
                        gains,
                        plant,
                        out,
                        config: Some(config),
                        calibration: calibrate,
                        alarm_sigma,
                        diagnosis: None,
                        settling_s: settling,
                        fault_filter_s: (fault_filter > 0.0).then_some(fault_filter),
                    },
                    json.as_deref(),
                )
            }
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fdid: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run_demo(
    scenario: &str,
    seed: Option<u64>,
    duration: Option<f64>,
    out: PathBuf,
    speed: Option<f64>,
    iface: Option<String>,
) -> anyhow::Result<()> {
    use std::io::{IsTerminal as _, Write as _};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    use fdid::demo::{DemoNotice, DemoOptions};

    // The daemon's log lines (its alarms among them) stay in its MCAP log; the terminal gets
    // the timeline below, and RUST_LOG=info shows the lines too.
    fdid::logging::init(tracing::level_filters::LevelFilter::OFF)?;
    let mut scenario = synth::scenario::builtin::resolve(scenario)
        .with_context(|| format!("scenario {scenario}"))?;
    if let Some(seed) = seed {
        scenario.seed = seed;
    }
    if let Some(duration) = duration {
        anyhow::ensure!(
            duration.is_finite() && duration > 0.0,
            "--duration must be a positive number of seconds, got {duration}"
        );
        scenario.truncate(duration);
    }
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let cancel = Arc::clone(&cancel);
        ctrlc::set_handler(move || cancel.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    let pace = speed.map_or("as fast as it runs".to_owned(), |s| {
        format!("at {s}× real time")
    });
    let how = match &iface {
        None => "in one process (the frames, DBC, tick assembly, engine, diagnosis bank and MCAP \
                 log of `fdid run`)"
            .to_owned(),
        Some(i) => format!(
            "over {i} (the daemon's loop of `fdid run` and the turbine, each on its own socket)"
        ),
    };
    println!(
        "fdid demo: scenario {} ({} s, seed {}), the virtual turbine and the daemon {how}, \
         {pace}; Ctrl-C ends it",
        scenario.name, scenario.duration_s, scenario.seed
    );
    if scenario.faults.is_empty() {
        println!("faults injected: none");
    } else {
        println!("faults injected:");
        let width = scenario
            .faults
            .iter()
            .map(|f| f.name.len())
            .max()
            .unwrap_or(0);
        for f in &scenario.faults {
            let label = synth::output::FaultLabel::of(&f.kind);
            println!(
                "  {:<width$}  {:>7.1}–{:<7.1} s  {} on {}",
                f.name, f.window.start_s, f.window.end_s, label.kind, label.target
            );
        }
    }
    println!("alarms (diagnosis: component isolated as faulty; observer: fault channel):");
    let terminal = std::io::stdout().is_terminal();
    let mut progress_shown = false;
    let mut next_tenth = 1;
    let options = DemoOptions {
        scenario,
        out_dir: out,
        speed,
        drop_frame_every: None,
        iface,
    };
    let outcome = fdid::demo::run(&options, &cancel, |n| match n {
        DemoNotice::Progress {
            simulated_s,
            total_s,
            wall_s,
        } => {
            let share = if *total_s > 0.0 {
                simulated_s / total_s
            } else {
                1.0
            };
            let line = format!(
                "  … t = {simulated_s:7.1} s of {total_s:.0} s ({:3.0} %), {:.1}× real time",
                100.0 * share,
                simulated_s / wall_s.max(1e-9)
            );
            if terminal {
                print!("\r{line}\x1b[K");
                let _ = std::io::stdout().flush();
                progress_shown = true;
            } else if share * 10.0 >= f64::from(next_tenth) {
                println!("{line}");
                while share * 10.0 >= f64::from(next_tenth) {
                    next_tenth += 1;
                }
            }
        }
        DemoNotice::Alarm(change) => {
            if progress_shown {
                print!("\r\x1b[K");
                progress_shown = false;
            }
            println!("{}", fdid::run::timeline::format_change(change));
        }
    })
    .context("fdid demo")?;
    if progress_shown {
        println!();
    }
    let live = &outcome.live;
    let c = &outcome.counters;
    if live.interrupted {
        println!(
            "interrupted at t = {:.1} s: the log and the recording are finished up to there",
            live.samples as f64 * options.scenario.sample_time_s
        );
    }
    println!(
        "ran {} samples in {:.1} s: {} steps, {} stale, {} frames received by the daemon ({} \
         malformed); the turbine applied the daemon's commands to {} samples and read a \
         substitute in {}; {} reply timeouts",
        live.samples,
        outcome.wall_s,
        c.steps,
        c.stale_ticks,
        c.frames_in,
        c.malformed,
        live.daemon_commands_applied,
        live.substituted_samples,
        live.reply_timeouts
    );
    println!(
        "daemon log: {} ({} records{})",
        outcome
            .log
            .files
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        outcome.log.written,
        if outcome.log.is_complete() {
            String::new()
        } else {
            format!(", {} dropped", outcome.log.dropped)
        }
    );
    println!("turbine recording: {}", outcome.recording.display());
    println!(
        "setup: {} (the same daemon on a bus: fdid run --config {})",
        outcome.config.display(),
        outcome.config.display()
    );
    // The score: the analysis of the turbine's recording (with the truth) by the same engine
    // and bank, as `fdid analyze` would give it.
    let setup_dir = outcome
        .config
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let analyze_options = AnalyzeOptions {
        input: outcome.recording.clone(),
        model: setup_dir.join("turbine-ts-model.toml"),
        gains: setup_dir.join("turbine-gains.toml"),
        plant: None,
        out: None,
        config: Some(outcome.config.clone()),
        calibration: Vec::new(),
        alarm_sigma: None,
        diagnosis: None,
        settling_s: 10.0,
        fault_filter_s: Some(1.0),
    };
    println!(
        "score (fdid analyze --input {} --config {}):",
        outcome.recording.display(),
        outcome.config.display()
    );
    let started = std::time::Instant::now();
    let report = analyze(&analyze_options)
        .with_context(|| format!("scoring {}", outcome.recording.display()))?;
    print_report(&analyze_options, &report, started.elapsed().as_secs_f64());
    print_diagnosis(&report);
    let log_dir = outcome
        .log
        .files
        .first()
        .and_then(|f| f.parent())
        .map_or_else(|| options.out_dir.join("log"), Path::to_path_buf);
    run_report(&fdid::report::ReportOptions {
        log: log_dir,
        recording: Some(outcome.recording.clone()),
        config: Some(outcome.config.clone()),
        out: options.out_dir.join("report.html"),
    })
}

/// `fdid report`, and the demo's last step.
fn run_report(options: &fdid::report::ReportOptions) -> anyhow::Result<()> {
    let outcome = fdid::report::generate(options)
        .with_context(|| format!("the report of {}", options.log.display()))?;
    println!(
        "report: {} ({} figures, {} series, {} timeline lanes, {} samples, in {:.2} s; the \
         figures as SVG in {})",
        outcome.html.display(),
        outcome.figures.len(),
        outcome.series,
        outcome.lanes,
        outcome.samples,
        outcome.wall_s,
        outcome
            .figures
            .first()
            .and_then(|f| f.parent())
            .map_or_else(String::new, |d| d.display().to_string())
    );
    Ok(())
}

/// Loads and checks everything `fdid run` would use.
fn load(config: &Path) -> anyhow::Result<Setup> {
    let config = Config::load(config)?;
    Ok(Setup::load(config)?)
}

fn check(path: &Path) -> anyhow::Result<()> {
    let setup = load(path)?;
    let c = setup.config.clone();
    let plant = format!("{} ({})", setup.plant.name, setup.plant.origin);
    let inputs: std::collections::BTreeSet<String> = setup
        .inputs
        .iter()
        .map(|(_, r)| r.message.clone())
        .collect();
    let outputs: std::collections::BTreeSet<String> = setup
        .outputs
        .iter()
        .map(|(_, r)| r.message.clone())
        .collect();
    let core = Core::new(setup)?;
    println!(
        "{}: ok. Plant {plant}, interface {}, {} input messages ({}), {} output messages, \
         sample time {} ms, log in {}",
        path.display(),
        c.bus.interface,
        inputs.len(),
        inputs.into_iter().collect::<Vec<_>>().join(", "),
        outputs.len(),
        c.engine.sample_time_ms,
        c.log.dir.display()
    );
    drop(core);
    Ok(())
}

/// Opens the configured SocketCAN interface (again after a failure).
fn run_daemon(path: &Path) -> anyhow::Result<()> {
    let destination = fdid::logging::init(tracing::level_filters::LevelFilter::INFO)?;
    let service = Service::from_env();
    let setup = load(path)?;
    let c = setup.config.clone();
    let mut core = Core::new(setup)?;
    let n_states = core.state_names().len();
    std::fs::create_dir_all(&c.log.dir)
        .with_context(|| format!("log folder {}", c.log.dir.display()))?;
    let topics = fdid::run::logged::topics_of(&core);
    let mut metadata = std::collections::BTreeMap::new();
    metadata.insert("config".to_owned(), c.path.display().to_string());
    metadata.insert("dbc".to_owned(), c.files.dbc.display().to_string());
    metadata.insert("model".to_owned(), c.files.model.display().to_string());
    metadata.insert("gains".to_owned(), c.files.gains.display().to_string());
    let (log, sender) = McapLog::start(
        LogConfig::of(&c.log, "fdid"),
        &c.bus.interface,
        &topics,
        metadata,
    )?;
    let mut events = LoggedEvents::new(sender, log.topic_ids().to_vec(), service.clone(), n_states)
        .with_residuals(c.log.residuals);
    let mut connector = fdid::run::SocketConnector {
        interface: c.bus.interface.clone(),
        ids: core.input_ids(),
    };
    let timing = IoTiming::of(&c.bus);
    tracing::info!(
        "fdid {} on {} (logs to {destination:?}, MCAP in {})",
        env!("CARGO_PKG_VERSION"),
        c.bus.interface,
        c.log.dir.display()
    );
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("tokio runtime")?;
    let counters = runtime.block_on(async {
        let shutdown = async {
            let mut term =
                match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                    Ok(s) => s,
                    Err(e) => {
                        tracing::error!("SIGTERM handler: {e}");
                        return;
                    }
                };
            tokio::select! {
                _ = term.recv() => tracing::info!("SIGTERM: stopping"),
                _ = tokio::signal::ctrl_c() => tracing::info!("SIGINT: stopping"),
            }
        };
        // READY=1 comes from the loop: once the bus is open and the first step ran.
        serve(&mut core, &mut connector, timing, &mut events, shutdown).await
    });
    if let Err(e) = service.stopping() {
        tracing::warn!("STOPPING notification: {e}");
    }
    let summary = log.finish().context("finishing the MCAP log")?;
    let counters = counters?;
    let c = core.counters();
    tracing::info!(
        "stopped: {} frames received ({} malformed, {} unknown IDs, {} error frames), {} steps, \
         {} frames sent, {} dropped, {} reconnects; MCAP {} records in {} files, {} dropped",
        c.frames_in + c.malformed + c.unknown_ids + c.error_frames,
        c.malformed,
        c.unknown_ids,
        c.error_frames,
        c.steps,
        counters.sent,
        counters.dropped,
        counters.reconnects,
        summary.written,
        summary.files.len(),
        summary.dropped
    );
    Ok(())
}

/// `fdid analyze` on a daemon log: the re-run's counters, its alarm timeline and its log.
fn run_replay(options: &fdid::analyze::daemon_log::ReplayOptions) -> anyhow::Result<()> {
    let outcome = fdid::analyze::daemon_log::replay(options).with_context(|| {
        format!(
            "re-running the daemon on {} with {}",
            options.input.display(),
            options.config.display()
        )
    })?;
    let span_s = outcome
        .span_ns
        .map_or(0.0, |(a, b)| b.saturating_sub(a) as f64 * 1e-9);
    println!(
        "re-ran the daemon ({}) on {} file(s) of {}: {} received frames over {span_s:.1} s, {} \
         steps ({} by the clock: ticks cut at their deadline or a silent bus), in {:.1} s",
        options.config.display(),
        outcome.files.len(),
        options.input.display(),
        outcome.frames,
        outcome.counters.steps,
        outcome.clock_steps,
        outcome.wall_s
    );
    for path in &outcome.cut_off {
        println!(
            "  {} ends before its summary (cut off): read up to its last readable chunk",
            path.display()
        );
    }
    if outcome.clock_steps_not_taken > 0 {
        println!(
            "  {} of the log's clock steps were not taken with this configuration (another \
             tick deadline or input timeout)",
            outcome.clock_steps_not_taken
        );
    }
    let c = &outcome.counters;
    println!(
        "counters: {} stale ticks, {} malformed frames, {} unknown ids, {} counter jumps, {} \
         error frames, {} saturated outputs",
        c.stale_ticks, c.malformed, c.unknown_ids, c.counter_jumps, c.error_frames, c.saturated
    );
    if outcome.alarms.is_empty() {
        println!("alarms: none raised");
    } else {
        println!("alarms (diagnosis: component isolated as faulty; observer: fault channel):");
        for change in &outcome.alarms {
            println!("{}", fdid::run::timeline::format_change(change));
        }
    }
    if let Some(log) = &outcome.log {
        println!(
            "the re-run's log: {} ({} records)",
            log.files
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            log.written
        );
    }
    Ok(())
}

fn run_analyze(options: &AnalyzeOptions, json: Option<&Path>) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    let report =
        analyze(options).with_context(|| format!("analysis of {}", options.input.display()))?;
    print_report(options, &report, started.elapsed().as_secs_f64());
    print_diagnosis(&report);
    if let Some(path) = json {
        let score = report
            .diagnosis
            .as_ref()
            .and_then(|d| d.score.as_ref())
            .context("--json: the recording has no true faults to score the diagnosis against")?;
        let text = serde_json::to_string_pretty(score).context("encoding the score")?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
        println!("diagnosis score written to {}", path.display());
    }
    Ok(())
}

/// The diagnosis bank's part of the report: per injected fault and the false alarms.
fn print_diagnosis(r: &AnalyzeReport) {
    let Some(d) = &r.diagnosis else {
        println!("\ndiagnosis bank: not run (no [diagnosis] in the configuration)");
        return;
    };
    let simulated = r.samples as f64 * r.sample_time_s;
    println!(
        "\ndiagnosis bank: {} residuals, {} detectors, {:.3} s ({:.0}× real time); {} samples \
         with an alarm",
        estimation::diagnosis::RESIDUAL_COUNT,
        estimation::diagnosis::DETECTOR_COUNT,
        d.bank_s,
        simulated / d.bank_s.max(1e-9),
        d.alarmed_samples
    );
    if let Some(text) = &d.calibrated {
        println!("calibrated; for the configuration:\n\n{text}");
    }
    let Some(score) = &d.score else {
        return;
    };
    println!(
        "{:<30} {:<22} {:>8} {:>8} {:>7} {:>6} {:>7}  {:<40} {:<5} {:<12} {:>10} {:>7}",
        "fault",
        "target",
        "start s",
        "end s",
        "suspect",
        "delay",
        "delay s",
        "first alarm",
        "isol.",
        "class",
        "estimate",
        "clear s"
    );
    for f in &score.faults {
        let first = if f.first_alarm.is_empty() {
            "missed".to_owned()
        } else {
            f.first_alarm.join("+")
        };
        println!(
            "{:<30} {:<22} {:>8.1} {:>8.1} {:>7} {:>6} {:>7}  {:<40} {:<5} {:<12} {:>10} {:>7}",
            f.name,
            f.target,
            f.start_s,
            f.end_s,
            f.suspected_delay_samples
                .map_or_else(|| "—".to_owned(), |d| d.to_string()),
            f.delay_samples
                .map_or_else(|| "—".to_owned(), |d| d.to_string()),
            opt(f.delay_s),
            first,
            if f.isolated { "yes" } else { "no" },
            f.class.as_deref().unwrap_or("—"),
            match (f.estimate, f.damping_ratio) {
                // A pitch actuator's dynamics: ω_n [rad/s] / ζ.
                (Some(omega), Some(zeta)) => format!("{omega:.2}/{zeta:.2}"),
                (Some(v), None) => format!("{v:.4}"),
                (None, _) => "—".to_owned(),
            },
            opt(f.clearing_delay_s),
        );
        if !f.other_alarms.is_empty() {
            println!(
                "    also alarmed in the window: {}",
                f.other_alarms.join(", ")
            );
        }
    }
    println!(
        "suspect, delay: samples from the fault's start until its component is among the \
         candidates, and until an alarm names it"
    );
    if score.false_alarms.is_empty() {
        println!(
            "no false alarm (outside the windows and {} s after each; {} s for the drive \
             train's balance)",
            score.clear_allowance_s,
            fdid::analyze::diagnosis::BALANCE_CLEAR_ALLOWANCE_S
        );
    } else {
        let shown: Vec<String> = score
            .false_alarms
            .iter()
            .take(20)
            .map(|a| format!("{} at {:.2} s", a.alarm, a.start_s))
            .collect();
        println!(
            "{} false alarms (outside the windows and {} s after each; {} s for the drive \
             train's balance): {}",
            score.false_alarms.len(),
            score.clear_allowance_s,
            fdid::analyze::diagnosis::BALANCE_CLEAR_ALLOWANCE_S,
            shown.join(", ")
        );
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_owned(), |v| format!("{v:.2}"))
}

fn print_report(options: &AnalyzeOptions, r: &AnalyzeReport, wall_s: f64) {
    let simulated = r.samples as f64 * r.sample_time_s;
    println!(
        "{}: {} samples ({simulated:.1} s) in {wall_s:.2} s: model and gains {:.3} s, \
         reading {:.3} s, engine {:.3} s ({:.0}× real time), writing {:.3} s",
        options.input.display(),
        r.samples,
        r.load_s,
        r.read_s,
        r.engine_s,
        simulated / r.engine_s.max(1e-9),
        r.write_s,
    );
    for (j, name) in r.fault_names.iter().enumerate() {
        let (sigma, raise) = (
            r.alarm_sigma.get(j).copied().unwrap_or(f64::NAN),
            r.alarms.get(j).map_or(f64::NAN, |a| a.raise),
        );
        println!("  alarm {name}: fault-free σ {sigma:.4e}, raise at {raise:.4e}");
    }
    println!(
        "  observer refused {} samples; pass-through {}",
        r.refused,
        if r.pass_through.is_empty() {
            "never".to_owned()
        } else {
            r.pass_through
                .iter()
                .map(|(n, c)| format!("{n} {c}"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    );
    let Some(scores) = &r.scores else {
        println!("  no true faults in the recording: no score");
        return;
    };
    println!(
        "\n{:<42} {:>9} {:>9} {:>11} {:>11} {:>8} {:>8} {:>6} {:>8}",
        "fault channel / window",
        "start s",
        "end s",
        "RMS in",
        "RMS out",
        "rel. %",
        "detect s",
        "clear s",
        "false"
    );
    for (name, s) in r.fault_names.iter().zip(scores) {
        if s.windows.is_empty() {
            println!(
                "{:<42} {:>9} {:>9} {:>11} {:>11.4e} {:>8} {:>8} {:>6} {:>3} ({:.1} s)",
                name, "—", "—", "—", s.rms_outside, "—", "—", "—", s.false_alarms, s.false_alarm_s
            );
        }
        for w in &s.windows {
            println!(
                "{:<42} {:>9.1} {:>9.1} {:>11.4e} {:>11.4e} {:>8.2} {:>8} {:>6} {:>3} ({:.1} s)",
                name,
                w.start_s,
                w.end_s,
                w.rms_inside,
                s.rms_outside,
                100.0 * w.rms_inside / w.rms_fault,
                opt(w.detection_delay_s),
                opt(w.clearing_delay_s),
                s.false_alarms,
                s.false_alarm_s
            );
        }
    }
    for (name, s) in r.fault_names.iter().zip(scores) {
        if !s.false_alarm_starts_s.is_empty() {
            let shown: Vec<String> = s
                .false_alarm_starts_s
                .iter()
                .take(10)
                .map(|t| format!("{t:.1}"))
                .collect();
            println!("  false alarms of {name} at {} s", shown.join(", "));
        }
    }
    println!(
        "RMS in: of f̂ − f inside the window after {} s of settling; rel.: RMS in / RMS of the \
         fault there; false: alarm raises (and time) outside every window",
        options.settling_s
    );
}
