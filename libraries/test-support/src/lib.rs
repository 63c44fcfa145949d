//! What every multi-process test shares (a dev-dependency only): a domain of its own
//! ([`TestDomain`]), children killed and reaped when dropped ([`Proc`]), the one way to find
//! the binaries cargo built ([`bin`]), `kalmap eval --json` run as a user runs it
//! ([`eval_json`]), waits with deadlines, and one test group at a time.

mod domain;
mod process;

pub use domain::TestDomain;
pub use process::{Proc, bin, eval_json, exclusive, wait_until};
