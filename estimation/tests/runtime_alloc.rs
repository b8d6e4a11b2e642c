//! `RuntimeObserver::step` allocates nothing after start-up: a counting global allocator over
//! 10 000 steps of the 24-rule turbine observer (shipped gains, and the same with every rule's
//! `Φ_i` made distinct so that no rules are merged), including refused samples.
//!
//! The allocator counts only on the thread that switched counting on, so the test harness's
//! own threads do not disturb the count.

#![allow(unsafe_code)]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use estimation::Model;
use estimation::gains_file::GainsFile;
use estimation::runtime::observer::RuntimeObserver;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    // `try_with`: never fails for a const, destructor-free thread-local, but must not panic
    // inside the allocator if it ever did.
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards every call unchanged to the system allocator; the bookkeeping touches only
// an atomic and a const thread-local `Cell<bool>`, neither of which allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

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
