//! Seeded random streams: one independent ChaCha8 stream per consumer, so that adding a consumer
//! or changing how many numbers one draws never shifts another's sequence.

use rand::SeedableRng as _;
use rand_chacha::ChaCha8Rng;

/// The consumers of random numbers in a run; the discriminant is the ChaCha stream number
/// (sensors use `SENSOR_BASE + sensor index`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Turbulence white noise.
    Turbulence,
    /// Gust times, amplitudes and durations.
    Gusts,
    /// Uniform measurement disturbances of thesis section 7.3.1.
    ThesisOutputDisturbance,
    /// Uniform state disturbances of thesis section 7.4.
    ThesisStateDisturbance,
    /// Brownian increments of the stochastic drive train.
    Brownian,
    /// Measurement noise of one sensor (index 0..13).
    Sensor(usize),
}

impl Stream {
    fn number(self) -> u64 {
        match self {
            Self::Turbulence => 1,
            Self::Gusts => 2,
            Self::ThesisOutputDisturbance => 3,
            Self::ThesisStateDisturbance => 4,
            Self::Brownian => 5,
            Self::Sensor(i) => 100 + i as u64,
        }
    }
}

/// The random stream `stream` of the run seeded with `seed`.
pub fn stream(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream.number());
    rng
}
