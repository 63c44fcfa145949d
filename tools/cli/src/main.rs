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

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the filter in-process over a dataset and score it against ground truth.
    Eval(commands::eval::EvalArgs),
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Eval(args) => commands::eval::execute(args),
    }
}
