//! A short account of a run, printed by `synth generate` and used by tests.

use crate::record::{Region, Sample};
use crate::scenario::{FaultKind, FaultSpec, Scenario};
use crate::sensors::SensorId;

/// Running statistics of one signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Sum of values, for the mean.
    sum: f64,
    /// Number of values.
    count: u64,
}

impl Default for Stats {
    fn default() -> Self {
        Self {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            sum: 0.0,
            count: 0,
        }
    }
}

impl Stats {
    /// Adds a value.
    pub fn add(&mut self, value: f64) {
        self.min = self.min.min(value);
        self.max = self.max.max(value);
        self.sum += value;
        self.count += 1;
    }

    /// Mean of the values (NaN when empty).
    pub fn mean(&self) -> f64 {
        self.sum / self.count as f64
    }
}

/// What one declared fault did during the run.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultSummary {
    /// Fault name.
    pub name: String,
    /// Human description: kind and target.
    pub what: String,
    /// First and last sample time at which it was active [s].
    pub active_s: Option<(f64, f64)>,
    /// Largest |magnitude| seen (additive value in the affected signal's unit).
    pub peak_magnitude: f64,
}

/// Statistics of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Samples produced.
    pub samples: u64,
    /// Simulated time [s].
    pub simulated_s: f64,
    /// Samples in full load.
    pub full_load_samples: u64,
    /// Region switches.
    pub region_switches: u64,
    /// Hub wind [m/s].
    pub hub_wind_m_s: Stats,
    /// Electrical power [W].
    pub generator_power_w: Stats,
    /// Generator speed [rad/s].
    pub generator_speed_rad_s: Stats,
    /// Mean of the three pitch angles [deg].
    pub pitch_deg: Stats,
    /// Per declared fault.
    pub faults: Vec<FaultSummary>,
    last_region: Option<Region>,
}

impl RunSummary {
    /// An empty summary for `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            samples: 0,
            simulated_s: 0.0,
            full_load_samples: 0,
            region_switches: 0,
            hub_wind_m_s: Stats::default(),
            generator_power_w: Stats::default(),
            generator_speed_rad_s: Stats::default(),
            pitch_deg: Stats::default(),
            faults: scenario
                .faults
                .iter()
                .map(|f| FaultSummary {
                    name: f.name.clone(),
                    what: describe(f),
                    active_s: None,
                    peak_magnitude: 0.0,
                })
                .collect(),
            last_region: None,
        }
    }

    /// Adds one sample.
    pub fn add(&mut self, sample: &Sample, sample_time_s: f64) {
        self.samples += 1;
        self.simulated_s = (sample.index + 1) as f64 * sample_time_s;
        let region = sample.commands.region;
        if region == Region::FullLoad {
            self.full_load_samples += 1;
        }
        if self.last_region.is_some_and(|last| last != region) {
            self.region_switches += 1;
        }
        self.last_region = Some(region);
        self.hub_wind_m_s.add(sample.signals.hub_wind_m_s);
        self.generator_power_w.add(sample.signals.generator_power_w);
        self.generator_speed_rad_s
            .add(sample.truth.generator_speed_rad_s);
        self.pitch_deg
            .add(sample.truth.pitch_deg.iter().sum::<f64>() / 3.0);
        for (summary, value) in self.faults.iter_mut().zip(&sample.faults) {
            if value.active {
                let first = summary.active_s.map_or(sample.time_s, |(first, _)| first);
                summary.active_s = Some((first, sample.time_s));
            }
            summary.peak_magnitude = summary.peak_magnitude.max(value.magnitude.abs());
        }
    }
}

/// "sensor gain on rotor_speed_m1" and the like.
pub fn describe(fault: &FaultSpec) -> String {
    use crate::scenario::{ActuatorFault, SensorFault};
    match fault.kind {
        FaultKind::Sensor { sensor, mode } => {
            let what = match mode {
                SensorFault::FixedValue(v) => format!("stuck at {v} {}", unit(sensor)),
                SensorFault::Gain(g) => format!("gain ×{g}"),
                SensorFault::Offset(o) => format!("offset {o:+} {}", unit(sensor)),
                SensorFault::Drift { rate_per_s } => {
                    format!("drift {rate_per_s:+} {}/s", unit(sensor))
                }
            };
            format!("sensor {}: {what}", sensor.name())
        }
        FaultKind::Actuator { actuator, mode } => {
            let what = match mode {
                ActuatorFault::LossOfEffectiveness { loss } => {
                    format!("{:.0} % loss of effectiveness", 100.0 * loss)
                }
                ActuatorFault::Offset(o) => format!("offset {o:+}"),
            };
            format!("actuator {}: {what}", actuator.name())
        }
        FaultKind::PitchDynamics {
            blade,
            natural_frequency_rad_s,
            damping_ratio,
        } => format!(
            "pitch actuator {blade} dynamics: ω_n {natural_frequency_rad_s} rad/s, ζ {damping_ratio}"
        ),
        FaultKind::DriveTrainEfficiency { efficiency } => {
            format!("drive-train efficiency {efficiency}")
        }
    }
}

fn unit(sensor: SensorId) -> &'static str {
    sensor.dimension().unit()
}
