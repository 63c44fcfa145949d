//! `kalmap-estimator`: the EKF as a process in the kalmap group.

mod process;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    kalmap_node::logging::init("info");
    let args = process::Args::parse();
    match process::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            ExitCode::FAILURE
        }
    }
}
