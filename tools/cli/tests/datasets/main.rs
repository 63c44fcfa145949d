//! kalmap on the real data in `data/`: reader counts, measured accuracy bounds, and (ignored,
//! run with `--ignored --nocapture`) the ablation table of the report.

mod ablation;
mod common;
mod config_file;
mod hidden_barcodes;
mod perturbation;
mod range_distortion;
mod real_data;
mod victoria;
