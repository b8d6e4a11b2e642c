//! `RuntimeObserver::step` allocates nothing after start-up: a counting global allocator over
//! 10 000 steps of the 24-rule turbine observer (shipped gains, and the same with every rule's
//! `Φ_i` made distinct so that no rules are merged), including refused samples.
//!
//! The allocator (`fdid_e2e::alloc`) counts only on the thread that switched counting on.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::Model;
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
