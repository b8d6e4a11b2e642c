//! The residual generators of the bank: each residual is zero (up to sensor noise) on the
//! healthy plant and reacts to the faults of the components in its support
//! (`super::isolate::SUPPORT`). The signature table and the reason for each generator are in
//! `estimation/DIAGNOSIS.md`.
//!
//! Every generator is exact for the benchmark plant's structure (DESIGN.md §3): the residuals
//! carry sensor noise and, for the speed cross-checks, the drive train's torsion (below the
//! noise), nothing else. All state is fixed-size; [`ResidualBank::step`] allocates nothing.

use super::drive_train::{BalanceBlock, BalanceInput, DriveTrainBalance};
use super::plant::{PlantConstants, PlantSample};

/// Number of residuals.
pub const RESIDUAL_COUNT: usize = 24;

/// Names of the residuals, by index (see [`ResidualBank::step`] for each definition).
pub const RESIDUAL_NAMES: [&str; RESIDUAL_COUNT] = [
    "pitch1_pair",
    "pitch1_m1_model",
    "pitch1_m2_model",
    "pitch1_mean_model",
    "pitch2_pair",
    "pitch2_m1_model",
    "pitch2_m2_model",
    "pitch2_mean_model",
    "pitch3_pair",
    "pitch3_m1_model",
    "pitch3_m2_model",
    "pitch3_mean_model",
    "rotor_speed_pair",
    "generator_speed_pair",
    "rotor_m1_vs_generator_m1",
    "rotor_m1_vs_generator_m2",
    "rotor_m2_vs_generator_m1",
    "rotor_m2_vs_generator_m2",
    "converter_model",
    "power_g1_vs_torque",
    "power_g2_vs_torque",
    "power_g1_vs_model",
    "power_g2_vs_model",
    "drive_train_balance",
];

/// Index of the first pitch residual of blade `k` (0-based): pair, m1 model, m2 model, mean
/// model follow in that order.
#[must_use]
pub const fn pitch_base(blade: usize) -> usize {
    4 * blade
}
/// `ω_r,m1 − ω_r,m2`.
pub const ROTOR_PAIR: usize = 12;
/// `ω_g,m1 − ω_g,m2`.
pub const GENERATOR_PAIR: usize = 13;
/// First of the four cross-checks `ω_r,mi − ω_g,mj / N_g` (i, j = 1, 2 in row order).
pub const SPEED_CROSS: usize = 14;
/// `τ_g,m − τ̂_g` from the converter model.
pub const CONVERTER_MODEL: usize = 18;
/// First of the two `P_g,m / (η_gc ω_g,mj) − τ_g,m` (j = 1, 2).
pub const POWER_VS_TORQUE: usize = 19;
/// First of the two `P_g,m / (η_gc ω_g,mj) − τ̂_g` (j = 1, 2).
pub const POWER_VS_MODEL: usize = 21;
/// The drive train's torque balance `ln(G/A) − ln η_dt` over blocks (`super::drive_train`).
pub const DRIVE_TRAIN_BALANCE: usize = 23;

/// Nominal noise of the torque sensor and of one generator-speed sensor, used only for the
/// shape of the power residuals' operating-point scaling (their level is calibrated) [N·m],
/// [rad/s].
const SHAPE_TORQUE_NOISE_NM: f64 = 9.49;
const SHAPE_SPEED_NOISE_RAD_S: f64 = 0.224;

/// Absorption time of the pitch observers' position correction [s]: a sensor fault shows
/// fully in the dedicated residual at its onset and is absorbed over about this time, while the
/// pair residual keeps it (DIAGNOSIS.md, "Pitch loops").
pub const PITCH_ABSORPTION_S: f64 = 1.0;

/// Exact discretisation of the pitch actuator seen from the gateway (7-1-3 with DESIGN.md §3's
/// input): over one sample the actuator receives the held `u_k = β_s,k + β_k − ½(β_m1 + β_m2)_k`,
/// so the deviation `δ = β − β_k` obeys `δ̈ = ω_n² (w_k − δ) − 2ζω_n δ̇` from `δ = 0`,
/// `δ̇ = β̇_k`, with the known `w_k = β_s,k − ½(β_m1 + β_m2)_k` (the mean of the readings the
/// loop closes on, [`PlantSample::pitch_feedback_deg`]). Then
/// `β_{k+1} = β_k + Φ₁₂ β̇_k + Γ₁ w_k` and `β̇_{k+1} = Φ₂₂ β̇_k + Γ₂ w_k`, with `Φ = e^{A T}` and
/// `Γ = ∫₀ᵀ e^{A s} ds B`, `A = [[0, 1], [−ω_n², −2ζω_n]]`, `B = [0, ω_n²]ᵀ`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PitchModel {
    /// `Φ₂₂`.
    velocity_decay: f64,
    /// `Γ₂`.
    velocity_gain: f64,
    /// `Φ₁₂`.
    position_from_velocity: f64,
    /// `Γ₁`.
    position_gain: f64,
    /// Position correction gain of the observers.
    correction: f64,
}

impl PitchModel {
    fn new(c: &PlantConstants) -> Self {
        let t = c.sample_time_s;
        let a = c.pitch_natural_frequency_rad_s * c.pitch_natural_frequency_rad_s;
        let damping = 2.0 * c.pitch_damping_ratio * c.pitch_natural_frequency_rad_s;
        // e^{M T} of the augmented M = [[A, B], [0, 0]] holds Φ and Γ.
        let m = [
            [0.0, t, 0.0],
            [-a * t, -damping * t, a * t],
            [0.0, 0.0, 0.0],
        ];
        let e = expm3(&m);
        Self {
            velocity_decay: e[1][1],
            velocity_gain: e[1][2],
            position_from_velocity: e[0][1],
            position_gain: e[0][2],
            correction: (t / PITCH_ABSORPTION_S).min(1.0),
        }
    }
}

/// `e^M` of a 3×3 matrix: Taylor series of `M / 2^s` (norm ≤ 1/2, 18 terms: error below
/// 10⁻¹⁶ relative) squared `s` times.
pub(super) fn expm3(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let norm = m
        .iter()
        .map(|row| row.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut squarings = 0;
    let mut scale = 1.0;
    while norm * scale > 0.5 && squarings < 60 {
        scale *= 0.5;
        squarings += 1;
    }
    let scaled: [[f64; 3]; 3] = core::array::from_fn(|i| core::array::from_fn(|j| m[i][j] * scale));
    let identity: [[f64; 3]; 3] =
        core::array::from_fn(|i| core::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }));
    let mut result = identity;
    let mut term = identity;
    for n in 1..=18 {
        term = mul3(&term, &scaled);
        for row in &mut term {
            for v in row.iter_mut() {
                *v /= f64::from(n);
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                result[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..squarings {
        result = mul3(&result, &result);
    }
    result
}

fn mul3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    core::array::from_fn(|i| core::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// Samples of position corrections that dead reckoning takes back
/// ([`ResidualBank::start_pitch_dead_reckoning`]): 0.5 s, longer than the bank takes to isolate
/// a pitch-sensor fault of the benchmark's size (2–9 samples, `DIAGNOSIS.md` §8). Taking back
/// healthy corrections too costs their noise, `σ L √N` (0.03° for σ 0.447°, `L` 0.01).
const PITCH_LOOKBACK: usize = 50;

/// One observer of a blade's pitch: position and rate [deg], [deg/s].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct PitchObserver {
    position_deg: f64,
    rate_deg_s: f64,
}

impl PitchObserver {
    /// Predicts over one sample with input `w`, then corrects with `measured`; returns the
    /// innovation `measured − predicted`. The correction is `model.correction` times it.
    fn step(&mut self, model: &PitchModel, w_previous: f64, measured: f64) -> f64 {
        self.predict(model, w_previous);
        let innovation = measured - self.position_deg;
        self.position_deg += model.correction * innovation;
        innovation
    }

    /// Predicts over one sample with input `w`, without a correction.
    fn predict(&mut self, model: &PitchModel, w_previous: f64) {
        self.position_deg +=
            model.position_from_velocity * self.rate_deg_s + model.position_gain * w_previous;
        self.rate_deg_s = model.velocity_decay * self.rate_deg_s + model.velocity_gain * w_previous;
    }
}

/// The residual generators and their state.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualBank {
    constants: PlantConstants,
    pitch_model: PitchModel,
    /// Per blade: observers on sensor 1, sensor 2 and the mean of both.
    pitch: [[PitchObserver; 3]; 3],
    /// Per blade: `w` of the previous sample.
    pitch_input_previous: [f64; 3],
    /// Per blade, while both its sensors are in doubt: the actuator model alone, from the last
    /// trusted estimate ([`ResidualBank::start_pitch_dead_reckoning`]).
    pitch_dead_reckoning: [Option<PitchObserver>; 3],
    /// Per blade and observer, the position corrections of the last [`PITCH_LOOKBACK`]
    /// samples [deg] (a ring, written at `pitch_lookback_next`).
    pitch_corrections: [[[f64; PITCH_LOOKBACK]; 3]; 3],
    pitch_lookback_next: usize,
    /// Converter model output `τ̂_g` at this sample [N·m].
    torque_model_nm: f64,
    torque_setpoint_previous_nm: f64,
    converter_decay: f64,
    drive_train: DriveTrainBalance,
    /// The drive-train block this step finished, if any.
    balance_block: Option<BalanceBlock>,
    started: bool,
    residuals: [f64; RESIDUAL_COUNT],
    scales: [f64; RESIDUAL_COUNT],
}

impl ResidualBank {
    /// Generators for a plant with `constants` (checked by the caller,
    /// [`PlantConstants::problem`]).
    #[must_use]
    pub fn new(constants: PlantConstants) -> Self {
        Self {
            constants,
            pitch_model: PitchModel::new(&constants),
            pitch: [[PitchObserver::default(); 3]; 3],
            pitch_input_previous: [0.0; 3],
            pitch_dead_reckoning: [None; 3],
            pitch_corrections: [[[0.0; PITCH_LOOKBACK]; 3]; 3],
            pitch_lookback_next: 0,
            torque_model_nm: 0.0,
            torque_setpoint_previous_nm: 0.0,
            converter_decay: (-constants.converter_bandwidth_rad_s * constants.sample_time_s).exp(),
            drive_train: DriveTrainBalance::new(constants),
            balance_block: None,
            started: false,
            residuals: [0.0; RESIDUAL_COUNT],
            scales: [1.0; RESIDUAL_COUNT],
        }
    }

    /// Forgets every state; the next sample starts the generators again.
    pub fn reset(&mut self) {
        *self = Self::new(self.constants);
    }

    /// `true` once a sample has initialised the generators (the first sample's residuals are
    /// zero by construction).
    #[must_use]
    pub fn started(&self) -> bool {
        self.started
    }

    /// Residuals of the last step, by index ([`RESIDUAL_NAMES`]).
    #[must_use]
    pub fn residuals(&self) -> &[f64; RESIDUAL_COUNT] {
        &self.residuals
    }

    /// Operating-point scale of each residual's noise at the last step (1 except for the power
    /// residuals, whose noise grows with the torque): the residual divided by its calibrated
    /// σ and by this scale is standard normal on the healthy plant.
    #[must_use]
    pub fn scales(&self) -> &[f64; RESIDUAL_COUNT] {
        &self.scales
    }

    /// Pitch `[position, rate]` of blade `blade` (0-based) estimated by the observer corrected
    /// with the mean of both sensors [deg, deg/s].
    #[must_use]
    pub fn pitch_mean_state(&self, blade: usize) -> Option<[f64; 2]> {
        let o = self.pitch.get(blade)?.get(2)?;
        Some([o.position_deg, o.rate_deg_s])
    }

    /// Pitch of blade `blade` (0-based) estimated by the observer corrected with sensor
    /// `sensor` (0-based) only [deg]: the actuator model driven by the known loop input, its
    /// position pulled towards that sensor over [`PITCH_ABSORPTION_S`]. Its error against the
    /// real blade is that sensor's noise low-passed by the correction, about
    /// `σ √(L / (2 − L))` with `L = T / PITCH_ABSORPTION_S` (0.032° for σ 0.447°, T 10 ms),
    /// while the actuator behaves as modelled. `None` before the first sample.
    #[must_use]
    pub fn pitch_sensor_estimate_deg(&self, blade: usize, sensor: usize) -> Option<f64> {
        let o = self.pitch.get(blade)?.get(sensor.min(1))?;
        self.started.then_some(o.position_deg)
    }

    /// Starts dead reckoning of blade `blade`'s pitch (0-based), unless it runs already: from
    /// now on the actuator model alone, driven by the loop's known input, from the state of
    /// the observer corrected with sensor `from` (0, 1; 2: the mean of both) with its
    /// corrections of the last [`PITCH_LOOKBACK`] samples taken back: the sensor may have been
    /// faulty for a few samples before it was isolated, and the corrections are the only way
    /// its readings enter the estimate (a position correction carries forward unchanged; the
    /// rate is never corrected). For a blade whose two sensors are both in doubt. The
    /// model's position error has no restoring force (the loop's input drives the blade and
    /// the model alike, so an error neither grows nor decays): the estimate keeps the error it
    /// started with, plus whatever the model's mismatch integrates.
    pub fn start_pitch_dead_reckoning(&mut self, blade: usize, from: usize) {
        let from = from.min(2);
        let (Some(slot), Some(observers), Some(corrections)) = (
            self.pitch_dead_reckoning.get_mut(blade),
            self.pitch.get(blade),
            self.pitch_corrections.get(blade),
        ) else {
            return;
        };
        if slot.is_none()
            && let Some(mut start) = observers.get(from).copied()
        {
            start.position_deg -= corrections[from].iter().sum::<f64>();
            *slot = Some(start);
        }
    }

    /// Ends the dead reckoning of blade `blade`'s pitch (0-based).
    pub fn stop_pitch_dead_reckoning(&mut self, blade: usize) {
        if let Some(slot) = self.pitch_dead_reckoning.get_mut(blade) {
            *slot = None;
        }
    }

    /// Blade `blade`'s pitch by dead reckoning [deg], while it runs.
    #[must_use]
    pub fn pitch_dead_reckoning_deg(&self, blade: usize) -> Option<f64> {
        self.pitch_dead_reckoning
            .get(blade)
            .copied()
            .flatten()
            .map(|o| o.position_deg)
    }

    /// The drive-train block that the last step finished, if it can be used: the
    /// `drive_train_balance` residual is new only then (it holds its value in between).
    #[must_use]
    pub fn balance_block(&self) -> Option<BalanceBlock> {
        self.balance_block
    }

    /// The drive-train block in progress will not be reported (an input is in doubt).
    pub fn spoil_balance(&mut self) {
        self.drive_train.spoil();
    }

    /// The plant constants the generators were built with.
    #[must_use]
    pub fn constants(&self) -> &PlantConstants {
        &self.constants
    }

    /// Initialises every generator from the first sample.
    fn start(&mut self, s: &PlantSample) {
        for (blade, observers) in self.pitch.iter_mut().enumerate() {
            let [m1, m2] = s.pitch_deg[blade];
            let mean = 0.5 * (m1 + m2);
            for (observer, start) in observers.iter_mut().zip([m1, m2, mean]) {
                *observer = PitchObserver {
                    position_deg: start,
                    rate_deg_s: 0.0,
                };
            }
        }
        self.torque_model_nm = s.generator_torque_nm;
        self.started = true;
    }

    /// A sample whose readings are not all the plant's (a stale tick: some held from the
    /// sample before): every model moves on one sample with its known input, as the plant
    /// did, and nothing is compared with the readings; the residuals keep their last values
    /// and the drive train's balance block goes on without it. Without this, a lost frame
    /// would leave each model a sample behind the plant, and the innovations of the samples
    /// after it would carry that lag (at 16 m/s, one lost frame in 25 samples raised every
    /// pitch actuator in seconds).
    pub fn skip(&mut self, s: &PlantSample) {
        self.balance_block = None;
        if !self.started {
            return;
        }
        let model = self.pitch_model;
        for blade in 0..3 {
            let w = self.pitch_input_previous[blade];
            for j in 0..3 {
                self.pitch[blade][j].predict(&model, w);
                self.pitch_corrections[blade][j][self.pitch_lookback_next] = 0.0;
            }
            if let Some(o) = &mut self.pitch_dead_reckoning[blade] {
                o.predict(&model, w);
            }
            self.pitch_input_previous[blade] =
                s.pitch_setpoint_deg[blade] - s.pitch_feedback_deg[blade];
        }
        self.pitch_lookback_next = (self.pitch_lookback_next + 1) % PITCH_LOOKBACK;
        let a = self.converter_decay;
        self.torque_model_nm =
            a * self.torque_model_nm + (1.0 - a) * self.torque_setpoint_previous_nm;
        self.torque_setpoint_previous_nm = s.torque_setpoint_nm;
    }

    /// Runs every generator on one sample and returns the residuals:
    ///
    /// - per blade k: `pitchk_pair = β_m1 − β_m2`; `pitchk_mj_model = β_mj − β̂_j`, the
    ///   innovation of an observer of the actuator model fed the known `w` and corrected with
    ///   sensor j only (a dedicated observer: a fault of the other sensor changes `w` and the
    ///   real blade alike, so it does not show); `pitchk_mean_model`, the same corrected with the
    ///   mean of both sensors;
    /// - `rotor_speed_pair = ω_r,m1 − ω_r,m2`, `generator_speed_pair = ω_g,m1 − ω_g,m2`, the
    ///   cross-checks `ω_r,mi − ω_g,mj / N_g` [rad/s of the rotor];
    /// - `converter_model = τ_g,m − τ̂_g`, `τ̂_g` the converter's first-order response (7-1-5)
    ///   to the setpoints sent, discretised exactly; `power_gj_vs_torque = P_g,m/(η_gc ω_g,mj) −
    ///   τ_g,m` and `power_gj_vs_model = P_g,m/(η_gc ω_g,mj) − τ̂_g` (7-1-6), one pair per
    ///   generator-speed sensor so that each involves one speed sensor only;
    /// - `drive_train_balance`, the torque balance of the drive train over blocks
    ///   (`super::drive_train`), updated when a block ends.
    pub fn step(&mut self, s: &PlantSample) -> &[f64; RESIDUAL_COUNT] {
        self.balance_block = self.drive_train.step(&BalanceInput::of(s));
        if let Some(block) = self.balance_block {
            self.residuals[DRIVE_TRAIN_BALANCE] = block.log_ratio;
            self.scales[DRIVE_TRAIN_BALANCE] = block.scale;
        }
        if !self.started {
            self.start(s);
            self.residuals = [0.0; RESIDUAL_COUNT];
            self.pitch_input_previous = core::array::from_fn(|blade| {
                s.pitch_setpoint_deg[blade] - s.pitch_feedback_deg[blade]
            });
            self.torque_setpoint_previous_nm = s.torque_setpoint_nm;
            return &self.residuals;
        }
        let model = self.pitch_model;
        for blade in 0..3 {
            let [m1, m2] = s.pitch_deg[blade];
            let mean = 0.5 * (m1 + m2);
            let w = self.pitch_input_previous[blade];
            let base = pitch_base(blade);
            self.residuals[base] = m1 - m2;
            for (j, measured) in [m1, m2, mean].into_iter().enumerate() {
                let innovation = self.pitch[blade][j].step(&model, w, measured);
                self.residuals[base + 1 + j] = innovation;
                self.pitch_corrections[blade][j][self.pitch_lookback_next] =
                    model.correction * innovation;
            }
            if let Some(o) = &mut self.pitch_dead_reckoning[blade] {
                o.predict(&model, w);
            }
            self.pitch_input_previous[blade] =
                s.pitch_setpoint_deg[blade] - s.pitch_feedback_deg[blade];
        }
        self.pitch_lookback_next = (self.pitch_lookback_next + 1) % PITCH_LOOKBACK;

        let n_g = self.constants.gear_ratio;
        let [r1, r2] = s.rotor_speed_rad_s;
        let [g1, g2] = s.generator_speed_rad_s;
        self.residuals[ROTOR_PAIR] = r1 - r2;
        self.residuals[GENERATOR_PAIR] = g1 - g2;
        for (i, r) in [r1, r2].into_iter().enumerate() {
            for (j, g) in [g1, g2].into_iter().enumerate() {
                self.residuals[SPEED_CROSS + 2 * i + j] = r - g / n_g;
            }
        }

        let a = self.converter_decay;
        self.torque_model_nm =
            a * self.torque_model_nm + (1.0 - a) * self.torque_setpoint_previous_nm;
        self.torque_setpoint_previous_nm = s.torque_setpoint_nm;
        let tau_m = s.generator_torque_nm;
        let tau_hat = self.torque_model_nm;
        self.residuals[CONVERTER_MODEL] = tau_m - tau_hat;
        for (j, omega_g) in [g1, g2].into_iter().enumerate() {
            // Near standstill the power carries no torque information: both residuals are 0.
            if omega_g.abs() > 1.0 {
                let relative = SHAPE_SPEED_NOISE_RAD_S / omega_g.abs();
                let spread = tau_m * relative / SHAPE_TORQUE_NOISE_NM;
                let electrical_nm =
                    s.generator_power_w / (self.constants.generator_efficiency * omega_g);
                let scale = (1.0 + spread * spread).sqrt();
                self.residuals[POWER_VS_TORQUE + j] = electrical_nm - tau_m;
                self.residuals[POWER_VS_MODEL + j] = electrical_nm - tau_hat;
                self.scales[POWER_VS_TORQUE + j] = scale;
                self.scales[POWER_VS_MODEL + j] = scale;
            } else {
                self.residuals[POWER_VS_TORQUE + j] = 0.0;
                self.residuals[POWER_VS_MODEL + j] = 0.0;
                self.scales[POWER_VS_TORQUE + j] = 1.0;
                self.scales[POWER_VS_MODEL + j] = 1.0;
            }
        }
        &self.residuals
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pitch_model_matches_a_fine_simulation_of_the_actuator() {
        let c = PlantConstants::benchmark();
        let model = PitchModel::new(&c);
        // Integrate δ̈ = ω_n² (w − δ) − 2ζω_n δ̇ from δ = 0, δ̇ = v over one sample with
        // 10 000 explicit midpoint steps.
        let (w, v) = (0.7, -3.0);
        let a = c.pitch_natural_frequency_rad_s.powi(2);
        let damping = 2.0 * c.pitch_damping_ratio * c.pitch_natural_frequency_rad_s;
        let (mut d, mut r) = (0.0_f64, v);
        let steps = 10_000;
        let h = c.sample_time_s / f64::from(steps);
        for _ in 0..steps {
            let acc = |d: f64, r: f64| a * (w - d) - damping * r;
            let (dm, rm) = (d + 0.5 * h * r, r + 0.5 * h * acc(d, r));
            d += h * rm;
            r += h * acc(dm, rm);
        }
        let predicted_d = model.position_from_velocity * v + model.position_gain * w;
        let predicted_r = model.velocity_decay * v + model.velocity_gain * w;
        assert!((predicted_d - d).abs() < 1e-9, "{predicted_d} vs {d}");
        assert!((predicted_r - r).abs() < 1e-7, "{predicted_r} vs {r}");
    }

    #[test]
    fn healthy_plant_gives_zero_residuals_without_noise() {
        // A noise-free plant that follows the models exactly: every residual stays at 0.
        let c = PlantConstants::benchmark();
        let model = PitchModel::new(&c);
        let mut bank = ResidualBank::new(c);
        let (mut beta, mut rate) = (4.0_f64, 0.0_f64);
        let mut torque = 20_000.0_f64;
        let decay = (-c.converter_bandwidth_rad_s * c.sample_time_s).exp();
        for k in 0..2000 {
            let setpoint = 4.0 + 2.0 * (f64::from(k) * 0.01).sin();
            let torque_setpoint = 20_000.0 + 3000.0 * (f64::from(k) * 0.013).cos();
            let omega_r = 1.5 + 0.1 * (f64::from(k) * 0.002).sin();
            let sample = PlantSample {
                wind_speed_m_s: 12.0,
                rotor_speed_rad_s: [omega_r; 2],
                generator_speed_rad_s: [omega_r * c.gear_ratio; 2],
                generator_torque_nm: torque,
                generator_power_w: c.generator_efficiency * omega_r * c.gear_ratio * torque,
                pitch_deg: [[beta; 2]; 3],
                torque_setpoint_nm: torque_setpoint,
                pitch_setpoint_deg: [setpoint; 3],
                pitch_feedback_deg: [beta; 3],
            };
            let r = *bank.step(&sample);
            // The drive-train balance needs a physical drive train (its own tests).
            for (name, value) in RESIDUAL_NAMES.iter().zip(r).take(DRIVE_TRAIN_BALANCE) {
                assert!(value.abs() < 1e-6, "{name} = {value} at sample {k}");
            }
            let w = setpoint - beta;
            let next_beta = beta + model.position_from_velocity * rate + model.position_gain * w;
            rate = model.velocity_decay * rate + model.velocity_gain * w;
            beta = next_beta;
            torque = decay * torque + (1.0 - decay) * torque_setpoint;
        }
    }
}
