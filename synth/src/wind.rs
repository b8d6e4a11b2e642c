//! Wind: the hub-height wind over the run and the effective wind on each blade.
//!
//! Hub wind `v_hub(t) = v_mean(t) + v_gust(t) + v_turb(t)`:
//! - `v_mean`: constant, step or piecewise-linear profile from the scenario;
//! - `v_gust`: seeded "Mexican-hat" gusts (the IEC extreme-operating-gust shape
//!   `−sin(3πτ/T)(1 − cos(2πτ/T))`, scaled so that its peak equals the drawn amplitude);
//! - `v_turb`: white noise through the Kaimal-type shaping filter
//!   `H(s) = (0.4 T s + 1)/((T s + 1)(0.25 T s + 1)) = 0.8/(T s + 1) + 0.2/(0.25 T s + 1)`,
//!   i.e. two first-order filters in parallel, with `T = L / v_mean`, normalised to unit variance
//!   and scaled to `σ_v = I · v_mean` (DESIGN.md §3: 12 % intensity, L = 600 m).
//!
//! The blade wind is `v_k = v_hub · F(ψ_k)` with `ψ_k` the azimuth of blade k (0 = up) and
//! `F = F_shear + F_shadow` averaged over the blade span with weight `r`:
//! power-law shear `(1 + r cos ψ / H)^α` and the potential-flow deficit of a cylindrical tower
//! `a² (y² − x²)/(x² + y²)²` (`y = r sin ψ` lateral distance, `x` = rotor overhang) on the lower
//! half. The tower radius and overhang are not benchmark facts: [`TOWER_RADIUS_M`] and
//! [`ROTOR_OVERHANG_M`] are our choice for a 4.8 MW machine.
//!
//! The whole hub-wind series is generated before the run at the controller rate, and the plant
//! interpolates linearly between samples.

use rand::RngExt as _;
use rand_distr::{Distribution as _, StandardNormal};

use crate::rng::{self, Stream};
use crate::scenario::{GustSpec, MeanWind, TurbulenceSpec, WindSpec};

/// Tower radius at the height swept by the blades [m] (our assumption).
pub const TOWER_RADIUS_M: f64 = 2.0;
/// Distance from the rotor plane to the tower axis [m] (our assumption).
pub const ROTOR_OVERHANG_M: f64 = 5.0;
/// Lowest hub wind the generator produces [m/s]: keeps `λ = R ω_r / v` finite.
pub const MIN_WIND_M_S: f64 = 0.5;
/// Number of azimuth points of the tabulated blade factor over one revolution.
const AZIMUTH_POINTS: usize = 1024;

/// Hub-wind series of one run, sampled every `sample_time_s`.
#[derive(Debug, Clone)]
pub struct WindSeries {
    sample_time_s: f64,
    hub_m_s: Vec<f64>,
    mean_m_s: Vec<f64>,
}

impl WindSeries {
    /// Generates `samples + 1` hub-wind values (the extra one lets the plant interpolate over the
    /// last sample interval).
    pub fn generate(spec: &WindSpec, seed: u64, sample_time_s: f64, samples: usize) -> Self {
        let n = samples + 1;
        let mut mean_m_s = Vec::with_capacity(n);
        for k in 0..n {
            mean_m_s.push(mean_wind(&spec.mean, k as f64 * sample_time_s));
        }
        let mut hub_m_s = mean_m_s.clone();
        if let Some(gusts) = &spec.gusts {
            add_gusts(&mut hub_m_s, gusts, seed, sample_time_s);
        }
        if let Some(turbulence) = &spec.turbulence {
            add_turbulence(&mut hub_m_s, &mean_m_s, turbulence, seed, sample_time_s);
        }
        for v in &mut hub_m_s {
            *v = v.max(MIN_WIND_M_S);
        }
        Self {
            sample_time_s,
            hub_m_s,
            mean_m_s,
        }
    }

    /// Hub wind at sample `k` [m/s] (the last value beyond the end).
    pub fn hub_at(&self, k: usize) -> f64 {
        self.hub_m_s
            .get(k)
            .or(self.hub_m_s.last())
            .copied()
            .unwrap_or(MIN_WIND_M_S)
    }

    /// Mean (slow) wind at sample `k` [m/s].
    pub fn mean_at(&self, k: usize) -> f64 {
        self.mean_m_s
            .get(k)
            .or(self.mean_m_s.last())
            .copied()
            .unwrap_or(MIN_WIND_M_S)
    }

    /// Sample time of the series [s].
    pub fn sample_time_s(&self) -> f64 {
        self.sample_time_s
    }
}

/// The mean wind of `mean` at time `t_s` [m/s].
pub fn mean_wind(mean: &MeanWind, t_s: f64) -> f64 {
    match mean {
        MeanWind::Constant { speed_m_s } => *speed_m_s,
        MeanWind::Step {
            before_m_s,
            after_m_s,
            at_s,
        } => {
            if t_s < *at_s {
                *before_m_s
            } else {
                *after_m_s
            }
        }
        MeanWind::Profile { points } => profile_at(points, t_s),
    }
}

fn profile_at(points: &[(f64, f64)], t_s: f64) -> f64 {
    let Some(&(_, first)) = points.first() else {
        return MIN_WIND_M_S;
    };
    if t_s <= points[0].0 {
        return first;
    }
    for pair in points.windows(2) {
        let (t0, v0) = pair[0];
        let (t1, v1) = pair[1];
        if t_s <= t1 {
            return v0 + (v1 - v0) * (t_s - t0) / (t1 - t0);
        }
    }
    points.last().map_or(first, |&(_, v)| v)
}

/// Shape of one gust at phase `x = τ/T ∈ [0, 1]`, peak 1 at `x = 0.5`.
fn gust_shape(x: f64) -> f64 {
    use std::f64::consts::PI;
    // −sin(3πx)(1 − cos 2πx) peaks at 2 (x = 0.5); divide by it.
    -(3.0 * PI * x).sin() * (1.0 - (2.0 * PI * x).cos()) / 2.0
}

fn add_gusts(hub: &mut [f64], spec: &GustSpec, seed: u64, ts: f64) {
    let mut rng = rng::stream(seed, Stream::Gusts);
    let run_s = (hub.len().saturating_sub(1)) as f64 * ts;
    for _ in 0..spec.count {
        let amplitude = draw(&mut rng, spec.amplitude_m_s);
        let duration = draw(&mut rng, spec.duration_s);
        let latest_start = (run_s - duration).max(0.0);
        let start = rng.random_range(0.0..=latest_start.max(f64::MIN_POSITIVE));
        let first = (start / ts).ceil() as usize;
        let last = ((start + duration) / ts).floor() as usize;
        for k in first..=last.min(hub.len().saturating_sub(1)) {
            let x = (k as f64 * ts - start) / duration;
            if let Some(v) = hub.get_mut(k) {
                *v += amplitude * gust_shape(x.clamp(0.0, 1.0));
            }
        }
    }
}

fn draw(rng: &mut rand_chacha::ChaCha8Rng, (low, high): (f64, f64)) -> f64 {
    if high > low {
        rng.random_range(low..=high)
    } else {
        low
    }
}

/// Stationary variance of `0.8/(T s + 1) + 0.2/(0.25 T s + 1)` driven by white noise of
/// intensity `q`, divided by `q / T`: `0.8²/2 + 0.2²/(2·0.25) + 2·0.8·0.2/1.25 = 0.656`.
const TURBULENCE_VARIANCE_FACTOR: f64 = 0.656;

fn add_turbulence(hub: &mut [f64], mean: &[f64], spec: &TurbulenceSpec, seed: u64, ts: f64) {
    let mut rng = rng::stream(seed, Stream::Turbulence);
    // Start both filter states in their stationary distribution (unit output variance), so the
    // first seconds are as turbulent as the rest.
    let first_mean = mean.first().copied().unwrap_or(MIN_WIND_M_S).max(1.0);
    let t0 = spec.length_scale_m / first_mean;
    let (mut slow, mut fast) = stationary_start(&mut rng, t0);
    for (v, &v_mean) in hub.iter_mut().zip(mean) {
        let time_constant = spec.length_scale_m / v_mean.max(1.0);
        let unit = 0.8 * slow + 0.2 * fast;
        *v += spec.intensity * v_mean * unit;
        // Euler–Maruyama of x' = (−x + w)/τ with w white of intensity q = T/0.656 (unit output
        // variance); h/τ ≤ 0.01/6 here, so the step is far inside the filter's accuracy.
        let q = time_constant / TURBULENCE_VARIANCE_FACTOR;
        let dw: f64 = StandardNormal.sample(&mut rng);
        let w_dt = (q * ts).sqrt() * dw;
        let tau_fast = 0.25 * time_constant;
        slow += (-slow * ts + w_dt) / time_constant;
        fast += (-fast * ts + w_dt) / tau_fast;
    }
}

/// Draws correlated stationary states of the two filter branches for unit output variance.
fn stationary_start(rng: &mut rand_chacha::ChaCha8Rng, time_constant: f64) -> (f64, f64) {
    let q = time_constant / TURBULENCE_VARIANCE_FACTOR;
    let (t1, t2) = (time_constant, 0.25 * time_constant);
    let p11 = q / (2.0 * t1);
    let p22 = q / (2.0 * t2);
    let p12 = q / (t1 + t2);
    // Cholesky of [[p11, p12], [p12, p22]].
    let l11 = p11.sqrt();
    let l21 = p12 / l11;
    let l22 = (p22 - l21 * l21).max(0.0).sqrt();
    let z1: f64 = StandardNormal.sample(rng);
    let z2: f64 = StandardNormal.sample(rng);
    (l11 * z1, l21 * z1 + l22 * z2)
}

/// Effective-wind factor `F(ψ)` of one blade over a revolution, tabulated.
#[derive(Debug, Clone)]
pub struct BladeWindFactor {
    table: Vec<f64>,
}

impl BladeWindFactor {
    /// Tabulates `F(ψ)` for the rotor radius and hub height of the turbine.
    pub fn new(spec: &WindSpec, rotor_radius_m: f64, hub_height_m: f64) -> Self {
        // 8-point Gauss–Legendre nodes and weights on [−1, 1].
        const NODES: [f64; 8] = [
            -0.960_289_856_497_536_3,
            -0.796_666_477_413_626_7,
            -0.525_532_409_916_329,
            -0.183_434_642_495_649_8,
            0.183_434_642_495_649_8,
            0.525_532_409_916_329,
            0.796_666_477_413_626_7,
            0.960_289_856_497_536_3,
        ];
        const WEIGHTS: [f64; 8] = [
            0.101_228_536_290_376_3,
            0.222_381_034_453_374_5,
            0.313_706_645_877_887_3,
            0.362_683_783_378_362,
            0.362_683_783_378_362,
            0.313_706_645_877_887_3,
            0.222_381_034_453_374_5,
            0.101_228_536_290_376_3,
        ];
        let radius = rotor_radius_m;
        let mut table = Vec::with_capacity(AZIMUTH_POINTS + 1);
        for i in 0..=AZIMUTH_POINTS {
            let azimuth = std::f64::consts::TAU * i as f64 / AZIMUTH_POINTS as f64;
            let (sin, cos) = azimuth.sin_cos();
            let mut weighted = 0.0;
            let mut weight_sum = 0.0;
            for (node, weight) in NODES.iter().zip(WEIGHTS) {
                let r = 0.5 * radius * (node + 1.0);
                let w = weight * r;
                let mut factor = (1.0 + r * cos / hub_height_m).powf(spec.shear_exponent);
                if spec.tower_shadow && cos < 0.0 {
                    let x = ROTOR_OVERHANG_M;
                    let y = r * sin;
                    let d2 = x * x + y * y;
                    factor += TOWER_RADIUS_M * TOWER_RADIUS_M * (y * y - x * x) / (d2 * d2);
                }
                weighted += w * factor;
                weight_sum += w;
            }
            table.push(weighted / weight_sum);
        }
        Self { table }
    }

    /// `F(ψ)` for azimuth `azimuth_rad` (any value; wrapped to one revolution).
    #[inline]
    pub fn at(&self, azimuth_rad: f64) -> f64 {
        use std::f64::consts::TAU;
        // The plant keeps azimuths within two turns: subtracting is much cheaper than `fmod`.
        let mut wrapped = azimuth_rad;
        if !(0.0..2.0 * TAU).contains(&wrapped) {
            wrapped = wrapped.rem_euclid(TAU);
        }
        if wrapped >= TAU {
            wrapped -= TAU;
        }
        let position = wrapped * (AZIMUTH_POINTS as f64 / TAU);
        let i = (position as usize).min(AZIMUTH_POINTS - 1);
        let fraction = position - i as f64;
        match (self.table.get(i), self.table.get(i + 1)) {
            (Some(a), Some(b)) => a + (b - a) * fraction,
            _ => 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(mean: MeanWind) -> WindSpec {
        WindSpec {
            mean,
            turbulence: None,
            gusts: None,
            shear_exponent: 0.1,
            tower_shadow: true,
        }
    }

    #[test]
    fn profile_interpolates_and_holds() {
        let points = vec![(0.0, 5.0), (100.0, 15.0)];
        let mean = MeanWind::Profile { points };
        assert_eq!(mean_wind(&mean, 0.0), 5.0);
        assert!((mean_wind(&mean, 50.0) - 10.0).abs() < 1e-12);
        assert_eq!(mean_wind(&mean, 1000.0), 15.0);
    }

    #[test]
    fn turbulence_has_the_declared_intensity() {
        let mut s = spec(MeanWind::Constant { speed_m_s: 10.0 });
        s.turbulence = Some(TurbulenceSpec {
            intensity: 0.12,
            length_scale_m: 600.0,
        });
        let series = WindSeries::generate(&s, 7, 0.01, 400_000);
        let n = series.hub_m_s.len() as f64;
        let mean = series.hub_m_s.iter().sum::<f64>() / n;
        let var = series
            .hub_m_s
            .iter()
            .map(|v| (v - mean).powi(2))
            .sum::<f64>()
            / n;
        let intensity = var.sqrt() / 10.0;
        // 4000 s is about 65 filter time constants: a 20 % band on σ is ample.
        assert!((intensity - 0.12).abs() < 0.024, "intensity {intensity}");
        assert!((mean - 10.0).abs() < 0.5, "mean {mean}");
    }

    #[test]
    fn gusts_peak_at_their_amplitude() {
        let mut s = spec(MeanWind::Constant { speed_m_s: 10.0 });
        s.gusts = Some(GustSpec {
            count: 1,
            amplitude_m_s: (4.0, 4.0),
            duration_s: (10.0, 10.0),
        });
        let series = WindSeries::generate(&s, 3, 0.01, 10_000);
        let peak = series.hub_m_s.iter().cloned().fold(f64::MIN, f64::max);
        assert!((peak - 14.0).abs() < 0.01, "peak {peak}");
    }

    #[test]
    fn blade_factor_shows_shear_and_tower_shadow() {
        let f = BladeWindFactor::new(&spec(MeanWind::Constant { speed_m_s: 10.0 }), 57.5, 87.0);
        let up = f.at(0.0);
        let horizontal = f.at(std::f64::consts::FRAC_PI_2);
        let down = f.at(std::f64::consts::PI);
        assert!(
            up > horizontal,
            "shear: blade up sees more wind ({up} vs {horizontal})"
        );
        assert!(
            down < horizontal - 0.02,
            "tower shadow: {down} vs {horizontal}"
        );
        assert!((horizontal - 1.0).abs() < 1e-9);
        assert!((f.at(std::f64::consts::TAU + 0.3) - f.at(0.3)).abs() < 1e-12);
    }
}
