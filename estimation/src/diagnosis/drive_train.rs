//! The drive train's torque balance: the residual that sees the drive-train efficiency
//! `η_dt` (benchmark fault 9), with the unknown aerodynamic torque taken from the anemometer
//! and an aerodynamic model instead of being estimated.
//!
//! From the drive train (7-1-4), with the shaft torque `τ_s = K_dt θ_Δ + B_dt (ω_r − ω_g/N_g)`:
//!
//! ```text
//! J_r ω̇_r = τ_r − τ_s − B_r ω_r
//! J_g ω̇_g = η_dt τ_s / N_g − B_g ω_g − τ_g
//! ```
//!
//! Eliminating `τ_s` (and with it the torsion, which no sensor sees) leaves one balance that
//! holds at every instant:
//!
//! ```text
//! G = N_g (J_g ω̇_g + B_g ω_g + τ_g)  =  η_dt (τ_r − B_r ω_r − J_r ω̇_r) = η_dt A
//! ```
//!
//! The generator side `G` is measured: `ω_g` the mean of both speed sensors, `τ_g` the torque
//! sensor. On the rotor side the aerodynamic torque is the model's (7-1-1),
//! `τ_r = ρπR³/6 · Σ_k C_q(λ, β_k) v²` with `λ = R ω_g/(N_g v)`, `β_k` the mean of blade k's two
//! pitch sensors and `v = gain · (v_m − offset)` the anemometer through its calibration (a
//! nacelle transfer function, fitted on fault-free runs by `super::Calibration`), and
//! `ω_r ≈ ω_g/N_g` (the difference is the torsion rate, whose integral is below 10⁻³ of the
//! balance).
//!
//! Signal path, per sample:
//!
//! 1. `v_m`, `ω_g` and each `β_k` through a first-order low-pass of [`INPUT_FILTER_S`]: the
//!    anemometer's noise (0.7 m/s, 9 % at 8 m/s) would otherwise bias `τ_r`, which is convex in
//!    `v`, by about 1 %;
//! 2. `τ_r`, `ω_g` and `τ_g` through two first-order low-passes of [`SMOOTHING_S`] each, and
//!    `ω̇_g` as the difference of the smoothed speed: the torsional mode (4.5 Hz) shows in `ω_g`
//!    but hardly moves the rotor, so `J_r ω̇_g / N_g` taken unfiltered would put several percent
//!    of false torque into a block; the smoothing attenuates the mode 200 times, and being the
//!    same on both sides it leaves the balance exact for slower motion;
//! 3. both sides summed over blocks of [`BLOCK_S`]; a block is not used when the torsional
//!    mode rings (the speed's ripple about its smoothed value above
//!    [`MAX_SPEED_RIPPLE_RAD_S`]), the turbine stands still, or the caller spoiled it; at each
//!    block's end the residual is
//!    `ln(ΣG / ΣA) − ln η_dt,nominal`, 0 on the healthy plant, `ln(η_dt/η_dt,nominal)` (−0.053
//!    for fault 9) with a changed efficiency.
//!
//! Blocks rather than samples: the balance's error is correlated over seconds (turbulence and
//! the filters), the block values are nearly independent (lag-1 correlation 0.1–0.2 on
//! fault-free runs, DIAGNOSIS.md), so the detectors run on one value per block.
//!
//! Its noise falls with the wind (the anemometer's relative noise): the residual's
//! operating-point scale is `√(1 + (v_ref/v̄)²)`, `v̄` the block's mean wind and `v_ref =`
//! [`WIND_NOISE_REFERENCE_M_S`], the wind at which the anemometer's share equals the rest.
//!
//! What the balance cannot tell apart: a drive train that loses torque and an anemometer that
//! reads high by the matching amount (at constant tip-speed ratio, `η` 0.92 for 0.97 is an
//! anemometer about 2 % high). The bank reads a shift in the plausible range of an efficiency
//! drop as the drive train, any other as the anemometer (`super::bank`, DIAGNOSIS.md).
//!
//! Fixed-size state; [`DriveTrainBalance::step`] allocates nothing.

use super::plant::{PlantConstants, PlantSample};

/// Time constant of the input low-pass on the anemometer, the generator speed and the pitch
/// angles [s].
pub const INPUT_FILTER_S: f64 = 0.1;
/// Time constant of each of the two low-passes on both sides of the balance [s].
pub const SMOOTHING_S: f64 = 0.5;
/// Length of one block of the balance [s].
pub const BLOCK_S: f64 = 10.0;
/// Wind at which the anemometer's share of the balance's noise equals the rest [m/s]
/// (fault-free runs: block σ 0.0079 at 4.5 m/s, 0.0034 at 20 m/s).
pub const WIND_NOISE_REFERENCE_M_S: f64 = 10.0;
/// A block whose generator speed moves by more than this about its smoothed value (RMS over
/// the block) is not used [rad/s]. The baseline controller chattering between its regions
/// (tens of switches in 10 s) rings the torsional mode to 7–9 rad/s RMS, where the balance
/// misfits by up to 9σ; turbulence, the pitch loop and the sensors' noise give 0.2–1 rad/s,
/// and up to 3 rad/s the balance's whitened blocks keep a σ of 1.0–1.1 (fault-free runs,
/// DIAGNOSIS.md).
pub const MAX_SPEED_RIPPLE_RAD_S: f64 = 2.0;
/// Below this wind or generator speed a block is not used [m/s], [rad/s] (a turbine at
/// standstill has no balance to check).
const MIN_WIND_M_S: f64 = 2.0;
const MIN_GENERATOR_SPEED_RAD_S: f64 = 1.0;

/// What the balance reads from one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BalanceInput {
    /// Anemometer reading `v_m` [m/s].
    pub wind_m_s: f64,
    /// Mean of both generator-speed sensors [rad/s].
    pub speed_rad_s: f64,
    /// Generator-torque sensor [N·m].
    pub torque_nm: f64,
    /// Each blade's mean of its two pitch sensors [deg].
    pub pitch_deg: [f64; 3],
}

impl BalanceInput {
    /// The balance's reading of `s`.
    #[must_use]
    pub fn of(s: &PlantSample) -> Self {
        Self {
            wind_m_s: s.wind_speed_m_s,
            speed_rad_s: 0.5 * (s.generator_speed_rad_s[0] + s.generator_speed_rad_s[1]),
            torque_nm: s.generator_torque_nm,
            pitch_deg: core::array::from_fn(|k| 0.5 * (s.pitch_deg[k][0] + s.pitch_deg[k][1])),
        }
    }
}

/// One finished block of the balance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalanceBlock {
    /// `ln(ΣG/ΣA) − ln η_dt,nominal` [-].
    pub log_ratio: f64,
    /// Mean calibrated wind over the block [m/s].
    pub wind_m_s: f64,
    /// Operating-point scale of the residual's noise, `√(1 + (v_ref/v̄)²)` [-].
    pub scale: f64,
}

/// Second-order low-pass (two equal first-order stages, exact discretisation).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Smoother {
    stages: [f64; 2],
}

impl Smoother {
    fn start(&mut self, value: f64) {
        self.stages = [value; 2];
    }

    fn step(&mut self, decay: f64, value: f64) -> f64 {
        self.stages[0] = decay * self.stages[0] + (1.0 - decay) * value;
        self.stages[1] = decay * self.stages[1] + (1.0 - decay) * self.stages[0];
        self.stages[1]
    }
}

/// The torque balance's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveTrainBalance {
    constants: PlantConstants,
    /// `ρπR³/6` [kg].
    blade_constant: f64,
    input_decay: f64,
    smooth_decay: f64,
    block_samples: u32,
    started: bool,
    wind_m_s: f64,
    speed_rad_s: f64,
    pitch_deg: [f64; 3],
    aero_torque: Smoother,
    speed: Smoother,
    torque: Smoother,
    /// Smoothed generator speed at the previous sample [rad/s].
    speed_previous: f64,
    rotor_side_sum: f64,
    generator_side_sum: f64,
    wind_sum: f64,
    /// Sum of the squared difference between the generator speed and its smoothed value.
    ripple_sum: f64,
    count: u32,
    /// The block in progress cannot be used (standstill, or spoiled by the caller).
    spoiled: bool,
}

impl DriveTrainBalance {
    /// A balance for a plant with `constants`.
    #[must_use]
    pub fn new(constants: PlantConstants) -> Self {
        let ts = constants.sample_time_s;
        Self {
            constants,
            blade_constant: constants.air_density_kg_m3
                * core::f64::consts::PI
                * constants.rotor_radius_m.powi(3)
                / 6.0,
            input_decay: (-ts / INPUT_FILTER_S).exp(),
            smooth_decay: (-ts / SMOOTHING_S).exp(),
            block_samples: (BLOCK_S / ts).round().max(1.0) as u32,
            started: false,
            wind_m_s: 0.0,
            speed_rad_s: 0.0,
            pitch_deg: [0.0; 3],
            aero_torque: Smoother::default(),
            speed: Smoother::default(),
            torque: Smoother::default(),
            speed_previous: 0.0,
            rotor_side_sum: 0.0,
            generator_side_sum: 0.0,
            wind_sum: 0.0,
            ripple_sum: 0.0,
            count: 0,
            spoiled: false,
        }
    }

    /// Forgets every state.
    pub fn reset(&mut self) {
        *self = Self::new(self.constants);
    }

    /// The block in progress will not be reported (the caller knows an input to be in doubt).
    pub fn spoil(&mut self) {
        self.spoiled = true;
    }

    /// The rotor's aerodynamic torque `τ_r` (7-1-1) at wind `wind_m_s`, generator speed
    /// `speed_rad_s` and pitch angles `pitch_deg` [N·m].
    #[must_use]
    pub fn aero_torque_nm(&self, wind_m_s: f64, speed_rad_s: f64, pitch_deg: [f64; 3]) -> f64 {
        let c = &self.constants;
        let v = wind_m_s.max(MIN_WIND_M_S);
        let lambda = c.rotor_radius_m * speed_rad_s / (c.gear_ratio * v);
        let cq: f64 = pitch_deg.iter().map(|&b| c.aero.cq(lambda, b)).sum();
        self.blade_constant * cq * v * v
    }

    /// Adds one sample's reading; returns the block that this sample ends, if it can be used.
    pub fn step(&mut self, input: &BalanceInput) -> Option<BalanceBlock> {
        let BalanceInput {
            wind_m_s,
            speed_rad_s,
            torque_nm,
            pitch_deg,
        } = *input;
        let c = self.constants;
        let wind = c.wind_gain * (wind_m_s - c.wind_offset_m_s);
        if !self.started {
            self.wind_m_s = wind;
            self.speed_rad_s = speed_rad_s;
            self.pitch_deg = pitch_deg;
            let aero = self.aero_torque_nm(wind, speed_rad_s, pitch_deg);
            self.aero_torque.start(aero);
            self.speed.start(speed_rad_s);
            self.torque.start(torque_nm);
            self.speed_previous = speed_rad_s;
            self.started = true;
            return None;
        }
        let a = self.input_decay;
        self.wind_m_s = a * self.wind_m_s + (1.0 - a) * wind;
        self.speed_rad_s = a * self.speed_rad_s + (1.0 - a) * speed_rad_s;
        for (filtered, &b) in self.pitch_deg.iter_mut().zip(&pitch_deg) {
            *filtered = a * *filtered + (1.0 - a) * b;
        }
        let aero = self.aero_torque_nm(self.wind_m_s, self.speed_rad_s, self.pitch_deg);
        let d = self.smooth_decay;
        let aero = self.aero_torque.step(d, aero);
        let speed = self.speed.step(d, speed_rad_s);
        let torque = self.torque.step(d, torque_nm);
        let acceleration = (speed - self.speed_previous) / c.sample_time_s;
        self.speed_previous = speed;
        let n_g = c.gear_ratio;
        let rotor_side = aero
            - c.rotor_damping_nms_per_rad * speed / n_g
            - c.rotor_inertia_kg_m2 * acceleration / n_g;
        let generator_side = n_g
            * (c.generator_inertia_kg_m2 * acceleration
                + c.generator_damping_nms_per_rad * speed
                + torque);
        if self.wind_m_s < MIN_WIND_M_S || speed < MIN_GENERATOR_SPEED_RAD_S {
            self.spoiled = true;
        }
        self.rotor_side_sum += rotor_side;
        self.generator_side_sum += generator_side;
        self.wind_sum += self.wind_m_s;
        self.ripple_sum += (speed_rad_s - speed) * (speed_rad_s - speed);
        self.count += 1;
        if self.count < self.block_samples {
            return None;
        }
        let (rotor, generator) = (self.rotor_side_sum, self.generator_side_sum);
        let wind_mean = self.wind_sum / f64::from(self.count);
        let ripple = (self.ripple_sum / f64::from(self.count)).sqrt();
        let usable =
            !self.spoiled && rotor > 0.0 && generator > 0.0 && ripple <= MAX_SPEED_RIPPLE_RAD_S;
        self.rotor_side_sum = 0.0;
        self.generator_side_sum = 0.0;
        self.wind_sum = 0.0;
        self.ripple_sum = 0.0;
        self.count = 0;
        self.spoiled = false;
        if !usable {
            return None;
        }
        let log_ratio = (generator / rotor).ln() - c.drive_train_efficiency.ln();
        let relative = WIND_NOISE_REFERENCE_M_S / wind_mean.max(MIN_WIND_M_S);
        Some(BalanceBlock {
            log_ratio,
            wind_m_s: wind_mean,
            scale: (1.0 + relative * relative).sqrt(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A noise-free drive train (7-1-4) under a varying wind, simulated with small symplectic Euler steps
    /// and sampled at 100 Hz: the balance reads `ln(η/η_nominal)` on every block.
    fn blocks_of(efficiency: f64, seconds: f64) -> Vec<BalanceBlock> {
        let c = PlantConstants::benchmark();
        let mut balance = DriveTrainBalance::new(c);
        let (k_dt, b_dt, n_g) = (2.7e9, 775.49, c.gear_ratio);
        let (jr, jg) = (c.rotor_inertia_kg_m2, c.generator_inertia_kg_m2);
        let (br, bg) = (c.rotor_damping_nms_per_rad, c.generator_damping_nms_per_rad);
        let substeps = 100;
        let h = c.sample_time_s / f64::from(substeps);
        let pitch = [0.0; 3];
        // Start in torsional equilibrium: a twist of 0 would ring the mode for minutes.
        let (mut wr, mut wg) = (0.9, 0.9 * n_g);
        let mut theta = balance.aero_torque_nm(8.0, wg, pitch) / k_dt;
        let mut out = Vec::new();
        let samples = (seconds / c.sample_time_s) as usize;
        for k in 0..samples {
            let t = k as f64 * c.sample_time_s;
            let wind = 8.0 + 0.8 * (0.05 * t).sin() + 0.3 * (0.4 * t).sin();
            // The partial-load law, held over the sample like a controller's output.
            let torque = 1.2171 * wg * wg;
            for _ in 0..substeps {
                let tau_r = balance.aero_torque_nm(wind, wr * n_g, pitch);
                let tau_s = k_dt * theta + b_dt * (wr - wg / n_g);
                let dwr = (tau_r - tau_s - br * wr) / jr;
                let dwg = (efficiency * tau_s / n_g - bg * wg - torque) / jg;
                // Symplectic Euler: the lightly damped mode neither grows nor decays.
                wr += h * dwr;
                wg += h * dwg;
                theta += h * (wr - wg / n_g);
            }
            let input = BalanceInput {
                wind_m_s: wind,
                speed_rad_s: wg,
                torque_nm: torque,
                pitch_deg: pitch,
            };
            if let Some(block) = balance.step(&input) {
                out.push(block);
            }
        }
        out
    }

    #[test]
    fn healthy_drive_train_balances() {
        let blocks = blocks_of(0.97, 201.0);
        assert_eq!(blocks.len(), 20);
        // The first block holds the filters' start. The start is not in equilibrium and rings
        // the torsional mode, which the smoothing leaves at ±2·10⁻³ (a third of the fault-free
        // noise of a block).
        for b in &blocks[1..] {
            assert!(b.log_ratio.abs() < 3e-3, "{b:?}");
            assert!((b.scale - (1.0 + (10.0 / b.wind_m_s).powi(2)).sqrt()).abs() < 1e-12);
        }
    }

    #[test]
    fn efficiency_drop_shows_as_its_log_ratio() {
        let expected = (0.92_f64 / 0.97).ln();
        // The same ringing as in the healthy case.
        for b in &blocks_of(0.92, 201.0)[1..] {
            assert!((b.log_ratio - expected).abs() < 3e-3, "{b:?} vs {expected}");
        }
    }

    #[test]
    fn spoiled_and_standstill_blocks_are_not_reported() {
        let c = PlantConstants::benchmark();
        let mut balance = DriveTrainBalance::new(c);
        let samples = (BLOCK_S / c.sample_time_s) as usize;
        let mut reported = 0;
        for k in 0..3 * samples + 1 {
            if k == samples + 10 {
                balance.spoil();
            }
            let speed = if k > 2 * samples { 0.0 } else { 85.0 };
            let input = BalanceInput {
                wind_m_s: 8.0,
                speed_rad_s: speed,
                torque_nm: 9000.0,
                pitch_deg: [0.0; 3],
            };
            if balance.step(&input).is_some() {
                reported += 1;
            }
        }
        assert_eq!(reported, 1, "only the first block is clean");
    }
}
