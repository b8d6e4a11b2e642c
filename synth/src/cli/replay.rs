//! `synth replay`: arguments, what it prints. The work is [`synth::replay`]'s.

use std::io::Write as _;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context as _, Result, bail};
use fdid_can::{BlockingSocket, BusError};
use synth::output::SampleFrames;
use synth::replay::{
    InterfaceMap, Observer, Origin, Pace, Progress, Recording, ReplayOptions, Report, Routes,
};

/// Arguments of `synth replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The recording: a synth MCAP run (its frames encoded with --dbc, as `synth generate
    /// --candump` does) or a candump log (frames sent as logged). Told apart by content.
    #[arg(long, value_name = "FILE")]
    input: PathBuf,
    /// The CAN interface to send on (frames of logged interfaces without a --map, and all the
    /// frames of an MCAP run).
    #[arg(long, value_name = "IFACE")]
    iface: String,
    /// Replay this many times faster than recorded (0.5: half speed).
    #[arg(long, value_name = "X", default_value_t = 1.0, value_parser = parse_speed, conflicts_with = "max")]
    speed: f64,
    /// No pacing: send as fast as the interface takes the frames (reports frames/s).
    #[arg(long)]
    max: bool,
    /// Repeat the recording until SIGINT/SIGTERM; the schedule continues (the next pass starts
    /// one sample period, or one median frame spacing for a candump log, after the last frame),
    /// and so do an MCAP run's counters.
    #[arg(long = "loop")]
    looped: bool,
    /// Send frames logged on interface OLD on NEW instead (canplayer's OLD=NEW; repeatable).
    #[arg(long = "map", value_name = "OLD=NEW")]
    maps: Vec<InterfaceMap>,
    /// Only frames at or after this recording time [s] (absolute: the candump timestamps, the
    /// MCAP log times).
    #[arg(long, value_name = "S", value_parser = parse_time)]
    from: Option<f64>,
    /// Only frames before this recording time [s] (absolute, as --from).
    #[arg(long, value_name = "S", value_parser = parse_time)]
    to: Option<f64>,
    /// The DBC that encodes an MCAP run's frames [default: the shipped turbine.dbc].
    #[arg(long, value_name = "FILE")]
    dbc: Option<PathBuf>,
    /// Also write the report as JSON to this file.
    #[arg(long, value_name = "FILE")]
    report_json: Option<PathBuf>,
    /// No progress on stderr (the report is still printed).
    #[arg(long, short)]
    quiet: bool,
}

fn parse_speed(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!(
            "`{s}`: expected a positive number (1 = recorded speed)"
        )),
    }
}

fn parse_time(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!(
            "`{s}`: expected a recording time in seconds, 0 or more"
        )),
    }
}

/// Runs `synth replay`.
pub fn run(args: ReplayArgs) -> Result<()> {
    if let (Some(from), Some(to)) = (args.from, args.to)
        && from >= to
    {
        bail!("--from {from} must be before --to {to}");
    }
    let input = args.input.display().to_string();
    // The input file and the interface are both checked before decoding a possibly large
    // recording, and a failure names each that failed.
    let bytes = std::fs::read(&args.input).with_context(|| format!("cannot read {input}"));
    let (bytes, default_bus) = match (bytes, open(&args.iface)) {
        (Ok(bytes), Ok(bus)) => (bytes, bus),
        (Err(error), Ok(_)) | (Ok(_), Err(error)) => return Err(error),
        (Err(read), Err(open)) => bail!("{read:#}; {open:#}"),
    };

    let (dbc, dbc_name) = match &args.dbc {
        Some(file) => (fdid_dbc::Dbc::load(file)?, file.display().to_string()),
        None => (
            fdid_dbc::Dbc::parse(crate::SHIPPED_DBC, "dbc/turbine.dbc")?,
            "dbc/turbine.dbc".to_owned(),
        ),
    };
    let encoder = SampleFrames::new(dbc, &dbc_name)?;
    let mut rec = Recording::from_bytes(&bytes, &input, encoder)?;
    drop(bytes);
    if rec.frames.is_empty() {
        bail!("{input}: no frames to replay");
    }
    rec.cut(args.from, args.to)?;
    if let Origin::Mcap(m) = &rec.origin {
        if !args.maps.is_empty() {
            eprintln!("warning: {input} is an MCAP run, logged on no interface: --map ignored");
        }
        if m.clamped() > 0 {
            eprintln!(
                "warning: {} values were outside their DBC signal's range and are sent clamped",
                m.clamped()
            );
        }
    }
    let routes = Routes::new(&rec.interfaces, &args.iface, &args.maps)?;
    for unused in &routes.unused {
        eprintln!("warning: --map {unused}=…: {input} logs no frame on {unused}");
    }
    let mut buses = vec![default_bus];
    for name in routes.interfaces.iter().skip(1) {
        buses.push(open(name)?);
    }

    let cancel = Arc::new(AtomicBool::new(false));
    {
        let cancel = Arc::clone(&cancel);
        ctrlc::set_handler(move || cancel.store(true, Ordering::Relaxed))
            .context("cannot install the SIGINT/SIGTERM handler")?;
    }
    let options = ReplayOptions {
        pace: if args.max {
            Pace::Max
        } else {
            Pace::Speed(args.speed)
        },
        looped: args.looped,
        ..ReplayOptions::default()
    };
    let mut observer = Printer { quiet: args.quiet };
    let report = synth::replay::replay(
        &mut rec,
        &routes.route,
        buses.as_mut_slice(),
        &options,
        &cancel,
        &mut observer,
    )?;
    println!("{}", summary_line(&report, &routes.interfaces));
    if let Some(path) = &args.report_json {
        let text = serde_json::to_string_pretty(&report).context("cannot format the report")?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Opens `name` (the error names the interface and the OS error).
fn open(name: &str) -> Result<BlockingSocket> {
    Ok(BlockingSocket::open(name)?)
}

/// Prints progress and send errors on stderr.
struct Printer {
    quiet: bool,
}

impl Observer for Printer {
    fn progress(&mut self, p: &Progress) {
        if self.quiet {
            return;
        }
        // Formatted straight to stderr: nothing allocated while sending.
        let mut err = std::io::stderr().lock();
        write!(
            err,
            "replay: {:.1} s, {} frames, pass {}",
            p.elapsed_s, p.frames, p.pass
        )
        .ok();
        if let Some(max) = p.max_error_ms {
            write!(err, ", max error {max:.3} ms").ok();
        }
        if p.send_errors > 0 {
            write!(err, ", {} send errors", p.send_errors).ok();
        }
        writeln!(err).ok();
    }

    fn send_error(&mut self, error: &BusError, errors: u64) {
        eprintln!("replay: {error} ({errors} send errors so far; continuing)");
    }
}

/// The one-line report.
fn summary_line(r: &Report, interfaces: &[String]) -> String {
    let on = interfaces.join(", ");
    let passes = if r.passes > 1 {
        format!(" in {} passes", r.passes)
    } else {
        String::new()
    };
    let errors = if r.send_errors > 0 {
        format!("; {} send errors", r.send_errors)
    } else {
        String::new()
    };
    let head = format!(
        "replay: {} frames{passes} in {:.3} s on {on}",
        r.frames, r.duration_s
    );
    match (r.speed, r.mean_error_ms, r.p99_error_ms, r.max_error_ms) {
        (Some(speed), Some(mean), Some(p99), Some(max)) => format!(
            "{head} (speed {speed}): timing error mean {mean:.3} ms, p99 {p99:.3} ms, max {max:.3} ms; {} frames later than 1 ms{errors}",
            r.late_over_1ms
        ),
        (Some(speed), ..) => format!("{head} (speed {speed}){errors}"),
        (None, ..) => format!("{head} (max speed): {:.0} frames/s{errors}", r.frames_per_s),
    }
}
