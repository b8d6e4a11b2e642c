//! Alarm logic per fault channel on `f̂` (4-21): `estimation::runtime::alarm`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::runtime::alarm::{
    Acknowledge, AlarmBank, AlarmConfig, AlarmConfigError, AlarmState, Severity, estimate_noise,
};

const CONFIG: AlarmConfig = AlarmConfig {
    raise: 1.0,
    clear: 0.5,
    critical: 3.0,
    raise_samples: 5,
    clear_samples: 8,
};

fn bank(config: AlarmConfig) -> AlarmBank {
    AlarmBank::new(vec![config]).unwrap()
}

fn feed(bank: &mut AlarmBank, value: f64, samples: u32) -> AlarmState {
    let mut state = AlarmState::default();
    for _ in 0..samples {
        state = bank.update(&[value])[0];
    }
    state
}

#[test]
fn raises_on_exactly_the_nth_sample_above() {
    let mut bank = bank(CONFIG);
    let state = feed(&mut bank, 1.5, CONFIG.raise_samples - 1);
    assert!(!state.active && !state.latched);
    assert_eq!(state.samples_since_raise, None);
    let state = bank.update(&[-1.5])[0]; // |f̂| counts, sign does not
    assert!(state.active && state.latched);
    assert_eq!(state.severity, Severity::Warning);
    assert_eq!(state.samples_since_raise, Some(0));
    assert_eq!(state.raises, 1);
    let state = feed(&mut bank, 1.5, 3);
    assert_eq!(state.samples_since_raise, Some(3));
    assert_eq!(state.active_samples, 4);
}

#[test]
fn a_dip_restarts_the_raise_run() {
    let mut bank = bank(CONFIG);
    feed(&mut bank, 1.5, CONFIG.raise_samples - 1);
    bank.update(&[0.9]); // between clear and raise: not above
    let state = feed(&mut bank, 1.5, CONFIG.raise_samples - 1);
    assert!(!state.active);
    assert!(bank.update(&[1.5])[0].active);
    // Exactly at the threshold is not above it.
    let mut other = self::bank(CONFIG);
    assert!(!feed(&mut other, CONFIG.raise, 100).active);
}

#[test]
fn clears_on_exactly_the_mth_sample_below() {
    let mut bank = bank(CONFIG);
    feed(&mut bank, 2.0, CONFIG.raise_samples);
    let state = feed(&mut bank, 0.1, CONFIG.clear_samples - 1);
    assert!(state.active);
    let state = bank.update(&[0.1])[0];
    assert!(!state.active);
    assert!(state.latched, "latched after clearing");
    assert_eq!(state.severity, Severity::Normal);
    assert_eq!(state.samples_since_raise, None);
    // Active from the raising sample through the last sample before the clearing one.
    assert_eq!(state.active_samples, u64::from(CONFIG.clear_samples));
}

#[test]
fn hysteresis_no_chattering_between_the_thresholds() {
    // A signal oscillating inside the band (clear, raise) never raises ...
    let mut bank = bank(CONFIG);
    for k in 0..10_000 {
        let value = if k % 2 == 0 { 0.99 } else { 0.51 };
        let state = bank.update(&[value])[0];
        assert!(!state.active);
    }
    // ... and, once raised, never clears.
    feed(&mut bank, 2.0, CONFIG.raise_samples);
    for k in 0..10_000 {
        let value = if (k / 7) % 2 == 0 { 0.99 } else { 0.51 };
        let state = bank.update(&[value])[0];
        assert!(state.active, "sample {k}");
    }
    assert_eq!(bank.states()[0].raises, 1);
    // A signal crossing both thresholds faster than the persistence does not toggle either.
    let mut bank = self::bank(CONFIG);
    for k in 0..10_000 {
        let value = if (k / 4) % 2 == 0 { 1.5 } else { 0.1 };
        assert!(!bank.update(&[value])[0].active);
    }
    feed(&mut bank, 2.0, CONFIG.raise_samples);
    for k in 0..10_000 {
        let value = if (k / 7) % 2 == 0 { 1.5 } else { 0.1 };
        assert!(bank.update(&[value])[0].active);
    }
    assert_eq!(bank.states()[0].raises, 1);
}

#[test]
fn latch_is_acknowledged_only_after_the_alarm_clears() {
    let mut bank = AlarmBank::new(vec![CONFIG, CONFIG]).unwrap();
    assert_eq!(bank.acknowledge(0), Acknowledge::NotLatched);
    assert_eq!(bank.acknowledge(2), Acknowledge::NoSuchChannel);
    for _ in 0..CONFIG.raise_samples {
        bank.update(&[5.0, 0.0]);
    }
    assert_eq!(bank.acknowledge(0), Acknowledge::StillActive);
    assert!(bank.states()[0].latched && bank.states()[0].active);
    assert!(!bank.states()[1].latched, "channels are independent");
    for _ in 0..CONFIG.clear_samples {
        bank.update(&[0.0, 0.0]);
    }
    let state = bank.states()[0];
    assert!(!state.active && state.latched);
    assert_eq!(state.latched_severity, Severity::Critical);
    assert_eq!(bank.acknowledge(0), Acknowledge::Cleared);
    assert!(!bank.states()[0].latched);
    assert_eq!(bank.states()[0].latched_severity, Severity::Normal);
    assert_eq!(bank.acknowledge(0), Acknowledge::NotLatched);
    // The latch stays cleared without a new raise, and a new raise latches again.
    bank.update(&[0.0, 0.0]);
    assert!(!bank.states()[0].latched);
    for _ in 0..CONFIG.raise_samples {
        bank.update(&[5.0, 0.0]);
    }
    assert!(bank.states()[0].latched);
    assert_eq!(bank.states()[0].raises, 2);
}

#[test]
fn severity_escalates_after_the_persistence_above_critical() {
    let mut bank = bank(CONFIG);
    feed(&mut bank, 1.5, CONFIG.raise_samples);
    assert_eq!(bank.states()[0].severity, Severity::Warning);
    let state = feed(&mut bank, 4.0, CONFIG.raise_samples - 1);
    assert_eq!(state.severity, Severity::Warning);
    assert_eq!(bank.update(&[4.0])[0].severity, Severity::Critical);
    // No fall-back within the activation; Normal after clearing, latched severity kept.
    let state = feed(&mut bank, 1.5, 50);
    assert_eq!(state.severity, Severity::Critical);
    let state = feed(&mut bank, 0.0, CONFIG.clear_samples);
    assert_eq!(state.severity, Severity::Normal);
    assert_eq!(state.latched_severity, Severity::Critical);
    // A step straight above critical raises as critical.
    let mut bank = self::bank(CONFIG);
    let state = feed(&mut bank, 10.0, CONFIG.raise_samples);
    assert!(state.active);
    assert_eq!(state.severity, Severity::Critical);
}

#[test]
fn nan_neither_raises_nor_clears_and_is_flagged() {
    // Inactive: NaN holds the state and breaks the run above.
    let mut bank = bank(CONFIG);
    feed(&mut bank, 2.0, CONFIG.raise_samples - 1);
    let state = bank.update(&[f64::NAN])[0];
    assert!(!state.valid && !state.active);
    assert_eq!(state.invalid_samples, 1);
    assert!(!bank.update(&[2.0])[0].active, "run restarted by the NaN");
    let state = feed(&mut bank, 2.0, CONFIG.raise_samples - 1);
    assert!(state.active && state.valid);
    // Active: a long NaN stretch does not clear, and breaks the run below.
    let state = feed(&mut bank, f64::NAN, 1000);
    assert!(state.active && !state.valid);
    assert_eq!(state.invalid_samples, 1001);
    assert_eq!(state.samples_since_raise, Some(1000));
    feed(&mut bank, 0.0, CONFIG.clear_samples - 1);
    bank.update(&[f64::INFINITY]);
    assert!(
        bank.update(&[0.0])[0].active,
        "infinity is invalid too, and restarts the run"
    );
    assert!(!feed(&mut bank, 0.0, CONFIG.clear_samples - 1).active);
    // A missing entry is an invalid sample; extra entries are ignored.
    let state = bank.update(&[])[0];
    assert!(!state.valid);
    assert_eq!(state.invalid_samples, 1003);
    assert!(bank.update(&[0.0, f64::NAN])[0].valid);
}

#[test]
fn defaults_from_the_noise_level() {
    let config = AlarmConfig::from_noise(0.5, 100.0).unwrap();
    assert_eq!(
        config,
        AlarmConfig {
            raise: 3.0,
            clear: 1.5,
            critical: 6.0,
            raise_samples: 40,
            clear_samples: 100,
        }
    );
    let fast = AlarmConfig::from_noise(0.5, 1000.0).unwrap();
    assert_eq!((fast.raise_samples, fast.clear_samples), (400, 1000));
    let slow = AlarmConfig::from_noise(0.5, 1.0).unwrap();
    assert_eq!((slow.raise_samples, slow.clear_samples), (1, 1));
    assert!(matches!(
        AlarmConfig::from_noise(0.0, 100.0),
        Err(AlarmConfigError::Sigma { .. })
    ));
    assert!(matches!(
        AlarmConfig::from_noise(f64::NAN, 100.0),
        Err(AlarmConfigError::Sigma { .. })
    ));
    assert!(matches!(
        AlarmConfig::from_noise(1.0, 0.0),
        Err(AlarmConfigError::SampleRate { .. })
    ));
}

#[test]
fn invalid_configurations_are_rejected() {
    let cases = [
        AlarmConfig {
            clear: 1.0,
            ..CONFIG
        },
        AlarmConfig {
            raise: f64::NAN,
            ..CONFIG
        },
        AlarmConfig {
            clear: 0.0,
            ..CONFIG
        },
        AlarmConfig {
            critical: 0.9,
            ..CONFIG
        },
        AlarmConfig {
            raise_samples: 0,
            ..CONFIG
        },
        AlarmConfig {
            clear_samples: 0,
            ..CONFIG
        },
    ];
    for case in cases {
        let err = AlarmBank::new(vec![CONFIG, case]).unwrap_err();
        assert_eq!(err.channel, 1, "{case:?}");
    }
    assert!(
        AlarmBank::new(vec![AlarmConfig {
            critical: f64::INFINITY,
            ..CONFIG
        }])
        .is_ok()
    );
}

#[test]
fn robust_sigma_by_hand() {
    // median 3, |x − 3| = [2, 1, 0, 1, 97] → MAD 1: the outlier 100 does not matter.
    let estimate = estimate_noise(&[1.0, 2.0, 3.0, 4.0, 100.0]).unwrap();
    assert_eq!(estimate.median, 3.0);
    assert!((estimate.sigma - 1.4826).abs() < 1e-4);
    assert_eq!(estimate.samples, 5);
    // Even count: median of [1, 2, 4, 8] is 3, |x − 3| = [2, 1, 1, 5] → MAD 1.5.
    let estimate = estimate_noise(&[8.0, f64::NAN, 1.0, 4.0, 2.0, f64::INFINITY]).unwrap();
    assert_eq!(estimate.median, 3.0);
    assert!((estimate.sigma - 1.5 * 1.4826).abs() < 1e-4);
    assert_eq!(estimate.samples, 4);
    assert!(estimate_noise(&[]).is_none());
    assert!(estimate_noise(&[f64::NAN]).is_none());
}

/// SplitMix64 (Steele, Lea, Flood 2014): a small deterministic generator for the test.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform on (0, 1].
    fn uniform(&mut self) -> f64 {
        #[allow(clippy::cast_precision_loss)]
        let u = ((self.next_u64() >> 11) + 1) as f64;
        u / (1_u64 << 53) as f64
    }

    /// Standard normal by Box–Muller (one of the pair).
    fn gaussian(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

const SAMPLES: usize = 1_000_000;

/// White (`rho = 0`) or AR(1) Gaussian noise of unit variance.
fn noise(seed: u64, rho: f64) -> Vec<f64> {
    let mut rng = SplitMix64(seed);
    let gain = (1.0 - rho * rho).sqrt();
    let mut x = rng.gaussian();
    (0..SAMPLES)
        .map(|_| {
            x = rho * x + gain * rng.gaussian();
            x
        })
        .collect()
}

fn raises(config: AlarmConfig, samples: &[f64]) -> u64 {
    let mut bank = AlarmBank::new(vec![config]).unwrap();
    for &v in samples {
        bank.update(&[v]);
    }
    bank.states()[0].raises
}

#[test]
fn no_false_alarm_on_a_million_noise_samples_at_the_defaults() {
    for (seed, rho) in [(1, 0.0), (2, 0.95)] {
        let samples = noise(seed, rho);
        // The generator has Gaussian tails: P(|x| > 4) = 6.3e-5 → about 63 samples.
        let above_4 = samples.iter().filter(|v| v.abs() > 4.0).count();
        assert!(
            (20..=200).contains(&above_4),
            "rho {rho}: {above_4} above 4σ"
        );
        // σ from a fault-free stretch, robustly.
        let estimate = estimate_noise(&samples[..100_000]).unwrap();
        assert!(
            (estimate.sigma - 1.0).abs() < 0.05,
            "rho {rho}: σ̂ = {}",
            estimate.sigma
        );
        let config = AlarmConfig::from_noise(estimate.sigma, 100.0).unwrap();
        assert_eq!(raises(config, &samples), 0, "rho {rho}");
        // The harness does see false alarms when the thresholds are too low.
        let low = AlarmConfig {
            raise: 2.5 * estimate.sigma,
            clear: estimate.sigma,
            critical: f64::INFINITY,
            raise_samples: 1,
            clear_samples: 1,
        };
        assert!(raises(low, &samples) > 1000, "rho {rho}");
    }
}
