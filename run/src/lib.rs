//! One run's folder and console, shared by every command that runs something.
//!
//! - `files`: the run folder, files written whole or not at all, JSON, number formats.
//! - [`steps`]: `steps.csv`, one row per control step.
//! - [`Summary`]: `summary.json` of a swarm run, for its writer and every reader.
//! - [`console`]: logs and progress bars, on a terminal or in a log file.

#![warn(unreachable_pub)]

pub mod console;
mod files;
pub mod steps;
mod summary;

pub use files::{
    absolute, default_run_dir, percentile, print_json, read_json, thousands, write_json,
    write_whole,
};
pub use summary::{DroppedMessages, Records, RewardTotals, Summary};
