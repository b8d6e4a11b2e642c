//! `synth replay` without a CAN bus: loading (candump and MCAP), the time window, the
//! interface maps, the timing statistics, the schedule and the send loop on a memory sink, and
//! the command line's errors.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use fdid_can::candump::Problem;
use fdid_can::{BusError, Frame};
use fdid_dbc::Dbc;
use synth::output::SampleFrames;
use synth::replay::{
    CandumpProblem, InterfaceMap, MapError, Observer, Origin, Pace, Progress, Recording,
    ReplayError, ReplayFrame, ReplayOptions, Routes, Schedule, SendTo, TimingStats, replay,
};

const SHIPPED_DBC: &str = include_str!("../../../dbc/turbine.dbc");
const SYNTH: &str = env!("CARGO_BIN_EXE_synth");

fn dbc() -> Dbc {
    Dbc::parse(SHIPPED_DBC, "dbc/turbine.dbc").unwrap()
}

fn encoder() -> SampleFrames {
    SampleFrames::new(dbc(), "dbc/turbine.dbc").unwrap()
}

fn candump(text: &str) -> Result<Recording, ReplayError> {
    Recording::from_bytes(text.as_bytes(), "run.log", encoder())
}

/// A 5 s thesis run, generated once per test binary run under the target's test folder:
/// (run.mcap, run.log).
fn generated_run() -> &'static (PathBuf, PathBuf) {
    static RUN: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("replay-run");
        std::fs::create_dir_all(&dir).unwrap();
        let mcap = dir.join("run.mcap");
        let log = dir.join("run.log");
        let status = Command::new(SYNTH)
            .args([
                "generate",
                "--scenario",
                "thesis",
                "--duration",
                "5",
                "--quiet",
            ])
            .arg("--out")
            .arg(&mcap)
            .arg("--candump")
            .arg(&log)
            .status()
            .unwrap();
        assert!(status.success());
        (mcap, log)
    })
}

fn load(path: &Path) -> Recording {
    Recording::load(path, encoder()).unwrap()
}

// ---- candump ---------------------------------------------------------------------------------

#[test]
fn candump_frames_parsed_blank_and_comment_lines_skipped() {
    let rec = candump(
        "# a comment\n\
         (1.000000) can0 123#DEADBEEF\n\
         \n\
         (1.000500) can1 1ABCDEF0#\r\n\
         (1.001) can0 7FF#0102030405060708\n",
    )
    .unwrap();
    assert!(matches!(rec.origin, Origin::Candump));
    assert_eq!(rec.interfaces, ["can0", "can1"]);
    let f = &rec.frames;
    assert_eq!(f.len(), 3);
    assert_eq!(
        f[0],
        ReplayFrame {
            time_ns: 1_000_000_000,
            interface: 0,
            frame: Frame::new(0x123, &[0xde, 0xad, 0xbe, 0xef]),
        }
    );
    assert_eq!(f[1].time_ns, 1_000_500_000);
    assert_eq!(f[1].interface, 1);
    assert_eq!(
        (f[1].frame.id, f[1].frame.extended, f[1].frame.len),
        (0x1abc_def0, true, 0)
    );
    assert_eq!(f[2].frame.payload(), [1, 2, 3, 4, 5, 6, 7, 8]);
    assert_eq!(f[2].time_ns, 1_001_000_000);
}

#[test]
fn candump_out_of_order_lines_sorted_by_time() {
    let rec = candump("(2.0) can0 100#01\n(1.0) can0 101#02\n(2.0) can0 102#03\n").unwrap();
    let ids: Vec<u32> = rec.frames.iter().map(|f| f.frame.id).collect();
    assert_eq!(ids, [0x101, 0x100, 0x102]);
}

#[test]
fn candump_each_error_class_names_its_line() {
    let cases = [
        ("(0.1) can0 100##1DEAD", CandumpProblem::FdFrame),
        ("(0.1) can0 100#R", CandumpProblem::RemoteFrame),
        ("(0.1) can0 100#r2", CandumpProblem::RemoteFrame),
        (
            "(0.1) can0 20000004#000C000000000000",
            CandumpProblem::ErrorFrame,
        ),
        (
            "(0.1) can0 100##10000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000",
            CandumpProblem::Line(Problem::FdLength(65)),
        ),
        ("(0.1) can0 100#ABC", CandumpProblem::Line(Problem::Hex)),
        ("(0.1) can0 100#GG", CandumpProblem::Line(Problem::Hex)),
        ("(0.1) can0 100#00.11", CandumpProblem::Line(Problem::Hex)),
        (
            "(0.1) can0 100#000102030405060708",
            CandumpProblem::Line(Problem::TooLong(9)),
        ),
        (
            "(0.1) can0 10#00",
            CandumpProblem::Line(Problem::Identifier),
        ),
        (
            "(0.1) can0 800#00",
            CandumpProblem::Line(Problem::Identifier),
        ),
        (
            "(0.1) can0 XYZ#00",
            CandumpProblem::Line(Problem::Identifier),
        ),
        ("(0.1) can0 100", CandumpProblem::Line(Problem::Identifier)),
        ("(0.1) can0 100#00 T", CandumpProblem::Line(Problem::Fields)),
        ("(0.1) can0", CandumpProblem::Line(Problem::Fields)),
        ("0.1 can0 100#00", CandumpProblem::Line(Problem::Timestamp)),
        (
            "(abc) can0 100#00",
            CandumpProblem::Line(Problem::Timestamp),
        ),
        ("(0.1 can0 100#00", CandumpProblem::Line(Problem::Timestamp)),
    ];
    for (bad, expected) in cases {
        let text = format!("# header\n(0.0) can0 100#00\n\n{bad}\n(0.2) can0 100#00\n");
        let Err(error) = candump(&text) else {
            panic!("`{bad}` accepted");
        };
        let ReplayError::Candump { line, problem, .. } = &error else {
            panic!("`{bad}`: {error}");
        };
        assert_eq!((*line, *problem), (4, expected), "`{bad}`");
        let message = error.to_string();
        assert!(message.starts_with("run.log:4: "), "{message}");
        assert!(
            message.contains("expected") || message.contains("only classic"),
            "{message}"
        );
    }
}

#[test]
fn candump_not_utf8_is_an_error() {
    let bytes = b"(0.0) can0 100#00\n(0.1) can\xff0 100#00\n";
    let error = Recording::from_bytes(bytes, "x.log", encoder()).unwrap_err();
    assert!(matches!(
        error,
        ReplayError::Candump {
            line: 2,
            problem: CandumpProblem::Line(Problem::NotText),
            ..
        }
    ));
}

#[test]
fn candump_loop_gap_is_the_median_spacing() {
    let rec = candump(
        "(0.00) can0 100#00\n(0.00) can0 101#00\n(0.01) can0 100#00\n(0.02) can0 100#00\n(0.05) can0 100#00\n",
    )
    .unwrap();
    assert_eq!(rec.pass_gap_ns(), 10_000_000);
    let one = candump("(3.0) can0 100#00\n").unwrap();
    assert_eq!(one.pass_gap_ns(), 10_000_000);
}

// ---- MCAP ------------------------------------------------------------------------------------

#[test]
fn mcap_frames_equal_the_candump_writers() {
    let (mcap, log) = generated_run();
    let from_mcap = load(mcap);
    let from_log = load(log);
    let Origin::Mcap(m) = &from_mcap.origin else {
        panic!("not read as MCAP");
    };
    assert_eq!(m.sample_period_ns(), 10_000_000);
    assert_eq!(m.frames_per_sample(), 6);
    assert_eq!(from_mcap.interfaces, [""]);
    assert_eq!(from_log.interfaces, ["vcan0"]);
    assert_eq!(from_mcap.frames.len(), 500 * 6);
    assert_eq!(from_mcap.frames, from_log.frames);
    assert_eq!(from_mcap.pass_gap_ns(), 10_000_000);
}

#[test]
fn window_keeps_absolute_recording_times_from_inclusive_to_exclusive() {
    let (mcap, log) = generated_run();
    for path in [mcap, log] {
        let mut rec = load(path);
        rec.cut(Some(1.0), Some(2.0)).unwrap();
        assert_eq!(rec.frames.len(), 100 * 6);
        assert_eq!(rec.span_ns(), (1_000_000_000, 1_990_000_000));
        let mut rec = load(path);
        rec.cut(Some(4.5), None).unwrap();
        assert_eq!(rec.span_ns(), (4_500_000_000, 4_990_000_000));
        let mut rec = load(path);
        rec.cut(None, Some(0.02)).unwrap();
        assert_eq!(rec.frames.len(), 2 * 6);
        let mut rec = load(path);
        assert!(matches!(
            rec.cut(Some(10.0), Some(11.0)),
            Err(ReplayError::EmptyWindow { .. })
        ));
    }
}

#[test]
fn mcap_garbage_after_magic_is_an_error_naming_the_file() {
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    bytes.extend_from_slice(&[0; 40]);
    let error = Recording::from_bytes(&bytes, "broken.mcap", encoder()).unwrap_err();
    assert!(error.to_string().starts_with("broken.mcap: "), "{error}");
}

// ---- interface maps --------------------------------------------------------------------------

#[test]
fn map_values_parsed_and_bad_ones_explained() {
    let m: InterfaceMap = "can0=vcan1".parse().unwrap();
    assert_eq!((m.from.as_str(), m.to.as_str()), ("can0", "vcan1"));
    for bad in [
        "can0",
        "=vcan0",
        "can0=",
        "a=b=c",
        "can 0=vcan0",
        "averyveryverylongname=v",
    ] {
        let error = bad.parse::<InterfaceMap>().unwrap_err();
        assert_eq!(error, MapError::Syntax(bad.to_owned()));
        assert!(error.to_string().contains("expected OLD=NEW"));
    }
}

#[test]
fn routes_follow_canplayer() {
    let logged: Vec<String> = ["can0", "can1", "can2"].map(String::from).to_vec();
    let maps = ["can0=vcan1", "can2=vcan0", "can9=vcan2"].map(|m| m.parse().unwrap());
    let r = Routes::new(&logged, "vcan0", &maps).unwrap();
    assert_eq!(r.interfaces, ["vcan0", "vcan1"]);
    assert_eq!(r.route, [1, 0, 0]);
    assert_eq!(r.unused, ["can9"]);
    // Unmapped interfaces go to the default; an MCAP run's nameless interface too.
    let r = Routes::new(&[String::new()], "vcan3", &[]).unwrap();
    assert_eq!((r.interfaces, r.route), (vec!["vcan3".to_owned()], vec![0]));
    let dup = ["can0=vcan1", "can0=vcan2"].map(|m| m.parse().unwrap());
    assert_eq!(
        Routes::new(&logged, "vcan0", &dup),
        Err(MapError::Duplicate("can0".into()))
    );
}

// ---- timing ----------------------------------------------------------------------------------

#[test]
fn timing_statistics_of_known_errors() {
    let mut s = TimingStats::new();
    // 990 frames 10 µs late, 10 frames 2 ms late.
    for _ in 0..990 {
        s.record(10_000);
    }
    for _ in 0..10 {
        s.record(2_000_000);
    }
    assert_eq!(s.count(), 1000);
    assert!((s.mean_ns().unwrap() - 29_900.0).abs() < 1e-6);
    let p99 = s.quantile_ns(0.99).unwrap();
    assert!((10_000..11_000).contains(&p99), "{p99}");
    assert_eq!(s.quantile_ns(0.995), Some(2_000_000));
    assert_eq!(s.max_ns(), Some(2_000_000));
    assert_eq!(s.late_over_1ms(), 10);
}

#[test]
fn schedule_is_absolute_scaled_and_continues_across_passes() {
    let s = Schedule::new(100_000_000, 4_990_000_000, 10_000_000, 1.0);
    assert_eq!(s.offset(100_000_000, 0), Duration::ZERO);
    assert_eq!(s.offset(4_990_000_000, 0), Duration::from_millis(4890));
    // The next pass starts one gap after the last frame.
    assert_eq!(s.offset(100_000_000, 1), Duration::from_millis(4900));
    assert_eq!(s.offset(110_000_000, 2), Duration::from_millis(9810));
    let half = Schedule::new(100_000_000, 4_990_000_000, 10_000_000, 0.5);
    assert_eq!(half.offset(4_990_000_000, 0), Duration::from_millis(9780));
    let double = Schedule::new(100_000_000, 4_990_000_000, 10_000_000, 2.0);
    assert_eq!(double.offset(100_000_000, 1), Duration::from_millis(2450));
}

/// A sink keeping what it was sent (preallocated), cancelling after `stop_after` frames and
/// failing the frames in `fail`.
struct Memory<'a> {
    sent: Vec<(Instant, usize, Frame)>,
    stop_after: usize,
    cancel: &'a AtomicBool,
    fail: std::ops::Range<usize>,
    calls: usize,
}

impl<'a> Memory<'a> {
    fn new(stop_after: usize, cancel: &'a AtomicBool) -> Self {
        Self {
            sent: Vec::with_capacity(stop_after.min(4096)),
            stop_after,
            cancel,
            fail: 0..0,
            calls: 0,
        }
    }
}

impl SendTo for Memory<'_> {
    fn send(&mut self, interface: usize, frame: &Frame) -> Result<(), BusError> {
        self.calls += 1;
        if self.fail.contains(&(self.calls - 1)) {
            return Err(BusError::Send {
                interface: "mem0".into(),
                id: frame.id,
                error: std::io::Error::from_raw_os_error(100),
                retryable: false,
            });
        }
        self.sent.push((Instant::now(), interface, *frame));
        if self.sent.len() >= self.stop_after {
            self.cancel.store(true, Ordering::Relaxed);
        }
        Ok(())
    }
}

#[derive(Default)]
struct Count {
    errors: Vec<u64>,
}

impl Observer for Count {
    fn progress(&mut self, _: &Progress) {}
    fn send_error(&mut self, _: &BusError, errors: u64) {
        self.errors.push(errors);
    }
}

#[test]
fn paced_replay_keeps_the_recorded_spacing() {
    // 20 timestamps 10 ms apart, two frames each, played at speed 2: 95 ms.
    let text: String = (0..20)
        .map(|k| {
            format!(
                "(5.{:02}0000) can0 100#{k:02X}\n(5.{:02}0000) can1 200#\n",
                k, k
            )
        })
        .collect();
    let mut rec = candump(&text).unwrap();
    let cancel = AtomicBool::new(false);
    let mut sink = Memory::new(usize::MAX, &cancel);
    let options = ReplayOptions {
        pace: Pace::Speed(2.0),
        ..ReplayOptions::default()
    };
    let start = Instant::now();
    let report = replay(
        &mut rec,
        &[0, 1],
        &mut sink,
        &options,
        &cancel,
        &mut Count::default(),
    )
    .unwrap();
    assert_eq!(
        (report.frames, report.passes, report.send_errors),
        (40, 1, 0)
    );
    assert_eq!(report.speed, Some(2.0));
    // The schedule starts `lead` after the call (a little later: `t0` is taken inside).
    let t0 = start + options.lead;
    for (i, (at, interface, frame)) in sink.sent.iter().enumerate() {
        assert_eq!(*interface, i % 2);
        assert_eq!(frame.id, if i % 2 == 0 { 0x100 } else { 0x200 });
        let due = Duration::from_millis(5 * (i as u64 / 2));
        let late = at.duration_since(t0).as_secs_f64() - due.as_secs_f64();
        // Never early; late only by scheduling noise on a shared machine, not accumulating.
        assert!((0.0..0.050).contains(&late), "frame {i}: {late} s");
    }
    assert!(report.duration_s >= 0.095, "{}", report.duration_s);
    assert!(report.mean_error_ms.unwrap() >= 0.0);
    assert!(report.max_error_ms.unwrap() >= report.p99_error_ms.unwrap() - 1e-3);
}

#[test]
fn max_replay_reports_frames_per_second_and_counts_send_errors() {
    let text: String = (0..50)
        .map(|k| format!("({k}.000000) can0 100#00\n"))
        .collect();
    let mut rec = candump(&text).unwrap();
    let cancel = AtomicBool::new(false);
    let mut sink = Memory::new(usize::MAX, &cancel);
    sink.fail = 10..20;
    let options = ReplayOptions {
        pace: Pace::Max,
        ..ReplayOptions::default()
    };
    let mut observer = Count::default();
    let report = replay(&mut rec, &[0], &mut sink, &options, &cancel, &mut observer).unwrap();
    assert_eq!((report.frames, report.send_errors), (40, 10));
    assert_eq!(report.speed, None);
    assert_eq!(report.mean_error_ms, None);
    assert!(report.frames_per_s > 0.0);
    // Reported once: the others came within the same second.
    assert_eq!(observer.errors, [1]);
    let json = serde_json::to_value(&report).unwrap();
    for key in [
        "frames",
        "passes",
        "duration_s",
        "speed",
        "mean_error_ms",
        "p99_error_ms",
        "max_error_ms",
        "late_over_1ms",
        "frames_per_s",
        "send_errors",
    ] {
        assert!(json.get(key).is_some(), "{key}");
    }
}

#[test]
fn looped_mcap_replay_continues_the_counters() {
    let (mcap, _) = generated_run();
    let dbc = dbc();
    // 5 samples a pass: the counters of pass p are those of samples 5p … 5p + 4.
    let mut rec = load(mcap);
    rec.cut(Some(0.0), Some(0.05)).unwrap();
    let cancel = AtomicBool::new(false);
    let passes = 4;
    let mut sink = Memory::new(passes * 5 * 6, &cancel);
    let options = ReplayOptions {
        pace: Pace::Max,
        looped: true,
        ..ReplayOptions::default()
    };
    let report = replay(
        &mut rec,
        &[0],
        &mut sink,
        &options,
        &cancel,
        &mut Count::default(),
    )
    .unwrap();
    assert_eq!(report.frames, (passes * 30) as u64);
    assert_eq!(report.passes, passes as u64);
    let mut values = [0.0; 8];
    for (i, (_, _, frame)) in sink.sent.iter().enumerate() {
        let m = dbc.message_by_id(frame.id, frame.extended).unwrap();
        let decoded = m
            .decode(frame.payload(), &mut values[..m.signals().len()])
            .unwrap();
        assert_eq!(decoded.counter, Some((i / 6 % 16) as u8), "frame {i}");
    }
    // The values are the recording's in every pass.
    let first: Vec<_> = sink.sent[..30]
        .iter()
        .map(|s| s.2.payload()[..6].to_vec())
        .collect();
    let third: Vec<_> = sink.sent[60..90]
        .iter()
        .map(|s| s.2.payload()[..6].to_vec())
        .collect();
    assert_eq!(first, third);
}

#[test]
fn paced_loop_schedule_continues_after_one_sample_period() {
    let (mcap, _) = generated_run();
    let mut rec = load(mcap);
    rec.cut(Some(1.0), Some(1.03)).unwrap();
    let cancel = AtomicBool::new(false);
    let mut sink = Memory::new(2 * 3 * 6, &cancel);
    let options = ReplayOptions {
        pace: Pace::Speed(1.0),
        looped: true,
        ..ReplayOptions::default()
    };
    let start = Instant::now();
    replay(
        &mut rec,
        &[0],
        &mut sink,
        &options,
        &cancel,
        &mut Count::default(),
    )
    .unwrap();
    // Second pass, first frame: 20 ms (last sample) + 10 ms (one sample period) after `t0`.
    let t0 = start + options.lead;
    let second = sink.sent[18].0.duration_since(t0).as_secs_f64();
    assert!((0.030..0.060).contains(&second), "{second}");
}

// ---- command line ----------------------------------------------------------------------------

fn synth_replay(args: &[&str]) -> (bool, String) {
    let out = Command::new(SYNTH)
        .arg("replay")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn cli_missing_interface_is_named() {
    let (_, log) = generated_run();
    let (ok, stderr) = synth_replay(&["--input", log.to_str().unwrap(), "--iface", "nosuchcan0"]);
    assert!(!ok);
    assert!(stderr.contains("nosuchcan0"), "{stderr}");
    assert_eq!(stderr.matches("os error").count(), 1, "{stderr}");
}

#[test]
fn cli_missing_input_is_named() {
    let (ok, stderr) = synth_replay(&["--input", "/nonexistent/x.log", "--iface", "nosuchcan0"]);
    assert!(!ok);
    assert!(
        stderr.contains("cannot read /nonexistent/x.log"),
        "{stderr}"
    );
    // Both problems at once: the interface is named too.
    let (ok, stderr) = synth_replay(&["--input", "x", "--iface", "nosuchcan0"]);
    assert!(!ok);
    assert!(stderr.contains("cannot read x"), "{stderr}");
    assert!(stderr.contains("nosuchcan0"), "{stderr}");
}

#[test]
fn cli_bad_arguments_are_explained() {
    let (ok, stderr) = synth_replay(&["--input", "x", "--iface", "vcan0", "--map", "can0"]);
    assert!(!ok);
    assert!(stderr.contains("expected OLD=NEW"), "{stderr}");
    let (ok, stderr) = synth_replay(&["--input", "x", "--iface", "vcan0", "--speed=-2"]);
    assert!(!ok);
    assert!(stderr.contains("positive number"), "{stderr}");
    let (ok, stderr) = synth_replay(&["--input", "x", "--iface", "v", "--max", "--speed", "2"]);
    assert!(!ok);
    assert!(stderr.contains("cannot be used with"), "{stderr}");
    let (ok, stderr) = synth_replay(&[
        "--input", "x", "--iface", "vcan0", "--from", "3", "--to", "2",
    ]);
    assert!(!ok);
    assert!(
        stderr.contains("--from 3 must be before --to 2"),
        "{stderr}"
    );
}
