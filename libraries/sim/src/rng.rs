//! Independent, reproducible random streams from one seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Which part of the simulation draws from a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Initial-pose perturbation and odometry noise (the robot process).
    Robot = 1,
    /// Measurement noise (the sensor process).
    Sensor = 2,
    /// Prior means drawn around the true landmarks.
    Priors = 3,
    /// Map means drawn around the true landmarks.
    Map = 4,
}

/// The generator for `stream` under `seed`: same seed, same numbers, in any process.
pub fn stream_rng(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}
