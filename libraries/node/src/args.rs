//! The flags every process of the group and the operator tools share, one declaration each
//! (flag, environment variable, default): put one in an `Args` struct with
//! `#[command(flatten)]`, where its help stands. A program whose help says more of it
//! replaces the help with `#[command(mut_arg("domain", |a| a.help("…")))]`.

use std::path::PathBuf;

/// `--domain` (or `KALMAP_DOMAIN`), default `kalmap`: the iceoryx2 prefix and root path.
#[derive(Debug, Clone, clap::Args)]
pub struct Domain {
    /// Isolation domain (iceoryx2 prefix and root path) shared by the process group.
    #[arg(
        id = "domain",
        long = "domain",
        value_name = "DOMAIN",
        env = kalmap_protocol::DOMAIN_ENV,
        default_value = kalmap_protocol::DEFAULT_DOMAIN
    )]
    pub name: String,
}

/// `--dataset`, default `sim:loop`: the world of the run.
#[derive(Debug, Clone, clap::Args)]
pub struct Dataset {
    /// The world: `sim:<scenario>`, `sim:<file.toml>`, or a recorded dataset,
    /// `mrclam:<DatasetN dir>` (with `--robot`) or `victoria-park:<dir>`.
    #[arg(
        id = "dataset",
        long = "dataset",
        value_name = "DATASET",
        default_value = DEFAULT_DATASET
    )]
    pub spec: String,
}

/// The world a program runs in when `--dataset` is not given.
pub const DEFAULT_DATASET: &str = "sim:loop";

/// `--dataset-config FILE.toml`: a recorded dataset's configuration file.
#[derive(Debug, Clone, clap::Args)]
pub struct DatasetConfig {
    /// A recorded dataset's configuration file, as `kalmap eval --dataset-config` reads it.
    #[arg(
        id = "dataset_config",
        long = "dataset-config",
        value_name = "FILE.toml"
    )]
    pub path: Option<PathBuf>,
}
