//! `synth`: the benchmark turbine simulator's command line.

use std::io::{BufWriter, IsTerminal as _, Write as _};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use clap::{Parser, Subcommand};
mod cli;

use synth::output::{CandumpRunWriter, CsvRunWriter, McapRunWriter, PendingFile, RunWriter};

/// The shipped DBC, the default of `--dbc`.
const SHIPPED_DBC: &str = include_str!("../../dbc/turbine.dbc");
use synth::run::{RunError, run_scenario};
use synth::scenario::{Scenario, builtin};
use synth::summary::RunSummary;

/// Simulator of the 4.8 MW benchmark wind turbine (Odgaard et al.; thesis chapter 7).
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate one run and write truth, sensors, commands and faults (MCAP, optionally CSV).
    Generate(GenerateArgs),
    /// Send a recording's input frames (MCAP run or candump log) onto a CAN interface with
    /// their original spacing, and report the timing error achieved.
    Replay(cli::replay::ReplayArgs),
    /// The plant and its controller live on a CAN interface at 100 Hz: a virtual turbine for
    /// the daemon (optionally in lockstep with it).
    Turbine(cli::turbine::TurbineArgs),
    /// List the built-in scenarios, or print one as TOML to start your own from.
    Scenarios {
        /// Print this built-in scenario's TOML.
        #[arg(long, value_name = "NAME")]
        show: Option<String>,
    },
}

#[derive(Debug, clap::Args)]
struct GenerateArgs {
    #[command(flatten)]
    scenario: cli::scenario::ScenarioArgs,
    /// MCAP output file [default: <scenario>.mcap].
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Also write the run as CSV to this file.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Also write the turbine's and controller's input frames as a candump log (for
    /// canplayer and `synth replay`), encoded with --dbc.
    #[arg(long, value_name = "FILE")]
    candump: Option<PathBuf>,
    /// The DBC of the candump frames [default: the shipped turbine.dbc].
    #[arg(long, value_name = "FILE", requires = "candump")]
    dbc: Option<PathBuf>,
    /// The interface name written in the candump log.
    #[arg(
        long,
        value_name = "IFACE",
        default_value = "vcan0",
        requires = "candump"
    )]
    candump_interface: String,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Generate(args) => generate(args),
        Command::Replay(args) => cli::replay::run(args),
        Command::Turbine(args) => cli::turbine::run(args),
        Command::Scenarios { show: Some(name) } => {
            let text = builtin::builtin_text(&name).with_context(|| {
                format!(
                    "no built-in scenario `{name}`; the built-ins are: {}",
                    builtin::BUILTIN_NAMES.join(", ")
                )
            })?;
            print!("{text}");
            Ok(())
        }
        Command::Scenarios { show: None } => {
            for name in builtin::BUILTIN_NAMES {
                let scenario = builtin::resolve(name)?;
                println!("{name:<24}{}", scenario.description);
            }
            Ok(())
        }
    }
}

fn generate(args: GenerateArgs) -> Result<()> {
    let scenario = args.scenario.resolve()?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}.mcap", scenario.name)));

    let cancel = Arc::new(AtomicBool::new(false));
    {
        let cancel = Arc::clone(&cancel);
        ctrlc::set_handler(move || cancel.store(true, Ordering::Relaxed))
            .context("cannot install the Ctrl-C handler")?;
    }

    let mut mcap = McapRunWriter::new(BufWriter::new(PendingFile::create(&out)?), &scenario)?;
    let mut csv = match &args.csv {
        Some(path) => Some(CsvRunWriter::new(
            BufWriter::new(PendingFile::create(path)?),
            &scenario,
        )?),
        None => None,
    };

    let mut candump = match &args.candump {
        Some(path) => {
            let (dbc, name) = match &args.dbc {
                Some(file) => (fdid_dbc::Dbc::load(file)?, file.display().to_string()),
                None => (
                    fdid_dbc::Dbc::parse(SHIPPED_DBC, "dbc/turbine.dbc")?,
                    "dbc/turbine.dbc".to_owned(),
                ),
            };
            Some(CandumpRunWriter::new(
                BufWriter::new(PendingFile::create(path)?),
                dbc,
                &name,
                &args.candump_interface,
            )?)
        }
        None => None,
    };

    let show_progress = !args.quiet && std::io::stderr().is_terminal();
    let mut progress = Progress::new(show_progress, scenario.sample_time_s);
    let started = Instant::now();
    let result = {
        let mut writers: Vec<&mut (dyn RunWriter + Send)> = vec![&mut mcap];
        if let Some(csv) = csv.as_mut() {
            writers.push(csv);
        }
        if let Some(candump) = candump.as_mut() {
            writers.push(candump);
        }
        run_scenario(&scenario, &mut writers, &cancel, |done, total| {
            progress.update(done, total)
        })
    };
    progress.clear();
    let summary = match result {
        Ok(summary) => summary,
        Err(RunError::Interrupted { at_s }) => {
            bail!("interrupted at {at_s:.1} s simulated; no output written")
        }
        Err(error) => return Err(error.into()),
    };

    let file = mcap.finish()?;
    commit(file, &out)?;
    if let Some(csv) = csv {
        let path = args.csv.as_deref().unwrap_or(Path::new(""));
        commit(csv.finish()?, path)?;
    }
    if let Some(candump) = candump {
        let path = args.candump.as_deref().unwrap_or(Path::new(""));
        if candump.clamped() > 0 {
            eprintln!(
                "warning: {} values were outside their DBC signal's range and sent clamped",
                candump.clamped()
            );
        }
        commit(candump.finish()?, path)?;
    }
    if !args.quiet {
        print_summary(
            &scenario,
            &summary,
            started.elapsed(),
            &out,
            args.csv.as_deref(),
        );
    }
    Ok(())
}

fn commit(file: BufWriter<PendingFile>, path: &Path) -> Result<()> {
    let pending = file
        .into_inner()
        .map_err(|e| e.into_error())
        .with_context(|| format!("cannot write {}", path.display()))?;
    pending.commit()?;
    Ok(())
}

/// A one-line progress indicator on a terminal.
struct Progress {
    enabled: bool,
    sample_time_s: f64,
    started: Instant,
    last_draw: Option<Instant>,
}

impl Progress {
    fn new(enabled: bool, sample_time_s: f64) -> Self {
        Self {
            enabled,
            sample_time_s,
            started: Instant::now(),
            last_draw: None,
        }
    }

    fn update(&mut self, done: u64, total: u64) {
        if !self.enabled {
            return;
        }
        let now = Instant::now();
        if self
            .last_draw
            .is_some_and(|last| now - last < Duration::from_millis(100))
            && done < total
        {
            return;
        }
        self.last_draw = Some(now);
        let fraction = if total == 0 {
            1.0
        } else {
            done as f64 / total as f64
        };
        let width = 30;
        let filled = (fraction * width as f64).round() as usize;
        eprint!(
            "\r[{}{}] {:5.1} %  {:.0}/{:.0} s simulated  {:.1} s",
            "#".repeat(filled),
            " ".repeat(width - filled.min(width)),
            100.0 * fraction,
            done as f64 * self.sample_time_s,
            total as f64 * self.sample_time_s,
            self.started.elapsed().as_secs_f64()
        );
        std::io::stderr().flush().ok();
    }

    fn clear(&self) {
        if self.enabled && self.last_draw.is_some() {
            eprint!("\r{}\r", " ".repeat(80));
            std::io::stderr().flush().ok();
        }
    }
}

fn print_summary(
    scenario: &Scenario,
    summary: &RunSummary,
    wall: Duration,
    out: &Path,
    csv: Option<&Path>,
) {
    let wall_s = wall.as_secs_f64();
    println!(
        "scenario   {} (seed {}): {}",
        scenario.name, scenario.seed, scenario.description
    );
    println!(
        "simulated  {:.0} s in {:.2} s wall time ({:.0}× real time), {} samples at {} Hz",
        summary.simulated_s,
        wall_s,
        summary.simulated_s / wall_s.max(1e-9),
        summary.samples,
        (1.0 / scenario.sample_time_s).round()
    );
    println!(
        "wind       {:.1} … {:.1} m/s (mean {:.1}); full load {:.0} % of the time, {} region switches",
        summary.hub_wind_m_s.min,
        summary.hub_wind_m_s.max,
        summary.hub_wind_m_s.mean(),
        100.0 * summary.full_load_samples as f64 / summary.samples.max(1) as f64,
        summary.region_switches
    );
    println!(
        "power      mean {:.2} MW, max {:.2} MW; generator speed {:.1} … {:.1} rad/s; pitch {:.1} … {:.1}°",
        summary.generator_power_w.mean() / 1e6,
        summary.generator_power_w.max / 1e6,
        summary.generator_speed_rad_s.min,
        summary.generator_speed_rad_s.max,
        summary.pitch_deg.min,
        summary.pitch_deg.max
    );
    if summary.faults.is_empty() {
        println!("faults     none");
    }
    for fault in &summary.faults {
        let window = fault.active_s.map_or_else(
            || "never active".to_owned(),
            |(first, last)| format!("active {first:.2} … {last:.2} s"),
        );
        println!(
            "fault      {:<28} {} — {window}, peak |f| {:.4}",
            fault.name, fault.what, fault.peak_magnitude
        );
    }
    let size = std::fs::metadata(out).map(|m| m.len()).unwrap_or(0);
    println!("wrote      {} ({:.1} MB)", out.display(), size as f64 / 1e6);
    if let Some(csv) = csv {
        println!("wrote      {}", csv.display());
    }
}
