//! The loop's [`Events`](super::Events) for the real daemon: every frame and every step into
//! the MCAP log, alarm changes and pass-through changes as events (and in the tracing log),
//! and the systemd watchdog pinged from healthy steps only.

use std::time::Instant;

use estimation::runtime::alarm::Severity as AlarmSeverity;
use estimation::runtime::compensation::HealthIssue;

use super::Events;
use super::core::{Core, DaemonState};
use estimation::diagnosis::COMPONENT_NAMES;

/// The components whose damping ratio the log carries (pitch actuators 1–3).
const PITCH_ACTUATORS: [usize; 3] = [
    estimation::diagnosis::isolate::pitch_actuator(0),
    estimation::diagnosis::isolate::pitch_actuator(1),
    estimation::diagnosis::isolate::pitch_actuator(2),
];
use crate::mcap_log::{
    FieldKind, FrameRecord, LogRecord, LogSender, NumbersRecord, Severity, TopicId, TopicSpec,
};
use crate::service::Service;
use fdid_can::{BusError, Frame};

/// The numeric topics of `core`'s log ([`topics`] of its inputs, states, fault channels and
/// bank).
#[must_use]
pub fn topics_of(core: &Core) -> Vec<TopicSpec> {
    topics(
        &core.input_names(),
        &core.state_names(),
        &core.fault_names(),
        core.residual_sigma().as_ref(),
    )
}

/// The numeric topics of the daemon's log, in the order of [`LoggedEvents::new`]'s ids; with
/// the diagnosis bank (`residual_sigma`: its fault-free σ per residual, `Core::residual_sigma`),
/// the bank's six topics last (`/diagnosis/state`, `/diagnosis/classes`,
/// `/diagnosis/estimates`, `/diagnosis/residuals`, `/diagnosis/scales`,
/// `/diagnosis/corrected`).
///
/// The bank's whitened residuals are not logged: each is exactly its residual over its scale
/// times its σ, `z = r / (scale × σ)` (`DiagnosisBank::step`), with the scale in
/// `/diagnosis/scales` and σ in the comment of the residual's field in the schema of
/// `/diagnosis/residuals` (written exactly: Rust's shortest round-trip form). On a sample the
/// bank refuses (a value not finite: the step is invalid) the bank keeps its previous whitened
/// residuals while its residuals restart.
#[must_use]
pub fn topics(
    input_names: &[String],
    state_names: &[String],
    fault_names: &[String],
    residual_sigma: Option<&[f64; estimation::diagnosis::RESIDUAL_COUNT]>,
) -> Vec<TopicSpec> {
    let numbers = |names: &[String], unit: &str| -> Vec<(String, FieldKind, String)> {
        names
            .iter()
            .map(|n| {
                (
                    logformat::field_name(n),
                    FieldKind::Number,
                    format!("{n} [{unit}]"),
                )
            })
            .collect()
    };
    let mut inputs: Vec<(String, FieldKind, String)> = input_names
        .iter()
        .map(|n| {
            (
                logformat::field_name(n),
                FieldKind::Number,
                format!("decoded input {n} [DBC unit]"),
            )
        })
        .collect();
    inputs.push((
        "stale".into(),
        FieldKind::Bool,
        "an input message was missing or late [1]".into(),
    ));
    let mut alarms = Vec::new();
    for n in fault_names {
        let name = logformat::field_name(n);
        alarms.push((
            format!("{name}_active"),
            FieldKind::Bool,
            format!("alarm of {n} raised [1]"),
        ));
        alarms.push((
            format!("{name}_latched"),
            FieldKind::Bool,
            format!("alarm of {n} raised and not acknowledged [1]"),
        ));
        alarms.push((
            format!("{name}_severity"),
            FieldKind::Integer,
            format!("alarm of {n}: 0 normal, 1 warning, 2 critical [1]"),
        ));
    }
    let spec = |topic: &str, schema: &str, description: &str, fields| TopicSpec {
        topic: topic.into(),
        schema_name: schema.into(),
        description: description.into(),
        fields,
    };
    // The bank's topics, each within the log's field limit (`MAX_FIELDS`).
    let per_component = |suffix: &str, kind: FieldKind, description: &str| {
        COMPONENT_NAMES
            .iter()
            .map(|c| (format!("{c}{suffix}"), kind, description.to_owned()))
            .collect::<Vec<_>>()
    };
    let mut diagnosis_state = per_component(
        "",
        FieldKind::Integer,
        "0 normal, 1 suspect (a candidate, not yet isolated), 2 faulty (isolated) [1]",
    );
    diagnosis_state.push((
        "unexplained".into(),
        FieldKind::Bool,
        "the evidence needs more than three faulty components [1]".into(),
    ));
    let diagnosis_classes = per_component(
        "",
        FieldKind::Integer,
        "fault class while faulty: 0 unknown, 1 fixed value, 2 offset, 3 gain, 4 drift, 5 \
         dynamics, 6 efficiency [1]",
    );
    let mut diagnosis_estimates = per_component(
        "",
        FieldKind::Number,
        "fault size while faulty (value, offset, gain or drift per s; natural frequency of \
         changed dynamics [rad/s]) [unit of the signal]",
    );
    diagnosis_estimates.extend(PITCH_ACTUATORS.iter().map(|&c| {
        (
            format!("{}_damping_ratio", COMPONENT_NAMES[c]),
            FieldKind::Number,
            "damping ratio while faulty with changed dynamics [1]".to_owned(),
        )
    }));
    let units = ["m/s", "rad/s", "rad/s", "rad/s", "rad/s", "N*m", "W"];
    let mut corrected: Vec<(String, FieldKind, String)> = estimation::diagnosis::SENSOR_NAMES
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let unit = units.get(i).copied().unwrap_or("deg");
            (
                (*n).to_owned(),
                FieldKind::Number,
                format!("corrected reading [{unit}]"),
            )
        })
        .collect();
    corrected.extend(estimation::diagnosis::SENSOR_NAMES.iter().map(|n| {
        (
            format!("{n}_source"),
            FieldKind::Integer,
            "0 its reading, 1 the twin sensor, 2 a model (analytical redundancy), 3 unavailable \
             (faulty, nothing healthy measures it: the reading) [1]"
                .to_owned(),
        )
    }));
    let sigma = residual_sigma.copied().unwrap_or_default();
    let residuals: Vec<(String, FieldKind, String)> = estimation::diagnosis::RESIDUAL_NAMES
        .iter()
        .zip(sigma)
        .map(|(n, s)| {
            (
                (*n).to_owned(),
                FieldKind::Number,
                format!(
                    "residual; whitened = residual / (scale x sigma), sigma = {s:e} \
                     [unit of its signal]"
                ),
            )
        })
        .collect();
    let scales: Vec<(String, FieldKind, String)> = estimation::diagnosis::RESIDUAL_NAMES
        .iter()
        .map(|n| {
            (
                (*n).to_owned(),
                FieldKind::Number,
                "operating-point scale of the residual's noise [1]".to_owned(),
            )
        })
        .collect();
    let mut specs = vec![
        spec(
            "/inputs",
            "fdid/msg/Inputs",
            "The sample's decoded inputs",
            inputs,
        ),
        spec(
            "/estimates/state",
            "fdid/msg/StateEstimate",
            "Estimated plant state x̂",
            numbers(state_names, "model unit"),
        ),
        spec(
            "/estimates/faults",
            "fdid/msg/FaultEstimate",
            "Fault estimates f̂ (4-21)",
            numbers(fault_names, "channel unit"),
        ),
        spec(
            "/estimates/residual",
            "fdid/msg/OutputResidual",
            "Output residual y − C̄x̂",
            vec![
                ("omega_r".into(), FieldKind::Number, "[rad/s]".into()),
                ("omega_g".into(), FieldKind::Number, "[rad/s]".into()),
                ("beta".into(), FieldKind::Number, "[deg]".into()),
                ("tau_g".into(), FieldKind::Number, "[N*m]".into()),
            ],
        ),
        spec(
            "/compensation",
            "fdid/msg/Compensation",
            "Compensated command u_c (4-26), corrected measurement y_c (4-22)",
            vec![
                (
                    "generator_torque_ref_compensated".into(),
                    FieldKind::Number,
                    "[N*m]".into(),
                ),
                (
                    "pitch_ref_compensated".into(),
                    FieldKind::Number,
                    "[deg]".into(),
                ),
                (
                    "rotor_speed_corrected".into(),
                    FieldKind::Number,
                    "[rad/s]".into(),
                ),
                (
                    "compensating".into(),
                    FieldKind::Bool,
                    "the correction is applied [1]".into(),
                ),
                (
                    "pass_through_reasons".into(),
                    FieldKind::Integer,
                    "bit k: HealthIssue k (input_stale, non_finite, residual_exceeded, \
                     estimate_implausible, observer_failed, time_step, shape, input_silent) [1]"
                        .into(),
                ),
            ],
        ),
        spec(
            "/alarms",
            "fdid/msg/Alarms",
            "Alarm state per fault channel",
            alarms,
        ),
        spec(
            "/status",
            "fdid/msg/Status",
            "Daemon status and counters",
            vec![
                (
                    "state".into(),
                    FieldKind::Integer,
                    "0 starting, 1 compensating, 2 pass-through [1]".into(),
                ),
                ("frames_in".into(), FieldKind::Integer, "[1]".into()),
                ("unknown_ids".into(), FieldKind::Integer, "[1]".into()),
                ("malformed".into(), FieldKind::Integer, "[1]".into()),
                ("counter_jumps".into(), FieldKind::Integer, "[1]".into()),
                ("error_frames".into(), FieldKind::Integer, "[1]".into()),
                ("stale_ticks".into(), FieldKind::Integer, "[1]".into()),
                ("saturated".into(), FieldKind::Integer, "[1]".into()),
                ("log_dropped".into(), FieldKind::Integer, "[1]".into()),
            ],
        ),
    ];
    if residual_sigma.is_some() {
        specs.push(spec(
            "/diagnosis/state",
            "fdid/msg/DiagnosisState",
            "Diagnosis bank: state of each component",
            diagnosis_state,
        ));
        specs.push(spec(
            "/diagnosis/classes",
            "fdid/msg/DiagnosisClasses",
            "Diagnosis bank: fault class of each faulty component",
            diagnosis_classes,
        ));
        specs.push(spec(
            "/diagnosis/estimates",
            "fdid/msg/DiagnosisEstimates",
            "Diagnosis bank: fault size of each faulty component",
            diagnosis_estimates,
        ));
        specs.push(spec(
            "/diagnosis/residuals",
            "fdid/msg/DiagnosisResiduals",
            "Diagnosis bank: residuals",
            residuals,
        ));
        specs.push(spec(
            "/diagnosis/scales",
            "fdid/msg/DiagnosisScales",
            "Diagnosis bank: operating-point scale of each residual's noise (1 except for the \
             power residuals and the drive train's balance)",
            scales,
        ));
        specs.push(spec(
            "/diagnosis/corrected",
            "fdid/msg/CorrectedReadings",
            "Corrected reading of each sensor and its source",
            corrected,
        ));
    }
    specs
}

/// Events into the MCAP log and the service manager.
pub struct LoggedEvents {
    log: LogSender,
    ids: Vec<TopicId>,
    service: Service,
    started: Instant,
    last_alarms: Vec<(bool, AlarmSeverity)>,
    last_state: DaemonState,
    values: Vec<f64>,
    n_states: usize,
    last_status_s: u64,
    service_error_logged: bool,
    /// Components isolated at the last step (for the raise and clear events).
    last_faulty: estimation::diagnosis::Components,
    /// Whether the residual-level topics are logged.
    residuals: bool,
    /// Whether `READY=1` went out (after the loop's first turn on an open bus).
    ready_sent: bool,
    /// When the last `bus` event of the current wait was logged [ns].
    last_waiting_event_ns: Option<u64>,
}

/// How much each attempt to open a missing interface extends systemd's start-up timeout.
const START_EXTENSION: std::time::Duration = std::time::Duration::from_secs(10);
/// At most one `bus` event per this while the interface is being waited for [ns].
const WAITING_EVENT_INTERVAL_NS: u64 = 10_000_000_000;

/// The `STATUS=` line after a step: what the daemon does (and why it passes the command
/// through), then its counters.
#[must_use]
pub fn status_line(state: DaemonState, reasons: &[String], c: &super::Counters) -> String {
    let doing = match state {
        DaemonState::Starting => "starting".to_owned(),
        DaemonState::Compensating => "compensating".to_owned(),
        DaemonState::PassThrough if reasons.is_empty() => {
            "passing the controller's command through (re-engage hold-off)".to_owned()
        }
        DaemonState::PassThrough => format!(
            "passing the controller's command through ({})",
            reasons.join(", ")
        ),
    };
    format!(
        "{doing}; {} steps, {} stale, {} malformed frames",
        c.steps, c.stale_ticks, c.malformed
    )
}

impl LoggedEvents {
    /// Events to `log` (topic ids in the order of [`topics`], made for `n_states` plant
    /// states) and `service`.
    #[must_use]
    pub fn new(log: LogSender, ids: Vec<TopicId>, service: Service, n_states: usize) -> Self {
        Self {
            log,
            ids,
            service,
            started: Instant::now(),
            last_alarms: Vec::new(),
            last_state: DaemonState::Starting,
            values: Vec::with_capacity(64),
            n_states,
            last_status_s: 0,
            service_error_logged: false,
            last_faulty: 0,
            residuals: false,
            ready_sent: false,
            last_waiting_event_ns: None,
        }
    }

    /// Also logs the residual-level diagnostics (`/estimates/residual`, `/diagnosis/residuals`,
    /// `/diagnosis/scales`; `log.residuals`): without them their channels stay empty.
    #[must_use]
    pub fn with_residuals(mut self, on: bool) -> Self {
        self.residuals = on;
        self
    }

    /// Sends the values gathered for `topic` if it is logged at all: the residual-level topics
    /// only with [`LoggedEvents::with_residuals`].
    fn residual_numbers(&mut self, topic: usize, time_ns: u64, sample: u64) {
        if self.residuals {
            self.numbers(topic, time_ns, sample);
        } else {
            self.values.clear();
        }
    }

    /// `READY=1`, once: the bus is open and the loop's first turn ran (a step, or the first
    /// heartbeat, which goes out right after the bus opened). Not the first step: that needs
    /// the turbine's frames, and a controller off for maintenance must not fail the start.
    fn mark_ready(&mut self) {
        if !self.ready_sent {
            self.ready_sent = true;
            if let Err(e) = self.service.ready() {
                self.service_error(&e);
            }
            self.last_status_s = u64::MAX;
        }
    }

    /// The watchdog from a turn of the loop that ran no step (the bus failed, or is being
    /// reopened): only after `READY=1`, as systemd arms the watchdog then; before it, the
    /// start-up timeout applies.
    fn watchdog_while_running(&mut self) {
        if self.ready_sent
            && let Err(e) = self.service.watchdog_if_due(Instant::now())
        {
            self.service_error(&e);
        }
    }

    fn numbers(&mut self, topic: usize, time_ns: u64, sample: u64) {
        if let Some(&id) = self.ids.get(topic) {
            self.log.send(LogRecord::Numbers(NumbersRecord::new(
                id,
                time_ns,
                sample,
                &self.values,
            )));
        }
        self.values.clear();
    }

    fn event(&self, time_ns: u64, severity: Severity, name: &'static str, message: String) {
        match severity {
            Severity::Error | Severity::Critical => tracing::error!("{message}"),
            Severity::Warning => tracing::warn!("{message}"),
            _ => tracing::info!("{message}"),
        }
        self.log.send(LogRecord::Event {
            time_ns,
            severity,
            name,
            message,
        });
    }

    /// A failed notification to the service manager, logged once.
    fn service_error(&mut self, e: &crate::service::ServiceError) {
        if !self.service_error_logged {
            self.service_error_logged = true;
            tracing::warn!("service manager notification failed (logged once): {e}");
        }
    }

    /// Records dropped by the log so far.
    #[must_use]
    pub fn log_dropped(&self) -> u64 {
        self.log.dropped()
    }
}

impl LoggedEvents {
    /// The bank's two topics and its raise and clear events.
    fn diagnosis(&mut self, d: &super::core::DiagnosisSnapshot, t: u64, k: u64) {
        let step = &d.step;
        for c in 0..COMPONENT_NAMES.len() {
            let bit = |set: u32| f64::from(u8::from(set & (1 << c) != 0));
            self.values
                .push(2.0 * bit(step.faulty) + bit(step.ambiguous & !step.faulty));
        }
        self.values.push(f64::from(u8::from(step.unexplained)));
        self.numbers(7, t, k);
        self.values
            .extend(step.estimates.iter().map(|e| f64::from(e.class.code())));
        self.numbers(8, t, k);
        self.values.extend(step.estimates.iter().map(|e| e.value));
        self.values.extend(
            PITCH_ACTUATORS
                .iter()
                .map(|&c| step.estimates.get(c).map_or(f64::NAN, |e| e.damping_ratio)),
        );
        self.numbers(9, t, k);
        self.values.extend_from_slice(&d.residuals);
        self.residual_numbers(10, t, k);
        self.values.extend_from_slice(&d.scales);
        self.residual_numbers(11, t, k);
        self.values.extend_from_slice(&d.corrected.values);
        self.values
            .extend(d.corrected.sources.iter().map(|s| f64::from(s.code())));
        self.numbers(12, t, k);
        let (raised, cleared) = (
            step.faulty & !self.last_faulty,
            self.last_faulty & !step.faulty,
        );
        for (c, name) in COMPONENT_NAMES.iter().enumerate() {
            if raised & (1 << c) != 0 {
                self.event(
                    t,
                    Severity::Warning,
                    "diagnosis",
                    format!("sample {k}: {name} isolated as faulty"),
                );
            }
            if cleared & (1 << c) != 0 {
                self.event(
                    t,
                    Severity::Info,
                    "diagnosis",
                    format!("sample {k}: {name} cleared"),
                );
            }
        }
        self.last_faulty = step.faulty;
    }
}

impl Events for LoggedEvents {
    fn frame(&mut self, rx: bool, frame: &Frame, time_ns: u64) {
        self.log.send(LogRecord::Frame(FrameRecord {
            time_ns,
            rx,
            frame: *frame,
        }));
    }

    fn step(&mut self, core: &Core) {
        let Some(r) = core.last_report() else {
            return;
        };
        let (t, k) = (r.time_ns, r.sample);
        self.values.extend_from_slice(&r.inputs);
        self.values.push(f64::from(u8::from(r.stale)));
        self.numbers(0, t, k);
        let s = &r.step;
        // x̂ of the plant states (the augmented state's fault parts are /estimates/faults).
        let n = self.n_states.min(s.x_hat.len());
        self.values
            .extend_from_slice(s.x_hat.get(..n).unwrap_or_default());
        self.numbers(1, t, k);
        self.values.extend_from_slice(&s.fault);
        self.numbers(2, t, k);
        self.values.extend_from_slice(&s.output_residual);
        self.residual_numbers(3, t, k);
        let first = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        self.values
            .extend_from_slice(&[first(&s.u_c, 0), first(&s.u_c, 1), first(&s.y_c, 0)]);
        self.values.push(f64::from(u8::from(s.compensating)));
        self.values.push(f64::from(s.pass_through.bits()));
        self.numbers(4, t, k);
        for a in &s.alarms {
            self.values.push(f64::from(u8::from(a.active)));
            self.values.push(f64::from(u8::from(a.latched)));
            self.values.push(match a.severity {
                AlarmSeverity::Normal => 0.0,
                AlarmSeverity::Warning => 1.0,
                AlarmSeverity::Critical => 2.0,
            });
        }
        self.numbers(5, t, k);
        let c = core.counters();
        let state = core.state();
        self.values.extend_from_slice(&[
            f64::from(state as u8),
            c.frames_in as f64,
            c.unknown_ids as f64,
            c.malformed as f64,
            c.counter_jumps as f64,
            c.error_frames as f64,
            c.stale_ticks as f64,
            c.saturated as f64,
            self.log.dropped() as f64,
        ]);
        self.numbers(6, t, k);
        if let Some(d) = &r.diagnosis {
            self.diagnosis(d, t, k);
        }

        // Events: alarm and state changes.
        if self.last_alarms.len() != s.alarms.len() {
            self.last_alarms = vec![(false, AlarmSeverity::Normal); s.alarms.len()];
        }
        for (j, a) in s.alarms.iter().enumerate() {
            let before = self
                .last_alarms
                .get(j)
                .copied()
                .unwrap_or((false, a.severity));
            if (a.active, a.severity) != before {
                let (severity, what) = if a.active {
                    (
                        if a.severity == AlarmSeverity::Critical {
                            Severity::Critical
                        } else {
                            Severity::Warning
                        },
                        format!("raised ({:?})", a.severity),
                    )
                } else {
                    (Severity::Info, "cleared".to_owned())
                };
                self.event(
                    t,
                    severity,
                    "alarm",
                    format!("sample {k}: alarm of fault channel {j} {what}"),
                );
            }
            if let Some(x) = self.last_alarms.get_mut(j) {
                *x = (a.active, a.severity);
            }
        }
        if state != self.last_state {
            let reasons: Vec<String> = HealthIssue::ALL
                .iter()
                .filter(|i| s.pass_through.contains(**i) || s.episode.contains(**i))
                .map(|i| format!("{i:?}"))
                .collect();
            let (severity, message) = match state {
                DaemonState::PassThrough => (
                    Severity::Warning,
                    format!(
                        "sample {k}: passing the controller's command through ({})",
                        if reasons.is_empty() {
                            format!("re-engage hold-off, {} samples left", s.holdoff_remaining)
                        } else {
                            reasons.join(", ")
                        }
                    ),
                ),
                _ => (Severity::Info, format!("sample {k}: {state:?}")),
            };
            self.event(t, severity, "state", message);
            self.last_state = state;
        }
        self.mark_ready();
        // The watchdog from the loop's steps: a step runs every sample, and on a silent bus
        // every input timeout, so a hung loop stops it. Pass-through is a correct state, not a
        // reason to be restarted (its reasons are on the bus, in STATUS= and in the log).
        if let Err(e) = self.service.watchdog_if_due(Instant::now()) {
            self.service_error(&e);
        }
        let secs = self.started.elapsed().as_secs();
        if secs != self.last_status_s {
            self.last_status_s = secs;
            let reasons: Vec<String> = HealthIssue::ALL
                .iter()
                .filter(|i| s.pass_through.contains(**i) || s.episode.contains(**i))
                .map(|i| format!("{i:?}"))
                .collect();
            let status = status_line(state, &reasons, &c);
            if let Err(e) = self.service.status(&status) {
                self.service_error(&e);
            }
        }
    }

    fn bus_waiting(&mut self, error: &BusError, since_ns: u64, time_ns: u64) {
        let waited_s = time_ns.saturating_sub(since_ns) as f64 * 1e-9;
        let status = if self.ready_sent {
            format!("bus down, reopening it for {waited_s:.0} s (outputs stopped): {error}")
        } else {
            // Before READY the start-up timeout runs: each attempt extends it, so that a
            // hot-plugged adapter can be waited for as long as it takes.
            if let Err(e) = self.service.extend_start_timeout(START_EXTENSION) {
                self.service_error(&e);
            }
            format!("waiting for the interface for {waited_s:.0} s: {error}")
        };
        if let Err(e) = self.service.status(&status) {
            self.service_error(&e);
        }
        // Each attempt is a turn of the loop: it is alive, waiting for its bus.
        self.watchdog_while_running();
        if self
            .last_waiting_event_ns
            .is_none_or(|t| time_ns.saturating_sub(t) >= WAITING_EVENT_INTERVAL_NS)
        {
            self.last_waiting_event_ns = Some(time_ns);
            self.event(time_ns, Severity::Warning, "bus", status);
        }
    }

    fn heartbeat(&mut self, core: &Core, _time_ns: u64) {
        self.mark_ready();
        // A heartbeat is a turn of the loop: on a bus where the turbine sends nothing (yet),
        // no step runs, and the loop is alive all the same.
        self.watchdog_while_running();
        let secs = self.started.elapsed().as_secs();
        if core.counters().steps == 0 && secs != self.last_status_s {
            self.last_status_s = secs;
            if let Err(e) = self
                .service
                .status("on the bus, waiting for the turbine's first input frame")
            {
                self.service_error(&e);
            }
        }
    }

    fn bus_open(&mut self, interface: &str, time_ns: u64) {
        self.last_waiting_event_ns = None;
        self.event(time_ns, Severity::Info, "bus", format!("{interface} open"));
        let status = format!("{interface} open, waiting for the first sample");
        if let Err(e) = self.service.status(&status) {
            self.service_error(&e);
        }
        self.watchdog_while_running();
    }

    fn bus_error(&mut self, error: &BusError) {
        let t = u64::try_from(self.started.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.event(t, Severity::Error, "bus", error.to_string());
        self.watchdog_while_running();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_status_line_says_what_the_daemon_does_and_why() {
        let c = super::super::Counters {
            steps: 12,
            stale_ticks: 3,
            malformed: 1,
            ..Default::default()
        };
        assert_eq!(
            status_line(DaemonState::Compensating, &[], &c),
            "compensating; 12 steps, 3 stale, 1 malformed frames"
        );
        let reasons = ["InputStale".to_owned(), "ResidualExceeded".to_owned()];
        assert_eq!(
            status_line(DaemonState::PassThrough, &reasons, &c),
            "passing the controller's command through (InputStale, ResidualExceeded); 12 \
             steps, 3 stale, 1 malformed frames"
        );
        assert!(status_line(DaemonState::PassThrough, &[], &c).contains("re-engage hold-off"));
    }

    #[test]
    fn every_topic_fits_the_log_with_and_without_the_diagnosis_bank() {
        let states = vec!["omega_r".to_owned(); 6];
        let faults = vec!["tau_g_ref".to_owned(), "omega_r".to_owned()];
        let inputs: Vec<String> = (0..15).map(|i| format!("input_{i}")).collect();
        let sigma = [0.5; estimation::diagnosis::RESIDUAL_COUNT];
        for diagnosis in [false, true] {
            let specs = topics(&inputs, &states, &faults, diagnosis.then_some(&sigma));
            assert_eq!(specs.len(), if diagnosis { 13 } else { 7 });
            if diagnosis {
                // σ is in the residuals' schema exactly (the shortest form that reads back).
                let residuals = specs.iter().find(|s| s.topic == "/diagnosis/residuals");
                let (_, _, comment) = &residuals.unwrap().fields[0];
                assert!(comment.contains("sigma = 5e-1 "), "{comment}");
                assert_eq!("5e-1".parse::<f64>().unwrap(), 0.5);
                let odd = 0.1 + 0.2;
                assert_eq!(format!("{odd:e}").parse::<f64>().unwrap(), odd);
            }
            for spec in &specs {
                assert!(
                    spec.fields.len() <= crate::mcap_log::MAX_FIELDS,
                    "{}: {} fields",
                    spec.topic,
                    spec.fields.len()
                );
            }
        }
    }
}
