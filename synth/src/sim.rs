//! One simulated run: the continuous plant, sampled every `Ts` by the sensors and the baseline
//! controller, with the scenario's wind, disturbances and faults.
//!
//! At tick `k` (`t_k = k Ts`): the sensors read the plant (faults, noise, bias, disturbances);
//! the controller computes its commands from the readings; actuator faults corrupt them; the
//! [`Sample`] of tick `k` is complete; the plant then integrates over `[t_k, t_{k+1}]` with the
//! inputs held.
//!
//! [`Simulation::next_sample_with`] puts a [`LoopElement`] in the loop (e.g. a fault-tolerant
//! estimator): it may correct the readings before the controller reads them and change the
//! controller's commands before they reach the actuators (see [`crate::closed_loop`]).

use rand::RngExt as _;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, StandardNormal};
use turbine::{AeroModel, AeroTable, AeroTableError, TurbineParams};

use crate::closed_loop::{ActuatorSetpoints, LoopElement, PassThrough, Tick};
use crate::controller::BaselineController;
use crate::faults::FaultSet;
use crate::plant::{HeldInputs, Plant, PlantState, PlantStateExt as _, plant_state};
use crate::record::{Commands, FaultValue, Region, Sample, TruthSignals, TruthState};
use crate::rng::{self, Stream};
use crate::scenario::{ActuatorId, AeroSpec, Disturbances, Scenario};
use crate::sensors::{SENSOR_COUNT, SensorId, SensorNoise};
use crate::wind::{BladeWindFactor, WindSeries};

/// Why a run cannot start.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario's aerodynamic table could not be read.
    #[error("cannot load the aerodynamic table of scenario `{scenario}`: {source}")]
    AeroTable {
        /// Scenario name.
        scenario: String,
        /// What went wrong.
        #[source]
        source: AeroTableError,
    },
    /// The sample time is not an integer multiple of the plant step.
    #[error(
        "sample time {sample_time_s} s is not an integer multiple of the plant step {plant_step_s} s"
    )]
    StepMismatch {
        /// Controller sample time [s].
        sample_time_s: f64,
        /// Plant step [s].
        plant_step_s: f64,
    },
}

/// `B_d` of thesis section 7.4 on `[ω_r, ω_g, θ_Δ]`.
const THESIS74_B_D: [[f64; 3]; 3] = [[-0.6, 0.04, -0.08], [0.2, -0.02, 0.04], [-0.3, -0.01, 0.02]];

/// A run in progress.
pub struct Simulation {
    scenario: Scenario,
    plant: Plant,
    controller: BaselineController,
    wind: WindSeries,
    faults: FaultSet,
    noise: SensorNoise,
    output_disturbance_rng: ChaCha8Rng,
    state_disturbance_rng: ChaCha8Rng,
    brownian_rng: ChaCha8Rng,
    state: PlantState,
    substeps: usize,
    total_samples: u64,
    next_index: u64,
    sample: Sample,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("scenario", &self.scenario.name)
            .field("next_index", &self.next_index)
            .field("total_samples", &self.total_samples)
            .finish_non_exhaustive()
    }
}

impl Simulation {
    /// Prepares a run of `scenario` on the benchmark turbine.
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        Self::with_params(scenario, TurbineParams::BENCHMARK)
    }

    /// Prepares a run of `scenario` on a turbine with parameters `params`.
    pub fn with_params(scenario: &Scenario, params: TurbineParams) -> Result<Self, SimError> {
        let ratio = scenario.sample_time_s / scenario.plant_step_s;
        let substeps = ratio.round();
        if substeps < 1.0 || (ratio - substeps).abs() > 1e-6 * ratio {
            return Err(SimError::StepMismatch {
                sample_time_s: scenario.sample_time_s,
                plant_step_s: scenario.plant_step_s,
            });
        }
        let aero = match &scenario.aero {
            AeroSpec::Analytic => AeroModel::default(),
            AeroSpec::Table { path, kind } => {
                AeroModel::Table(AeroTable::load(path, *kind).map_err(|source| {
                    SimError::AeroTable {
                        scenario: scenario.name.clone(),
                        source,
                    }
                })?)
            }
        };
        let total_samples = (scenario.duration_s / scenario.sample_time_s).round() as u64;
        let wind = WindSeries::generate(
            &scenario.wind,
            scenario.seed,
            scenario.sample_time_s,
            total_samples as usize,
        );
        let blade_factor =
            BladeWindFactor::new(&scenario.wind, params.rotor_radius_m, params.hub_height_m);
        let plant = Plant::new(params, aero, blade_factor);
        let start = initial_operating_point(&plant, wind.hub_at(0));
        let controller = BaselineController::new(
            params,
            scenario.sample_time_s,
            start.region,
            start.integrator_deg,
        );
        let faults = FaultSet::new(&scenario.faults, params);
        let seed = scenario.seed;
        Ok(Self {
            plant,
            controller,
            wind,
            noise: SensorNoise::new(seed, scenario.noise.enabled),
            output_disturbance_rng: rng::stream(seed, Stream::ThesisOutputDisturbance),
            state_disturbance_rng: rng::stream(seed, Stream::ThesisStateDisturbance),
            brownian_rng: rng::stream(seed, Stream::Brownian),
            state: start.state,
            substeps: substeps as usize,
            total_samples,
            next_index: 0,
            sample: Sample {
                index: 0,
                time_s: 0.0,
                truth: TruthState::default(),
                signals: TruthSignals::default(),
                measured: [0.0; SENSOR_COUNT],
                commands: Commands::default(),
                faults: vec![FaultValue::default(); faults.len()],
            },
            faults,
            scenario: scenario.clone(),
        })
    }

    /// Runs the whole scenario and returns every sample (for tests and small analyses: a 4400 s
    /// run is 440 000 samples in memory).
    pub fn collect(mut self) -> Vec<Sample> {
        let mut samples = Vec::with_capacity(usize::try_from(self.total_samples).unwrap_or(0));
        while let Some(sample) = self.next_sample() {
            samples.push(sample.clone());
        }
        samples
    }

    /// Number of samples the run produces (`duration / Ts`).
    pub fn total_samples(&self) -> u64 {
        self.total_samples
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Index of the next sample.
    pub fn next_index(&self) -> u64 {
        self.next_index
    }

    /// Produces the next sample and advances the plant to the following tick; `None` after the
    /// last sample.
    pub fn next_sample(&mut self) -> Option<&Sample> {
        self.step(&mut PassThrough)
    }

    /// Like [`next_sample`](Self::next_sample), with `element` in the loop: the controller reads
    /// the values `element` corrects, and the actuators receive the setpoints it sends (see
    /// [`crate::closed_loop`]). The sample records both sides (`measured` and the controller's
    /// inputs, the controller's references and the setpoints).
    pub fn next_sample_with(&mut self, element: &mut dyn LoopElement) -> Option<&Sample> {
        self.step(element)
    }

    /// Runs the whole scenario with `element` in the loop and returns every sample (see
    /// [`collect`](Self::collect)).
    pub fn collect_with(mut self, element: &mut dyn LoopElement) -> Vec<Sample> {
        let mut samples = Vec::with_capacity(usize::try_from(self.total_samples).unwrap_or(0));
        while let Some(sample) = self.next_sample_with(element) {
            samples.push(sample.clone());
        }
        samples
    }

    /// One tick; generic so that [`next_sample`](Self::next_sample) compiles the pass-through
    /// away.
    fn step<E: LoopElement + ?Sized>(&mut self, element: &mut E) -> Option<&Sample> {
        let k = self.next_index;
        if k >= self.total_samples {
            return None;
        }
        let ts = self.scenario.sample_time_s;
        let t = k as f64 * ts;
        let p = *self.plant.params();
        let x = self.state;
        let hub_wind = self.wind.hub_at(k as usize);

        self.faults.update(t, &mut self.sample.faults);
        let parameters = self.faults.parameters(&mut self.sample.faults);

        // Truth at t_k.
        let aero = self.plant.aero_point(&x, hub_wind);
        let omega_r = x.rotor_speed();
        let omega_g = x.generator_speed();
        let tau_g = x.generator_torque();
        let power = p.generator_efficiency * omega_g * tau_g;
        let pitch = [x.pitch(0), x.pitch(1), x.pitch(2)];
        let healthy = [
            hub_wind, omega_r, omega_r, omega_g, omega_g, tau_g, power, pitch[0], pitch[0],
            pitch[1], pitch[1], pitch[2], pitch[2],
        ];

        // Sensors.
        let faulty = self.faults.sensors(&healthy, t, &mut self.sample.faults);
        let noise = self.noise.draw();
        let disturbance = self.output_disturbance(t);
        let mut measured = [0.0; SENSOR_COUNT];
        for sensor in SensorId::ALL {
            let i = sensor.index();
            let bias = if sensor == SensorId::WindSpeed {
                self.scenario.noise.anemometer_bias_m_s
            } else {
                0.0
            };
            measured[i] =
                faulty.clean[i] + faulty.noise_scale[i] * (noise[i] + bias + disturbance[i]);
        }

        // The loop element's corrections, then the controller on them (on the measured signals,
        // like the original, without an element).
        let tick = Tick {
            index: k,
            time_s: t,
            sample_time_s: ts,
        };
        let mut corrected = measured;
        element.correct_sensors(tick, &measured, &mut corrected);
        let speed_input = corrected[SensorId::GeneratorSpeed1.index()];
        let power_input = corrected[SensorId::GeneratorPower.index()];
        let out = self.controller.step(speed_input, power_input);

        // The loop element's setpoints, then the actuator faults.
        let mut setpoints = ActuatorSetpoints::from_controller(&out);
        element.compensate(tick, &out, &measured, &mut setpoints);
        let converter_input = self.faults.actuator(
            ActuatorId::GeneratorTorque,
            setpoints.generator_torque_nm,
            &mut self.sample.faults,
        );
        let mut pitch_input = [0.0; 3];
        for (blade, (input, setpoint)) in
            pitch_input.iter_mut().zip(setpoints.pitch_deg).enumerate()
        {
            // The actuator's local position loop closes on the readings the loop element
            // corrected (the measured ones without an element).
            let m1 = corrected[SensorId::Pitch1Sensor1.index() + 2 * blade];
            let m2 = corrected[SensorId::Pitch1Sensor2.index() + 2 * blade];
            let reference = setpoint + pitch[blade] - 0.5 * (m1 + m2);
            *input = self.faults.actuator(
                ActuatorId::Pitch(blade + 1),
                reference,
                &mut self.sample.faults,
            );
        }

        let sample = &mut self.sample;
        sample.time_s = t;
        sample.truth = TruthState {
            rotor_speed_rad_s: omega_r,
            generator_speed_rad_s: omega_g,
            torsion_angle_rad: x.torsion_angle(),
            pitch_deg: pitch,
            pitch_rate_deg_s: [x.pitch_rate(0), x.pitch_rate(1), x.pitch_rate(2)],
            generator_torque_nm: tau_g,
            azimuth_rad: x.azimuth(),
        };
        sample.signals = TruthSignals {
            hub_wind_m_s: hub_wind,
            mean_wind_m_s: self.wind.mean_at(k as usize),
            blade_wind_m_s: aero.blade_wind_m_s,
            tip_speed_ratio: omega_r * p.rotor_radius_m / hub_wind,
            aero_torque_nm: aero.rotor_torque_nm,
            aero_power_w: aero.rotor_torque_nm * omega_r,
            generator_power_w: power,
            sensors: healthy,
        };
        sample.measured = measured;
        sample.commands = Commands {
            generator_torque_ref_nm: out.generator_torque_ref_nm,
            pitch_ref_deg: out.pitch_ref_deg,
            region: out.region,
            converter_input_nm: converter_input,
            pitch_actuator_input_deg: pitch_input,
            input_generator_speed_rad_s: speed_input,
            input_generator_power_w: power_input,
            generator_torque_setpoint_nm: setpoints.generator_torque_nm,
            pitch_setpoint_deg: setpoints.pitch_deg,
        };

        // Integrate the plant to t_{k+1}.
        let held = HeldInputs {
            converter_input_nm: converter_input,
            pitch_input_deg: pitch_input,
            pitch_natural_frequency_rad_s: parameters.pitch_natural_frequency_rad_s,
            pitch_damping_coefficient: parameters.pitch_damping_coefficient,
            pitch_stiffness: parameters.pitch_stiffness,
            drive_train_efficiency: parameters.drive_train_efficiency,
            hub_wind_m_s: (hub_wind, self.wind.hub_at(k as usize + 1)),
            held_disturbance: self.state_disturbance(),
            thesis73_disturbance: self.scenario.disturbances == Disturbances::Thesis73,
        };
        let diffusion = self.scenario.stochastic.map(|s| s.diffusion);
        let brownian = &mut self.brownian_rng;
        self.plant
            .advance(&mut self.state, &held, t, ts, self.substeps, |state, h| {
                let Some(w) = diffusion else { return };
                // Euler–Maruyama increment of `W x dw` (7-4-1), one scalar Wiener process.
                let z: f64 = StandardNormal.sample(brownian);
                let dw = h.sqrt() * z;
                for (x, w_i) in state.drive_train_mut().into_iter().zip(w) {
                    *x += w_i * *x * dw;
                }
            });

        self.next_index = k + 1;
        self.sample.index = k;
        Some(&self.sample)
    }

    /// `d_su` of thesis section 7.3.1 on the sensors of `[ω_r, ω_g, β, τ_g]` at `t_s`.
    fn output_disturbance(&mut self, t_s: f64) -> [f64; SENSOR_COUNT] {
        let mut out = [0.0; SENSOR_COUNT];
        if self.scenario.disturbances != Disturbances::Thesis73 {
            return out;
        }
        let rng = &mut self.output_disturbance_rng;
        let rotor: f64 = rng.random_range(-0.02..=0.02);
        let generator: f64 = rng.random_range(-0.2..=0.2);
        let pitch = 0.01 * t_s.sin();
        let torque = 0.2 * (5.0 * t_s).sin();
        for sensor in SensorId::ALL {
            out[sensor.index()] = match sensor {
                SensorId::RotorSpeed1 | SensorId::RotorSpeed2 => rotor,
                SensorId::GeneratorSpeed1 | SensorId::GeneratorSpeed2 => generator,
                SensorId::GeneratorTorque => torque,
                SensorId::WindSpeed | SensorId::GeneratorPower => 0.0,
                _ => pitch,
            };
        }
        out
    }

    /// `B_d d` of thesis section 7.4, held over one sample, on the rows
    /// `[ω_r, ω_g, θ_Δ, β̇, β, τ_g]`.
    fn state_disturbance(&mut self) -> [f64; 6] {
        let mut rows = [0.0; 6];
        if self.scenario.disturbances != Disturbances::Thesis74 {
            return rows;
        }
        let rng = &mut self.state_disturbance_rng;
        let d: [f64; 3] = [
            rng.random_range(-0.01..=0.01),
            rng.random_range(-0.01..=0.01),
            rng.random_range(-0.01..=0.01),
        ];
        for (row, b) in rows.iter_mut().zip(THESIS74_B_D) {
            *row = b[0] * d[0] + b[1] * d[1] + b[2] * d[2];
        }
        rows
    }
}

/// Where a run starts: a steady state of the plant with the baseline controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    /// Plant state.
    pub state: PlantState,
    /// Controller region.
    pub region: Region,
    /// PI integrator [deg] (the steady pitch in full load).
    pub integrator_deg: f64,
}

/// The steady state of the plant and baseline controller under a uniform wind `wind_m_s`.
///
/// Partial load: `ω_r` solves `τ_r(ω_r) = K_dt θ_Δ + B_r ω_r` with `τ_g = K_opt ω_g²`,
/// `ω_g = N_g ω_r` and `θ_Δ = N_g (B_g ω_g + τ_g)/(η_dt K_dt)` (the drive-train equations at
/// rest). If that point is at or above rated power or speed, full load: `ω_g = ω_nom`,
/// `τ_g = P_r/(η_gc ω_nom)` and the pitch that balances the torques.
pub fn initial_operating_point(plant: &Plant, wind_m_s: f64) -> OperatingPoint {
    let p = *plant.params();
    let n = p.gear_ratio;
    let eta = p.drive_train_efficiency;
    let k_opt = p.k_opt();
    let load = |omega_r: f64, tau_g: f64| {
        let omega_g = n * omega_r;
        let theta = n * (p.generator_damping_nms_per_rad * omega_g + tau_g)
            / (eta * p.drive_train_stiffness_nm_per_rad);
        (
            theta,
            p.drive_train_stiffness_nm_per_rad * theta + p.rotor_damping_nms_per_rad * omega_r,
        )
    };
    let partial_balance = |omega_r: f64| {
        let tau_g = k_opt * (n * omega_r).powi(2);
        plant.uniform_rotor_torque(omega_r, wind_m_s, 0.0) - load(omega_r, tau_g).1
    };
    // The balance can also vanish on the stalled branch at very low tip-speed ratios: take the
    // fastest root, scanning down from well above rated speed.
    let omega_r = highest_root(partial_balance, 0.05, 2.0 * p.rated_rotor_speed_rad_s())
        .unwrap_or(p.rated_rotor_speed_rad_s());
    let omega_g = n * omega_r;
    let tau_g = k_opt * omega_g * omega_g;
    let power = p.generator_efficiency * omega_g * tau_g;
    let partial = OperatingPoint {
        state: plant_state(omega_r, omega_g, load(omega_r, tau_g).0, [0.0; 3], tau_g),
        region: Region::PartialLoad,
        integrator_deg: 0.0,
    };
    if power < p.rated_power_w && omega_g < p.rated_generator_speed_rad_s {
        return partial;
    }
    let omega_r = p.rated_rotor_speed_rad_s();
    let tau_g = p.rated_power_w / (p.generator_efficiency * p.rated_generator_speed_rad_s);
    let (theta, needed) = load(omega_r, tau_g);
    let full_balance = |pitch: f64| plant.uniform_rotor_torque(omega_r, wind_m_s, pitch) - needed;
    match bisect(full_balance, p.pitch_min_deg, 60.0) {
        Some(pitch) => OperatingPoint {
            state: plant_state(
                omega_r,
                p.rated_generator_speed_rad_s,
                theta,
                [pitch; 3],
                tau_g,
            ),
            region: Region::FullLoad,
            integrator_deg: pitch,
        },
        None => partial,
    }
}

/// The highest root of `f` in `[low, high]`: the first sign change met scanning down from
/// `high` in 200 steps, refined by bisection.
fn highest_root(f: impl Fn(f64) -> f64, low: f64, high: f64) -> Option<f64> {
    const STEPS: usize = 200;
    let step = (high - low) / STEPS as f64;
    let mut upper = high;
    for i in 1..=STEPS {
        let lower = high - step * i as f64;
        if f(lower).signum() != f(upper).signum() {
            return bisect(&f, lower, upper);
        }
        upper = lower;
    }
    None
}

/// A root of `f` in `[low, high]` by bisection, if `f` changes sign there.
fn bisect(f: impl Fn(f64) -> f64, mut low: f64, mut high: f64) -> Option<f64> {
    let mut f_low = f(low);
    if f_low.signum() == f(high).signum() {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (low + high);
        let f_mid = f(mid);
        if f_mid.signum() == f_low.signum() {
            low = mid;
            f_low = f_mid;
        } else {
            high = mid;
        }
    }
    Some(0.5 * (low + high))
}
