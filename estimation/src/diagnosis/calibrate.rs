//! Calibration of the bank from fault-free runs: the noise of each residual and of each sensor,
//! and the anemometer's calibration that the drive-train balance needs.
//!
//! Offline (it keeps every value of the runs it sees); the bank itself is what runs per
//! sample.

use super::SENSOR_COUNT;
use super::bank::DiagnosisConfig;
use super::drive_train::{BalanceInput, DriveTrainBalance};
use super::plant::{PlantConstants, PlantSample};
use super::residuals::{DRIVE_TRAIN_BALANCE, RESIDUAL_COUNT, ResidualBank};

/// Fewest usable drive-train blocks a calibration accepts (200 s).
pub const MIN_CALIBRATION_BLOCKS: usize = 20;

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
    /// Per run, the balance's inputs of every sample (the first `skip` spoil their blocks).
    balance_runs: Vec<Vec<BalanceInput>>,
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
    /// Too few drive-train blocks (the turbine stood still, or the runs are short).
    #[error(
        "calibration needs at least {needed} usable drive-train blocks of 10 s, found {found}: \
         calibrate on longer runs of a turning turbine"
    )]
    TooFewBlocks {
        /// Blocks needed.
        needed: usize,
        /// Blocks found.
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
            balance_runs: vec![Vec::new()],
        }
    }

    /// Starts a new run (the generators start again).
    pub fn start_run(&mut self) {
        self.bank.reset();
        self.previous = None;
        self.seen = 0;
        if self.balance_runs.last().is_some_and(|run| !run.is_empty()) {
            self.balance_runs.push(Vec::new());
        }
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
        if let Some(run) = self.balance_runs.last_mut() {
            run.push(BalanceInput::of(sample));
        }
        self.seen += 1;
        if self.seen > self.skip {
            // The balance holds its value between blocks: its σ comes from the blocks
            // (`finish`), not from these samples.
            for (i, ((series, value), scale)) in
                self.residuals.iter_mut().zip(r).zip(scales).enumerate()
            {
                if i != DRIVE_TRAIN_BALANCE {
                    series.push((value / scale).abs());
                }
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
            if r == DRIVE_TRAIN_BALANCE {
                continue;
            }
            let sigma = median(series) * MAD_TO_SIGMA;
            if sigma.is_nan() || sigma <= 0.0 {
                return Err(CalibrationError::NoNoise {
                    name: super::RESIDUAL_NAMES[r],
                });
            }
            residual_sigma[r] = sigma;
        }
        // The balance's own σ: one value per block (not the value it holds per sample), with
        // the anemometer calibrated.
        let constants = self.fit_wind_calibration()?;
        let mut blocks: Vec<f64> = self
            .balance_blocks(&constants)
            .iter()
            .map(|z| z.abs())
            .collect();
        let sigma = median(&mut blocks) * MAD_TO_SIGMA;
        if sigma.is_nan() || sigma <= 0.0 {
            return Err(CalibrationError::NoNoise {
                name: super::RESIDUAL_NAMES[DRIVE_TRAIN_BALANCE],
            });
        }
        residual_sigma[DRIVE_TRAIN_BALANCE] = sigma;
        let mut sensor_sigma = [0.0; SENSOR_COUNT];
        for (s, series) in self.increments.iter_mut().enumerate() {
            sensor_sigma[s] = median(series) * MAD_TO_SIGMA / core::f64::consts::SQRT_2;
        }
        Ok(DiagnosisConfig {
            constants,
            residual_sigma,
            sensor_sigma,
            sensor_quantum,
            warm_up_s,
            clear_after_s,
        })
    }
}

impl Calibration {
    /// The drive-train balance's blocks over every run with `constants`, each divided by its
    /// operating-point scale; blocks that overlap a run's warm-up are left out.
    fn balance_blocks(&self, constants: &PlantConstants) -> Vec<f64> {
        let mut out = Vec::new();
        for run in &self.balance_runs {
            let mut balance = DriveTrainBalance::new(*constants);
            for (k, x) in run.iter().enumerate() {
                if k < self.skip {
                    balance.spoil();
                }
                if let Some(block) = balance.step(x) {
                    out.push(block.log_ratio / block.scale);
                }
            }
        }
        out
    }

    /// The anemometer's calibration `v = gain · (v_m − offset)` that makes the drive-train
    /// balance read the nominal efficiency on the fault-free runs: least squares over the
    /// blocks (Gauss–Newton with difference quotients; two parameters, so that both the level
    /// and the trend with the wind are removed: the rotor-effective wind differs from the
    /// hub's by the wind shear and the tower shadow, whose effect on the torque depends on the
    /// operating point).
    ///
    /// # Errors
    ///
    /// Fewer than [`MIN_CALIBRATION_BLOCKS`] usable blocks.
    fn fit_wind_calibration(&self) -> Result<PlantConstants, CalibrationError> {
        let with = |offset: f64, gain: f64| PlantConstants {
            wind_offset_m_s: offset,
            wind_gain: gain,
            ..self.constants
        };
        let (mut offset, mut gain) = (self.constants.wind_offset_m_s, self.constants.wind_gain);
        let found = self.balance_blocks(&with(offset, gain)).len();
        if found < MIN_CALIBRATION_BLOCKS {
            return Err(CalibrationError::TooFewBlocks {
                needed: MIN_CALIBRATION_BLOCKS,
                found,
            });
        }
        let (d_offset, d_gain) = (1e-3, 1e-4);
        for _ in 0..12 {
            let r = self.balance_blocks(&with(offset, gain));
            let r_offset = self.balance_blocks(&with(offset + d_offset, gain));
            let r_gain = self.balance_blocks(&with(offset, gain + d_gain));
            if r.len() != r_offset.len() || r.len() != r_gain.len() {
                break;
            }
            // Normal equations of the 2 × 2 linearised problem.
            let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for ((&e, &eo), &eg) in r.iter().zip(&r_offset).zip(&r_gain) {
                let (j1, j2) = ((eo - e) / d_offset, (eg - e) / d_gain);
                a11 += j1 * j1;
                a12 += j1 * j2;
                a22 += j2 * j2;
                b1 += j1 * e;
                b2 += j2 * e;
            }
            let det = a11 * a22 - a12 * a12;
            if !(det.is_finite() && det > 0.0) {
                break;
            }
            let step_offset = -(a22 * b1 - a12 * b2) / det;
            let step_gain = -(a11 * b2 - a12 * b1) / det;
            if !(step_offset.is_finite() && step_gain.is_finite()) {
                break;
            }
            offset += step_offset;
            gain += step_gain;
            if step_offset.abs() < 1e-5 && step_gain.abs() < 1e-7 {
                break;
            }
        }
        Ok(with(offset, gain))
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
