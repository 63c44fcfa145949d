//! One module per `kalmap` subcommand.

pub mod eval;
