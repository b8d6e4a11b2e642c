//! Thesis section 7.4 at run time: the chapter-6 observer (6-1-3) of the stochastic drive
//! train (7-4-1), with the shipped gains `examples/drivetrain-stochastic-gains.toml`
//! ((6-1-21)+(6-1-22), see `examples/README.md`), on the simulator's `drivetrain-stochastic`
//! scenario over several Brownian paths (seeds), in process (`synth::sim::Simulation`).
//!
//! # The observer
//!
//! (6-1-3) `dz = [Rz + TB̄u + (L_1 + L_2)y]dt, x̂ = z + Hy` is the structure of (3-4)/(4-4)
//! with `K_1 = L_1`, `K_2 = L_2 = RH` (6-1-8), `D = 0`: `estimation::runtime::observer::
//! RuntimeObserver` runs it unchanged (one rule, no premises), with the exact zero-order hold
//! `Φ = e^{RTs}`, `Γ = ∫e^{Rτ}dτ·[TB̄ L_1+L_2]` of the gains file (`estimation::discrete`).
//!
//! # What it is fed (only bus data)
//!
//! * `y = [ω_r ω_g]`: the means of the two rotor-speed and the two generator-speed sensors.
//! * `u_2 = τ_g`: the torque the generator would deliver without the fault, i.e. the
//!   controller's torque set-point through the converter's known first-order lag
//!   `α_gc/(s + α_gc)` (7-1-5), discretised exactly. (The measured `τ_g,m` is the faulty
//!   torque itself: fed with it, the observer would see no fault.) The true fault in the
//!   model's terms is then `f = τ_g − τ_g,nominal` (`B_f = B[:, 2]`), which the truth of each
//!   sample gives.
//! * `u_1 = τ_r`: not measured. Estimated from the anemometer, the mean rotor speed and the
//!   mean pitch with the shipped aerodynamic model (`turbine::aero`, `AeroModel::default()`):
//!   `τ̂_r = 3·(ρπR³/6)·C_q(ω_rR/v_m, β_m)·v_m²`, with `v_m` the anemometer reading minus
//!   the anemometer's documented +1.5 m/s offset (DESIGN.md §3: a calibration constant of
//!   the sensor, like a gain; the scenario gives the same value). Any error of `τ̂_r` enters
//!   the rotor equation, outside the decoupled direction `B_d1`, and shows in `f̂` as about
//!   `−η_dt·Δτ_r/N_g` in steady state. The same observer fed with the true aerodynamic torque
//!   (an oracle) is run beside it to separate that error from the observer's own.
//!
//! # What is measured
//!
//! The scenario is cut in time: the wind profile of the built-in scenario from 1700 s on is
//! moved to start at 0 s, so that the thesis's fault window (2000–3500 s, full load) becomes
//! `[300, 1800)` s; the run ends at 1900 s. The fault estimate is the observer's `f̂`
//! through a first-order low-pass of `FILTER_S` = 20 s (the thesis plots "the estimate of
//! the mean" of the fault): unfiltered, the Brownian terms put about ±13 kN·m of noise on `f̂`
//! (`0.02·ω_r dw` on the rotor is a torque noise of `0.02·ω_r·J_r` ≈ 1.9 MN·m/√s, which at
//! low frequency the observer cannot tell from a generator-torque fault: about 19 kN·m/√s in
//! `f`'s terms). Per seed, after `SETTLE_S` past the start and each fault edge: RMS and mean
//! of `f̂ − f` inside the window, RMS of `f̂` outside it, the time from the onset until `f̂`
//! is past half the true fault, and the RMS errors of `ω̂_r`, `ω̂_g`, `θ̂_Δ`; over the seeds:
//! the mean of `f̂` against the mean of `f` (the thesis's figure 7.4.4 plots means over 5
//! paths). The state errors are large (several rad/s): with `d_1` decoupled,
//! `H = B̄_d1(C̄B̄_d1)⁺` has `−0.3` in the `ω_g` column, so the noise term `TW̄x dw` of the
//! error dynamics (6-1-9) carries `0.3·0.05·ω_g` ≈ 2.4 rad/s/√s into the `ω_r` error, against
//! error modes as slow as 0.12 1/s (the LMI's `a = βθ_l`).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::Model;
use estimation::gains_file::GainsFile;
use estimation::runtime::observer::RuntimeObserver;
use synth::scenario::builtin;
use synth::scenario::{MeanWind, Scenario};
use synth::sensors::SensorId;
use synth::sim::Simulation;
use turbine::{AeroModel, TurbineParams};

/// Seeds (Brownian paths, and with them the wind, noise and disturbance streams).
const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];
/// The built-in scenario's time that becomes 0 s here [s].
const SHIFT_S: f64 = 1700.0;
/// Fault window in the shortened run [s] (the thesis's 2000 s onset, shifted).
const FAULT_START_S: f64 = 300.0;
const FAULT_END_S: f64 = 1800.0;
const DURATION_S: f64 = 1900.0;
/// Time constant of the first-order low-pass on `f̂` [s]: the estimate of the fault's mean.
const FILTER_S: f64 = 20.0;
/// Time left after the start and after each fault edge [s]: 5 filter time constants (the
/// observer's slowest error mode is 8.3 s).
const SETTLE_S: f64 = 5.0 * FILTER_S;
/// The anemometer's offset in the benchmark (DESIGN.md §3) [m/s].
const ANEMOMETER_OFFSET_M_S: f64 = 1.5;

fn root() -> String {
    format!("{}/..", env!("CARGO_MANIFEST_DIR"))
}

fn model_and_gains() -> (Model, GainsFile) {
    let model = Model::load(format!(
        "{}/examples/drivetrain-stochastic-model.toml",
        root()
    ))
    .unwrap_or_else(|e| panic!("{e}"));
    let path = format!("{}/examples/drivetrain-stochastic-gains.toml", root());
    let text = std::fs::read_to_string(&path).unwrap();
    let gains = GainsFile::load_for(&text, &path, &model).unwrap_or_else(|e| panic!("{e}"));
    (model, gains)
}

/// The built-in `drivetrain-stochastic` scenario with `seed`, its wind profile from
/// `SHIFT_S` on moved to 0 s, the fault window moved to `[FAULT_START_S, FAULT_END_S)`.
fn scenario(seed: u64) -> Scenario {
    let mut s = builtin::resolve("drivetrain-stochastic").unwrap();
    assert!(s.stochastic.is_some(), "the scenario has the Brownian term");
    s.seed = seed;
    s.duration_s = DURATION_S;
    let MeanWind::Profile { points } = &s.wind.mean else {
        panic!("the scenario's wind is a profile");
    };
    let at = |t: f64| {
        let mut v = points.first().map_or(0.0, |p| p.1);
        for w in points.windows(2) {
            if let [(t0, v0), (t1, v1)] = w
                && t >= *t0
                && t <= *t1
            {
                v = v0 + (v1 - v0) * (t - t0) / (t1 - t0);
            }
        }
        v
    };
    let mut shifted = vec![(0.0, at(SHIFT_S))];
    shifted.extend(
        points
            .iter()
            .filter(|p| p.0 > SHIFT_S)
            .map(|p| (p.0 - SHIFT_S, p.1)),
    );
    s.wind.mean = MeanWind::Profile { points: shifted };
    assert_eq!(s.faults.len(), 1);
    let fault = &mut s.faults[0];
    assert_eq!(fault.window.start_s, 2000.0, "the thesis's onset");
    fault.window.start_s = FAULT_START_S;
    fault.window.end_s = FAULT_END_S;
    s
}

/// Running sums for an RMS and a mean.
#[derive(Default, Clone, Copy)]
struct Stat {
    n: f64,
    sum: f64,
    sum_sq: f64,
}

impl Stat {
    fn add(&mut self, e: f64) {
        self.n += 1.0;
        self.sum += e;
        self.sum_sq += e * e;
    }
    fn rms(&self) -> f64 {
        (self.sum_sq / self.n).sqrt()
    }
    fn mean(&self) -> f64 {
        self.sum / self.n
    }
}

/// One path's figures.
#[derive(Default)]
struct PathReport {
    /// `f̂ − f` inside the window after settling [N·m].
    window: Stat,
    /// The same for the unfiltered `f̂` [N·m].
    window_raw: Stat,
    /// `f̂` in the fault-free parts after settling [N·m].
    fault_free: Stat,
    /// The true fault inside the window (for its size) [N·m].
    truth: Stat,
    /// The oracle observer (true `τ_r`): `f̂ − f` inside the window [N·m].
    oracle_window: Stat,
    /// State errors after settling: `ω_r` [rad/s], `ω_g` [rad/s], `θ_Δ` [rad].
    states: [Stat; 3],
    /// Measurement errors of the averaged speed sensors, for comparison [rad/s].
    measured: [Stat; 2],
    /// `τ̂_r − τ_r` [N·m].
    aero: Stat,
    /// First time after the onset at which `f̂` is past half the true fault [s].
    detected_after_s: Option<f64>,
}

/// `f̂(t)` and `f(t)` per sample, to average over the paths.
struct Traces {
    f_hat: Vec<f64>,
    f_true: Vec<f64>,
}

fn settled(t: f64) -> bool {
    let since = |edge: f64| t >= edge + SETTLE_S;
    (t < FAULT_START_S && since(0.0))
        || ((FAULT_START_S..FAULT_END_S).contains(&t) && since(FAULT_START_S))
        || (t >= FAULT_END_S && since(FAULT_END_S))
}

fn run_path(seed: u64, model: &Model, gains: &GainsFile) -> (PathReport, Traces) {
    let params = TurbineParams::BENCHMARK;
    let aero = AeroModel::default();
    let blade = params.blade_torque_constant();
    let mut observer = RuntimeObserver::new(model, gains).unwrap();
    let mut oracle = RuntimeObserver::new(model, gains).unwrap();
    let ts = observer.ts_s();
    let scenario = scenario(seed);
    assert!((scenario.sample_time_s - ts).abs() < 1e-12);
    let mut sim = Simulation::new(&scenario).unwrap();
    // The converter's lag α_gc/(s + α_gc), exact ZOH at Ts.
    let lag = (-params.converter_bandwidth_rad_s * ts).exp();
    let mut tau_g_nominal: Option<f64> = None;
    // The first-order low-pass on f̂ and on the oracle's f̂ (time constant FILTER_S).
    let filter = 1.0 - (-ts / FILTER_S).exp();
    let mut f_filtered: Option<f64> = None;
    let mut oracle_filtered: Option<f64> = None;
    let mut report = PathReport::default();
    let total = usize::try_from(sim.total_samples()).unwrap();
    let mut traces = Traces {
        f_hat: Vec::with_capacity(total),
        f_true: Vec::with_capacity(total),
    };
    while let Some(sample) = sim.next_sample() {
        let t = sample.time_s;
        let m = &sample.measured;
        let omega_r = 0.5 * (m[SensorId::RotorSpeed1.index()] + m[SensorId::RotorSpeed2.index()]);
        let omega_g =
            0.5 * (m[SensorId::GeneratorSpeed1.index()] + m[SensorId::GeneratorSpeed2.index()]);
        let pitch = (SensorId::Pitch1Sensor1.index()..=SensorId::Pitch3Sensor2.index())
            .map(|i| m[i])
            .sum::<f64>()
            / 6.0;
        let wind = (m[SensorId::WindSpeed.index()] - ANEMOMETER_OFFSET_M_S).max(1.0);
        let lambda = omega_r * params.rotor_radius_m / wind;
        let tau_r_hat = 3.0 * blade * aero.cq(lambda, pitch) * wind * wind;
        // τ_g,nominal at t_k: the lag of the set-points up to t_{k−1}; it starts at the
        // measured torque (fault-free at t = 0).
        let nominal = *tau_g_nominal.get_or_insert(m[SensorId::GeneratorTorque.index()]);
        let truth = &sample.truth;
        let f_true = truth.generator_torque_nm - nominal;
        let y = [omega_r, omega_g];
        let est = observer.step(&[tau_r_hat, nominal], &y, &[]).unwrap();
        let f_raw = est.fault[0];
        let f_hat = *f_filtered.get_or_insert(f_raw);
        f_filtered = Some(f_hat + filter * (f_raw - f_hat));
        let x_err = [
            est.x_hat[0] - truth.rotor_speed_rad_s,
            est.x_hat[1] - truth.generator_speed_rad_s,
            est.x_hat[2] - truth.torsion_angle_rad,
        ];
        let oracle_raw = oracle
            .step(&[sample.signals.aero_torque_nm, nominal], &y, &[])
            .unwrap()
            .fault[0];
        let oracle_f = *oracle_filtered.get_or_insert(oracle_raw);
        oracle_filtered = Some(oracle_f + filter * (oracle_raw - oracle_f));
        traces.f_hat.push(f_hat);
        traces.f_true.push(f_true);
        let in_window = (FAULT_START_S..FAULT_END_S).contains(&t);
        if in_window
            && report.detected_after_s.is_none()
            && f_hat.abs() > 0.5 * f_true.abs()
            && f_hat.signum() == f_true.signum()
        {
            report.detected_after_s = Some(t - FAULT_START_S);
        }
        if settled(t) {
            if in_window {
                report.window.add(f_hat - f_true);
                report.window_raw.add(f_raw - f_true);
                report.oracle_window.add(oracle_f - f_true);
                report.truth.add(f_true);
            } else {
                report.fault_free.add(f_hat);
            }
            for (s, e) in report.states.iter_mut().zip(x_err) {
                s.add(e);
            }
            report.measured[0].add(omega_r - truth.rotor_speed_rad_s);
            report.measured[1].add(omega_g - truth.generator_speed_rad_s);
            report.aero.add(tau_r_hat - sample.signals.aero_torque_nm);
        }
        let setpoint = sample.commands.generator_torque_setpoint_nm;
        tau_g_nominal = Some(lag * nominal + (1.0 - lag) * setpoint);
    }
    (report, traces)
}

#[test]
fn chapter_6_observer_tracks_the_torque_loss_over_five_brownian_paths() {
    let started = std::time::Instant::now();
    let (model, gains) = model_and_gains();
    let mut reports = Vec::new();
    let mut mean_hat: Vec<f64> = Vec::new();
    let mut mean_true: Vec<f64> = Vec::new();
    // The paths are independent: simulated side by side (one thread each), then taken in
    // seed order, so that the sums below are those of a sequential run.
    let paths: Vec<(PathReport, Traces)> = std::thread::scope(|scope| {
        let (model, gains) = (&model, &gains);
        let handles: Vec<_> = SEEDS
            .map(|seed| scope.spawn(move || run_path(seed, model, gains)))
            .into_iter()
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (seed, (r, traces)) in SEEDS.into_iter().zip(paths) {
        if mean_hat.is_empty() {
            mean_hat = vec![0.0; traces.f_hat.len()];
            mean_true = vec![0.0; traces.f_true.len()];
        }
        for (m, v) in mean_hat.iter_mut().zip(&traces.f_hat) {
            *m += v / SEEDS.len() as f64;
        }
        for (m, v) in mean_true.iter_mut().zip(&traces.f_true) {
            *m += v / SEEDS.len() as f64;
        }
        eprintln!(
            "seed {seed}: true fault mean {:.0} N·m; f̂ − f in window: RMS {:.0}, mean {:.0} N·m \
             (unfiltered RMS {:.0}; oracle τ_r: RMS {:.0}, mean {:.0}); f̂ fault-free RMS {:.0} \
             N·m; detected after {:?} s; τ̂_r − τ_r RMS {:.3e} mean {:.3e} N·m; state RMS \
             errors ω_r {:.4} rad/s (sensor mean {:.4}), ω_g {:.4} rad/s (sensor mean {:.4}), \
             θ_Δ {:.3e} rad",
            r.truth.mean(),
            r.window.rms(),
            r.window.mean(),
            r.window_raw.rms(),
            r.oracle_window.rms(),
            r.oracle_window.mean(),
            r.fault_free.rms(),
            r.detected_after_s,
            r.aero.rms(),
            r.aero.mean(),
            r.states[0].rms(),
            r.measured[0].rms(),
            r.states[1].rms(),
            r.measured[1].rms(),
            r.states[2].rms(),
        );
        reports.push(r);
    }
    let ts = 0.01;
    let mut mean_window = Stat::default();
    let mut mean_truth = Stat::default();
    for (k, (h, f)) in mean_hat.iter().zip(&mean_true).enumerate() {
        let t = k as f64 * ts;
        if settled(t) && (FAULT_START_S..FAULT_END_S).contains(&t) {
            mean_window.add(h - f);
            mean_truth.add(*f);
        }
    }
    eprintln!(
        "mean over {} paths: true fault {:.0} N·m; mean f̂ − mean f in window: RMS {:.0}, mean \
         {:.0} N·m; wall time {:.1?}",
        SEEDS.len(),
        mean_truth.mean(),
        mean_window.rms(),
        mean_window.mean(),
        started.elapsed()
    );

    // The thresholds, relative to the fault's size (50 % of the rated torque ≈ 15 kN·m), are
    // about 1.5× what was measured (see examples/README.md).
    let size = mean_truth.mean().abs();
    assert!(size > 10e3, "the 50 % loss is about 15 kN·m, got {size}");
    assert!(
        mean_window.rms() < 0.2 * size,
        "mean over paths: RMS of mean f̂ − mean f {} N·m",
        mean_window.rms()
    );
    assert!(
        mean_window.mean().abs() < 0.05 * size,
        "mean over paths: bias {} N·m",
        mean_window.mean()
    );
    for (seed, r) in SEEDS.iter().zip(&reports) {
        assert!(
            r.window.rms() < 0.45 * size,
            "seed {seed}: RMS of f̂ − f {} N·m",
            r.window.rms()
        );
        assert!(
            r.window.mean().abs() < 0.15 * size,
            "seed {seed}: bias {} N·m",
            r.window.mean()
        );
        assert!(
            r.fault_free.rms() < 0.35 * size,
            "seed {seed}: fault-free RMS of f̂ {} N·m",
            r.fault_free.rms()
        );
        let detected = r.detected_after_s.unwrap_or(f64::INFINITY);
        assert!(detected < 60.0, "seed {seed}: detected after {detected} s");
        // The estimated τ_r costs little next to the Brownian terms: the oracle fed with the
        // true aerodynamic torque does barely better.
        assert!(
            r.window.rms() < 1.2 * r.oracle_window.rms(),
            "seed {seed}: {} N·m with τ̂_r, {} N·m with the true τ_r",
            r.window.rms(),
            r.oracle_window.rms()
        );
        // State errors: bounded, but far above the sensors' (see the module docs of the
        // design test: (6-1-9)'s TW̄x dw carries H's −0.3·0.05·ω_g into ω_r and θ_Δ).
        let [wr, wg, th] = r.states.map(|s| s.rms());
        assert!(
            wr < 7.0 && wg < 20.0 && th < 3.5,
            "seed {seed}: state errors {wr} rad/s, {wg} rad/s, {th} rad"
        );
    }
}
