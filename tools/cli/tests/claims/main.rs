//! The estimation core's claims (consistency, association, health, priors, …), measured on the
//! simulator.
//! Run with `--nocapture` to see the measured figures.

mod association;
mod consistency;
mod covariance_setting;
mod eval_json;
mod health;
mod linearisation_setting;
mod loop_closure;
mod priors;
