//! The agents' benchmarks, apart from the product's modules: each times one part of a
//! controller against a baseline measured in the same run, so the figure is a ratio that
//! background load cancels out of. `vavswarm bench dqn` and `vavswarm bench maddpg` print
//! them; `cargo run --release -p vavswarm-agents --example mpc_decision_time` times the MPC.

mod dqn;
mod maddpg;
mod mpc;

pub use dqn::{DqnTimings, measure as dqn};
pub use maddpg::{MaddpgTimings, measure as maddpg};
pub use mpc::{MpcDecisionTimings, measure as mpc_decision};
