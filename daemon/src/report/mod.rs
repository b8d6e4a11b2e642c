//! `fdid report`: one self-contained HTML page (no script, no network: the figures are inline
//! SVG) from the daemon's MCAP log, with the `synth` recording of the same run for the truth
//! when there is one. Each figure is also written as an `.svg` file beside the page.
//!
//! The figures, in the page's order: the timeline of every verdict (components the bank found
//! suspect or faulty, the observer's channel alarms, pass-through), per fault channel the
//! observer's estimate against its raise thresholds and the injected fault (the counterpart of
//! the thesis's figures 7.3.x), the bank's residuals over their calibrated σ, the compensated
//! against the controller's commands, the corrected against the raw readings of every sensor
//! that was substituted, and the daemon's counters. Tables: the run (files, samples, counters)
//! and, with the truth, the score per injected fault and the false alarms.
//!
//! Every series is decimated into a min/max envelope of [`chart::BUCKETS`] buckets, so a
//! one-sample spike in a 4400 s run stays visible.

pub mod chart;
pub mod tables;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use estimation::diagnosis::{COMPONENT_NAMES, RESIDUAL_NAMES, SENSOR_NAMES};
use estimation::runtime::alarm::RAISE_SIGMAS;

use self::chart::{BUCKETS, Chart, Envelope, Lanes, Level, Line, Window, escape};
use self::tables::{LogKind, LogTables, Table};
use crate::analyze::diagnosis::{BALANCE_CLEAR_ALLOWANCE_S, expected_component};
use crate::analyze::recording::Recording;
use crate::config::Config;

/// Why no report could be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The daemon's log.
    #[error(transparent)]
    Log(#[from] tables::TablesError),
    /// The recording with the truth.
    #[error(transparent)]
    Recording(#[from] crate::analyze::recording::RecordingError),
    /// The configuration (for the thresholds and the fault channels' targets).
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// A file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
}

/// The topics of the daemon's log (and of an estimates file) that the report reads.
pub const REPORTED_TOPICS: [&str; 11] = [
    "/inputs",
    "/estimates/faults",
    "/compensation",
    "/alarms",
    "/status",
    "/diagnosis/state",
    "/diagnosis/residuals",
    "/diagnosis/scales",
    "/diagnosis/corrected",
    crate::mcap_log::EVENTS_TOPIC,
    // An estimates file's, read as `/diagnosis/state`.
    "/diagnosis/alarms",
];

/// What to report on.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// The daemon's log: a folder of its `.mcap` files, or one of them.
    pub log: PathBuf,
    /// The `synth` recording of the same run, for the truth (`None`: no score, no truth).
    pub recording: Option<PathBuf>,
    /// The daemon's configuration, for the thresholds and the sample time (`None`: the one the
    /// log's metadata names, if it is still there).
    pub config: Option<PathBuf>,
    /// The HTML file to write; the figures go to `<stem>-figures/` beside it.
    pub out: PathBuf,
}

/// What was written.
#[derive(Debug, Clone)]
pub struct ReportOutcome {
    /// The page.
    pub html: PathBuf,
    /// The figures, as `.svg` files.
    pub figures: Vec<PathBuf>,
    /// Lines drawn over all figures.
    pub series: usize,
    /// Lanes of the alarm timeline.
    pub lanes: usize,
    /// Samples of the log.
    pub samples: usize,
    /// Wall time [s].
    pub wall_s: f64,
}

/// One figure: its file name (without `.svg`), caption and SVG text.
struct Figure {
    name: String,
    caption: String,
    svg: String,
    series: usize,
    lanes: usize,
}

/// The fault windows of the recording: per declared fault, `(name, target, kind, start,
/// end)` [s] of each interval where it is active.
fn fault_windows(recording: &Recording) -> Vec<(usize, f64, f64)> {
    let ts = recording.sample_time_s;
    let mut windows = Vec::new();
    for i in 0..recording.faults.len() {
        let mut start = None;
        for (k, s) in recording.samples.iter().enumerate() {
            let on = s.faults.get(i).is_some_and(|f| f.active);
            match (on, start) {
                (true, None) => start = Some(k),
                (false, Some(a)) => {
                    windows.push((i, a as f64 * ts, k as f64 * ts));
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(a) = start {
            windows.push((i, a as f64 * ts, recording.samples.len() as f64 * ts));
        }
    }
    windows.sort_by(|a, b| a.1.total_cmp(&b.1));
    windows
}

/// Intervals where `values[k] >= level` (per sample `times[k]`), as `(start, end)` [s].
fn intervals(times: &[f64], values: &[f64], level: f64, ts: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = None;
    for (&t, &v) in times.iter().zip(values) {
        match (v >= level, start) {
            (true, None) => start = Some(t),
            (false, Some(a)) => {
                out.push((a, t));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(a), Some(&last)) = (start, times.last()) {
        out.push((a, last + ts));
    }
    out
}

/// Makes the report (see the module documentation).
///
/// # Errors
/// [`ReportError`] naming the file that could not be read or written.
pub fn generate(options: &ReportOptions) -> Result<ReportOutcome, ReportError> {
    let started = Instant::now();
    // The log and the recording are read at the same time, on two threads.
    let (log, recording) = std::thread::scope(|scope| {
        let recording = scope.spawn(|| {
            options
                .recording
                .as_deref()
                .map(Recording::load)
                .transpose()
        });
        let log = LogTables::load(&options.log, |t| REPORTED_TOPICS.contains(&t));
        let recording = match recording.join() {
            Ok(r) => r,
            Err(panic) => std::panic::resume_unwind(panic),
        };
        (log, recording)
    });
    let (mut recording, mut log) = (recording?, log?);
    let mut recording_path = options.recording.clone();
    if log.kind == LogKind::Estimates {
        if recording.is_none() {
            // An estimates file names the recording it was made of.
            recording_path = log
                .metadata
                .get("input")
                .map(PathBuf::from)
                .filter(|p| p.is_file());
            recording = recording_path.as_deref().map(Recording::load).transpose()?;
        }
        if let Some(r) = &recording {
            log.add_recording_inputs(r);
        }
    }
    let config_path = options
        .config
        .clone()
        .or_else(|| log.metadata.get("config").map(PathBuf::from))
        .filter(|p| p.is_file());
    let config = config_path.as_deref().map(Config::load).transpose()?;
    let ts = match (&config, &recording) {
        (Some(c), _) => c.engine.sample_time_ms as f64 * 1e-3,
        (None, Some(r)) => r.sample_time_s,
        (None, None) => 0.01,
    };
    // The alarms' σ the file was made with (an estimates file says), else the configuration's.
    let alarm_sigma = log
        .metadata
        .get("alarm_sigma")
        .and_then(|s| parse_list(s))
        .or_else(|| config.as_ref().map(|c| c.alarms.sigma.clone()))
        .unwrap_or_default();
    let fault_targets: Vec<String> = log.metadata.get("fault_targets").map_or_else(
        || {
            config
                .as_ref()
                .and_then(|c| crate::analyze::run::plant_of_config(&c.path).ok())
                .map(|p| p.faults.iter().map(|f| f.target.clone()).collect())
                .unwrap_or_default()
        },
        |t| t.split(',').map(str::to_owned).collect(),
    );
    let report = Report {
        log: &log,
        config: config.as_ref(),
        recording: recording.as_ref().filter(|r| r.has_truth),
        recording_path: recording_path.as_deref(),
        ts,
        alarm_sigma: &alarm_sigma,
        fault_targets: &fault_targets,
    };
    let figures = report.figures();
    let html = report.page(&figures, options);

    let dir = options
        .out
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let stem = options
        .out
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("report");
    let figures_dir = dir.join(format!("{stem}-figures"));
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Io { path, source }
    };
    std::fs::create_dir_all(&figures_dir).map_err(io(&figures_dir))?;
    let mut files = Vec::new();
    for f in &figures {
        let path = figures_dir.join(format!("{}.svg", f.name));
        std::fs::write(&path, &f.svg).map_err(io(&path))?;
        files.push(path);
    }
    std::fs::write(&options.out, html).map_err(io(&options.out))?;
    Ok(ReportOutcome {
        html: options.out.clone(),
        figures: files,
        series: figures.iter().map(|f| f.series).sum(),
        lanes: figures.iter().map(|f| f.lanes).sum(),
        samples: log.table("/inputs").map_or(0, Table::len),
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Whether a residual (by name) belongs to a chart.
type Membership = fn(&str) -> bool;

struct Report<'a> {
    log: &'a LogTables,
    config: Option<&'a Config>,
    recording: Option<&'a Recording>,
    /// The recording's file.
    recording_path: Option<&'a Path>,
    ts: f64,
    /// Fault-free σ of each fault channel's estimate (the alarms').
    alarm_sigma: &'a [f64],
    /// The target (actuator or sensor) of each fault channel.
    fault_targets: &'a [String],
}

/// `[1.0, 2.5]` (Rust's `Debug` of a list of numbers) → its numbers.
fn parse_list(text: &str) -> Option<Vec<f64>> {
    let inner = text.trim().strip_prefix('[')?.strip_suffix(']')?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().ok())
        .collect()
}

/// The settling at start that the y axes leave out [s]: the observer's alarm start-up (10 s
/// by default) and the bank's warm-up, whichever is longer.
fn settle_s(config: Option<&Config>) -> f64 {
    config.map_or(10.0, |c| {
        c.engine
            .alarm_startup_s
            .max(c.diagnosis.as_ref().map_or(0.0, |d| d.warm_up_s))
    })
}

impl Report<'_> {
    /// Time of every record of `table` [s]: the time the file gives, else its sample number
    /// times the sample time.
    fn times(&self, table: &Table) -> Vec<f64> {
        table
            .times_s
            .clone()
            .unwrap_or_else(|| table.samples.iter().map(|&k| k as f64 * self.ts).collect())
    }

    fn span(&self) -> (f64, f64) {
        self.log.table("/inputs").map_or((0.0, 1.0), |t| {
            let times = self.times(t);
            let first = times.first().copied().unwrap_or(0.0);
            let last = times.last().copied().unwrap_or(0.0);
            (first, last.max(first + self.ts))
        })
    }

    /// The injected faults as shaded windows, those on `target` only when given.
    fn windows(&self, target: Option<&str>) -> Vec<Window> {
        let Some(r) = self.recording else {
            return Vec::new();
        };
        fault_windows(r)
            .into_iter()
            .filter_map(|(i, a, b)| {
                let f = r.faults.get(i)?;
                (target.is_none_or(|t| f.target == t)).then(|| Window {
                    name: format!("{} ({} on {})", f.name, f.kind, f.target),
                    start_s: a,
                    end_s: b,
                })
            })
            .collect()
    }

    fn chart(&self, title: &str, y_label: &str) -> Chart {
        let (t0, t1) = self.span();
        Chart {
            title: title.to_owned(),
            y_label: y_label.to_owned(),
            t0,
            t1,
            lines: Vec::new(),
            levels: Vec::new(),
            windows: self.windows(None),
        }
    }

    fn line(
        &self,
        table: &Table,
        times: &[f64],
        field: &str,
        name: &str,
        dashed: bool,
    ) -> Option<Line> {
        let values = table.column(field)?;
        let (t0, t1) = self.span();
        Some(Line {
            name: name.to_owned(),
            envelope: Envelope::of(times, values, t0, t1, BUCKETS),
            dashed,
        })
    }

    /// Every figure, in the page's order; the residuals' (the most series) drawn on a second
    /// thread meanwhile.
    fn figures(&self) -> Vec<Figure> {
        let settle = self.span().0 + settle_s(self.config);
        std::thread::scope(|scope| {
            let residuals = scope.spawn(|| self.residual_figures(settle));
            let mut figures = self.verdict_figures(settle);
            let rest = self.signal_figures(settle);
            match residuals.join() {
                Ok(r) => figures.extend(r),
                Err(panic) => std::panic::resume_unwind(panic),
            }
            figures.extend(rest);
            figures
        })
    }

    fn chart_figure(name: &str, caption: String, chart: &Chart, settle: f64) -> Figure {
        Figure {
            name: name.to_owned(),
            caption,
            svg: chart.svg(name, settle),
            series: chart.drawn().count(),
            lanes: 0,
        }
    }

    /// The timeline and the fault channels.
    fn verdict_figures(&self, settle: f64) -> Vec<Figure> {
        let mut figures = Vec::new();
        if let Some(lanes) = self.timeline() {
            figures.push(Figure {
                name: "timeline".into(),
                caption: "Every verdict over the run: the components the diagnosis bank found \
                          suspect or isolated as faulty, the observer's channel alarms, and the \
                          samples the daemon passed the controller's command through; shaded: \
                          the injected faults."
                    .into(),
                svg: lanes.svg(),
                series: 0,
                lanes: lanes.lanes.len(),
            });
        }
        for (i, chart) in self.fault_charts().into_iter().enumerate() {
            let caption = format!(
                "{}: the observer's estimate (filtered as the alarms see it) against the raise \
                 thresholds ±{RAISE_SIGMAS}σ and the injected fault.",
                chart.title
            );
            figures.push(Self::chart_figure(
                &format!("fault-channel-{}", i + 1),
                caption,
                &chart,
                settle,
            ));
        }
        figures
    }

    fn residual_figures(&self, settle: f64) -> Vec<Figure> {
        self.residual_charts()
            .into_iter()
            .map(|(name, chart)| {
                let caption = format!(
                    "{}: each residual of the diagnosis bank divided by its calibrated \
                     fault-free σ and its operating-point scale (the bank's whitened residual).",
                    chart.title
                );
                Self::chart_figure(&name, caption, &chart, settle)
            })
            .collect()
    }

    /// The commands, the corrected readings and the counters.
    fn signal_figures(&self, settle: f64) -> Vec<Figure> {
        let mut figures = Vec::new();
        for (name, chart) in self.command_charts() {
            let caption = format!(
                "{}: the controller's command (dashed) and the command the daemon sent.",
                chart.title
            );
            figures.push(Self::chart_figure(&name, caption, &chart, settle));
        }
        for (name, chart) in self.corrected_charts() {
            let caption = format!(
                "{}: the raw reading (dashed) and the corrected reading the daemon sent while \
                 it substituted the sensor.",
                chart.title
            );
            figures.push(Self::chart_figure(&name, caption, &chart, settle));
        }
        if let Some(chart) = self.counter_chart() {
            figures.push(Self::chart_figure(
                "counters",
                "The daemon's counters since start: stale ticks, malformed frames, unknown \
                 identifiers, counter jumps, error frames, saturated outputs, log records \
                 dropped."
                    .into(),
                &chart,
                f64::NEG_INFINITY,
            ));
        }
        figures
    }

    fn timeline(&self) -> Option<Lanes> {
        let (t0, t1) = self.span();
        let mut lanes = Vec::new();
        if let Some(state) = self.log.table("/diagnosis/state") {
            let times = self.times(state);
            for name in COMPONENT_NAMES {
                let Some(values) = state.column(name) else {
                    continue;
                };
                let mut spans: Vec<chart::Interval> = intervals(&times, values, 1.0, self.ts)
                    .into_iter()
                    .map(|(a, b)| (a, b, 1))
                    .collect();
                spans.extend(
                    intervals(&times, values, 2.0, self.ts)
                        .into_iter()
                        .map(|(a, b)| (a, b, 2)),
                );
                if !spans.is_empty() {
                    lanes.push((name.to_owned(), spans));
                }
            }
        }
        if let Some(alarms) = self.log.table("/alarms") {
            let times = self.times(alarms);
            for field in alarms.fields.iter().filter(|f| f.ends_with("_active")) {
                let Some(values) = alarms.column(field) else {
                    continue;
                };
                let spans: Vec<_> = intervals(&times, values, 1.0, self.ts)
                    .into_iter()
                    .map(|(a, b)| (a, b, 2))
                    .collect();
                lanes.push((
                    format!("alarm {}", field.trim_end_matches("_active")),
                    spans,
                ));
            }
        }
        if let Some(c) = self.log.table("/compensation") {
            let times = self.times(c);
            if let Some(reasons) = c.column("pass_through_reasons") {
                let on: Vec<f64> = reasons
                    .iter()
                    .map(|&r| f64::from(u8::from(r > 0.0)))
                    .collect();
                let spans: Vec<_> = intervals(&times, &on, 1.0, self.ts)
                    .into_iter()
                    .map(|(a, b)| (a, b, 1))
                    .collect();
                lanes.push(("passing through".to_owned(), spans));
            }
        }
        (!lanes.is_empty()).then(|| Lanes {
            title: "Alarm timeline".into(),
            t0,
            t1,
            lanes,
            windows: self.windows(None),
        })
    }

    fn fault_charts(&self) -> Vec<Chart> {
        let Some(faults) = self.log.table("/estimates/faults") else {
            return Vec::new();
        };
        let times = self.times(faults);
        let mut charts = Vec::new();
        for (j, field) in faults.fields.iter().enumerate() {
            let mut chart = self.chart(&format!("Fault channel {}: {field}", j + 1), field);
            chart
                .lines
                .extend(self.line(faults, &times, field, "estimate f̂", false));
            if let Some(sigma) = self.alarm_sigma.get(j) {
                let v = RAISE_SIGMAS * sigma;
                chart.levels.push(Level {
                    name: format!("raise threshold +{RAISE_SIGMAS}σ"),
                    value: v,
                });
                chart.levels.push(Level {
                    name: format!("raise threshold −{RAISE_SIGMAS}σ"),
                    value: -v,
                });
            }
            let target = self.fault_targets.get(j).map(String::as_str);
            if let (Some(r), Some(target)) = (self.recording, target) {
                chart.windows = self.windows(Some(target));
                let of_target: Vec<usize> = r
                    .faults
                    .iter()
                    .enumerate()
                    .filter(|(_, f)| f.target == target)
                    .map(|(i, _)| i)
                    .collect();
                let rt: Vec<f64> = (0..r.samples.len())
                    .map(|k| k as f64 * r.sample_time_s)
                    .collect();
                let truth: Vec<f64> = r
                    .samples
                    .iter()
                    .map(|s| {
                        of_target
                            .iter()
                            .filter_map(|&i| s.faults.get(i))
                            .filter(|f| f.active)
                            .map(|f| f.magnitude)
                            .sum()
                    })
                    .collect();
                let (t0, t1) = self.span();
                chart.lines.push(Line {
                    name: format!("injected fault on {target}"),
                    envelope: Envelope::of(&rt, &truth, t0, t1, BUCKETS),
                    dashed: true,
                });
            }
            charts.push(chart);
        }
        charts
    }

    fn residual_charts(&self) -> Vec<(String, Chart)> {
        let Some(table) = self.log.table("/diagnosis/residuals") else {
            return Vec::new();
        };
        let times = self.times(table);
        let sigma = self
            .config
            .and_then(|c| c.diagnosis.as_ref())
            .map(|d| d.residual_sigma);
        let scale_table = self.log.table("/diagnosis/scales");
        let groups: [(&str, &str, Membership); 6] = [
            ("residuals-speed", "Speed residuals", |n| {
                n.contains("speed") || n.starts_with("rotor")
            }),
            ("residuals-pitch1", "Blade 1 pitch residuals", |n| {
                n.starts_with("pitch1")
            }),
            ("residuals-pitch2", "Blade 2 pitch residuals", |n| {
                n.starts_with("pitch2")
            }),
            ("residuals-pitch3", "Blade 3 pitch residuals", |n| {
                n.starts_with("pitch3")
            }),
            ("residuals-power", "Power and converter residuals", |n| {
                n.starts_with("power") || n.starts_with("converter")
            }),
            ("residuals-drive-train", "Drive-train balance", |n| {
                n.starts_with("drive_train")
            }),
        ];
        let (t0, t1) = self.span();
        let mut charts = Vec::new();
        for (name, title, member) in groups {
            let mut chart = self.chart(
                title,
                if sigma.is_some() || table.fields.iter().any(|f| f.starts_with("z_")) {
                    "residual / σ [-]"
                } else {
                    "residual [unit of the signal]"
                },
            );
            for (i, r) in RESIDUAL_NAMES.iter().enumerate() {
                if !member(r) {
                    continue;
                }
                let Some(values) = table.column(r) else {
                    continue;
                };
                let s = sigma
                    .and_then(|s| s.get(i).copied())
                    .filter(|s| *s > 0.0)
                    .unwrap_or(1.0);
                // The whitened residual: as an estimates file gives it, else the residual over
                // its σ and its operating-point scale.
                let scaled: Vec<f64> = match (
                    table.column(&format!("z_{r}")),
                    scale_table.and_then(|t| t.column(r)),
                ) {
                    (Some(z), _) => z.to_vec(),
                    (None, Some(k)) if k.len() == values.len() => {
                        values.iter().zip(k).map(|(v, k)| v / (k * s)).collect()
                    }
                    _ => values.iter().map(|v| v / s).collect(),
                };
                chart.lines.push(Line {
                    name: (*r).to_owned(),
                    envelope: Envelope::of(&times, &scaled, t0, t1, BUCKETS),
                    dashed: false,
                });
            }
            if !chart.lines.is_empty() {
                charts.push((name.to_owned(), chart));
            }
        }
        charts
    }

    fn command_charts(&self) -> Vec<(String, Chart)> {
        let (Some(inputs), Some(comp)) =
            (self.log.table("/inputs"), self.log.table("/compensation"))
        else {
            return Vec::new();
        };
        let (ti, tc) = (self.times(inputs), self.times(comp));
        let mut charts = Vec::new();
        for (name, title, unit, raw, sent) in [
            (
                "commands-torque",
                "Generator torque command",
                "torque [N·m]",
                "generator_torque_ref",
                "generator_torque_ref_compensated",
            ),
            (
                "commands-pitch",
                "Pitch command",
                "pitch [deg]",
                "pitch_ref",
                "pitch_ref_compensated",
            ),
        ] {
            let mut chart = self.chart(title, unit);
            chart
                .lines
                .extend(self.line(inputs, &ti, raw, "controller's command", true));
            chart
                .lines
                .extend(self.line(comp, &tc, sent, "sent by the daemon", false));
            if chart.lines.len() == 2 {
                charts.push((name.to_owned(), chart));
            }
        }
        charts
    }

    fn corrected_charts(&self) -> Vec<(String, Chart)> {
        let (Some(inputs), Some(corrected)) = (
            self.log.table("/inputs"),
            self.log.table("/diagnosis/corrected"),
        ) else {
            return Vec::new();
        };
        let (ti, tc) = (self.times(inputs), self.times(corrected));
        let mut charts = Vec::new();
        for sensor in SENSOR_NAMES {
            let substituted = corrected
                .column(&format!("{sensor}_source"))
                .is_some_and(|s| s.iter().any(|&v| v > 0.0));
            if !substituted {
                continue;
            }
            let mut chart =
                self.chart(&format!("Sensor {sensor}"), &format!("{sensor} [DBC unit]"));
            chart
                .lines
                .extend(self.line(inputs, &ti, sensor, "raw reading", true));
            chart
                .lines
                .extend(self.line(corrected, &tc, sensor, "corrected reading", false));
            charts.push((format!("corrected-{sensor}"), chart));
        }
        charts
    }

    fn counter_chart(&self) -> Option<Chart> {
        let status = self.log.table("/status")?;
        let times = self.times(status);
        let mut chart = self.chart("Daemon counters", "count since start [-]");
        for field in [
            "stale_ticks",
            "malformed",
            "unknown_ids",
            "counter_jumps",
            "error_frames",
            "saturated",
            "log_dropped",
        ] {
            chart
                .lines
                .extend(self.line(status, &times, field, field, false));
        }
        Some(chart)
    }

    /// The score per injected fault from the log's own verdicts: when the expected component
    /// was first isolated inside the window, when it cleared after it, what else was raised in
    /// the window; and the raises outside every window (and its clearing allowance).
    fn score_rows(&self) -> Option<(Vec<[String; 7]>, Vec<String>)> {
        let r = self.recording?;
        let state = self.log.table("/diagnosis/state")?;
        let times = self.times(state);
        let windows = fault_windows(r);
        let mut rows = Vec::new();
        let column = |c: usize| COMPONENT_NAMES.get(c).and_then(|n| state.column(n));
        for &(i, a, b) in &windows {
            let Some(f) = r.faults.get(i) else { continue };
            let expected = expected_component(f);
            let inside = |t: f64| t >= a && t < b;
            let delay = expected.and_then(column).and_then(|v| {
                times
                    .iter()
                    .zip(v)
                    .find(|(t, x)| inside(**t) && **x >= 2.0)
                    .map(|(t, _)| t - a)
            });
            let cleared = expected.and_then(column).and_then(|v| {
                times
                    .iter()
                    .zip(v)
                    .find(|(t, x)| **t >= b && **x < 2.0)
                    .map(|(t, _)| t - b)
            });
            let others: Vec<&str> = COMPONENT_NAMES
                .iter()
                .enumerate()
                .filter(|(c, _)| Some(*c) != expected)
                .filter(|(c, _)| {
                    column(*c)
                        .is_some_and(|v| times.iter().zip(v).any(|(t, x)| inside(*t) && *x >= 2.0))
                })
                .map(|(_, n)| *n)
                .collect();
            rows.push([
                f.name.clone(),
                format!("{} on {}", f.kind, f.target),
                format!("{a:.1}–{b:.1}"),
                expected
                    .and_then(|c| COMPONENT_NAMES.get(c))
                    .map_or("—".into(), |n| (*n).to_owned()),
                delay.map_or("not isolated".into(), |d| format!("{d:.2}")),
                cleared.map_or("—".into(), |d| format!("{d:.2}")),
                if others.is_empty() {
                    "—".into()
                } else {
                    others.join(", ")
                },
            ]);
        }
        let mut false_alarms = Vec::new();
        for (c, name) in COMPONENT_NAMES.iter().enumerate() {
            let Some(v) = column(c) else { continue };
            let allowance = if name.starts_with("drive_train") || name.starts_with("wind") {
                BALANCE_CLEAR_ALLOWANCE_S
            } else {
                crate::analyze::diagnosis::CLEAR_ALLOWANCE_S
            };
            for (start, _) in intervals(&times, v, 2.0, self.ts) {
                let explained = windows
                    .iter()
                    .any(|&(_, a, b)| start >= a && start < b + allowance);
                if !explained {
                    false_alarms.push(format!("{name} raised at {start:.2} s"));
                }
            }
        }
        Some((rows, false_alarms))
    }

    fn page(&self, figures: &[Figure], options: &ReportOptions) -> String {
        let mut html =
            String::with_capacity(figures.iter().map(|f| f.svg.len()).sum::<usize>() + 16 * 1024);
        let (t0, t1) = self.span();
        let _ = write!(
            html,
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>fdid report: {}</title>\
             <style>body{{font-family:sans-serif;max-width:1000px;margin:1em auto;color:#222}}\
             table{{border-collapse:collapse;margin:.5em 0}}td,th{{border:1px solid #ccc;padding:2px 8px;text-align:left;font-size:13px}}\
             figure{{margin:1.5em 0}}figcaption{{font-size:13px;color:#444}}</style></head><body>\
             <h1>fdid report</h1>",
            escape(&options.log.display().to_string())
        );
        let _ = write!(
            html,
            "<table><tr><th>{}</th><td>{}</td></tr>",
            match self.log.kind {
                LogKind::Daemon => "daemon log",
                LogKind::Estimates => "estimates (fdid analyze)",
            },
            escape(
                &self
                    .log
                    .files
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        );
        if let Some(c) = self.config {
            let _ = write!(
                html,
                "<tr><th>configuration</th><td>{}</td></tr>",
                escape(&c.path.display().to_string())
            );
        }
        if let Some(p) = self.recording_path {
            let _ = write!(
                html,
                "<tr><th>truth</th><td>{}</td></tr>",
                escape(&p.display().to_string())
            );
        }
        let samples = self.log.table("/inputs").map_or(0, Table::len);
        let _ = write!(
            html,
            "<tr><th>samples</th><td>{samples} ({:.1}–{:.1} s at {} ms)</td></tr>",
            t0,
            t1,
            self.ts * 1e3
        );
        for (k, v) in &self.log.metadata {
            let _ = write!(
                html,
                "<tr><th>{}</th><td>{}</td></tr>",
                escape(k),
                escape(v)
            );
        }
        if let Some(status) = self.log.table("/status") {
            for field in &status.fields {
                if let Some(last) = status.column(field).and_then(|v| v.last()) {
                    let _ = write!(html, "<tr><th>{}</th><td>{last}</td></tr>", escape(field));
                }
            }
        }
        html.push_str("</table>");
        if let Some((rows, false_alarms)) = self.score_rows() {
            html.push_str("<h2>Score</h2><table><tr><th>fault</th><th>kind</th><th>window [s]</th><th>component</th><th>isolated after [s]</th><th>cleared after the end [s]</th><th>also isolated in the window</th></tr>");
            for row in rows {
                html.push_str("<tr>");
                for cell in row {
                    let _ = write!(html, "<td>{}</td>", escape(&cell));
                }
                html.push_str("</tr>");
            }
            html.push_str("</table>");
            if false_alarms.is_empty() {
                html.push_str("<p>No false alarm (a component isolated outside every window and its clearing allowance).</p>");
            } else {
                let _ = write!(
                    html,
                    "<p>False alarms: {}</p>",
                    escape(&false_alarms.join("; "))
                );
            }
        }
        html.push_str("<h2>Figures</h2>");
        if self.log.kind == LogKind::Daemon && self.log.table("/diagnosis/residuals").is_none() {
            let _ = write!(
                html,
                "<p>This log holds no residuals (<code>log.residuals = false</code>, as \
                 shipped). <code>fdid analyze --input {0} --out DIR</code> re-runs the daemon \
                 on the log's frames and writes them, every record as the daemon had it; \
                 <code>fdid report --log DIR</code> then plots them.</p>",
                escape(&options.log.display().to_string())
            );
        }
        for f in figures {
            let _ = write!(
                html,
                "<figure id=\"{}\">{}<figcaption>{} <a href=\"{}-figures/{}.svg\">SVG</a></figcaption></figure>",
                f.name,
                f.svg,
                escape(&f.caption),
                escape(
                    options
                        .out
                        .file_stem()
                        .and_then(|s| s.to_str())
                        .unwrap_or("report")
                ),
                f.name
            );
        }
        let mut events = String::new();
        for e in &self.log.events {
            let _ = write!(
                events,
                "<tr><td>{:.3}</td><td>{}</td><td>{}</td></tr>",
                e.0 as f64 * 1e-9,
                escape(&e.1),
                escape(&e.2)
            );
        }
        if !events.is_empty() {
            let _ = write!(
                html,
                "<h2>Events</h2><table><tr><th>daemon time [s]</th><th>name</th><th>message</th></tr>{events}</table>"
            );
        }
        html.push_str("</body></html>\n");
        html
    }
}

/// The report's default file beside a log: `<log folder>/../report.html`.
#[must_use]
pub fn default_out(log: &Path) -> PathBuf {
    let base = if log.is_dir() {
        log
    } else {
        log.parent().unwrap_or(log)
    };
    base.parent().unwrap_or(base).join("report.html")
}
