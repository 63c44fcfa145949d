//! One module per `kalmap` subcommand.

pub mod bench;
pub mod eval;
pub mod mode;
pub mod plot;
pub mod replay;
pub mod status;
