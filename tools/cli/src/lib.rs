//! The operator tool's library: runs over simulated scenarios, simulated inputs and file
//! formats, shared by the `kalmap` binary and the tests.

pub mod dataset;
pub mod hidden_ids;
pub mod nees;
pub mod sim_eval;
pub mod sim_inputs;
pub mod tum;
