//! `RuntimeObserver::step` allocates nothing after start-up: a counting global allocator over
//! 10 000 steps of the 24-rule turbine observer (shipped gains, and the same with every rule's
//! `Φ_i` made distinct so that no rules are merged), including refused samples. The same for
//! `DiagnosisBank::step` on synthetic readings through two fault episodes (isolation,
//! estimates) and non-finite samples.
//!
//! The allocator (`fdid_e2e::alloc`) counts only on the thread that switched counting on.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::Model;
use estimation::diagnosis::synthetic;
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

#[test]
fn diagnosis_step_allocates_nothing() {
    // Calibrated on the same plant without faults (not counted).
    let mut bank = synthetic::calibrated_bank().unwrap();
    let (mut alarmed, mut invalid) = (0, 0);
    let count = allocations_in(|| {
        for k in 0..10_000 {
            let mut sample = synthetic::readings(k, true);
            if k % 1000 == 999 {
                sample.wind_speed_m_s = f64::NAN;
            }
            let step = bank.step(&sample);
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
