//! The diagnosis bank (`estimation::diagnosis`) over a recording, and its score per injected
//! fault.
//!
//! Score definitions (`Ts` the sample time):
//! - a fault's *window*: the samples where the recording's truth marks it active;
//! - its *expected components*: the component its target and kind name
//!   ([`expected_component`]) and those of every fault whose window contains its start
//!   (benchmark fault 5 is two sensors at once);
//! - *detected*: an alarm is active in the window; *delay*: from the window's start to the
//!   first such sample; *first alarm*: the components alarmed then; *isolated*: the first
//!   alarm names only expected components;
//! - *suspected*: the first sample in the window where an expected component is alarmed or among
//!   the candidates the bank cannot yet tell apart (e.g. "converter or torque sensor");
//! - *other alarms*: components alarmed in the window besides the first alarm's;
//! - *clearing delay*: from the window's end to the first sample without any alarm;
//! - *false alarm*: a component alarm rising outside every window and its clearing
//!   allowance, [`CLEAR_ALLOWANCE_S`] after the window's end ([`BALANCE_CLEAR_ALLOWANCE_S`]
//!   for the alarms of the drive train's torque balance, which works in blocks of 10 s).

use estimation::diagnosis::{
    COMPONENT_COUNT, COMPONENT_NAMES, Calibration, CalibrationError, Components, DiagnosisBank,
    DiagnosisConfig, DiagnosisConfigError, DiagnosisStep, FaultClass, PlantConstants, SENSOR_COUNT,
};

use super::feed::{FeedError, PlantFeed};
use super::recording::{DeclaredFault, Recording};
use crate::plant::PlantInterface;

/// Time after a fault's window during which alarms still belong to it [s]: the bank's
/// `clear_after_s` (3 s) plus the re-absorption of the fault's end by the pitch observers
/// (about 1 s, `PITCH_ABSORPTION_S`) and their CUSUM fall-back; the benchmark runs here clear
/// within 7.6 s.
pub const CLEAR_ALLOWANCE_S: f64 = 15.0;

/// The allowance of the alarms that the drive train's torque balance raises (the drive train,
/// or the anemometer it names) [s]: [`CLEAR_ALLOWANCE_S`] plus three of its blocks
/// (`estimation::diagnosis::drive_train::BLOCK_S`). The block in progress at the window's end
/// still holds some of the fault; each healthy block after it ends the test's alarm with
/// probability 0.84 (`MeanShift::capped_at_threshold`), so two more leave it on with
/// probability 0.03.
pub const BALANCE_CLEAR_ALLOWANCE_S: f64 =
    CLEAR_ALLOWANCE_S + 3.0 * estimation::diagnosis::drive_train::BLOCK_S;

/// Components whose alarms have [`BALANCE_CLEAR_ALLOWANCE_S`].
const BALANCE_COMPONENTS: Components = (1 << estimation::diagnosis::isolate::DRIVE_TRAIN)
    | (1 << estimation::diagnosis::isolate::WIND_SENSOR);

/// The component a scenario fault is on, by its target and kind (`synth/SCENARIOS.md`): a
/// sensor fault on the sensor, an actuator fault on the converter or the blade's pitch
/// actuator, a pitch-dynamics change on the pitch actuator, an efficiency change on the drive
/// train; `None` for a fault the bank has no component for.
#[must_use]
pub fn expected_component(fault: &DeclaredFault) -> Option<usize> {
    let name = match (fault.kind.as_str(), fault.target.as_str()) {
        (kind, "generator_torque") if kind.starts_with("sensor_") => "generator_torque_sensor",
        (kind, "generator_power") if kind.starts_with("sensor_") => "generator_power_sensor",
        (kind, "wind_speed") if kind.starts_with("sensor_") => "wind_speed_sensor",
        (kind, target) if kind.starts_with("sensor_") => target,
        (kind, "generator_torque") if kind.starts_with("actuator_") => "converter",
        ("pitch_dynamics" | "actuator_loss" | "actuator_offset", "pitch1") => "pitch_actuator_1",
        ("pitch_dynamics" | "actuator_loss" | "actuator_offset", "pitch2") => "pitch_actuator_2",
        ("pitch_dynamics" | "actuator_loss" | "actuator_offset", "pitch3") => "pitch_actuator_3",
        ("drivetrain_efficiency", _) => "drive_train",
        _ => return None,
    };
    COMPONENT_NAMES.iter().position(|&n| n == name)
}

/// One component's fault class, size and damping ratio (`estimation::diagnosis::FaultEstimate`).
pub type ComponentEstimate = (FaultClass, f64, f64);

/// What the bank concluded at every sample of a run.
#[derive(Debug, Clone, Default)]
pub struct DiagnosisSeries {
    /// Components isolated as faulty, per sample.
    pub faulty: Vec<Components>,
    /// Components in question but not yet isolated, per sample.
    pub ambiguous: Vec<Components>,
    /// At every sample with an isolated component: the sample and the class and value of each
    /// component's fault.
    pub estimates: Vec<(usize, [ComponentEstimate; COMPONENT_COUNT])>,
    /// Samples where the evidence needed more than three faults.
    pub unexplained_samples: usize,
    /// Wall time of the bank's steps [s].
    pub bank_s: f64,
}

impl DiagnosisSeries {
    /// An empty series for `n` samples.
    #[must_use]
    pub fn with_capacity(n: usize) -> Self {
        Self {
            faulty: Vec::with_capacity(n),
            ambiguous: Vec::with_capacity(n),
            ..Self::default()
        }
    }

    /// Appends the bank's conclusion at the next sample.
    pub fn push(&mut self, step: &DiagnosisStep) {
        let k = self.faulty.len();
        self.faulty.push(step.faulty);
        self.ambiguous.push(step.ambiguous);
        if step.faulty != 0 {
            self.estimates.push((
                k,
                core::array::from_fn(|c| {
                    let e = step.estimates[c];
                    (e.class, e.value, e.damping_ratio)
                }),
            ));
        }
        if step.unexplained {
            self.unexplained_samples += 1;
        }
    }

    /// The estimates at sample `k`, if a component was isolated there.
    #[must_use]
    pub fn estimates_at(&self, k: usize) -> Option<&[ComponentEstimate; COMPONENT_COUNT]> {
        self.estimates
            .binary_search_by_key(&k, |(at, _)| *at)
            .ok()
            .and_then(|i| self.estimates.get(i))
            .map(|(_, e)| e)
    }
}

/// Runs `config`'s bank over `recording`.
///
/// # Errors
/// A configuration value out of range.
pub fn run_bank(
    config: &DiagnosisConfig,
    plant: &PlantInterface,
    recording: &Recording,
) -> Result<DiagnosisSeries, BankRunError> {
    let mut bank = DiagnosisBank::new(config.clone())?;
    let mut feed = PlantFeed::with_bank(plant)?;
    let mut series = DiagnosisSeries::with_capacity(recording.samples.len());
    let started = std::time::Instant::now();
    for s in &recording.samples {
        feed.load(s);
        if let Some(sample) = feed.bank_sample() {
            series.push(bank.step(&sample));
        }
    }
    series.bank_s = started.elapsed().as_secs_f64();
    Ok(series)
}

/// Calibrates the bank on fault-free recordings (see `estimation::diagnosis::Calibration`).
///
/// # Errors
/// Too short a calibration or one without noise.
pub fn calibrate(
    constants: PlantConstants,
    plant: &PlantInterface,
    recordings: &[Recording],
    sensor_quantum: [f64; SENSOR_COUNT],
    warm_up_s: f64,
    clear_after_s: f64,
) -> Result<DiagnosisConfig, BankRunError> {
    let mut feed = PlantFeed::with_bank(plant)?;
    let mut calibration = Calibration::new(constants, warm_up_s);
    for recording in recordings {
        calibration.start_run();
        for s in &recording.samples {
            feed.load(s);
            if let Some(sample) = feed.bank_sample() {
                calibration.add(&sample);
            }
        }
    }
    Ok(calibration.finish(sensor_quantum, warm_up_s, clear_after_s)?)
}

/// Why the bank cannot run over a recording.
#[derive(Debug, thiserror::Error)]
pub enum BankRunError {
    /// The plant interface cannot read it.
    #[error(transparent)]
    Feed(#[from] FeedError),
    /// The bank's configuration.
    #[error("diagnosis: {0}")]
    Config(#[from] DiagnosisConfigError),
    /// Its calibration.
    #[error("diagnosis calibration: {0}")]
    Calibration(#[from] CalibrationError),
}

/// The score of one injected fault.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FaultScore {
    /// Fault name (the scenario's).
    pub name: String,
    /// Its target.
    pub target: String,
    /// Its kind.
    pub kind: String,
    /// Window start [s].
    pub start_s: f64,
    /// Window end [s].
    pub end_s: f64,
    /// Components the alarm should name (its own and those of concurrent faults).
    pub expected: Vec<String>,
    /// An alarm was active inside the window.
    pub detected: bool,
    /// Detection delay [samples].
    pub delay_samples: Option<u64>,
    /// Detection delay [s].
    pub delay_s: Option<f64>,
    /// Components of the first alarm.
    pub first_alarm: Vec<String>,
    /// The first alarm names only expected components.
    pub isolated: bool,
    /// The fault's own component was alarmed in the window.
    pub own_component_alarmed: bool,
    /// Delay until the fault's own component was alarmed [samples].
    pub own_component_delay_samples: Option<u64>,
    /// Delay until an expected component was alarmed or among the candidates [samples].
    pub suspected_delay_samples: Option<u64>,
    /// Other components alarmed inside the window.
    pub other_alarms: Vec<String>,
    /// From the window's end to the first sample without any alarm [s].
    pub clearing_delay_s: Option<f64>,
    /// Class of the own component's fault at the window's last sample.
    pub class: Option<String>,
    /// Its size there (see `estimation::diagnosis::estimate`; for a pitch actuator with
    /// changed dynamics its natural frequency `ω_n` [rad/s]).
    pub estimate: Option<f64>,
    /// The damping ratio `ζ` there, for a pitch actuator with changed dynamics.
    pub damping_ratio: Option<f64>,
}

/// An alarm outside every window.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FalseAlarm {
    /// The component alarmed.
    pub alarm: String,
    /// When it rose [s].
    pub start_s: f64,
}

/// The score of a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DiagnosisScore {
    /// Per injected fault, in the recording's order.
    pub faults: Vec<FaultScore>,
    /// Alarms outside every window and its allowance.
    pub false_alarms: Vec<FalseAlarm>,
    /// The allowance after each window [s].
    pub clear_allowance_s: f64,
    /// Samples whose evidence needed more than three faults.
    pub unexplained_samples: usize,
}

fn names(set: Components) -> Vec<String> {
    (0..COMPONENT_COUNT)
        .filter(|c| set & (1 << c) != 0)
        .map(|c| COMPONENT_NAMES[c].to_owned())
        .collect()
}

/// Window `[start, end)` of fault `i`, if it is ever active.
fn window(recording: &Recording, i: usize) -> Option<(usize, usize)> {
    let active = |k: usize| {
        recording
            .samples
            .get(k)
            .and_then(|s| s.faults.get(i))
            .is_some_and(|f| f.active)
    };
    let n = recording.samples.len();
    let start = (0..n).find(|&k| active(k))?;
    let end = (start..n).find(|&k| !active(k)).unwrap_or(n);
    Some((start, end))
}

/// Scores `series` against the truth of `recording`.
#[must_use]
pub fn score(recording: &Recording, series: &DiagnosisSeries) -> DiagnosisScore {
    let ts = recording.sample_time_s;
    let n = series.faulty.len().min(recording.samples.len());
    let windows: Vec<Option<(usize, usize)>> = (0..recording.faults.len())
        .map(|i| window(recording, i))
        .collect();
    // Per sample, the components whose alarms are excused there.
    let allowance = (CLEAR_ALLOWANCE_S / ts).round() as usize;
    let balance_allowance = (BALANCE_CLEAR_ALLOWANCE_S / ts).round() as usize;
    let mut excused: Vec<Components> = vec![0; n];
    for &(start, end) in windows.iter().flatten() {
        for (k, slot) in excused
            .iter_mut()
            .enumerate()
            .take((end + balance_allowance).min(n))
            .skip(start)
        {
            *slot |= if k < end + allowance {
                Components::MAX
            } else {
                BALANCE_COMPONENTS
            };
        }
    }
    let own: Vec<Option<usize>> = recording.faults.iter().map(expected_component).collect();
    let mut faults = Vec::new();
    for (i, fault) in recording.faults.iter().enumerate() {
        let Some((start, end)) = windows[i] else {
            continue;
        };
        let end = end.min(n);
        let mut expected: Components = 0;
        for (j, w) in windows.iter().enumerate() {
            if let (Some((s, e)), Some(c)) = (w, own[j]) {
                if *s <= start && start < *e {
                    expected |= 1 << c;
                }
            }
        }
        let first = (start..end).find(|&k| series.faulty[k] != 0);
        let first_set = first.map_or(0, |k| series.faulty[k]);
        let all = (start..end).fold(0, |a, k| a | series.faulty[k]);
        let own_bit = own[i].map_or(0, |c| 1 << c);
        let own_first = (start..end).find(|&k| series.faulty[k] & own_bit != 0);
        let suspected = (start..end).find(|&k| {
            let candidates = series.faulty[k] | series.ambiguous.get(k).copied().unwrap_or(0);
            candidates & expected != 0
        });
        let clearing = (end..n).find(|&k| series.faulty[k] == 0);
        let last = end.saturating_sub(1);
        let (class, estimate, damping_ratio) = match (own[i], series.estimates_at(last)) {
            (Some(c), Some(e)) if series.faulty[last] & own_bit != 0 => (
                Some(e[c].0.name().to_owned()),
                Some(e[c].1).filter(|v| v.is_finite()),
                Some(e[c].2).filter(|v| v.is_finite() && e[c].0 == FaultClass::Dynamics),
            ),
            _ => (None, None, None),
        };
        faults.push(FaultScore {
            name: fault.name.clone(),
            target: fault.target.clone(),
            kind: fault.kind.clone(),
            start_s: start as f64 * ts,
            end_s: end as f64 * ts,
            expected: names(expected),
            detected: first.is_some(),
            delay_samples: first.map(|k| (k - start) as u64),
            delay_s: first.map(|k| (k - start) as f64 * ts),
            first_alarm: names(first_set),
            isolated: first_set != 0 && first_set & !expected == 0,
            own_component_alarmed: own_first.is_some(),
            own_component_delay_samples: own_first.map(|k| (k - start) as u64),
            suspected_delay_samples: suspected.map(|k| (k - start) as u64),
            other_alarms: names(all & !first_set),
            clearing_delay_s: clearing.map(|k| (k - end) as f64 * ts),
            class,
            estimate,
            damping_ratio,
        });
    }
    let mut false_alarms = Vec::new();
    for k in 0..n {
        // A component excused at the previous sample counts as quiet there: an alarm still on
        // when its allowance ends is a false one.
        let previous = if k == 0 {
            0
        } else {
            series.faulty[k - 1] & !excused[k - 1]
        };
        let rose = series.faulty[k] & !previous & !excused[k];
        for (c, name) in COMPONENT_NAMES.iter().enumerate() {
            if rose & (1 << c) != 0 {
                false_alarms.push(FalseAlarm {
                    alarm: (*name).to_owned(),
                    start_s: k as f64 * ts,
                });
            }
        }
    }
    DiagnosisScore {
        faults,
        false_alarms,
        clear_allowance_s: CLEAR_ALLOWANCE_S,
        unexplained_samples: series.unexplained_samples,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn declared(kind: &str, target: &str) -> DeclaredFault {
        DeclaredFault {
            name: "f".into(),
            kind: kind.into(),
            target: target.into(),
        }
    }

    #[test]
    fn every_benchmark_fault_kind_maps_to_its_component() {
        let component =
            |k: &str, t: &str| expected_component(&declared(k, t)).map(|c| COMPONENT_NAMES[c]);
        assert_eq!(component("sensor_fixed", "pitch1_m1"), Some("pitch1_m1"));
        assert_eq!(
            component("sensor_gain", "rotor_speed_m2"),
            Some("rotor_speed_m2")
        );
        assert_eq!(
            component("sensor_offset", "generator_torque"),
            Some("generator_torque_sensor")
        );
        assert_eq!(
            component("actuator_offset", "generator_torque"),
            Some("converter")
        );
        assert_eq!(
            component("actuator_loss", "generator_torque"),
            Some("converter")
        );
        assert_eq!(
            component("pitch_dynamics", "pitch3"),
            Some("pitch_actuator_3")
        );
        assert_eq!(
            component("actuator_offset", "pitch2"),
            Some("pitch_actuator_2")
        );
        assert_eq!(
            component("drivetrain_efficiency", "drive_train"),
            Some("drive_train")
        );
    }
}
