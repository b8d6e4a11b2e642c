//! Synthetic readings of a healthy benchmark turbine with two faults in turn, for the bank's
//! bench and its no-allocation test (deterministic, no simulator needed): the pitch follows its
//! setpoint exactly and the speeds, torque and power are consistent, with bounded
//! pseudo-random noise on every sensor.

use super::bank::DiagnosisBank;
use super::calibrate::{Calibration, CalibrationError};
use super::plant::{PlantConstants, PlantSample};

/// Readings at sample `k`; with `faults`, pitch sensor 1 of blade 2 stuck at 4° during samples
/// 1000..2000 and generator-speed sensor 2 reading 10 % low during 2500..3500 of every 4096.
#[must_use]
pub fn readings(k: u64, faults: bool) -> PlantSample {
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
        wind_speed_m_s: 15.0 + noise(0),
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
        pitch_feedback_deg: [0.0; 3],
    };
    let phase = k % 4096;
    if faults && (1000..2000).contains(&phase) {
        s.pitch_deg[1][0] = 4.0;
    }
    if faults && (2500..3500).contains(&phase) {
        s.generator_speed_rad_s[1] *= 0.9;
    }
    s.pitch_feedback_deg = core::array::from_fn(|b| 0.5 * (s.pitch_deg[b][0] + s.pitch_deg[b][1]));
    s
}

/// A bank calibrated on 30 000 healthy [`readings`] (bus resolution 0.01 on every sensor).
///
/// # Errors
/// None in practice: the readings are noisy and long enough.
pub fn calibrated_bank() -> Result<DiagnosisBank, CalibrationError> {
    let mut calibration = Calibration::new(PlantConstants::benchmark(), 1.0);
    for k in 0..30_000 {
        calibration.add(&readings(k, false));
    }
    let config = calibration.finish([0.01; super::SENSOR_COUNT], 1.0, 3.0)?;
    // The calibrated values are in range by construction.
    DiagnosisBank::new(config).map_err(|_| CalibrationError::TooShort {
        needed: 0,
        found: 0,
    })
}
