//! Isolation: from the detectors that fired to the faulty components.
//!
//! Each detector watches one residual, and the residual's *support* is the set of components
//! whose faults can make it react (the signature table of `estimation/DIAGNOSIS.md`, in bits
//! here). A detector that fired says "one of the components of my support is faulty" (a
//! conflict). The diagnosis is the smallest set of components that explains every conflict of
//! the episode (a minimum-cardinality hitting set, consistency-based diagnosis as in Reiter
//! 1987), and the bank names it only when it is unique: two candidates of the same size (e.g.
//! the pair residual alone, "sensor 1 or sensor 2") wait for the evidence that separates them.
//! Residuals that stay quiet exonerate nothing: a slow residual may not have reacted yet.

use super::plant::PlantSample;
use super::residuals::{
    CONVERTER_MODEL, DRIVE_TRAIN_BALANCE, GENERATOR_PAIR, POWER_VS_MODEL, POWER_VS_TORQUE,
    RESIDUAL_COUNT, ROTOR_PAIR, ResidualBank, SPEED_CROSS, pitch_base,
};

/// Number of components the bank tells apart.
pub const COMPONENT_COUNT: usize = 18;

/// Names of the components, by index: the alarm names on the bus and in the log.
pub const COMPONENT_NAMES: [&str; COMPONENT_COUNT] = [
    "pitch1_m1",
    "pitch1_m2",
    "pitch2_m1",
    "pitch2_m2",
    "pitch3_m1",
    "pitch3_m2",
    "pitch_actuator_1",
    "pitch_actuator_2",
    "pitch_actuator_3",
    "rotor_speed_m1",
    "rotor_speed_m2",
    "generator_speed_m1",
    "generator_speed_m2",
    "generator_torque_sensor",
    "generator_power_sensor",
    "converter",
    "wind_speed_sensor",
    "drive_train",
];

/// Index of blade `k`'s (0-based) pitch sensor `j` (0-based).
#[must_use]
pub const fn pitch_sensor(blade: usize, sensor: usize) -> usize {
    2 * blade + sensor
}
/// Index of blade `k`'s (0-based) pitch actuator.
#[must_use]
pub const fn pitch_actuator(blade: usize) -> usize {
    6 + blade
}
/// Rotor-speed sensor `i` (0-based).
#[must_use]
pub const fn rotor_speed(i: usize) -> usize {
    9 + i
}
/// Generator-speed sensor `j` (0-based).
#[must_use]
pub const fn generator_speed(j: usize) -> usize {
    11 + j
}
/// The generator-torque sensor.
pub const TORQUE_SENSOR: usize = 13;
/// The generator-power sensor.
pub const POWER_SENSOR: usize = 14;
/// The converter (generator-torque actuator).
pub const CONVERTER: usize = 15;
/// The anemometer.
pub const WIND_SENSOR: usize = 16;
/// The drive train (its efficiency `η_dt`).
pub const DRIVE_TRAIN: usize = 17;

/// Component of each of the thirteen sensors, in the order of [`super::SENSOR_NAMES`].
pub const SENSOR_COMPONENT: [usize; 13] = [
    WIND_SENSOR,
    rotor_speed(0),
    rotor_speed(1),
    generator_speed(0),
    generator_speed(1),
    TORQUE_SENSOR,
    POWER_SENSOR,
    pitch_sensor(0, 0),
    pitch_sensor(0, 1),
    pitch_sensor(1, 0),
    pitch_sensor(1, 1),
    pitch_sensor(2, 0),
    pitch_sensor(2, 1),
];

/// A set of components, one bit each.
pub type Components = u32;

const fn bit(component: usize) -> Components {
    1 << component
}

/// The support of each residual: the components whose faults it reacts to.
pub const SUPPORT: [Components; RESIDUAL_COUNT] = support_table();

const fn support_table() -> [Components; RESIDUAL_COUNT] {
    let mut table = [0; RESIDUAL_COUNT];
    let mut blade = 0;
    while blade < 3 {
        let base = pitch_base(blade);
        let m1 = bit(pitch_sensor(blade, 0));
        let m2 = bit(pitch_sensor(blade, 1));
        let actuator = bit(pitch_actuator(blade));
        table[base] = m1 | m2;
        table[base + 1] = m1 | actuator;
        table[base + 2] = m2 | actuator;
        table[base + 3] = m1 | m2 | actuator;
        blade += 1;
    }
    table[ROTOR_PAIR] = bit(rotor_speed(0)) | bit(rotor_speed(1));
    table[GENERATOR_PAIR] = bit(generator_speed(0)) | bit(generator_speed(1));
    let mut i = 0;
    while i < 2 {
        let mut j = 0;
        while j < 2 {
            table[SPEED_CROSS + 2 * i + j] = bit(rotor_speed(i)) | bit(generator_speed(j));
            j += 1;
        }
        i += 1;
    }
    table[CONVERTER_MODEL] = bit(CONVERTER) | bit(TORQUE_SENSOR);
    let mut j = 0;
    while j < 2 {
        table[POWER_VS_TORQUE + j] =
            bit(POWER_SENSOR) | bit(TORQUE_SENSOR) | bit(generator_speed(j));
        table[POWER_VS_MODEL + j] = bit(POWER_SENSOR) | bit(CONVERTER) | bit(generator_speed(j));
        j += 1;
    }
    // The balance reacts to both; the bank names one by the shift's sign and size.
    table[DRIVE_TRAIN_BALANCE] = bit(DRIVE_TRAIN) | bit(WIND_SENSOR);
    table
}

/// How strongly residual `r` reacts to a fault of component `c` at the operating point of
/// `s`: `|∂r/∂f_c|` divided by the residual's operating-point scale, `f_c` an additive
/// fault in the component's own unit (a sensor's reading, the converter's torque, a pitch
/// actuator's angle). 0 when `c` is not in the residual's support. Only the ratios between
/// residuals for one component matter (the isolation's weighing of quiet residuals).
#[must_use]
pub fn sensitivity(bank: &ResidualBank, r: usize, c: usize, s: &PlantSample) -> f64 {
    use super::isolate::{
        CONVERTER, POWER_SENSOR, TORQUE_SENSOR, generator_speed, pitch_actuator, pitch_sensor,
        rotor_speed,
    };
    if SUPPORT.get(r).is_none_or(|support| support & (1 << c) == 0) {
        return 0.0;
    }
    let scale = bank.scales().get(r).copied().unwrap_or(1.0);
    let n_g = bank.constants().gear_ratio;
    let raw = if r < ROTOR_PAIR {
        let (blade, which) = (r / 4, r % 4);
        let is_sensor = c == pitch_sensor(blade, 0) || c == pitch_sensor(blade, 1);
        match (which, is_sensor, c == pitch_actuator(blade)) {
            (3, true, _) => 0.5,
            (_, true, _) | (_, _, true) => 1.0,
            _ => 0.0,
        }
    } else if r == ROTOR_PAIR
        || r == GENERATOR_PAIR
        || r == CONVERTER_MODEL
        || r == DRIVE_TRAIN_BALANCE
    {
        // The balance is the only residual of the drive train and (with the frozen-reading
        // test, not a residual) of the anemometer: its weight against them is never compared.
        1.0
    } else if r < CONVERTER_MODEL {
        // ω_r,mi − ω_g,mj / N_g.
        if c == rotor_speed(0) || c == rotor_speed(1) {
            1.0
        } else {
            1.0 / n_g
        }
    } else {
        let j = (r - POWER_VS_TORQUE) % 2;
        let omega = s.generator_speed_rad_s[j].abs().max(1.0);
        if c == POWER_SENSOR {
            1.0 / (bank.constants().generator_efficiency * omega)
        } else if c == generator_speed(j) {
            s.generator_torque_nm.abs() / omega
        } else if c == TORQUE_SENSOR || c == CONVERTER {
            1.0
        } else {
            0.0
        }
    };
    raw / scale
}

/// Largest number of simultaneously faulty components the search considers.
pub const MAX_DIAGNOSIS_SIZE: u32 = 3;

/// Result of isolating one set of conflicts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Diagnosis {
    /// No conflict.
    Healthy,
    /// The one smallest set of components that explains every conflict.
    Isolated(Components),
    /// Several sets of the smallest size explain the conflicts (their union).
    Ambiguous(Components),
    /// No set of at most [`MAX_DIAGNOSIS_SIZE`] components explains them.
    Unexplained,
}

/// A residual that has not reacted, and how much its silence speaks against each component:
/// its sensitivity to that component's fault relative to the most sensitive residual that did
/// react to it (0 where the silence says nothing, e.g. a residual that would see the fault
/// far more weakly than the ones that fired).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Silence {
    /// Weight against each component, by index.
    pub weight: [f64; COMPONENT_COUNT],
}

impl Silence {
    /// A silence that counts 1 against every component of `support` (sensitivities unknown).
    #[must_use]
    pub fn uniform(support: Components) -> Self {
        Self {
            weight: core::array::from_fn(|c| if support & bit(c) != 0 { 1.0 } else { 0.0 }),
        }
    }

    /// The weight against a candidate set: that of its most implicated member.
    fn against(&self, candidate: Components) -> f64 {
        (0..COMPONENT_COUNT)
            .filter(|&c| candidate & bit(c) != 0)
            .map(|c| self.weight[c])
            .fold(0.0, f64::max)
    }
}

/// Two candidates whose silence costs differ by less than this are tied.
pub const TIE_MARGIN: f64 = 0.25;

/// Explains `conflicts` (each a set of components of which at least one is faulty) by the
/// minimum-cardinality hitting sets. Ties are broken by `silent`, the residuals that have not
/// reacted: the candidate whose faults those residuals should have seen least (the smallest
/// sum of [`Silence`] weights) wins, when it wins by [`TIE_MARGIN`]; otherwise the candidates
/// within the margin are [`Diagnosis::Ambiguous`]. Allocation-free; at most
/// `C(17,1) + C(17,2) + C(17,3) = 833` candidates are tried.
#[must_use]
pub fn diagnose(conflicts: &[Components], silent: &[Silence]) -> Diagnosis {
    if conflicts.is_empty() {
        return Diagnosis::Healthy;
    }
    let explains = |candidate: Components| conflicts.iter().all(|&c| c & candidate != 0);
    let cost = |candidate: Components| silent.iter().map(|s| s.against(candidate)).sum::<f64>();
    for size in 1..=MAX_DIAGNOSIS_SIZE {
        let mut best: Option<(f64, Components)> = None;
        for_each_subset(size, &mut |candidate| {
            if !explains(candidate) {
                return;
            }
            let c = cost(candidate);
            if best.is_none_or(|(b, _)| c < b) {
                best = Some((c, candidate));
            }
        });
        let Some((lowest, one)) = best else {
            continue;
        };
        let mut tied: Components = 0;
        let mut ties = 0_u32;
        for_each_subset(size, &mut |candidate| {
            if explains(candidate) && cost(candidate) < lowest + TIE_MARGIN {
                ties += 1;
                tied |= candidate;
            }
        });
        return if ties == 1 {
            Diagnosis::Isolated(one)
        } else {
            Diagnosis::Ambiguous(tied)
        };
    }
    Diagnosis::Unexplained
}

/// Calls `f` with every set of `size` components (1 ≤ size ≤ 3).
fn for_each_subset(size: u32, f: &mut impl FnMut(Components)) {
    let n = COMPONENT_COUNT;
    for a in 0..n {
        if size == 1 {
            f(bit(a));
            continue;
        }
        for b in a + 1..n {
            if size == 2 {
                f(bit(a) | bit(b));
                continue;
            }
            for c in b + 1..n {
                f(bit(a) | bit(b) | bit(c));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_component_has_a_unique_signature() {
        // The set of residuals a component's fault reaches, plus its frozen-reading test for a
        // sensor, isolates it alone: its conflicts are explained by it and by nothing smaller.
        for (component, name) in COMPONENT_NAMES.iter().enumerate() {
            let mut conflicts: Vec<Components> = SUPPORT
                .iter()
                .copied()
                .filter(|s| s & bit(component) != 0)
                .collect();
            if component == WIND_SENSOR || component == DRIVE_TRAIN {
                // The drive-train balance reacts to both; the bank names one of them by the
                // shift's sign and size (`super::bank::MIN_EFFICIENCY_RATIO`), so that its test's
                // conflict is that one alone. The anemometer also has its frozen-reading test.
                conflicts = vec![bit(component)];
            }
            assert_eq!(
                diagnose(&conflicts, &[]),
                Diagnosis::Isolated(bit(component)),
                "{name}"
            );
        }
    }

    #[test]
    fn pair_residual_alone_is_ambiguous_and_the_dedicated_observer_decides() {
        let base = pitch_base(0);
        let pair = SUPPORT[base];
        assert_eq!(diagnose(&[pair], &[]), Diagnosis::Ambiguous(pair));
        let with_m1 = [pair, SUPPORT[base + 1]];
        assert_eq!(
            diagnose(&with_m1, &[]),
            Diagnosis::Isolated(bit(pitch_sensor(0, 0)))
        );
        // Both dedicated observers and the mean observer, pair quiet: the actuator.
        let actuator = [SUPPORT[base + 1], SUPPORT[base + 2], SUPPORT[base + 3]];
        assert_eq!(
            diagnose(&actuator, &[]),
            Diagnosis::Isolated(bit(pitch_actuator(0)))
        );
    }

    #[test]
    fn benchmark_fault_5_is_the_pair_of_m2_speed_sensors() {
        let r2 = rotor_speed(1);
        let g2 = generator_speed(1);
        let conflicts: Vec<Components> = SUPPORT
            .iter()
            .copied()
            .filter(|s| s & (bit(r2) | bit(g2)) != 0)
            // The cross-check of the two faulty sensors may cancel; leave it out.
            .filter(|&s| s != bit(r2) | bit(g2))
            .collect();
        assert_eq!(
            diagnose(&conflicts, &[]),
            Diagnosis::Isolated(bit(r2) | bit(g2))
        );
        // As seen on the benchmark: the rotor pair and the m1 cross-checks have not reacted
        // (the 10 % gain on ω_r,m2 is 0.7σ), so {g1, g2} explains the conflicts as well as
        // {r2, g2}; the quiet residuals decide, {g1, g2} would leave four of them unexplained
        // (here each counts 1; the bank weighs them by their sensitivities).
        let seen = [
            SUPPORT[GENERATOR_PAIR],
            SUPPORT[SPEED_CROSS + 2],
            SUPPORT[SPEED_CROSS + 3],
            SUPPORT[POWER_VS_TORQUE + 1],
            SUPPORT[POWER_VS_MODEL + 1],
        ];
        let quiet = [
            SUPPORT[ROTOR_PAIR],
            SUPPORT[SPEED_CROSS],
            SUPPORT[SPEED_CROSS + 1],
            SUPPORT[POWER_VS_TORQUE],
            SUPPORT[POWER_VS_MODEL],
        ]
        .map(Silence::uniform);
        assert!(matches!(diagnose(&seen, &[]), Diagnosis::Ambiguous(_)));
        assert_eq!(
            diagnose(&seen, &quiet),
            Diagnosis::Isolated(bit(r2) | bit(g2))
        );
        // The generator sensor alone first (its residuals are the fast ones).
        let fast = [SUPPORT[GENERATOR_PAIR], SUPPORT[POWER_VS_TORQUE + 1]];
        assert_eq!(diagnose(&fast, &[]), Diagnosis::Isolated(bit(g2)));
    }

    #[test]
    fn no_conflict_is_healthy_and_too_many_is_unexplained() {
        assert_eq!(diagnose(&[], &[]), Diagnosis::Healthy);
        // Four conflicts on four different single components need four faults.
        let four = [bit(0), bit(2), bit(4), bit(9)];
        assert_eq!(diagnose(&four, &[]), Diagnosis::Unexplained);
    }
}

#[cfg(test)]
mod weighted_silence {
    use super::*;

    #[test]
    fn a_quiet_residual_that_would_see_the_fault_best_exonerates() {
        // A power-sensor drift: both `power_gj_vs_model` fired first ({P, C, g_j}). P would
        // show in `power_gj_vs_torque` as strongly (weight 1 each); the converter would show
        // in `converter_model` four times as strongly as in the power residuals (weight 4).
        let fired = [SUPPORT[POWER_VS_MODEL], SUPPORT[POWER_VS_MODEL + 1]];
        let mut vs_torque = [Silence::uniform(0); 2];
        for s in &mut vs_torque {
            s.weight[POWER_SENSOR] = 1.0;
        }
        let mut converter = Silence::uniform(0);
        converter.weight[CONVERTER] = 4.0;
        let silent = [vs_torque[0], vs_torque[1], converter];
        assert_eq!(
            diagnose(&fired, &silent),
            Diagnosis::Isolated(bit(POWER_SENSOR))
        );
        // Equal evidence both ways is a tie.
        converter.weight[CONVERTER] = 2.1;
        let silent = [vs_torque[0], vs_torque[1], converter];
        assert_eq!(
            diagnose(&fired, &silent),
            Diagnosis::Ambiguous(bit(POWER_SENSOR) | bit(CONVERTER))
        );
    }
}
