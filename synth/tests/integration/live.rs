//! `synth turbine` without CAN: the live turbine against an in-memory fake daemon (a closure
//! that answers each complete sample, or not), and the command line's start-up errors.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use fdid_can::{BlockingTransport, BusError, Frame};
use fdid_dbc::Dbc;
use synth::closed_loop::{ActuatorSetpoints, LoopElement, Tick};
use synth::controller::ControllerOutput;
use synth::live::{self, LiveConfig, LiveReport, LiveTurbine};
use synth::output::{OutputError, RunWriter};
use synth::record::Sample;
use synth::scenario::{Scenario, builtin};
use synth::sensors::{SENSOR_COUNT, SensorId};
use synth::sim::Simulation;

const DBC_TEXT: &str = include_str!("../../../dbc/turbine.dbc");

fn dbc() -> Dbc {
    Dbc::parse(DBC_TEXT, "turbine.dbc").unwrap()
}

fn scenario(duration_s: f64) -> Scenario {
    let mut s = builtin::resolve("thesis").unwrap();
    s.duration_s = duration_s;
    s.faults.retain(|f| f.window.start_s < duration_s);
    s
}

/// One sample's input frames as the fake daemon decoded them, by signal name.
#[derive(Debug, Clone, Default)]
struct Input {
    index: u64,
    counter: u8,
    values: HashMap<String, f64>,
}

/// What the fake daemon answers to a sample.
#[derive(Debug, Clone, Copy)]
struct Reply {
    torque_nm: f64,
    pitch_deg: f64,
    rotor_speed_corrected: f64,
    /// A substitute for `generator_speed_m1` (flagged in `Fdid_Corrected_Sources`).
    generator_speed_substitute: Option<f64>,
    state: u8,
}

/// A bus with a fake daemon behind it: once the 6 input frames of a sample have arrived it asks
/// `answer` and queues the 5 output frames (commands, corrected, estimates, alarms, status,
/// with its own rolling counter; with a substitute, its two frames before the status). An
/// empty queue waits out the timeout, as a socket would.
struct FakeBus<F: FnMut(&Input) -> Option<Reply>> {
    dbc: Dbc,
    answer: F,
    current: Input,
    frames_in_sample: usize,
    samples: u64,
    counter: u8,
    queue: VecDeque<Frame>,
    /// Every input sample received, decoded.
    inputs: Vec<Input>,
    /// Every input frame received, per sample.
    frames: Vec<Vec<Frame>>,
    /// Sends fail (interface down) for the samples in this range.
    down: std::ops::Range<u64>,
    /// Samples whose sending started.
    sends: u64,
}

impl<F: FnMut(&Input) -> Option<Reply>> FakeBus<F> {
    fn new(answer: F) -> Self {
        Self {
            dbc: dbc(),
            answer,
            current: Input::default(),
            frames_in_sample: 0,
            samples: 0,
            counter: 0,
            queue: VecDeque::new(),
            inputs: Vec::new(),
            frames: Vec::new(),
            down: 0..0,
            sends: 0,
        }
    }

    fn push(&mut self, name: &str, values: &[(&str, f64)]) {
        let m = self.dbc.message(name).unwrap();
        let mut v = vec![0.0; m.signals().len()];
        for (signal, x) in values {
            v[m.signal_index(signal).unwrap()] =
                m.signals()[m.signal_index(signal).unwrap()].clamp(*x);
        }
        let mut data = [0_u8; 8];
        let dlc = m.encode(&v, self.counter, &mut data).unwrap();
        self.queue
            .push_back(Frame::classic(m.id, m.extended, &data[..dlc]));
    }
}

impl<F: FnMut(&Input) -> Option<Reply>> BlockingTransport for FakeBus<F> {
    fn interface(&self) -> &str {
        "fake0"
    }

    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        if self.frames_in_sample == 0 {
            self.sends += 1;
        }
        if self.down.contains(&(self.sends - 1)) {
            return Err(BusError::Send {
                interface: "fake0".to_owned(),
                id: frame.id,
                error: std::io::Error::from_raw_os_error(100),
                retryable: false,
            });
        }
        let m = self.dbc.message_by_id(frame.id, false).unwrap();
        let mut values = vec![0.0; m.signals().len()];
        let decoded = m.decode(frame.payload(), &mut values).unwrap();
        if self.frames_in_sample == 0 {
            self.current = Input {
                index: self.samples,
                counter: decoded.counter.unwrap(),
                values: HashMap::new(),
            };
            self.frames.push(Vec::new());
        }
        assert_eq!(
            decoded.counter,
            Some(self.current.counter),
            "counter within a sample"
        );
        for (signal, v) in m.signals().iter().zip(values) {
            if signal.name != "counter" && signal.name != "checksum" {
                self.current.values.insert(signal.name.clone(), v);
            }
        }
        self.frames.last_mut().unwrap().push(*frame);
        self.frames_in_sample += 1;
        if self.frames_in_sample == 6 {
            self.frames_in_sample = 0;
            self.samples += 1;
            let input = self.current.clone();
            if let Some(r) = (self.answer)(&input) {
                self.push(
                    "Fdid_Commands",
                    &[
                        ("generator_torque_ref_compensated", r.torque_nm),
                        ("pitch_ref_compensated", r.pitch_deg),
                    ],
                );
                self.push(
                    "Fdid_Corrected",
                    &[("rotor_speed_corrected", r.rotor_speed_corrected)],
                );
                self.push("Fdid_FaultEstimates", &[]);
                self.push("Fdid_Alarms", &[]);
                if let Some(g) = r.generator_speed_substitute {
                    self.push(
                        "Fdid_Corrected_Speed_M1",
                        &[("generator_speed_m1_corrected", g)],
                    );
                    self.push(
                        "Fdid_Corrected_Sources",
                        &[
                            ("generator_speed_m1_substituted", 1.0),
                            ("generator_speed_m1_source", 1.0),
                        ],
                    );
                }
                self.push(
                    "Fdid_Status",
                    &[("state", f64::from(r.state)), ("reason_input_stale", 1.0)],
                );
                self.counter = (self.counter + 1) % 16;
            }
            self.inputs.push(input);
        }
        Ok(())
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        match self.queue.pop_front() {
            Some(frame) => Ok(Some(frame)),
            None => {
                std::thread::sleep(timeout);
                Ok(None)
            }
        }
    }
}

/// Keeps every sample.
#[derive(Default)]
struct Collect(Vec<Sample>);

impl RunWriter for Collect {
    fn write_sample(&mut self, s: &Sample) -> Result<(), OutputError> {
        self.0.push(s.clone());
        Ok(())
    }
}

fn lockstep(timeout_ms: u64) -> LiveConfig {
    LiveConfig {
        lockstep: true,
        reply_timeout: Duration::from_millis(timeout_ms),
        drop_frame_every: None,
        apply_replies: true,
    }
}

/// Runs `scenario` live against `answer`; returns the samples, the report and the fake bus's
/// record of what it received.
fn run_live<F: FnMut(&Input) -> Option<Reply>>(
    scenario: &Scenario,
    config: LiveConfig,
    answer: F,
) -> (Vec<Sample>, LiveReport, Vec<Input>, Vec<Vec<Frame>>) {
    let mut turbine = LiveTurbine::new(FakeBus::new(answer), dbc(), config).unwrap();
    let mut sim = Simulation::new(scenario).unwrap();
    let mut out = Collect::default();
    let cancel = AtomicBool::new(false);
    let report = live::run(&mut sim, &mut turbine, &mut out, &cancel, |_| {}).unwrap();
    let bus = turbine.bus_mut();
    let inputs = std::mem::take(&mut bus.inputs);
    let frames = std::mem::take(&mut bus.frames);
    (out.0, report, inputs, frames)
}

fn v(input: &Input, name: &str) -> f64 {
    input.values[name]
}

/// Passes the raw command through, as the daemon does in pass-through.
fn pass_through(input: &Input) -> Option<Reply> {
    Some(Reply {
        torque_nm: v(input, "generator_torque_ref"),
        pitch_deg: v(input, "pitch_ref"),
        rotor_speed_corrected: v(input, "rotor_speed_m1"),
        generator_speed_substitute: None,
        state: 2,
    })
}

#[test]
fn the_daemons_commands_are_applied_when_it_answers_and_the_raw_command_when_not() {
    let unanswered = |k: u64| k % 7 == 3;
    let (samples, report, _, _) = run_live(&scenario(5.0), lockstep(5), |input| {
        (!unanswered(input.index)).then(|| Reply {
            torque_nm: v(input, "generator_torque_ref") + 1000.0,
            pitch_deg: v(input, "pitch_ref") + 0.5,
            rotor_speed_corrected: v(input, "rotor_speed_m1"),
            generator_speed_substitute: None,
            state: 1,
        })
    });
    assert_eq!(samples.len(), 500);
    let mut expected_raw = 0;
    for s in &samples {
        let c = &s.commands;
        if unanswered(s.index) {
            expected_raw += 1;
            assert_eq!(c.generator_torque_setpoint_nm, c.generator_torque_ref_nm);
            assert_eq!(c.pitch_setpoint_deg, [c.pitch_ref_deg; 3]);
        } else {
            // Twice quantised (the input frame, then the reply): within one step.
            assert!(
                (c.generator_torque_setpoint_nm - (c.generator_torque_ref_nm + 1000.0)).abs()
                    <= 0.01 + 1e-9,
                "sample {}: {} vs {}",
                s.index,
                c.generator_torque_setpoint_nm,
                c.generator_torque_ref_nm
            );
            let pitch = c.pitch_ref_deg.max(-20.0) + 0.5;
            for p in c.pitch_setpoint_deg {
                assert!((p - pitch).abs() <= 0.01 + 1e-9, "sample {}", s.index);
            }
        }
    }
    assert_eq!(report.samples, 500);
    assert_eq!(report.raw_commands_applied, expected_raw);
    assert_eq!(report.daemon_commands_applied, 500 - expected_raw);
    assert_eq!(report.reply_timeouts, expected_raw);
    assert_eq!(report.first_timeout_sample, Some(3));
    assert_eq!(report.last_reply_sample, Some(499));
    let status = report.last_status.unwrap();
    assert_eq!(status.state, 1);
    assert_eq!(status.reasons.len(), 8);
    assert_eq!(status.reasons[0], ("reason_input_stale".to_owned(), true));
    assert!(status.reasons[1..].iter().all(|(_, bit)| !bit));
    assert!(report.max_reply_latency_ms >= report.mean_reply_latency_ms);
}

#[test]
fn after_three_lockstep_timeouts_the_turbine_stops_waiting_until_the_daemon_answers_again() {
    let started = Instant::now();
    let (_, report, _, _) = run_live(&scenario(10.0), lockstep(200), |_| None);
    // Waiting out every sample would take 200 s.
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "{:?}",
        started.elapsed()
    );
    assert_eq!(report.samples, 1000);
    assert_eq!(report.reply_timeouts, 3);
    assert_eq!(report.first_timeout_sample, Some(0));
    assert_eq!(report.raw_commands_applied, 1000);
    assert_eq!(report.daemon_commands_applied, 0);
    assert_eq!(report.last_reply_sample, None);
    assert_eq!(report.last_status, None);

    // A daemon that starts answering at sample 50: applied from then on, and the turbine
    // waits again.
    let (samples, report, _, _) = run_live(&scenario(2.0), lockstep(50), |input| {
        (input.index >= 50).then(|| pass_through(input)).flatten()
    });
    assert_eq!(report.raw_commands_applied, 50);
    assert_eq!(report.reply_timeouts, 3);
    assert_eq!(report.daemon_commands_applied, 150);
    assert_eq!(report.last_reply_sample, Some(199));
    for s in &samples[..50] {
        assert_eq!(
            s.commands.generator_torque_setpoint_nm,
            s.commands.generator_torque_ref_nm
        );
    }
}

/// Records the array the controller reads, around the live turbine.
struct SeeCorrected<'a, B: BlockingTransport> {
    inner: &'a mut LiveTurbine<B>,
    corrected: Vec<[f64; SENSOR_COUNT]>,
}

impl<B: BlockingTransport> LoopElement for SeeCorrected<'_, B> {
    fn correct_sensors(
        &mut self,
        tick: Tick,
        measured: &[f64; SENSOR_COUNT],
        corrected: &mut [f64; SENSOR_COUNT],
    ) {
        self.inner.correct_sensors(tick, measured, corrected);
        self.corrected.push(*corrected);
    }

    fn compensate(
        &mut self,
        tick: Tick,
        controller: &ControllerOutput,
        measured: &[f64; SENSOR_COUNT],
        setpoints: &mut ActuatorSetpoints,
    ) {
        self.inner.compensate(tick, controller, measured, setpoints);
    }
}

#[test]
fn substitutes_reach_the_controllers_input_with_one_sample_delay() {
    let offset = 3.0;
    let silent_from = 150;
    // The thesis's corrected rotor speed (Fdid_Corrected) changes nothing: only flagged
    // substitutes are used.
    let answer = move |input: &Input| {
        (input.index < silent_from).then(|| Reply {
            rotor_speed_corrected: v(input, "rotor_speed_m1") + 0.1,
            generator_speed_substitute: (input.index % 2 == 0)
                .then(|| v(input, "generator_speed_m1") + offset),
            ..pass_through(input).unwrap()
        })
    };
    let mut turbine = LiveTurbine::new(FakeBus::new(answer), dbc(), lockstep(2)).unwrap();
    let mut sim = Simulation::new(&scenario(2.0)).unwrap();
    let mut element = SeeCorrected {
        inner: &mut turbine,
        corrected: Vec::new(),
    };
    let mut samples = Vec::new();
    while let Some(s) = sim.next_sample_with(&mut element) {
        samples.push(s.clone());
    }
    let corrected = element.corrected;
    let generator = SensorId::GeneratorSpeed1.index();
    // Twice quantised (the input frame and the reply), 0.01 rad/s steps.
    let tolerance = 0.01 + 1e-9;
    let mut substituted = 0;
    for (k, (s, c)) in samples.iter().zip(&corrected).enumerate() {
        let substitute_before = k >= 1 && k - 1 < silent_from as usize && (k - 1) % 2 == 0;
        if substitute_before {
            substituted += 1;
            let expected = samples[k - 1].measured[generator] + offset;
            assert!(
                (c[generator] - expected).abs() <= tolerance,
                "sample {k}: {} vs {expected}",
                c[generator]
            );
        } else {
            assert_eq!(c[generator], s.measured[generator], "sample {k}");
        }
        for (i, (ci, mi)) in c.iter().zip(&s.measured).enumerate() {
            if i != generator {
                assert_eq!(ci, mi, "sample {k}, sensor {i}");
            }
        }
        // The baseline controller reads the corrected generator speed.
        assert_eq!(s.commands.input_generator_speed_rad_s, c[generator]);
    }
    assert_eq!(substituted, 75);
}

#[test]
fn the_frames_of_a_sample_decode_back_to_its_measured_values_and_commands() {
    let (samples, report, inputs, frames) = run_live(&scenario(3.0), lockstep(5), pass_through);
    assert_eq!(inputs.len(), samples.len());
    assert_eq!(report.clamped_values, 0);
    let dbc = dbc();
    for ((s, input), frames) in samples.iter().zip(&inputs).zip(&frames) {
        assert_eq!(input.index, s.index);
        assert_eq!(u64::from(input.counter), s.index % 16);
        let ids: Vec<u32> = frames.iter().map(|f| f.id).collect();
        assert_eq!(ids, [0x100, 0x101, 0x102, 0x103, 0x104, 0x110]);
        let half_step = |name: &str| {
            let m = dbc
                .messages()
                .iter()
                .find(|m| m.signal_index(name).is_some() && m.id < 0x200)
                .unwrap();
            0.5 * m.signals()[m.signal_index(name).unwrap()].step() * (1.0 + 1e-9)
        };
        for sensor in SensorId::ALL {
            let got = v(input, sensor.name());
            let want = s.measured[sensor.index()];
            assert!(
                (got - want).abs() <= half_step(sensor.name()),
                "sample {}, {}: {got} vs {want}",
                s.index,
                sensor.name()
            );
        }
        let torque = v(input, "generator_torque_ref");
        assert!(
            (torque - s.commands.generator_torque_ref_nm).abs()
                <= half_step("generator_torque_ref")
        );
        let pitch = v(input, "pitch_ref");
        assert!(
            (pitch - s.commands.pitch_ref_deg.max(-20.0)).abs() <= half_step("pitch_ref"),
            "sample {}: {pitch} vs {}",
            s.index,
            s.commands.pitch_ref_deg
        );
    }
}

#[test]
fn with_a_pass_through_daemon_the_run_is_synth_generate_up_to_the_dbc_quantisation() {
    let scenario = scenario(60.0);
    let (live, report, _, _) = run_live(&scenario, lockstep(5), pass_through);
    let generated = Simulation::new(&scenario).unwrap().collect();
    assert_eq!(live.len(), generated.len());
    assert_eq!(report.daemon_commands_applied, 6000);
    assert_eq!(report.reply_timeouts, 0);
    let mut max_speed = 0.0_f64;
    let mut max_torque = 0.0_f64;
    for (l, g) in live.iter().zip(&generated) {
        assert_eq!(l.index, g.index);
        assert_eq!(l.time_s, g.time_s);
        // What the plant gets: the controller's command quantised by the DBC, twice at most
        // (the input frame, then the daemon's echo): within one step of 0.01 N·m / 0.01°.
        let c = &l.commands;
        assert!((c.generator_torque_setpoint_nm - c.generator_torque_ref_nm).abs() <= 0.01 + 1e-9);
        let q = c.generator_torque_setpoint_nm / 0.01;
        assert!(
            (q - q.round()).abs() < 1e-6,
            "torque setpoint on the 0.01 N·m grid"
        );
        for p in c.pitch_setpoint_deg {
            assert!((p - c.pitch_ref_deg.max(-20.0)).abs() <= 0.01 + 1e-9);
        }
        assert_eq!(c.region, g.commands.region, "sample {}", l.index);
        // The plant trajectory: the quantisation's effect is far below the sensor noise.
        max_speed =
            max_speed.max((l.truth.generator_speed_rad_s - g.truth.generator_speed_rad_s).abs());
        max_torque =
            max_torque.max((l.truth.generator_torque_nm - g.truth.generator_torque_nm).abs());
        assert_eq!(l.signals.hub_wind_m_s, g.signals.hub_wind_m_s);
        let active = |s: &Sample| s.faults.iter().map(|f| f.active).collect::<Vec<_>>();
        assert_eq!(active(l), active(g));
    }
    eprintln!("max |Δω_g| = {max_speed:e} rad/s, max |Δτ_g| = {max_torque:e} N·m");
    assert!(max_speed < 1e-4, "{max_speed}");
    assert!(max_torque < 0.1, "{max_torque}");
}

#[test]
fn a_bus_error_is_counted_and_taken_as_no_reply_and_the_run_goes_on() {
    let mut bus = FakeBus::new(pass_through);
    // Samples 100 to 119 cannot be sent.
    bus.down = 100..120;
    let mut turbine = LiveTurbine::new(bus, dbc(), lockstep(5)).unwrap();
    let mut sim = Simulation::new(&scenario(2.0)).unwrap();
    let mut out = Collect::default();
    let mut notices = Vec::new();
    let report = live::run(
        &mut sim,
        &mut turbine,
        &mut out,
        &AtomicBool::new(false),
        |n| {
            notices.push(format!("{n:?}"));
        },
    )
    .unwrap();
    assert_eq!(report.samples, 200);
    assert_eq!(report.bus_errors, 20);
    assert_eq!(report.raw_commands_applied, 20);
    assert_eq!(report.daemon_commands_applied, 180);
    assert_eq!(report.reply_timeouts, 0);
    assert_eq!(report.last_reply_sample, Some(199));
    assert!(
        notices.iter().any(|n| n.contains("BusError")),
        "{notices:?}"
    );
}

#[test]
fn a_cancelled_run_stops_at_the_end_of_the_tick_and_still_reports() {
    let mut turbine = LiveTurbine::new(FakeBus::new(pass_through), dbc(), lockstep(5)).unwrap();
    let mut sim = Simulation::new(&scenario(2.0)).unwrap();
    let mut out = Collect::default();
    let report = live::run(
        &mut sim,
        &mut turbine,
        &mut out,
        &AtomicBool::new(true),
        |_| {},
    )
    .unwrap();
    assert_eq!(out.0.len(), 1);
    assert_eq!(report.samples, 1);
    assert!(report.interrupted);
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["samples"], 1);
    assert_eq!(json["first_timeout_sample"], serde_json::Value::Null);
    assert_eq!(json["last_status"]["state"], 2);
    assert_eq!(json["last_status"]["reason_input_stale"], true);
    assert_eq!(json["out"], serde_json::Value::Null);
}

#[test]
fn in_real_time_ticks_are_paced_at_the_sample_time_and_a_wait_ends_before_the_next_tick() {
    let config = LiveConfig {
        lockstep: false,
        reply_timeout: Duration::from_millis(200),
        drop_frame_every: None,
        apply_replies: true,
    };
    let started = Instant::now();
    let (_, report, _, _) = run_live(&scenario(1.0), config, |_| None);
    let wall = started.elapsed();
    // 100 ticks at 10 ms; each wait cut at the next deadline minus 1 ms, never 200 ms.
    assert!(wall >= Duration::from_millis(990), "{wall:?}");
    assert!(wall < Duration::from_millis(1500), "{wall:?}");
    assert_eq!(report.reply_timeouts, 100);
    assert_eq!(report.raw_commands_applied, 100);

    let started = Instant::now();
    let (_, report, _, _) = run_live(&scenario(1.0), config, pass_through);
    assert!(started.elapsed() >= Duration::from_millis(990));
    assert_eq!(report.daemon_commands_applied, 100);
}

#[test]
fn the_cli_fails_at_start_naming_a_missing_interface() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_synth"))
        .args([
            "turbine",
            "--iface",
            "nosuchcan0",
            "--duration",
            "1",
            "--out",
        ])
        .arg(&out)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("nosuchcan0"), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(!out.exists());
}

/// Keeps the identifiers of the frames sent; never answers.
#[derive(Default)]
struct Silent(Vec<u32>);

impl BlockingTransport for Silent {
    fn interface(&self) -> &str {
        "silent0"
    }

    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        self.0.push(frame.id);
        Ok(())
    }

    fn recv_timeout(&mut self, _timeout: Duration) -> Result<Option<Frame>, BusError> {
        Ok(None)
    }
}

#[test]
fn drop_frame_every_leaves_out_the_last_input_frame_of_every_nth_sample() {
    let config = LiveConfig {
        drop_frame_every: Some(10),
        ..lockstep(1)
    };
    let mut turbine = LiveTurbine::new(Silent::default(), dbc(), config).unwrap();
    let mut sim = Simulation::new(&scenario(1.0)).unwrap();
    let cancel = AtomicBool::new(false);
    let report = live::run(
        &mut sim,
        &mut turbine,
        &mut Collect::default(),
        &cancel,
        |_| {},
    )
    .unwrap();
    // Samples 10, 20, …, 90 of the 100 lose one frame each.
    assert_eq!(report.frames_dropped, 9);
    let ids = &turbine.bus_mut().0;
    assert_eq!(ids.len(), 6 * 100 - 9);
    let per_sample: Vec<u32> = ids[..6].to_vec();
    let last = *per_sample.last().unwrap();
    assert_eq!(ids.iter().filter(|&&id| id == last).count(), 100 - 9);
    for &id in &per_sample[..5] {
        assert_eq!(ids.iter().filter(|&&i| i == id).count(), 100, "id {id:#x}");
    }
    assert!(
        report
            .to_string()
            .contains("9 input frames left out on purpose")
    );
}
