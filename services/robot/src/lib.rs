//! The simulated robot and range-bearing sensor used by `kalmap-robot`, `kalmap-sensor` and
//! `kalmap eval`. Seeded (ChaCha8) and deterministic; the robot and the sensor draw noise from
//! separate streams derived from one seed, so each process can reproduce its part alone.

pub mod filter_source;
pub mod pacing;
pub mod resume;
pub mod sim;
