//! The 13 benchmark sensors (DESIGN.md §3): identities, units, noise levels, and the sampling
//! of the plant into measured values.

/// Number of benchmark sensors.
pub const SENSOR_COUNT: usize = 13;

/// Physical dimension of a signal, used to check units in scenario files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    /// Speed [m/s].
    Speed,
    /// Angular speed [rad/s].
    AngularSpeed,
    /// Angle [deg] (pitch).
    Angle,
    /// Torque [N·m].
    Torque,
    /// Power [W].
    Power,
    /// Dimensionless.
    Ratio,
    /// Time [s].
    Time,
    /// Frequency / rate [1/s], e.g. a natural frequency in rad/s.
    Frequency,
}

impl Dimension {
    /// The canonical unit, as written in files and outputs.
    pub fn unit(self) -> &'static str {
        match self {
            Self::Speed => "m/s",
            Self::AngularSpeed => "rad/s",
            Self::Angle => "deg",
            Self::Torque => "N*m",
            Self::Power => "W",
            Self::Ratio => "1",
            Self::Time => "s",
            Self::Frequency => "rad/s",
        }
    }
}

/// One of the 13 benchmark sensors. The discriminant is the index into sensor arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SensorId {
    /// Anemometer at hub height `v_hub,m` [m/s].
    WindSpeed = 0,
    /// Rotor speed, sensor 1 `ω_r,m1` [rad/s].
    RotorSpeed1,
    /// Rotor speed, sensor 2 `ω_r,m2` [rad/s].
    RotorSpeed2,
    /// Generator speed, sensor 1 `ω_g,m1` [rad/s].
    GeneratorSpeed1,
    /// Generator speed, sensor 2 `ω_g,m2` [rad/s].
    GeneratorSpeed2,
    /// Generator torque `τ_g,m` [N·m].
    GeneratorTorque,
    /// Generator power `P_g,m` [W].
    GeneratorPower,
    /// Blade 1 pitch, sensor 1 `β_1,m1` [deg].
    Pitch1Sensor1,
    /// Blade 1 pitch, sensor 2 `β_1,m2` [deg].
    Pitch1Sensor2,
    /// Blade 2 pitch, sensor 1 `β_2,m1` [deg].
    Pitch2Sensor1,
    /// Blade 2 pitch, sensor 2 `β_2,m2` [deg].
    Pitch2Sensor2,
    /// Blade 3 pitch, sensor 1 `β_3,m1` [deg].
    Pitch3Sensor1,
    /// Blade 3 pitch, sensor 2 `β_3,m2` [deg].
    Pitch3Sensor2,
}

impl SensorId {
    /// All sensors in index order.
    pub const ALL: [Self; SENSOR_COUNT] = [
        Self::WindSpeed,
        Self::RotorSpeed1,
        Self::RotorSpeed2,
        Self::GeneratorSpeed1,
        Self::GeneratorSpeed2,
        Self::GeneratorTorque,
        Self::GeneratorPower,
        Self::Pitch1Sensor1,
        Self::Pitch1Sensor2,
        Self::Pitch2Sensor1,
        Self::Pitch2Sensor2,
        Self::Pitch3Sensor1,
        Self::Pitch3Sensor2,
    ];

    /// Index into sensor arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name used in scenario files, outputs and CSV headers.
    pub fn name(self) -> &'static str {
        match self {
            Self::WindSpeed => "wind_speed",
            Self::RotorSpeed1 => "rotor_speed_m1",
            Self::RotorSpeed2 => "rotor_speed_m2",
            Self::GeneratorSpeed1 => "generator_speed_m1",
            Self::GeneratorSpeed2 => "generator_speed_m2",
            Self::GeneratorTorque => "generator_torque",
            Self::GeneratorPower => "generator_power",
            Self::Pitch1Sensor1 => "pitch1_m1",
            Self::Pitch1Sensor2 => "pitch1_m2",
            Self::Pitch2Sensor1 => "pitch2_m1",
            Self::Pitch2Sensor2 => "pitch2_m2",
            Self::Pitch3Sensor1 => "pitch3_m1",
            Self::Pitch3Sensor2 => "pitch3_m2",
        }
    }

    /// Looks a sensor up by its [`name`](Self::name).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Physical dimension of the reading.
    pub fn dimension(self) -> Dimension {
        match self {
            Self::WindSpeed => Dimension::Speed,
            Self::RotorSpeed1 | Self::RotorSpeed2 => Dimension::AngularSpeed,
            Self::GeneratorSpeed1 | Self::GeneratorSpeed2 => Dimension::AngularSpeed,
            Self::GeneratorTorque => Dimension::Torque,
            Self::GeneratorPower => Dimension::Power,
            _ => Dimension::Angle,
        }
    }

    /// Standard deviation of the benchmark's white measurement noise, in the sensor's unit
    /// (DESIGN.md §3: the original script's "sigma" values are variances).
    pub fn noise_std(self) -> f64 {
        match self {
            Self::WindSpeed => 0.5f64.sqrt(),
            Self::RotorSpeed1 | Self::RotorSpeed2 => 0.025f64.sqrt(),
            Self::GeneratorSpeed1 | Self::GeneratorSpeed2 => 0.05f64.sqrt(),
            Self::GeneratorTorque => 90.0f64.sqrt(),
            Self::GeneratorPower => 1000.0f64.sqrt(),
            _ => 0.2f64.sqrt(),
        }
    }

    /// The blade (1..=3) and sensor (1..=2) of a pitch sensor.
    pub fn pitch_blade_and_sensor(self) -> Option<(usize, usize)> {
        match self {
            Self::Pitch1Sensor1 => Some((1, 1)),
            Self::Pitch1Sensor2 => Some((1, 2)),
            Self::Pitch2Sensor1 => Some((2, 1)),
            Self::Pitch2Sensor2 => Some((2, 2)),
            Self::Pitch3Sensor1 => Some((3, 1)),
            Self::Pitch3Sensor2 => Some((3, 2)),
            _ => None,
        }
    }
}

/// White measurement noise, one seeded stream per sensor.
#[derive(Debug, Clone)]
pub struct SensorNoise {
    enabled: bool,
    streams: Vec<rand_chacha::ChaCha8Rng>,
}

impl SensorNoise {
    /// Noise for the run seeded with `seed`; all zeros when `enabled` is false.
    pub fn new(seed: u64, enabled: bool) -> Self {
        let streams = SensorId::ALL
            .iter()
            .map(|s| crate::rng::stream(seed, crate::rng::Stream::Sensor(s.index())))
            .collect();
        Self { enabled, streams }
    }

    /// Draws this tick's noise for every sensor.
    pub fn draw(&mut self) -> [f64; SENSOR_COUNT] {
        use rand_distr::Distribution as _;
        let mut out = [0.0; SENSOR_COUNT];
        if !self.enabled {
            return out;
        }
        for ((value, rng), sensor) in out.iter_mut().zip(&mut self.streams).zip(SensorId::ALL) {
            let z: f64 = rand_distr::StandardNormal.sample(rng);
            *value = sensor.noise_std() * z;
        }
        out
    }
}
