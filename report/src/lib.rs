//! The project's figures, each written twice into a folder as `<stem>.png` and `<stem>.svg`.
//!
//! Plain data in, files out; this crate knows nothing of the bus:
//! - [`epochs::draw`]: energy saving, comfort violations and reward over training epochs;
//! - [`week::draw`]: one week of a run (outdoor, zone temperatures, comfort policy, energy,
//!   reward), with [`week::from_steps_csv`] to read a run's `steps.csv`;
//! - [`floor::draw`]: the floor plan, each zone coloured by its mean temperature;
//! - [`compare::draw`]: energy saving and violations per controller;
//! - [`pareto::draw`]: a trade-off scatter (e.g. saving against violation), each series'
//!   Pareto front marked;
//! - [`sweep::draw`]: figures over one parameter, a panel each, a line per series.
//!
//! Text is drawn with DejaVu Sans, shipped in `fonts/` and compiled in, so no system font
//! library is used. Temperatures come in °C and are shown in °F, the paper's unit.
//!
//! `examples/` holds the epochs, floor and compare figures as the tests draw them (the week
//! figure is too large to ship); `VAVSWARM_REPORT_KEEP=<folder> cargo test -p
//! vavswarm-report` keeps every figure the tests draw in that folder.

mod canvas;
pub mod compare;
pub mod epochs;
pub mod floor;
pub mod pareto;
pub mod sweep;
pub mod week;

use std::path::PathBuf;

pub use week::{WeekSeries, mean_temperatures};

/// What went wrong making a figure; every message names the file it concerns.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The output folder could not be made.
    #[error("cannot create folder {path}: {source}")]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An input file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A CSV file has a missing column or a value that is not a number.
    #[error("{path} line {line}, column {column}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: usize,
        /// The column's header name.
        column: String,
        /// What is wrong.
        message: String,
    },
    /// A request that cannot be met, e.g. a week with no rows in a file.
    #[error("{path}: {message}")]
    Invalid {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The data handed to a `draw` function cannot make the figure.
    #[error("cannot draw {path}: {message}")]
    Input {
        /// The figure, as `<dir>/<stem>.{png,svg}`.
        path: PathBuf,
        /// What is wrong with the data.
        message: String,
    },
    /// The drawing backend failed, e.g. the file could not be written.
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The file being written.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
}

/// Result of this crate.
pub type Result<T, E = ReportError> = std::result::Result<T, E>;

/// The two files one figure was written to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    /// `<dir>/<stem>.png`
    pub png: PathBuf,
    /// `<dir>/<stem>.svg`
    pub svg: PathBuf,
}
