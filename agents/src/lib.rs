//! vavswarm's controllers and the arithmetic of its KPIs, as plain Rust: nothing here touches
//! the bus or the engine, so every algorithm can be read and tested on its own. Other crates
//! use what this root re-exports; the modules are the crate's own.
//!
//! - `schedule`: the building's own rule-based schedule (the baseline).
//! - `band`: the paper's logical → physical action (comfort policy → set points, safe band).
//! - `intake`: header checks and drop counts shared by every node.
//! - `zone`: the zone agent (sensors and commands in, state and actuation out).
//! - `controller`: the controller API, the schedule controller, the step collector.
//! - `kpi`: figures computed from zone temperatures and energy, step by step.
//! - `recorder`: the KPIs of a run from the step records that crossed the bus.
//! - `shadow`: shadow controllers' commands beside the commanding controller's, and how often
//!   they agree.
//! - `reward`: the paper's reward, R = −(L_T + L_H + L_E + L_S), for the learners, the MPC
//!   and every step record.
//! - `state`: the paper's normalised state.
//! - `learn`: what the learners share: MLP, hand-written gradients, Adam, replay ring,
//!   checkpoint files, one error type.
//! - `dqn`: the paper's deep Q-network (candle): joint action, replay, learner,
//!   checkpoints, and [`DqnController`].
//! - `pid`: the PID baseline, one loop per zone, time-proportioned comfort policy.
//! - `mpc`: the MPC baseline: a thermal model identified from the bus, a move-blocked
//!   search over the joint ON/OFF action against the DQN's loss.
//! - `maddpg`: the paper's MADDPG baseline (candle): one actor per zone, one centralised
//!   critic per zone, and [`MaddpgController`].
//! - `bench`: the agents' benchmarks (`vavswarm bench dqn`, `bench maddpg`).
//!
//! The paper's constants (°F/°C, the bands, working hours, the six zones) are
//! [`vavswarm_proto::paper`]'s.

#![warn(unreachable_pub)]

mod band;
pub mod bench;
mod controller;
mod dqn;
mod intake;
mod kpi;
mod learn;
mod maddpg;
mod mpc;
mod nan;
mod optimal_start;
mod pid;
mod recorder;
mod reward;
mod schedule;
mod shadow;
mod state;
mod zone;

pub use controller::{
    CompleteStep, Controller, PartialStep, ScheduleController, StepCollector, StepInputs,
    ZoneDecision, commands,
};
pub use dqn::agent::DqnStats;
pub use dqn::checkpoint as dqn_checkpoint;
pub use dqn::learner::{Learner as DqnLearner, LearnerConfig as DqnLearnerConfig, QHead};
pub use dqn::{DemonstrationConfig, DqnConfig, DqnController};
pub use intake::DropCounts;
pub use kpi::{SpreadFigures, ZoneSpread};
pub use learn::LearnError;
pub use learn::gradient::TdLoss;
pub use maddpg::agent::MaddpgStats;
pub use maddpg::checkpoint as maddpg_checkpoint;
pub use maddpg::learner::{MaddpgLearner, UpdateLosses};
pub use maddpg::{MaddpgConfig, MaddpgController, RewardSplit};
pub use mpc::{
    DEFAULT_IDENTIFICATION_DAYS as MPC_DEFAULT_IDENTIFICATION_DAYS, EnergyTerms, Features,
    IdentificationReport, MODEL_FILE as MPC_MODEL_FILE, MpcConfig, MpcController, MpcError,
    MpcStats, PredictionErrors, ThermalModel,
};
pub use optimal_start::{OptimalStartConfig, OptimalStartController};
pub use pid::{PidConfig, PidController, PidStats};
pub use recorder::{BandKpis, EnergyKpis, EpisodeKpis, KpiConfig, KpiSummary, Kpis, saving_pct};
pub use reward::{ComfortLoss, RecordReward, RewardConfig, RewardTerms};
pub use schedule::{BandF, BuildingSchedule};
pub use shadow::{AGREE_C, ShadowAgreement, ShadowLog, ShadowRow, agrees};
pub use zone::{ZoneAgent, ZoneAgentConfig, ZoneCounters};
