//! vavswarm's controllers and the arithmetic of its KPIs, as plain Rust: nothing here touches
//! the bus or the engine, so every algorithm can be read and tested on its own.
//!
//! - [`schedule`]: the building's own rule-based schedule (the baseline).
//! - [`band`]: the paper's logical → physical action (comfort policy → set points, safe band).
//! - [`intake`]: header checks and drop counts shared by every node.
//! - [`zone`]: the zone agent (sensors and commands in, state and actuation out).
//! - [`controller`]: the controller API, the schedule controller, the step collector.
//! - [`kpi`]: figures computed from zone temperatures and energy, step by step.
//! - [`recorder`]: the KPIs of a run from the step records that crossed the bus.
//! - [`dqn`]: the paper's deep Q-network (candle): reward, state, joint action, replay, learner,
//!   checkpoints, and `DqnController`.
//! - [`pid`]: the PID baseline, one loop per zone, time-proportioned comfort policy.
//! - [`mpc`]: the MPC baseline: a thermal model identified from the bus, a move-blocked
//!   search over the joint ON/OFF action against the DQN's loss.
//! - [`maddpg`]: the paper's MADDPG baseline (candle): one actor per zone, one centralised
//!   critic per zone, and `MaddpgController`.

pub mod band;
pub mod controller;
pub mod dqn;
pub mod intake;
pub mod kpi;
pub mod maddpg;
pub mod mpc;
pub mod pid;
pub mod recorder;
pub mod schedule;
pub mod zone;
