//! One module per `kalmap` subcommand.

pub mod bench;
pub mod eval;
pub mod mode;
pub mod status;
