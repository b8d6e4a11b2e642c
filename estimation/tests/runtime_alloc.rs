//! `RuntimeObserver::step` allocates nothing after start-up: a counting global allocator over
//! 10 000 steps of the 24-rule turbine observer (shipped gains, and the same with every rule's
//! `Φ_i` made distinct so that no rules are merged), including refused samples. The same for
//! `DiagnosisBank::step`, through fault episodes (isolation, estimates) and non-finite samples.
//!
//! The allocator (`fdid_e2e::alloc`) counts only on the thread that switched counting on.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::Model;
use estimation::diagnosis::{
    Calibration, DiagnosisBank, DiagnosisConfig, PlantConstants, PlantSample,
};
use estimation::gains_file::GainsFile;
use estimation::runtime::observer::RuntimeObserver;
use fdid_e2e::alloc::{Counting, allocations_in};

#[global_allocator]
static GLOBAL: Counting = Counting;

fn turbine() -> (Model, GainsFile) {
    let dir = format!("{}/../examples", env!("CARGO_MANIFEST_DIR"));
    let model = Model::load(format!("{dir}/turbine-ts-model.toml")).unwrap();
    let text = std::fs::read_to_string(format!("{dir}/turbine-gains.toml")).unwrap();
    let gains = GainsFile::load_for(&text, "turbine-gains.toml", &model).unwrap();
    (model, gains)
}

/// 10 000 steps with the operating point sweeping the whole grid (and beyond), every 97th
/// sample refused for a NaN; returns (accepted, refused, checksum).
fn run(obs: &mut RuntimeObserver) -> (usize, usize, f64) {
    let (mut accepted, mut refused, mut checksum) = (0, 0, 0.0);
    for k in 0..10_000 {
        let t = k as f64 * 0.01;
        let omega_r = 1.1 + 0.9 * (0.31 * t).sin();
        let beta = 11.0 + 16.0 * (0.17 * t).sin();
        let lambda = 6.5 + 3.5 * (0.23 * t).cos();
        let u = [20.0 + (0.5 * t).sin(), beta];
        let y = [
            omega_r,
            95.0 * omega_r,
            if k % 97 == 0 { f64::NAN } else { beta },
            20.0 + (0.5 * t).sin(),
        ];
        match obs.step(&u, &y, &[omega_r, beta, lambda]) {
            Ok(e) => {
                accepted += 1;
                checksum += e.fault[0] + e.weights[7];
            }
            Err(_) => refused += 1,
        }
    }
    (accepted, refused, checksum)
}

#[test]
fn step_allocates_nothing() {
    let (model, gains) = turbine();
    let mut distinct = gains.clone();
    for (i, rule) in distinct.rules.iter_mut().enumerate() {
        if let Some(phi) = rule.phi.as_mut() {
            phi[(0, 0)] *= 1.0 - 1e-9 * (i + 1) as f64;
        }
    }
    for (label, gains, blocks) in [("shipped", &gains, 1), ("distinct Φ_i", &distinct, 24)] {
        let mut obs = RuntimeObserver::new(&model, gains).unwrap();
        assert_eq!(obs.distinct_rules(), blocks);
        // Start-up: the first step after construction is counted too.
        let mut result = (0, 0, 0.0);
        let count = allocations_in(|| result = run(&mut obs));
        let (accepted, refused, checksum) = result;
        println!(
            "{label}: {count} allocations in {} steps ({accepted} accepted, {refused} refused)",
            accepted + refused
        );
        assert_eq!(accepted + refused, 10_000);
        assert_eq!(refused, 104, "every 97th sample has a NaN");
        assert!(checksum.is_finite());
        assert_eq!(count, 0, "{label}: step allocated");
    }
    // The counter works: an allocation is seen.
    let seen = allocations_in(|| {
        let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(8));
        drop(v);
    });
    assert_eq!(seen, 1);
}

/// Noisy readings of a healthy plant at sample `k` (deterministic noise), with pitch sensor 1
/// of blade 2 stuck at 4° during samples 3000..5000, generator-speed sensor 2 reading 10 %
/// low during 6000..8000, and a NaN wind reading at every 1000th sample.
fn bank_sample(k: u64, faults: bool) -> PlantSample {
    let noise = |channel: u64| {
        let mut x = (k * 31 + channel).wrapping_mul(6_364_136_223_846_793_005);
        x ^= x >> 29;
        (x % 2000) as f64 / 1000.0 - 1.0
    };
    let t = k as f64 * 0.01;
    let beta = 8.0 + 2.0 * (0.3 * t).sin();
    let omega_r = 1.6 + 0.05 * (0.1 * t).sin();
    let torque = 30_000.0;
    let mut s = PlantSample {
        wind_speed_m_s: if k % 1000 == 999 {
            f64::NAN
        } else {
            15.0 + noise(0)
        },
        rotor_speed_rad_s: [omega_r + 0.2 * noise(1), omega_r + 0.2 * noise(2)],
        generator_speed_rad_s: [
            95.0 * omega_r + 0.3 * noise(3),
            95.0 * omega_r + 0.3 * noise(4),
        ],
        generator_torque_nm: torque + 10.0 * noise(5),
        generator_power_w: 0.98 * 95.0 * omega_r * torque + 30.0 * noise(6),
        pitch_deg: core::array::from_fn(|b| {
            [
                beta + 0.5 * noise(7 + 2 * b as u64),
                beta + 0.5 * noise(8 + 2 * b as u64),
            ]
        }),
        torque_setpoint_nm: torque,
        pitch_setpoint_deg: [beta; 3],
    };
    if faults && (3000..5000).contains(&k) {
        s.pitch_deg[1][0] = 4.0;
    }
    if faults && (6000..8000).contains(&k) {
        s.generator_speed_rad_s[1] *= 0.9;
    }
    s
}

#[test]
fn diagnosis_step_allocates_nothing() {
    // Calibrated on the same plant without faults (not counted).
    let mut calibration = Calibration::new(PlantConstants::benchmark(), 1.0);
    for k in 0..20_000 {
        calibration.add(&bank_sample(k, false));
    }
    let config: DiagnosisConfig = calibration
        .finish([0.01; estimation::diagnosis::SENSOR_COUNT], 1.0, 3.0)
        .unwrap();
    let mut bank = DiagnosisBank::new(config).unwrap();
    let (mut alarmed, mut invalid) = (0, 0);
    let count = allocations_in(|| {
        for k in 0..10_000 {
            let step = bank.step(&bank_sample(k, true));
            if step.faulty != 0 {
                alarmed += 1;
            }
            if !step.valid {
                invalid += 1;
            }
        }
    });
    println!("diagnosis bank: {count} allocations in 10 000 steps, {alarmed} with an alarm");
    // The episodes ran (isolation and estimates are on the path counted).
    assert!(alarmed > 1000, "{alarmed}");
    assert!(invalid >= 10, "{invalid}");
    assert_eq!(count, 0, "the bank's step allocated");
}
