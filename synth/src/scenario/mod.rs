//! Scenarios: what a run simulates (wind, noise, disturbances, faults), read from TOML.
//!
//! The types here are the validated form: every value is in its canonical unit and within range.
//! [`parse`] turns TOML text into a [`Scenario`] and reports problems with file, line and column;
//! [`builtin`] holds the scenarios shipped with the product (`thesis`, `benchmark`, `fault-free`,
//! `drivetrain-stochastic`) as TOML files under `synth/scenarios/`.

pub mod builtin;
pub mod parse;
pub mod units;

use std::path::PathBuf;

pub use parse::{ScenarioError, ScenarioErrorKind, load_scenario, parse_scenario};
use turbine::CoefficientKind;

use crate::sensors::SensorId;

/// A complete, validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Short name (`thesis`, or the file's `name` key).
    pub name: String,
    /// One-line description for summaries.
    pub description: String,
    /// Simulated duration [s].
    pub duration_s: f64,
    /// Seed of every random stream (wind, gusts, sensor noise, disturbances, Brownian motion).
    pub seed: u64,
    /// Controller and sensor sample time `Ts` [s] (0.01 in the benchmark).
    pub sample_time_s: f64,
    /// Fixed RK4 step of the continuous plant [s]; `sample_time_s` is an integer multiple of it.
    pub plant_step_s: f64,
    /// Wind at hub height and over the rotor.
    pub wind: WindSpec,
    /// Sensor noise.
    pub noise: NoiseSpec,
    /// Aerodynamic coefficients used by the plant.
    pub aero: AeroSpec,
    /// Extra unknown-input disturbances.
    pub disturbances: Disturbances,
    /// Brownian state perturbation of the drive train, if any (thesis section 7.4).
    pub stochastic: Option<StochasticSpec>,
    /// Declared faults, in file order; names are unique.
    pub faults: Vec<FaultSpec>,
    /// The TOML text the scenario was read from, kept for the output's metadata.
    pub source_text: String,
}

/// Wind model (DESIGN.md §3 "Wind").
#[derive(Debug, Clone, PartialEq)]
pub struct WindSpec {
    /// The slow (mean) hub wind.
    pub mean: MeanWind,
    /// Turbulence added to the mean, if any.
    pub turbulence: Option<TurbulenceSpec>,
    /// Seeded gusts added to the mean, if any.
    pub gusts: Option<GustSpec>,
    /// Wind-shear power-law exponent `α` (0.1 in the benchmark; 0 disables shear).
    pub shear_exponent: f64,
    /// Tower shadow on each blade as it passes the tower.
    pub tower_shadow: bool,
}

/// The mean hub wind over time.
#[derive(Debug, Clone, PartialEq)]
pub enum MeanWind {
    /// Constant speed [m/s].
    Constant {
        /// Wind speed [m/s].
        speed_m_s: f64,
    },
    /// A step from `before_m_s` to `after_m_s` at `at_s`.
    Step {
        /// Speed before the step [m/s].
        before_m_s: f64,
        /// Speed after the step [m/s].
        after_m_s: f64,
        /// Time of the step [s].
        at_s: f64,
    },
    /// Piecewise-linear through `(time [s], speed [m/s])` points, held constant after the last
    /// point; times strictly increase and the first is 0.
    Profile {
        /// The break points.
        points: Vec<(f64, f64)>,
    },
}

/// Turbulence: white noise through the two-stage Kaimal-type shaping filter of [`crate::wind`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurbulenceSpec {
    /// Turbulence intensity `σ_v / v_mean` [-] (0.12).
    pub intensity: f64,
    /// Turbulence length scale `L` [m] (600).
    pub length_scale_m: f64,
}

/// Gusts: `count` "Mexican-hat" gusts at seeded times with seeded amplitude and duration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GustSpec {
    /// Number of gusts over the run.
    pub count: u32,
    /// Range of gust amplitudes [m/s] (min, max).
    pub amplitude_m_s: (f64, f64),
    /// Range of gust durations [s] (min, max).
    pub duration_s: (f64, f64),
}

/// Sensor noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseSpec {
    /// White noise with the benchmark's standard deviations on every sensor.
    pub enabled: bool,
    /// Constant bias of the anemometer [m/s] (+1.5 in the benchmark).
    pub anemometer_bias_m_s: f64,
}

/// Where the plant's `C_q(λ, β)` comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum AeroSpec {
    /// The analytic model shipped with the product ([`turbine::AnalyticAero::SHIPPED`]).
    Analytic,
    /// A table in the CSV layout of the benchmark's `cq_table.csv`; relative paths are resolved
    /// against the scenario file's folder.
    Table {
        /// Path of the CSV file.
        path: PathBuf,
        /// Whether the table holds `C_q` or `C_p`; `None` reads it from the file's header
        /// comment.
        kind: Option<CoefficientKind>,
    },
}

/// Unknown-input disturbances added to the plant and the sensors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Disturbances {
    /// None.
    #[default]
    None,
    /// Thesis section 7.3.1: `d_u1 = 0.01 sin t`, `d_u2 = 0.03 sin 2t` through `B_u` on the state
    /// equation, and `d_su = [U(±0.02), U(±0.2), 0.01 sin t, 0.2 sin 5t]` on the outputs
    /// `[ω_r, ω_g, β, τ_g]` (`D_u = I`).
    Thesis73,
    /// Thesis section 7.4: `d = [d_1 d_2 d_3]`, each uniform in `±0.01`, through
    /// `B_d = [−0.6 0.04 −0.08; 0.2 −0.02 0.04; −0.3 −0.01 0.02]` on the drive-train states
    /// `[ω_r, ω_g, θ_Δ]`.
    Thesis74,
}

/// Brownian perturbation `W x dw` of the drive-train states `[ω_r, ω_g, θ_Δ]` (7-4-1), one
/// scalar Wiener process `w`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StochasticSpec {
    /// Diagonal of `W` [1/√s] (thesis: 0.02, 0.05, 0.01).
    pub diffusion: [f64; 3],
}

impl Scenario {
    /// Shortens the run to `duration_s` (a positive number of seconds, checked by the caller):
    /// faults that would start after it are dropped, and windows and their ramps cut to it.
    pub fn truncate(&mut self, duration_s: f64) {
        self.duration_s = duration_s;
        self.faults.retain(|f| f.window.start_s < duration_s);
        for fault in &mut self.faults {
            fault.window.end_s = fault.window.end_s.min(duration_s);
            fault.window.ramp_s = fault
                .window
                .ramp_s
                .min(0.5 * (fault.window.end_s - fault.window.start_s));
        }
    }
}

/// One declared fault.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultSpec {
    /// Unique name, used in outputs.
    pub name: String,
    /// When it acts.
    pub window: FaultWindow,
    /// What it does.
    pub kind: FaultKind,
}

/// Time window of a fault: it grows linearly from 0 at `start_s` to full at `start_s + ramp_s`,
/// stays full, and decays to 0 at `end_s` (ramp 0: abrupt).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultWindow {
    /// Start [s].
    pub start_s: f64,
    /// End [s], greater than `start_s`.
    pub end_s: f64,
    /// Ramp in and out [s], at most half the window.
    pub ramp_s: f64,
}

impl FaultWindow {
    /// Ramp factor in `[0, 1]` at time `t_s`: 0 outside the window.
    pub fn severity(&self, t_s: f64) -> f64 {
        if t_s < self.start_s || t_s >= self.end_s {
            return 0.0;
        }
        if self.ramp_s <= 0.0 {
            return 1.0;
        }
        let rising = (t_s - self.start_s) / self.ramp_s;
        let falling = (self.end_s - t_s) / self.ramp_s;
        rising.min(falling).clamp(0.0, 1.0)
    }

    /// `true` when `t_s` lies in `[start_s, end_s)`, ramps included.
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.end_s
    }

    /// `true` when the two windows share any instant.
    pub fn overlaps(&self, other: &Self) -> bool {
        self.start_s < other.end_s && other.start_s < self.end_s
    }
}

/// What a fault does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// A sensor reads wrong.
    Sensor {
        /// The sensor.
        sensor: SensorId,
        /// How it reads wrong.
        mode: SensorFault,
    },
    /// An actuator acts wrong.
    Actuator {
        /// The actuator.
        actuator: ActuatorId,
        /// How it acts wrong.
        mode: ActuatorFault,
    },
    /// The pitch actuator of one blade changes its dynamics (benchmark faults 6 and 7: hydraulic
    /// pressure drop, air in the oil); with a ramp the coefficients `ω_n²` and `2ζω_n` move
    /// linearly.
    PitchDynamics {
        /// Blade 1..=3.
        blade: usize,
        /// Faulty natural frequency `ω_n` [rad/s].
        natural_frequency_rad_s: f64,
        /// Faulty damping ratio `ζ` [-].
        damping_ratio: f64,
    },
    /// The drive-train efficiency `η_dt` changes (benchmark fault 9).
    DriveTrainEfficiency {
        /// Faulty efficiency [-].
        efficiency: f64,
    },
}

/// Ways a sensor reads wrong; values are in the sensor's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorFault {
    /// Stuck at a value (no noise).
    FixedValue(f64),
    /// Reads `gain ×` the true value (plus noise).
    Gain(f64),
    /// Reads the true value plus an offset (plus noise).
    Offset(f64),
    /// Reads the true value plus `rate × (t − start)`.
    Drift {
        /// Drift rate [sensor unit per s].
        rate_per_s: f64,
    },
}

/// Actuators that faults can affect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ActuatorId {
    /// The converter (generator torque), input `τ_g,r`.
    GeneratorTorque,
    /// The pitch actuator of blade 1..=3.
    Pitch(usize),
}

impl ActuatorId {
    /// Name used in scenario files and outputs.
    pub fn name(self) -> &'static str {
        match self {
            Self::GeneratorTorque => "generator_torque",
            Self::Pitch(1) => "pitch1",
            Self::Pitch(2) => "pitch2",
            Self::Pitch(_) => "pitch3",
        }
    }
}

/// Ways an actuator acts wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActuatorFault {
    /// Loses a fraction of its effectiveness: input `(1 − loss) u` (thesis 7.3: 0.5).
    LossOfEffectiveness {
        /// Fraction lost, in `[0, 1]`.
        loss: f64,
    },
    /// Adds an offset to its input, in the actuator's unit (N·m or deg).
    Offset(f64),
}
