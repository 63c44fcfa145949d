//! Readers for recorded range-bearing landmark datasets, producing the estimator's time-ordered
//! [`kalmap_ekf::Input`]s plus what a run is scored against.
//!
//! * [`mrclam`]: UTIAS MRCLAM (Leung et al., IJRR 2011), indoor differential-drive robots.
//! * [`victoria_park`]: ACFR Victoria Park (Guivant & Nebot), a car with speed + steering
//!   controls and laser tree detections, GPS for scoring.
//!
//! Every reader refuses a malformed line with an error naming the file, the line and the
//! reason; a run never uses part of a file.

pub mod error;
pub mod interp;
pub mod mrclam;
pub mod stamp;
pub mod text;
pub mod victoria_park;

pub use error::DatasetError;
