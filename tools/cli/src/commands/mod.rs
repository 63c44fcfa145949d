//! One module per `kalmap` subcommand.

pub mod bench;
pub mod bench_ekf;
pub mod bench_estimator;
pub mod bench_map;
pub mod bench_replay;
pub mod bench_victoria;
pub mod eval;
pub mod mode;
pub mod plot;
pub mod replay;
pub mod status;
