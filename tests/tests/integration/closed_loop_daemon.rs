//! The daemon in the loop of the simulated turbine, in process: `synth`'s live turbine
//! (`LiveTurbine`, the same code as `synth turbine --lockstep`) against the daemon's `Core`
//! behind `fdid::run::InProcessBus`, so every frame goes through the DBC, the tick assembly, the
//! engine and the diagnosis bank as on a bus. The controller and the pitch loops read the
//! daemon's substitutes for faulty sensors; the actuators get its compensated commands.
//!
//! Per benchmark fault, alone in its window (benchmark scenario): three runs of the same seed,
//! without the daemon, with it monitoring only (`plant_receives = "raw"`: nothing it sends is
//! applied) and compensating, each compared with the fault-free run by the RMS deviation of the
//! generator power, the rotor speed and each blade's real pitch angle over the fault window,
//! from 10 s after its onset (the whole window's figures are printed too).
//! The runs' data go to `closed-loop-fault<N>-seed<S>.csv` under cargo's test scratch folder
//! (`target/tmp/`), the counterpart of the thesis figures 7.3.9–7.3.12 for every fault.
//!
//! The suite runs faults 1, 5 and 8 on one seed; the whole campaign (faults 1–9, seeds 1–3) is
//! `closed_loop_campaign_every_benchmark_fault`, run on demand with
//! `cargo test -p fdid-e2e --test integration closed_loop_campaign -- --ignored
//! --nocapture`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use fdid::config::Config;
use fdid::run::{Core, Counters, InProcessBus, Setup};
use synth::live::{LiveConfig, LiveReport, LiveTurbine};
use synth::record::Sample;
use synth::scenario::{Scenario, builtin};
use synth::sim::Simulation;

/// The benchmark's faults: number and the start of its window [s] (DESIGN.md §3).
const BENCHMARK_FAULTS: [(u32, f64); 9] = [
    (1, 2000.0),
    (2, 2300.0),
    (3, 2600.0),
    (4, 1500.0),
    (5, 1000.0),
    (6, 2900.0),
    (7, 3400.0),
    (8, 3800.0),
    (9, 4000.0),
];

/// Simulated time after a fault's window, so that its clearing is in the data [s].
const AFTER_S: f64 = 30.0;

/// Time given to the diagnosis and the correction after a fault's onset before the deviation
/// is measured [s], as in `closed_loop_engine.rs` (the detection delays are measured on their
/// own, `estimation/DIAGNOSIS.md` §8); the whole window's figures are printed beside.
const SETTLE_S: f64 = 10.0;

/// The benchmark scenario of `seed` with fault `number` alone, ending `AFTER_S` after its
/// window; and the window.
fn single_fault(seed: u64, number: u32) -> (Scenario, (f64, f64)) {
    let start = BENCHMARK_FAULTS
        .iter()
        .find(|(n, _)| *n == number)
        .map(|(_, s)| *s)
        .unwrap();
    let mut s = builtin::resolve("benchmark").unwrap();
    s.seed = seed;
    s.faults.retain(|f| f.window.start_s == start);
    assert!(!s.faults.is_empty(), "fault {number}");
    let end = s.faults.iter().map(|f| f.window.end_s).fold(0.0, f64::max);
    s.duration_s = end + AFTER_S;
    (s, (start, end))
}

/// How the daemon is in the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Daemon {
    /// Not at all.
    Absent,
    /// Running, its outputs not applied (`plant_receives = "raw"`).
    Monitoring,
    /// Its substitutes and compensated commands applied.
    Compensating,
}

/// The daemon's core with the shipped configuration and diagnosis bank.
fn core(dir: &std::path::Path, plant_receives: &str) -> Core {
    let text = format!(
        "{}\n[engine]\nplant_receives = \"{plant_receives}\"\n{}",
        fdid_e2e::daemon_config::shipped_config_text(dir),
        fdid_e2e::daemon_config::shipped_diagnosis_section()
    );
    let path = dir.join("fdid.toml");
    std::fs::write(&path, &text).unwrap();
    let config = Config::parse(&text, &path).unwrap_or_else(|e| panic!("{e}"));
    Core::new(Setup::load(config).unwrap_or_else(|e| panic!("{e}"))).unwrap()
}

/// One run of `scenario` with the daemon `how`; the samples and, with the daemon, its
/// counters and the turbine's report.
fn run(scenario: &Scenario, how: Daemon) -> (Vec<Sample>, Option<(Counters, LiveReport)>) {
    let sim = Simulation::new(scenario).unwrap();
    if how == Daemon::Absent {
        return (sim.collect(), None);
    }
    let dir = tempfile::tempdir().unwrap();
    let receives = if how == Daemon::Monitoring {
        "raw"
    } else {
        "compensated"
    };
    let bus = InProcessBus::new(core(dir.path(), receives));
    let dbc =
        fdid_dbc::Dbc::load(&fdid_e2e::daemon_config::workspace_root().join("dbc/turbine.dbc"))
            .unwrap();
    let config = LiveConfig {
        lockstep: true,
        reply_timeout: Duration::from_millis(20),
        drop_frame_every: None,
        apply_replies: how == Daemon::Compensating,
    };
    let mut turbine = LiveTurbine::new(bus, dbc, config).unwrap();
    let mut sim = sim;
    let mut samples = Vec::new();
    let cancel = AtomicBool::new(false);
    let mut keep = Keep(&mut samples);
    let report = synth::live::run(&mut sim, &mut turbine, &mut keep, &cancel, |_| {}).unwrap();
    assert_eq!(report.reply_timeouts, 0, "{report}");
    let counters = turbine.bus_mut().core().counters();
    if how == Daemon::Monitoring {
        // Monitoring: what the plant got is the controller's own command, every sample.
        for s in &samples {
            let c = &s.commands;
            assert_eq!(c.generator_torque_setpoint_nm, c.generator_torque_ref_nm);
        }
    }
    (samples, Some((counters, report)))
}

/// Keeps every sample of a live run.
struct Keep<'a>(&'a mut Vec<Sample>);

impl synth::output::RunWriter for Keep<'_> {
    fn write_sample(&mut self, s: &Sample) -> Result<(), synth::output::OutputError> {
        self.0.push(s.clone());
        Ok(())
    }
}

/// The quantities compared with the fault-free run.
const QUANTITIES: [&str; 5] = [
    "generator power [W]",
    "rotor speed [rad/s]",
    "blade 1 pitch [deg]",
    "blade 2 pitch [deg]",
    "blade 3 pitch [deg]",
];

fn quantities(s: &Sample) -> [f64; 5] {
    let p = s.truth.pitch_deg;
    [
        s.signals.generator_power_w,
        s.truth.rotor_speed_rad_s,
        p[0],
        p[1],
        p[2],
    ]
}

/// RMS deviation of each quantity from `healthy` over `window`.
fn deviation(run: &[Sample], healthy: &[Sample], window: (f64, f64)) -> [f64; 5] {
    let mut sum = [0.0; 5];
    let mut n = 0_u32;
    for (a, b) in run.iter().zip(healthy) {
        if (window.0..window.1).contains(&a.time_s) {
            let (qa, qb) = (quantities(a), quantities(b));
            for i in 0..5 {
                sum[i] += (qa[i] - qb[i]).powi(2);
            }
            n += 1;
        }
    }
    sum.map(|s| (s / f64::from(n.max(1))).sqrt())
}

/// The figures of one fault on one seed.
#[derive(Debug)]
struct Outcome {
    number: u32,
    seed: u64,
    /// Without the daemon, monitoring, compensating; from `SETTLE_S` after the onset.
    deviations: [[f64; 5]; 3],
    /// The same over the whole window, onset included.
    whole_window: [[f64; 5]; 3],
    csv: PathBuf,
}

impl Outcome {
    /// Per quantity, how much smaller the deviation is with compensation than without
    /// (1 − with/without); `None` where the fault causes no deviation to remove (below
    /// `floor`, a relative 1e-9 of the quantity's scale).
    fn reductions(&self) -> [Option<f64>; 5] {
        let floor = [1.0, 1e-6, 1e-6, 1e-6, 1e-6];
        core::array::from_fn(|i| {
            let (without, with) = (self.deviations[0][i], self.deviations[2][i]);
            (without > floor[i]).then(|| 1.0 - with / without)
        })
    }

    /// A deviation at the level of a quantity's own noise (what two runs differing in one
    /// sensor's noise path show): 10 kW, 1 mrad/s, 0.1°.
    fn noise_floor(&self, i: usize) -> f64 {
        [10e3, 1e-3, 0.1, 0.1, 0.1][i]
    }

    fn print(&self) {
        eprintln!(
            "fault {} seed {}: RMS deviation from the fault-free run from {SETTLE_S} s after the \
             onset to the window's end (without / monitoring / compensating, reduction; the \
             whole window's reduction)",
            self.number, self.seed
        );
        for (i, q) in QUANTITIES.iter().enumerate() {
            let r = self.reductions()[i]
                .map_or("no deviation".to_owned(), |r| format!("{:.1} %", 100.0 * r));
            let [without, _, with] = self.whole_window.map(|d| d[i]);
            let whole = if without > 0.0 {
                format!("{:.1} %", 100.0 * (1.0 - with / without))
            } else {
                "-".to_owned()
            };
            eprintln!(
                "  {q:<22} {:>12.5} {:>12.5} {:>12.5}  {r:>12}  {whole:>8}",
                self.deviations[0][i], self.deviations[1][i], self.deviations[2][i]
            );
        }
        eprintln!("  figure data: {}", self.csv.display());
    }
}

/// The three runs of benchmark fault `number` on `seed` and the fault-free run of the same
/// length (the wind's turbulence depends on the run's length); writes the CSV.
fn three_runs(seed: u64, number: u32) -> Outcome {
    let (scenario, window) = single_fault(seed, number);
    let mut fault_free = scenario.clone();
    fault_free.faults.clear();
    let healthy: Vec<Sample> = Simulation::new(&fault_free).unwrap().collect();
    let (without, _) = run(&scenario, Daemon::Absent);
    let (monitoring, _) = run(&scenario, Daemon::Monitoring);
    let (compensating, counters) = run(&scenario, Daemon::Compensating);
    // Monitoring changes nothing the plant does.
    for (a, b) in without.iter().zip(&monitoring) {
        assert_eq!(a.truth, b.truth, "t = {} s", a.time_s);
    }
    let settled = (window.0 + SETTLE_S, window.1);
    let deviations = [
        deviation(&without, &healthy, settled),
        deviation(&monitoring, &healthy, settled),
        deviation(&compensating, &healthy, settled),
    ];
    let whole_window = [
        deviation(&without, &healthy, window),
        deviation(&monitoring, &healthy, window),
        deviation(&compensating, &healthy, window),
    ];
    let (counters, report) = counters.unwrap();
    assert_eq!(counters.stale_ticks, 0);
    assert_eq!(counters.steps, compensating.len() as u64);
    eprintln!("fault {number} seed {seed}, compensating: {report}");
    let csv = write_csv(
        seed,
        number,
        [&healthy, &without, &monitoring, &compensating],
    );
    Outcome {
        number,
        seed,
        deviations,
        whole_window,
        csv,
    }
}

/// Writes the four runs' quantities side by side.
fn write_csv(seed: u64, number: u32, runs: [&[Sample]; 4]) -> PathBuf {
    let mut text = String::from("time_s");
    for run in ["fault_free", "faulty", "monitoring", "compensated"] {
        for q in [
            "power_w",
            "rotor_speed_rad_s",
            "pitch1_deg",
            "pitch2_deg",
            "pitch3_deg",
        ] {
            let _ = write!(text, ",{q}_{run}");
        }
    }
    text.push('\n');
    let [h, f, m, c] = runs;
    for (((h, f), m), c) in h.iter().zip(f).zip(m).zip(c) {
        let _ = write!(text, "{}", h.time_s);
        for s in [h, f, m, c] {
            for q in quantities(s) {
                let _ = write!(text, ",{q}");
            }
        }
        text.push('\n');
    }
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("closed-loop-fault{number}-seed{seed}.csv"));
    std::fs::write(&path, text).unwrap();
    path
}

/// The quantities a benchmark fault acts on directly (indices into [`QUANTITIES`]): the faulty
/// blade's pitch for a pitch-sensor fault, the power and the rotor speed otherwise.
fn direct(number: u32) -> &'static [usize] {
    match number {
        1 => &[2],
        2 => &[3],
        3 => &[4],
        6 => &[3],
        7 => &[4],
        _ => &[0, 1],
    }
}

/// The acceptance of one outcome, as the list of what fails: monitoring changes nothing; with
/// compensation no quantity deviates more than without (beyond its noise level); for a sensor
/// fault (1–5) and the converter offset (8) the deviation of what the fault acts on directly
/// is at least 90 % smaller wherever it causes one.
fn failures(o: &Outcome) -> Vec<String> {
    let mut out = Vec::new();
    let reductions = o.reductions();
    let at = format!("fault {} seed {}", o.number, o.seed);
    for (i, quantity) in QUANTITIES.iter().enumerate() {
        let [without, monitoring, with] = [0, 1, 2].map(|r| o.deviations[r][i]);
        if monitoring != without {
            out.push(format!("{at}: monitoring changed {quantity}"));
        }
        // Not worse, up to the bus's quantisation of the commands passed (0.01 N·m, 0.01°).
        if with > (1.01 * without).max(o.noise_floor(i)) {
            out.push(format!(
                "{at}: {quantity} deviates more with the daemon: {with} against {without}"
            ));
        }
    }
    if matches!(o.number, 1..=5 | 8) {
        for &i in direct(o.number) {
            if let Some(r) = reductions[i]
                && r < 0.9
            {
                out.push(format!(
                    "{at}: {} reduced by {:.1} % only",
                    QUANTITIES[i],
                    100.0 * r
                ));
            }
        }
    }
    out
}

#[test]
fn closed_loop_daemon_compensates_a_pitch_sensor_a_speed_sensor_and_the_converter_offset() {
    let seed = 2;
    for number in [1, 5, 8] {
        let outcome = three_runs(seed, number);
        outcome.print();
        let failed = failures(&outcome);
        assert!(failed.is_empty(), "{failed:#?}");
    }
}

/// Both pitch sensors of blade 1 stuck: benchmark fault 1 (`pitch1_m1` at 5°, 2000–2100 s),
/// and 30 s later `pitch1_m2` at 8° to the window's end; seeds 1–3 (seed 2's window is in full
/// load, the others' in partial load). Without the daemon the blade's position loop then
/// closes on a constant and the blade runs away (7 to 590° RMS). With it, the loop closes on the twin's observer while one sensor is
/// isolated, and once both are, on the actuator model alone from the second sensor's estimate
/// before its fault (dead reckoning): from 10 s after the second onset the blade stays within
/// a fraction of a degree of the fault-free run.
#[test]
fn closed_loop_daemon_dead_reckons_a_blade_whose_two_pitch_sensors_are_stuck() {
    for seed in 1..=3 {
        double_pitch_fault(seed);
    }
}

fn double_pitch_fault(seed: u64) {
    use synth::scenario::{FaultKind, SensorFault};
    use synth::sensors::SensorId;
    let (mut scenario, (start, end)) = single_fault(seed, 1);
    let mut second = scenario.faults[0].clone();
    second.name = "pitch1-m2-fixed".to_owned();
    second.window.start_s = start + 30.0;
    second.kind = FaultKind::Sensor {
        sensor: SensorId::Pitch1Sensor2,
        mode: SensorFault::FixedValue(8.0),
    };
    scenario.faults.push(second);
    let mut fault_free = scenario.clone();
    fault_free.faults.clear();
    let healthy: Vec<Sample> = Simulation::new(&fault_free).unwrap().collect();
    let both = (start + 30.0 + SETTLE_S, end);
    let (without, _) = run(&scenario, Daemon::Absent);
    let (compensating, counters) = run(&scenario, Daemon::Compensating);
    let (counters, report) = counters.unwrap();
    assert_eq!(counters.stale_ticks, 0);
    let d_without = deviation(&without, &healthy, both);
    let d_with = deviation(&compensating, &healthy, both);
    let d_single = deviation(&compensating, &healthy, (start + SETTLE_S, start + 30.0));
    let worst = compensating
        .iter()
        .zip(&healthy)
        .filter(|(a, _)| (both.0..both.1).contains(&a.time_s))
        .map(|(a, b)| (a.truth.pitch_deg[0] - b.truth.pitch_deg[0]).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "seed {seed}, blade-1 pitch deviation from the fault-free run, both sensors stuck: \
         without the daemon RMS {:.3e}°; compensating RMS {:.4}°, largest {worst:.4}° (one \
         stuck, compensating: RMS {:.4}°); compensating, power RMS {:.1} W, rotor speed \
         {:.2e} rad/s; {report}",
        d_without[2], d_with[2], d_single[2], d_with[0], d_with[1]
    );
    // Without the daemon the blade is degrees off (it runs away, or the plant ends in NaN),
    // and the daemon removes at least 90 % of that, as for a single sensor fault.
    let off = d_without[2];
    assert!(off.is_nan() || off >= 1.0, "seed {seed}: {d_without:?}");
    assert!(
        off.is_nan() || d_with[2] <= 0.1 * off,
        "seed {seed}: {d_with:?}"
    );
    // With it the blade follows within the single-sensor floor (0.05°, FAULT_TOLERANCE.md §1)
    // plus the dead reckoning's start error (the twin observer's 0.033° and the look-back's
    // 0.03°) and drift: 0.15° RMS is three times the floor, 0.5° at any sample.
    assert!(d_with[2] < 0.15, "seed {seed}: {d_with:?}");
    assert!(worst < 0.5, "seed {seed}: {worst}");
    // Every reading the loop closed on while both were isolated was a substitute.
    assert!(
        report.substituted_samples >= 10_000 - 100,
        "seed {seed}: {report}"
    );
}

#[test]
#[ignore = "the whole campaign (27 faults × 4 runs, about 8 minutes): run on demand"]
fn closed_loop_campaign_every_benchmark_fault() {
    let mut failed = Vec::new();
    for seed in 1..=3 {
        for (number, _) in BENCHMARK_FAULTS {
            let outcome = three_runs(seed, number);
            outcome.print();
            failed.extend(failures(&outcome));
        }
    }
    assert!(failed.is_empty(), "{failed:#?}");
}

/// On the fault-free benchmark run of `seed` (`duration_s` long) with the daemon compensating:
/// after its start-up hold-off it substitutes no reading and sends the controller's commands
/// unchanged (up to the DBC's quantisation of the command it passes), sample for sample.
/// Returns the samples checked.
fn no_harm(seed: u64, duration_s: f64) -> usize {
    let mut s = builtin::resolve("fault-free").unwrap();
    s.seed = seed;
    s.duration_s = duration_s;
    let (with, counters) = run(&s, Daemon::Compensating);
    let (counters, report) = counters.unwrap();
    assert_eq!(counters.stale_ticks, 0);
    assert_eq!(report.substituted_samples, 0, "seed {seed}: {report}");
    // The engine's start-up hold-off (1 s) and the bank's warm-up (5 s) are long over.
    let hold_off = 1000;
    let mut checked = 0;
    for (k, b) in with.iter().enumerate().skip(hold_off) {
        let c = &b.commands;
        // The torque command passes the DBC (0.01 N·m) and back; the pitch command likewise.
        assert!(
            (c.generator_torque_setpoint_nm - c.generator_torque_ref_nm).abs() <= 0.01,
            "seed {seed} sample {k}: torque {} for the controller's {}",
            c.generator_torque_setpoint_nm,
            c.generator_torque_ref_nm
        );
        for p in c.pitch_setpoint_deg {
            assert!(
                (p - c.pitch_ref_deg).abs() <= 0.01,
                "seed {seed} sample {k}: pitch {p} for {}",
                c.pitch_ref_deg
            );
        }
        // No substitute reached the controller: it read its own sensors.
        assert_eq!(
            c.input_generator_speed_rad_s.to_bits(),
            b.measured[synth::sensors::SensorId::GeneratorSpeed1.index()].to_bits(),
            "seed {seed} sample {k}"
        );
        checked += 1;
    }
    checked
}

#[test]
fn closed_loop_daemon_on_a_healthy_turbine_changes_nothing() {
    let checked = no_harm(4, 600.0);
    assert_eq!(checked, 60_000 - 1000);
}

#[test]
#[ignore = "20 fault-free runs of 4400 s with the daemon (about 10 minutes): run on demand"]
fn closed_loop_campaign_no_harm_on_twenty_fault_free_seeds() {
    for seed in 1..=20 {
        let checked = no_harm(seed, 4400.0);
        eprintln!("fault-free seed {seed}: {checked} samples, nothing substituted or changed");
    }
}
