//! One run's folder and console, shared by every command that runs something.
//!
//! - `files`: the run folder, files written whole or not at all, JSON, number formats.
//! - [`steps`]: `steps.csv`, one row per control step.
//! - [`Summary`] and [`SimulateSummary`]: `summary.json`, one versioned file for both kinds of
//!   run ([`RunSummary`]), for its writers and every reader.
//! - [`PlantReport`] and [`ControllerReport`]: `plant.json` and `controller.json`.
//! - [`console`]: logs and progress bars, on a terminal or in a log file.

#![warn(unreachable_pub)]

pub mod console;
mod files;
mod reports;
pub mod steps;
mod summary;

pub use files::{
    absolute, default_run_dir, percentile, print_json, read_json, thousands, write_json,
    write_whole,
};
pub use reports::{ControllerReport, PlantReport, Quantiles};
pub use summary::{
    Control, DroppedMessages, EnergyMj, Records, RewardTotals, RunSummary, SUMMARY_VERSION,
    SimulateSummary, Summary, ZoneFigure,
};
