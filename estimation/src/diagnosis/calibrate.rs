//! Calibration of the bank from fault-free runs: the noise of each residual and of each sensor.
//!
//! Offline (it keeps every value of the runs it sees); the bank itself is what runs per
//! sample.

use super::SENSOR_COUNT;
use super::bank::DiagnosisConfig;
use super::plant::{PlantConstants, PlantSample};
use super::residuals::{RESIDUAL_COUNT, ResidualBank};

/// `1/Φ⁻¹(3/4)`: the median absolute deviation of a Gaussian times this is its `σ`.
const MAD_TO_SIGMA: f64 = 1.482_602_218_505_602;

/// Collects the residuals and sensor increments of fault-free runs.
#[derive(Debug, Clone)]
pub struct Calibration {
    constants: PlantConstants,
    skip: usize,
    residuals: Vec<Vec<f64>>,
    increments: Vec<Vec<f64>>,
    bank: ResidualBank,
    previous: Option<[f64; SENSOR_COUNT]>,
    seen: usize,
}

/// Why a calibration could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Too few valid samples.
    #[error("calibration needs at least {needed} valid samples after the warm-up, found {found}")]
    TooShort {
        /// Samples needed.
        needed: usize,
        /// Samples found.
        found: usize,
    },
    /// A residual shows no noise: the run is not a noisy fault-free run.
    #[error(
        "residual `{name}` has no noise in the calibration run (median absolute deviation 0): \
         calibrate on a run with sensor noise"
    )]
    NoNoise {
        /// Residual name.
        name: &'static str,
    },
}

/// Fewest valid samples a calibration accepts (10 s at 100 Hz).
pub const MIN_CALIBRATION_SAMPLES: usize = 1000;

impl Calibration {
    /// An empty calibration for a plant with `constants`; the first `warm_up_s` of each run
    /// are skipped.
    #[must_use]
    pub fn new(constants: PlantConstants, warm_up_s: f64) -> Self {
        Self {
            constants,
            skip: (warm_up_s / constants.sample_time_s).round() as usize,
            residuals: vec![Vec::new(); RESIDUAL_COUNT],
            increments: vec![Vec::new(); SENSOR_COUNT],
            bank: ResidualBank::new(constants),
            previous: None,
            seen: 0,
        }
    }

    /// Starts a new run (the generators start again).
    pub fn start_run(&mut self) {
        self.bank.reset();
        self.previous = None;
        self.seen = 0;
    }

    /// Adds one sample of the current run; non-finite samples restart the run.
    pub fn add(&mut self, sample: &PlantSample) {
        if !sample.is_finite() {
            self.start_run();
            return;
        }
        let r = *self.bank.step(sample);
        let scales = *self.bank.scales();
        let sensors = sample.sensors();
        self.seen += 1;
        if self.seen > self.skip {
            for ((series, value), scale) in self.residuals.iter_mut().zip(r).zip(scales) {
                series.push((value / scale).abs());
            }
            if let Some(previous) = self.previous {
                for ((series, now), before) in self.increments.iter_mut().zip(sensors).zip(previous)
                {
                    series.push((now - before).abs());
                }
            }
        }
        self.previous = Some(sensors);
    }

    /// Number of samples collected.
    #[must_use]
    pub fn samples(&self) -> usize {
        self.residuals.first().map_or(0, Vec::len)
    }

    /// The bank configuration: each residual's σ is the median absolute deviation × 1.4826
    /// (the residuals are white and Gaussian on the healthy plant, DIAGNOSIS.md), each
    /// sensor's σ that of its sample-to-sample increments ÷ √2 (noise and the signal's own
    /// motion: what the frozen-reading test's false-alarm figure needs, since a healthy reading
    /// repeats when its increment is below the resolution), the bus resolutions as given.
    ///
    /// # Errors
    ///
    /// Fewer than [`MIN_CALIBRATION_SAMPLES`] samples, or a residual without noise.
    pub fn finish(
        mut self,
        sensor_quantum: [f64; SENSOR_COUNT],
        warm_up_s: f64,
        clear_after_s: f64,
    ) -> Result<DiagnosisConfig, CalibrationError> {
        let found = self.samples();
        if found < MIN_CALIBRATION_SAMPLES {
            return Err(CalibrationError::TooShort {
                needed: MIN_CALIBRATION_SAMPLES,
                found,
            });
        }
        let mut residual_sigma = [0.0; RESIDUAL_COUNT];
        for (r, series) in self.residuals.iter_mut().enumerate() {
            let sigma = median(series) * MAD_TO_SIGMA;
            if sigma.is_nan() || sigma <= 0.0 {
                return Err(CalibrationError::NoNoise {
                    name: super::RESIDUAL_NAMES[r],
                });
            }
            residual_sigma[r] = sigma;
        }
        let mut sensor_sigma = [0.0; SENSOR_COUNT];
        for (s, series) in self.increments.iter_mut().enumerate() {
            sensor_sigma[s] = median(series) * MAD_TO_SIGMA / core::f64::consts::SQRT_2;
        }
        Ok(DiagnosisConfig {
            constants: self.constants,
            residual_sigma,
            sensor_sigma,
            sensor_quantum,
            warm_up_s,
            clear_after_s,
        })
    }
}

/// Median of non-negative values (0 for none).
fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_and_noise_free_runs_are_refused() {
        let mut c = Calibration::new(PlantConstants::benchmark(), 0.0);
        let sample = PlantSample {
            rotor_speed_rad_s: [1.0; 2],
            generator_speed_rad_s: [95.0; 2],
            ..PlantSample::default()
        };
        for _ in 0..10 {
            c.add(&sample);
        }
        assert!(matches!(
            c.clone().finish([0.0; SENSOR_COUNT], 1.0, 3.0),
            Err(CalibrationError::TooShort { found: 10, .. })
        ));
        for _ in 0..2000 {
            c.add(&sample);
        }
        assert!(matches!(
            c.finish([0.0; SENSOR_COUNT], 1.0, 3.0),
            Err(CalibrationError::NoNoise { .. })
        ));
    }
}
