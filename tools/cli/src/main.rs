//! `kalmap`: the operator tool.

mod commands;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// kalmap operator tool: evaluate the estimator, switch its mode, inspect a running group.
#[derive(Debug, Parser)]
#[command(name = "kalmap", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once per process: the size of the largest variant costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
enum Command {
    /// Run the filter in-process over a dataset and score it against ground truth.
    Eval(commands::eval::EvalArgs),
    /// Switch the running estimator's mode (exit 0 when accepted).
    Mode(commands::mode::ModeArgs),
    /// Show the nodes, topic rates and estimator state of a running group.
    Status(commands::status::StatusArgs),
    /// Benchmarks that print figures (the pipeline through real processes).
    Bench(commands::bench::BenchArgs),
    /// Republish a recording's inputs into a running group.
    Replay(commands::replay::ReplayArgs),
    /// Draw an SVG figure (map, or NEES/NIS) from a recording.
    Plot(commands::plot::PlotArgs),
}

fn main() -> std::process::ExitCode {
    kalmap_node::logging::init("warn");
    let result: Result<std::process::ExitCode> = match Cli::parse().command {
        Command::Eval(args) => {
            commands::eval::execute(args).map(|()| std::process::ExitCode::SUCCESS)
        }
        Command::Mode(args) => commands::mode::execute(args),
        Command::Status(args) => {
            commands::status::execute(args).map(|()| std::process::ExitCode::SUCCESS)
        }
        Command::Bench(args) => {
            commands::bench::execute(args).map(|()| std::process::ExitCode::SUCCESS)
        }
        Command::Replay(args) => {
            commands::replay::execute(args).map(|()| std::process::ExitCode::SUCCESS)
        }
        Command::Plot(args) => {
            commands::plot::execute(args).map(|()| std::process::ExitCode::SUCCESS)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("kalmap: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
