//! The estimation core's tests, in one binary (one link step; nalgebra's layout).

mod association;
mod batch;
mod clutter_association;
mod common;
mod compressed;
mod dense_reference;
mod iterated;
mod jacobians;
mod long_run;
mod merge;
mod modes;
mod odometry_scale;
mod reacquire;
mod recovery;
mod robust_loss;
mod snapshot;
mod tally;
