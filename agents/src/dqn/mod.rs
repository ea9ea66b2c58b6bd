//! The paper's deep Q-network (Wang et al. 2023), as plain Rust on candle: no transport, no
//! engine, no I/O beyond checkpoint files. Read the files in this order:
//!
//! - [`reward`]: R = −(L_T + L_H + L_E + L_S), one pure function per term of the paper.
//! - [`action`]: the joint action (2^n for n zones), bit i = comfort policy of zone i.
//! - [`state`]: the normalised state (outdoor dry-bulb, working hours, zone temperatures,
//!   zone comfort policies: 14 values for six zones).
//! - [`replay`]: the uniform replay buffer with seeded sampling.
//! - [`network`]: the MLP Q-network and its seeded initialisation.
//! - [`gradient`]: the TD loss's gradient by hand (only the taken action's Q has one).
//! - [`adam`]: Adam, as in-place updates of each variable.
//! - [`learner`]: ε-greedy action selection, the TD target, the target network.
//! - [`checkpoint`]: save and resume a learner (safetensors + JSON).
//! - [`agent`]: [`agent::DqnController`], the learner as a
//!   [`Controller`](crate::controller::Controller).
//!
//! Threads: the network is small, and candle's CPU matmul splits work over rayon threads,
//! which costs more than it saves here. Run DQN nodes with `RAYON_NUM_THREADS=1` (candle
//! reads that variable; the code cannot set it without `unsafe`).

#![warn(missing_docs)]

pub use agent::{DqnConfig, DqnController};

pub mod action;
pub mod adam;
pub mod agent;
pub mod bench;
pub mod checkpoint;
pub mod gradient;
pub mod learner;
pub mod network;
pub mod replay;
pub mod reward;
pub mod state;

/// What can go wrong in the DQN code.
#[derive(Debug, thiserror::Error)]
pub enum DqnError {
    /// A tensor operation failed (shapes, dtypes, a safetensors file that does not match).
    #[error("tensor: {0}")]
    Candle(#[from] candle_core::Error),
    /// A checkpoint file could not be read or written.
    #[error("checkpoint {path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A checkpoint's JSON could not be read or written.
    #[error("checkpoint JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A configuration value is out of its range.
    #[error("bad configuration: {0}")]
    Config(String),
    /// An input that cannot be used (wrong length, a NaN reading, an action out of range).
    #[error("bad input: {0}")]
    Input(String),
}

/// The result type of the DQN code.
pub type Result<T> = std::result::Result<T, DqnError>;
