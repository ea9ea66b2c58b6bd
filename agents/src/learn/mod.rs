//! Learning code that belongs to no single algorithm: the DQN ([`crate::dqn`]) and MADDPG
//! ([`crate::maddpg`]) are both built from these parts, each keeping only what is its own.
//!
//! - [`network`]: the MLP (ReLU between layers, seeded PyTorch-style initialisation);
//! - [`gradient`]: its forward pass and hand-written backward passes (the TD loss's, a dense
//!   one for any output gradient, an input gradient), checked against candle's autograd;
//! - [`adam`]: Adam as in-place updates, with moments a checkpoint can hold;
//! - [`schedule`]: linear schedules (ε, the learning rate) and TD targets;
//! - [`replay`]: the ring of a replay buffer (slots, flags, seeded uniform sampling) and its
//!   flat row storage;
//! - [`checkpoint`]: what every checkpoint shares (its versioned JSON metadata, RNG
//!   positions, tensor files, I/O errors naming the file).
//!
//! One error type, [`LearnError`], for all of it and for both algorithms.

pub(crate) mod adam;
pub(crate) mod checkpoint;
pub(crate) mod gradient;
pub(crate) mod network;
pub(crate) mod replay;
pub(crate) mod schedule;

// The paper's hyper-parameter table where both learners have the same parameter, so the
// DQN's and MADDPG's rows of the comparison differ in the algorithm only.
/// γ, discount factor.
pub(crate) const DEFAULT_GAMMA: f64 = 0.9;
/// ε of ε-greedy exploration (at the start and, without decay, throughout).
pub(crate) const DEFAULT_EPSILON: f64 = 0.1;
/// Transitions in the buffer before the first gradient step (the paper's "minimal size").
pub(crate) const DEFAULT_LEARNING_STARTS: usize = 200;
/// Transitions per gradient step.
pub(crate) const DEFAULT_BATCH_SIZE: usize = 128;

/// What can go wrong in the learning code (DQN and MADDPG).
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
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

/// The result type of the learning code.
pub(crate) type Result<T> = std::result::Result<T, LearnError>;
