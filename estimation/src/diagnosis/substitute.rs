//! Corrected readings of the thirteen benchmark sensors from the bank's conclusion: the reading
//! itself while its sensor is held healthy, a substitute while it is isolated as faulty
//! (`estimation/DIAGNOSIS.md` §10).
//!
//! The substitute of a faulty sensor is the reference the bank's fault-size fit compares it
//! with ([`DiagnosisBank::corrected`](super::DiagnosisBank::corrected)), from sensors the same conclusion holds healthy:
//!
//! | sensor | substitute, in order of preference | source |
//! |---|---|---|
//! | `β_k,mj` | its twin `β_k,m(3−j)` through the blade's actuator model (the twin's dedicated observer, while the actuator is held healthy), else the twin's reading; with the twin isolated too, the actuator model alone from the last trusted estimate (dead reckoning, while the actuator is held healthy) | twin, model |
//! | `ω_r,mi` | `ω_g / N_g` from the healthy generator-speed sensors (the drive train's torsion rate is far below the sensor noise, §2.2), else its twin | model, twin |
//! | `ω_g,mj` | its twin, else `N_g ω_r` from the healthy rotor-speed sensors | twin, model |
//! | `τ_g,m` | `P_g,m / (η_gc ω_g)` (7-1-6) | model |
//! | `P_g,m` | `η_gc ω_g τ_g,m` (7-1-6) | model |
//! | `v_hub,m` | none: nothing else measures the wind | unavailable |
//!
//! Without a healthy reference (both twins isolated, except a pitch pair on a healthy actuator,
//! or the anemometer) the reading is passed on unchanged with the source
//! [`SensorSource::Unavailable`], so that whoever reads it knows it is not to be trusted.
//!
//! The switch-over needs no blending: a substitute and the reading of a healthy sensor are two
//! measurements of the same quantity and differ by their noise only, so releasing a substitute
//! (the sensor healthy again) steps by the noise, not by more. Taking a substitute steps by the
//! fault, which is the correction. Both are tested (`daemon/tests/integration/diagnosis.rs`).

use super::SENSOR_COUNT;
use super::plant::PlantSample;

/// Where a corrected reading comes from (its code on the bus in parentheses).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum SensorSource {
    /// The sensor's own reading: it is held healthy (0).
    #[default]
    Reading = 0,
    /// The twin sensor of the duplicated pair (1): its reading, or for a pitch sensor the
    /// blade's actuator model corrected with the twin alone.
    Twin = 1,
    /// Analytical redundancy: from other healthy sensors by the gear ratio or the power
    /// balance, or a pitch by its actuator model alone (both of the blade's sensors isolated)
    /// (2).
    Model = 2,
    /// The sensor is isolated as faulty and nothing healthy measures the same quantity: the
    /// reading, passed on unchanged (3).
    Unavailable = 3,
}

impl SensorSource {
    /// The code on the bus.
    #[must_use]
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// Whether the value is a substitute, not the sensor's own reading.
    #[must_use]
    pub const fn is_substitute(self) -> bool {
        matches!(self, Self::Twin | Self::Model)
    }
}

/// The corrected readings of one sample, in the order of [`super::SENSOR_NAMES`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CorrectedSensors {
    /// The corrected value of each sensor, in its unit (m/s, rad/s, N·m, W, deg).
    pub values: [f64; SENSOR_COUNT],
    /// Where each value comes from.
    pub sources: [SensorSource; SENSOR_COUNT],
}

impl CorrectedSensors {
    /// The readings of `sample` unchanged, every source [`SensorSource::Reading`].
    #[must_use]
    pub fn readings(sample: &PlantSample) -> Self {
        Self {
            values: sample.sensors(),
            sources: [SensorSource::Reading; SENSOR_COUNT],
        }
    }

    /// Whether any value is a substitute.
    #[must_use]
    pub fn any_substitute(&self) -> bool {
        self.sources.iter().any(|s| s.is_substitute())
    }

    /// Per blade, the mean of the two corrected pitch readings [deg] (what a position loop
    /// that reads them closes on).
    #[must_use]
    pub fn pitch_means_deg(&self) -> [f64; 3] {
        core::array::from_fn(|blade| {
            let i = PITCH_FIRST + 2 * blade;
            0.5 * (self.values[i] + self.values[i + 1])
        })
    }
}

/// Index of `pitch1_m1` in [`super::SENSOR_NAMES`].
const PITCH_FIRST: usize = 7;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readings_pass_unchanged_and_give_each_blades_loop_mean() {
        let sensors = [
            12.0, 1.6, 1.61, 152.0, 152.2, 30e3, 4.7e6, 1.0, 3.0, 5.0, 7.0, 9.0, 11.0,
        ];
        let sample = PlantSample::from_sensors(&sensors, 30e3, [2.0; 3]);
        let c = CorrectedSensors::readings(&sample);
        assert!(!c.any_substitute());
        assert_eq!(c.values, sensors);
        assert_eq!(c.pitch_means_deg(), [2.0, 6.0, 10.0]);
        assert_eq!(c.pitch_means_deg(), sample.pitch_feedback_deg);
        assert!(!SensorSource::Unavailable.is_substitute());
        assert!(SensorSource::Twin.is_substitute() && SensorSource::Model.is_substitute());
        assert_eq!(SensorSource::Unavailable.code(), 3);
    }
}
