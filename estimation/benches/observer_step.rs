//! One step of the 24-rule turbine observer (`RuntimeObserver::step`) beside the 10 ms sample
//! time. Target: at most 1 µs per step.
//!
//! Run with `cargo bench -p estimation --bench observer_step`. Two cases:
//!
//! - `shipped`: `examples/turbine-gains.toml` as is. Its 24 rules have identical `Φ_i`, `Γ_i`
//!   (they differ only along the decoupled direction), which the observer merges at
//!   construction: one `n̄×(n̄+m+p)` product per step.
//! - `distinct`: the same with every `Φ_i` perturbed by a relative 10⁻⁹, so that no rules are
//!   merged and the interior of the grid costs 8 products per step (the worst case for three
//!   premises).
//!
//! The operating point cycles through 64 points across the grid, so the active rule set
//! changes from step to step. After criterion's report, a plain timing loop prints ns per step
//! and the share of the sample time.
//!
//! The diagnosis bank (`DiagnosisBank::step`, 24 residuals, 70 detectors and the isolation)
//! is timed in the same run on noisy readings with a stuck pitch sensor and a biased speed
//! sensor in turn (so that its isolation and estimates run); its target is at most 10× the
//! observer's step measured here (the diagnosis issue). The ω_n/ζ fit that runs beside it
//! while a pitch actuator is isolated with changed dynamics is timed alone and added.

use std::hint::black_box;
use std::time::Instant;

use criterion::Criterion;
use estimation::Model;
use estimation::diagnosis::actuator::{ActuatorFit, ActuatorGrid};
use estimation::diagnosis::isolate::pitch_actuator;
use estimation::diagnosis::{DiagnosisBank, FaultClass, PlantConstants, PlantSample, synthetic};
use estimation::gains_file::GainsFile;
use estimation::runtime::observer::RuntimeObserver;

const TS_S: f64 = 0.01;
const TARGET_NS: f64 = 1000.0;

type Sample = ([f64; 2], [f64; 4], [f64; 3]);

fn observers() -> Vec<(&'static str, RuntimeObserver)> {
    let dir = format!("{}/../examples", env!("CARGO_MANIFEST_DIR"));
    let model = Model::load(format!("{dir}/turbine-ts-model.toml")).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    let text = std::fs::read_to_string(format!("{dir}/turbine-gains.toml")).unwrap_or_else(|e| {
        eprintln!("turbine-gains.toml: {e}");
        std::process::exit(1)
    });
    let gains = GainsFile::load_for(&text, "turbine-gains.toml", &model).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    let mut distinct = gains.clone();
    for (i, rule) in distinct.rules.iter_mut().enumerate() {
        if let Some(phi) = rule.phi.as_mut() {
            phi[(0, 0)] *= 1.0 - 1e-9 * (i + 1) as f64;
        }
    }
    [("shipped", &gains), ("distinct", &distinct)]
        .into_iter()
        .map(|(label, g)| {
            let obs = RuntimeObserver::new(&model, g).unwrap_or_else(|e| {
                eprintln!("{e}");
                std::process::exit(1)
            });
            (label, obs)
        })
        .collect()
}

/// 64 operating points across the grid (interiors, edges, beyond the ends).
fn samples() -> Vec<Sample> {
    (0..64)
        .map(|k| {
            let t = k as f64;
            let omega_r = 1.1 + 0.8 * (0.7 * t).sin();
            let beta = 11.0 + 15.0 * (0.37 * t).sin();
            let lambda = 6.5 + 3.0 * (0.53 * t).cos();
            (
                [20.0 + (0.3 * t).sin(), beta],
                [omega_r, 95.0 * omega_r, beta, 20.0 + (0.3 * t).sin()],
                [omega_r, beta, lambda],
            )
        })
        .collect()
}

fn step(obs: &mut RuntimeObserver, s: &Sample) -> f64 {
    match obs.step(black_box(&s.0), black_box(&s.1), black_box(&s.2)) {
        Ok(e) => e.fault[0],
        Err(e) => {
            eprintln!("step refused: {e}");
            std::process::exit(1)
        }
    }
}

fn bank() -> (DiagnosisBank, Vec<PlantSample>) {
    let bank = synthetic::calibrated_bank().unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    (
        bank,
        (0..4096).map(|k| synthetic::readings(k, true)).collect(),
    )
}

fn main() {
    let samples = samples();
    let mut criterion = Criterion::default().configure_from_args();
    let mut group = criterion.benchmark_group("observer_step");
    for (label, mut obs) in observers() {
        let mut k = 0;
        group.bench_function(label, |b| {
            b.iter(|| {
                k = (k + 1) % samples.len();
                samples.get(k).map(|s| step(&mut obs, s))
            });
        });
    }
    let (mut diagnosis, readings) = bank();
    let mut k = 0;
    group.bench_function("diagnosis bank", |b| {
        b.iter(|| {
            k = (k + 1) % readings.len();
            readings.get(k).map(|s| diagnosis.step(black_box(s)).faulty)
        });
    });
    group.finish();
    criterion.final_summary();

    // A plain timing loop, for the figure beside the sample time.
    const STEPS: usize = 2_000_000;
    println!();
    let mut observer_ns = Vec::new();
    for (label, mut obs) in observers() {
        let mut acc = 0.0;
        for s in samples.iter().cycle().take(10_000) {
            acc += step(&mut obs, s);
        }
        let started = Instant::now();
        for s in samples.iter().cycle().take(STEPS) {
            acc += step(&mut obs, s);
        }
        let ns = started.elapsed().as_secs_f64() * 1e9 / STEPS as f64;
        black_box(acc);
        println!(
            "observer_step/{label}: {ns:.0} ns per step ({} distinct [Φ_i Γ_i]) = {:.4} % of \
             the {:.0} ms sample time; target ≤ {TARGET_NS:.0} ns: {}",
            obs.distinct_rules(),
            100.0 * ns * 1e-9 / TS_S,
            TS_S * 1e3,
            if ns <= TARGET_NS { "met" } else { "MISSED" }
        );
        observer_ns.push((label, ns));
    }
    let (mut diagnosis, readings) = bank();
    let mut alarmed = 0_u64;
    let started = Instant::now();
    for s in readings.iter().cycle().take(STEPS) {
        alarmed += u64::from(diagnosis.step(s).faulty != 0);
    }
    let ns = started.elapsed().as_secs_f64() * 1e9 / STEPS as f64;
    black_box(alarmed);
    // How many pitch actuators the bank holds with changed dynamics on these readings (each
    // runs its ω_n/ζ fit, `estimation::diagnosis::actuator`, the costly part).
    let (mut diagnosis, _) = bank();
    let mut fitting = 0_u64;
    for s in readings.iter().cycle().take(100_000) {
        let step = diagnosis.step(s);
        fitting += (0..3)
            .filter(|&b| step.estimates[pitch_actuator(b)].class == FaultClass::Dynamics)
            .count() as u64;
    }
    println!(
        "diagnosis bank: {ns:.0} ns per step ({:.1} % of the steps with an alarm, on average \
         {:.2} pitch actuators fitted for changed dynamics)",
        100.0 * alarmed as f64 / STEPS as f64,
        fitting as f64 / 100_000.0
    );
    let grid = ActuatorGrid::new(&PlantConstants::benchmark());
    let mut fit = ActuatorFit::default();
    fit.start(8.0, 0.0);
    const FIT_STEPS: usize = 200_000;
    let started = Instant::now();
    for s in readings.iter().cycle().take(FIT_STEPS) {
        let [m1, m2] = s.pitch_deg[2];
        fit.add(&grid, black_box(0.5 * (m1 + m2)), s.pitch_setpoint_deg[2]);
    }
    let fit_ns = started.elapsed().as_secs_f64() * 1e9 / FIT_STEPS as f64;
    black_box(fit.estimate());
    println!(
        "  of which one pitch actuator's dynamics fit: {fit_ns:.0} ns per step (only while it \
         is isolated with changed dynamics)"
    );
    for (label, observer) in observer_ns {
        let ratio = ns / observer;
        println!(
            "  bank / observer_step/{label} in this run: {ratio:.2}× (target ≤ 10×: {})",
            if ratio <= 10.0 { "met" } else { "MISSED" }
        );
    }
}
