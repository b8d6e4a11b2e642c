//! An element in the control loop, in process: a stand-in for the fault-tolerant estimation
//! daemon on the bus, for closed-loop tests (thesis figures 7.3.9–7.3.12: faults with
//! compensation against the fault-free run and against faults without compensation).
//!
//! [`Simulation::next_sample_with`](crate::sim::Simulation::next_sample_with) calls a
//! [`LoopElement`] twice per tick `k`:
//!
//! ```text
//! plant at t_k ─► sensors (faults, noise) ─► measured ─► correct_sensors ─► corrected
//!                                               │                              │ ω_g,m1, P_g,m,
//!                                               │                              │ β_k,m1/m2 (pitch
//!                                               │                              ▼ loops, below)
//!                                               │                     baseline controller
//!                                               ▼                              │ τ_g,r, β_r
//!                                           compensate ◄───────────────────────┘
//!                                               │ setpoints τ_g, β_1..β_3
//!                                               ▼
//!                          actuator faults ─► plant over [t_k, t_{k+1}]
//! ```
//!
//! 1. [`LoopElement::correct_sensors`], after the sensors: it sees the 13 measured values (sensor
//!    faults, noise, bias and disturbances included: what the bus carries) and may overwrite the
//!    ones it corrects. The baseline controller reads its two inputs, `ω_g,m1` and `P_g,m`, from
//!    the corrected values, and so do the pitch actuators' local position loops (the
//!    `β_k − ½(β_k,m1 + β_k,m2)` term of the actuator input), as a controller and actuators
//!    wired to a gateway would: a pitch-sensor fault is compensated by substituting the
//!    faulty reading.
//! 2. [`LoopElement::compensate`], after the controller: it sees the controller's output and the
//!    measured values, and may overwrite the setpoints sent to the actuators (before actuator
//!    faults): the generator-torque setpoint and one pitch setpoint per blade.
//!
//! The element gets only what a daemon on the bus would have: the tick (index, time, sample
//! time), the measured values and the controller's output; never the plant state, the true
//! signals or the fault truth. Both calls have default bodies that change nothing, so an element
//! implements only the one it needs; [`PassThrough`] implements neither and is what
//! [`Simulation::next_sample`](crate::sim::Simulation::next_sample) uses, so a run without an
//! element is unchanged bit for bit.
//!
//! Each [`Sample`](crate::record::Sample) records what happened: `measured` holds the faulty
//! readings; [`Commands`](crate::record::Commands) holds what the controller read
//! (`input_generator_speed_rad_s`, `input_generator_power_w`), what it commanded
//! (`generator_torque_ref_nm`, `pitch_ref_deg`), the setpoints sent
//! (`generator_torque_setpoint_nm`, `pitch_setpoint_deg`) and what reached the actuators after
//! their faults (`converter_input_nm`, `pitch_actuator_input_deg`).
//!
//! Both calls are on the simulation's hot path: an element should not allocate per tick. The
//! simulation uses whatever the element writes, as is; a non-finite setpoint reaches the plant
//! (and the recorded sample shows it).
//!
//! ```
//! use synth::closed_loop::{ActuatorSetpoints, LoopElement, Tick};
//! use synth::controller::ControllerOutput;
//! use synth::sensors::SENSOR_COUNT;
//!
//! /// Doubles the torque setpoint from 100 s to 200 s (a converter known to lose half its
//! /// effectiveness there).
//! struct TorqueBoost;
//!
//! impl LoopElement for TorqueBoost {
//!     fn compensate(
//!         &mut self,
//!         tick: Tick,
//!         _controller: &ControllerOutput,
//!         _measured: &[f64; SENSOR_COUNT],
//!         setpoints: &mut ActuatorSetpoints,
//!     ) {
//!         if (100.0..200.0).contains(&tick.time_s) {
//!             setpoints.generator_torque_nm *= 2.0;
//!         }
//!     }
//! }
//! ```

use crate::controller::ControllerOutput;
use crate::sensors::SENSOR_COUNT;

/// The tick a [`LoopElement`] is called for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// Sample index `k`.
    pub index: u64,
    /// Time `t_k = k·Ts` [s].
    pub time_s: f64,
    /// Sample time `Ts` [s].
    pub sample_time_s: f64,
}

/// The setpoints sent to the actuators at one tick, before actuator faults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorSetpoints {
    /// Generator-torque setpoint sent to the converter [N·m].
    pub generator_torque_nm: f64,
    /// Pitch setpoint of blades 1, 2, 3 [deg].
    pub pitch_deg: [f64; 3],
}

impl ActuatorSetpoints {
    /// The setpoints that pass the controller's output through: `τ_g,r`, and `β_r` on every
    /// blade.
    pub fn from_controller(out: &ControllerOutput) -> Self {
        Self {
            generator_torque_nm: out.generator_torque_ref_nm,
            pitch_deg: [out.pitch_ref_deg; 3],
        }
    }
}

/// Something in the control loop between the sensors, the baseline controller and the actuators
/// (see the [module docs](self)). Both calls default to changing nothing.
pub trait LoopElement {
    /// Called at tick `k` after the sensors. `measured` holds the 13 readings, indexed by
    /// [`SensorId`](crate::sensors::SensorId); `corrected` starts as a copy of them and is what
    /// the controller reads (`ω_g,m1` and `P_g,m`): overwrite the values you correct.
    fn correct_sensors(
        &mut self,
        _tick: Tick,
        _measured: &[f64; SENSOR_COUNT],
        _corrected: &mut [f64; SENSOR_COUNT],
    ) {
    }

    /// Called at tick `k` after the controller. `controller` is its output (torque reference
    /// [N·m], collective pitch reference [deg], region), `measured` the readings as in
    /// [`correct_sensors`](Self::correct_sensors); `setpoints` starts as
    /// [`ActuatorSetpoints::from_controller`] and is what is sent to the actuators, before their
    /// faults: overwrite what you compensate.
    fn compensate(
        &mut self,
        _tick: Tick,
        _controller: &ControllerOutput,
        _measured: &[f64; SENSOR_COUNT],
        _setpoints: &mut ActuatorSetpoints,
    ) {
    }
}

/// No element: the controller reads the measured values and its output goes to the actuators
/// unchanged (what [`Simulation::next_sample`](crate::sim::Simulation::next_sample) uses).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PassThrough;

impl LoopElement for PassThrough {}
