//! The paper's deep Q-network (Wang et al. 2023), as plain Rust on candle: no transport, no
//! engine, no I/O beyond checkpoint files. It is built from the shared learning parts of
//! [`crate::learn`] (MLP, gradients, Adam, replay ring, checkpoint files) and the paper's
//! reward ([`crate::reward`]). Read the files in this order:
//!
//! - [`action`]: the joint action (2^n for n zones), bit i = comfort policy of zone i.
//! - [`state`]: the normalised state (outdoor dry-bulb, working hours, zone temperatures,
//!   zone comfort policies: 14 values for six zones).
//! - [`replay`]: the uniform replay buffer of transitions, with the target network's kept
//!   values.
//! - [`learner`]: ε-greedy action selection, the TD target, the target network.
//! - [`checkpoint`]: save and resume a learner (safetensors + JSON).
//! - [`agent`]: [`agent::DqnController`], the learner as a
//!   [`Controller`](crate::controller::Controller).
//!
//! Threads: the network is small, and candle's CPU matmul splits work over rayon threads,
//! which costs more than it saves here. Run DQN nodes with `RAYON_NUM_THREADS=1` (candle
//! reads that variable; the code cannot set it without `unsafe`).

pub use agent::{DemonstrationConfig, DqnConfig, DqnController};

pub(crate) mod action;
pub(crate) mod agent;
pub mod checkpoint;
pub(crate) mod learner;
pub(crate) mod replay;

pub(crate) use crate::learn::{LearnError, Result};
