//! `synth turbine`: the simulated turbine live on a CAN interface, with the daemon in its loop
//! (see [`synth::live`]).

use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context as _, Result, anyhow};
use fdid_can::BlockingSocket;
use synth::live::{self, LiveConfig, LiveTurbine, Notice};
use synth::output::{McapRunWriter, OutputError, PendingFile, RunWriter};
use synth::record::Sample;
use synth::sim::Simulation;

use super::scenario::ScenarioArgs;

/// Arguments of `synth turbine`.
#[derive(Debug, clap::Args)]
pub struct TurbineArgs {
    /// The CAN interface (`can0`, `vcan0` …).
    #[arg(long, value_name = "IF")]
    pub iface: String,
    /// Scenario and overrides.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// No real-time pacing: every tick waits for the daemon's reply (up to
    /// --reply-timeout-ms); deterministic.
    #[arg(long)]
    pub lockstep: bool,
    /// Longest wait for the daemon's reply to a sample, in milliseconds.
    #[arg(long, value_name = "MS", default_value_t = 200)]
    pub reply_timeout_ms: u64,
    /// Leave out the last input frame of every N-th sample (a lost frame on purpose, to test
    /// the daemon's ride-through of stale samples).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub drop_frame_every: Option<u64>,
    /// The daemon only monitors: its replies are awaited (in lockstep) but neither its
    /// commands nor its substitutes drive the turbine.
    #[arg(long)]
    pub monitor: bool,
    /// The DBC of the frames [default: the shipped turbine.dbc].
    #[arg(long, value_name = "FILE")]
    pub dbc: Option<PathBuf>,
    /// Record the run as MCAP (as `synth generate` writes it).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Also write the end-of-run report as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub report_json: Option<PathBuf>,
    /// No progress on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

/// A writer that keeps nothing (no `--out`).
struct Discard;

impl RunWriter for Discard {
    fn write_sample(&mut self, _s: &Sample) -> Result<(), OutputError> {
        Ok(())
    }
}

/// Runs `synth turbine`.
pub fn run(args: TurbineArgs) -> Result<()> {
    let scenario = args.scenario.resolve()?;
    let dbc = match &args.dbc {
        Some(file) => fdid_dbc::Dbc::load(file)?,
        None => fdid_dbc::Dbc::parse(crate::SHIPPED_DBC, "dbc/turbine.dbc")?,
    };
    let config = LiveConfig {
        lockstep: args.lockstep,
        reply_timeout: Duration::from_millis(args.reply_timeout_ms),
        drop_frame_every: args.drop_frame_every,
        apply_replies: !args.monitor,
    };
    // The error names the interface; its OS error is also its source, so print it once.
    let bus = BlockingSocket::open(&args.iface)?;
    let mut turbine = LiveTurbine::new(bus, dbc, config).context("cannot use the DBC")?;
    let ids = turbine.reply_ids();
    turbine
        .bus_mut()
        .receive_only(&ids)
        .map_err(|e| anyhow!("cannot set the receive filters: {e}"))?;
    let mut sim = Simulation::new(&scenario)?;

    let cancel = Arc::new(AtomicBool::new(false));
    {
        let cancel = Arc::clone(&cancel);
        ctrlc::set_handler(move || cancel.store(true, Ordering::Relaxed))
            .context("cannot install the Ctrl-C handler")?;
    }

    let mut mcap = match &args.out {
        Some(path) => Some(McapRunWriter::new(
            BufWriter::new(PendingFile::create(path)?),
            &scenario,
        )?),
        None => None,
    };
    let quiet = args.quiet;
    let iface = args.iface.clone();
    if !quiet {
        eprintln!(
            "synth turbine: scenario {} (seed {}, {:.0} s) on {iface}, {}",
            scenario.name,
            scenario.seed,
            scenario.duration_s,
            if args.lockstep {
                "in lockstep with the daemon".to_owned()
            } else {
                format!("in real time at {:.0} Hz", 1.0 / scenario.sample_time_s)
            }
        );
    }
    let result = {
        let mut discard = Discard;
        let writer: &mut dyn RunWriter = match mcap.as_mut() {
            Some(m) => m,
            None => &mut discard,
        };
        live::run(&mut sim, &mut turbine, writer, &cancel, |n| {
            print_notice(n, quiet);
        })
    };
    // An interrupted run is a complete recording of the ticks done.
    let mut report = result?;
    if let (Some(mcap), Some(path)) = (mcap, &args.out) {
        crate::commit(mcap.finish()?, path)?;
    }
    report.out = args.out.as_ref().map(|p| p.display().to_string());
    println!("{report}");
    if let Some(path) = &args.report_json {
        let json = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, json + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Prints a notice of the run on stderr (progress only without `--quiet`).
fn print_notice(notice: &Notice<'_>, quiet: bool) {
    match notice {
        Notice::FirstTimeout { sample } => {
            eprintln!("warning: no reply from the daemon to sample {sample}; raw command applied");
        }
        Notice::Timeouts { since_last, total } => {
            eprintln!("warning: {since_last} more reply timeouts ({total} in all)");
        }
        Notice::DaemonGone { sample } => eprintln!(
            "warning: {} timeouts in a row at sample {sample}: the daemon seems gone; not \
             waiting for replies until one comes again",
            live::GONE_AFTER_TIMEOUTS
        ),
        Notice::DaemonBack { sample } => {
            eprintln!("the daemon answers again (sample {sample}); waiting for its replies");
        }
        Notice::BusError {
            sample,
            error,
            total,
        } => eprintln!(
            "warning: bus error at sample {sample} ({total} in all), taken as no reply: {error}"
        ),
        Notice::Progress {
            samples,
            total,
            simulated_s,
            daemon_commands_applied,
            reply_timeouts,
        } => {
            if !quiet {
                eprintln!(
                    "{simulated_s:.1} s simulated ({samples}/{total} samples): daemon commands \
                     applied to {daemon_commands_applied}, {reply_timeouts} reply timeouts"
                );
            }
        }
    }
}
