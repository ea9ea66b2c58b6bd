//! Checkpoints: a learner saved to a folder and resumed from it.
//!
//! - `online.safetensors`, `target.safetensors`: the two networks (candle `VarMap` save/load,
//!   names `layer{i}.weight` / `layer{i}.bias`);
//! - `adam.safetensors`: Adam's moments (`m.<name>`, `v.<name>`);
//! - `replay.safetensors`: the replay buffer's transitions, oldest first (`states`,
//!   `next_states`, `actions`, `rewards`, `flags` = terminal + 2·truncated): checkpoints
//!   keep the replay buffer (`crate::learn::checkpoint` says why). A checkpoint without it
//!   resumes with an empty buffer;
//! - `learner.json`: [`CheckpointMeta`], the configuration, the counters (gradient steps,
//!   exploring actions, Adam's step), ε and the RNG positions, written last.

use std::path::Path;

use candle_core::Var;
use serde::{Deserialize, Serialize};

use super::learner::{Counters, Learner, LearnerConfig};
use crate::learn::checkpoint::{
    self as common, Meta, create_dir, load_named, rng_position, save_named, write_meta,
};
use crate::learn::{LearnError, Result};

/// Version of the checkpoint layout.
pub const FORMAT_VERSION: u32 = 1;
/// The JSON file's name.
pub const META_FILE: &str = "learner.json";
/// The online network's file.
pub const ONLINE_FILE: &str = "online.safetensors";
/// The target network's file.
pub const TARGET_FILE: &str = "target.safetensors";
/// Adam's moments' file.
pub const ADAM_FILE: &str = "adam.safetensors";
/// The replay buffer's file.
pub const REPLAY_FILE: &str = "replay.safetensors";

/// What `learner.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// The learner's configuration.
    pub config: LearnerConfig,
    /// Zones (0 for a learner of other sizes).
    pub zones: usize,
    /// Network layer sizes, input to output.
    pub sizes: Vec<usize>,
    /// Gradient steps done.
    pub updates: u64,
    /// Exploring actions chosen.
    pub explore_steps: u64,
    /// Actions a demonstrator chose (0 in checkpoints written before demonstrations).
    #[serde(default)]
    pub demonstrated: u64,
    /// Adam's step count.
    pub adam_step: u64,
    /// ε when saved (for the record; it follows from the counters).
    pub epsilon: f64,
    /// Position of the exploration RNG (a u128 as text).
    pub explore_rng_pos: String,
    /// Position of the replay-sampling RNG (a u128 as text).
    pub replay_rng_pos: String,
}

impl Meta for CheckpointMeta {
    const FILE: &'static str = META_FILE;
    const VERSION: u32 = FORMAT_VERSION;
    fn format_version(&self) -> u32 {
        self.format_version
    }
}

/// Adam's moments by name (`m.<name>`, `v.<name>`), in the online network's variable order.
fn moments(learner: &Learner) -> Vec<(String, Var)> {
    let (m, v, _) = learner.adam_parts();
    let mut moments = Vec::new();
    for (((name, _), m), v) in learner.online().named_vars().iter().zip(m).zip(v) {
        moments.push((format!("m.{name}"), m.clone()));
        moments.push((format!("v.{name}"), v.clone()));
    }
    moments
}

/// Saves `learner` into folder `dir` (created if missing), overwriting an older checkpoint.
pub fn save(learner: &Learner, dir: &Path) -> Result<()> {
    create_dir(dir)?;
    learner.online().varmap().save(dir.join(ONLINE_FILE))?;
    learner.target().varmap().save(dir.join(TARGET_FILE))?;
    save_named(&moments(learner), &dir.join(ADAM_FILE))?;
    learner.replay().save(&dir.join(REPLAY_FILE))?;
    let (explore_pos, replay_pos) = learner.rng_positions();
    let (_, _, adam_step) = learner.adam_parts();
    write_meta(
        dir,
        &CheckpointMeta {
            format_version: FORMAT_VERSION,
            config: learner.config().clone(),
            zones: learner.zones(),
            sizes: learner.online().sizes().to_vec(),
            updates: learner.updates(),
            explore_steps: learner.explore_steps(),
            demonstrated: learner.demonstrated(),
            adam_step,
            epsilon: learner.epsilon(),
            explore_rng_pos: explore_pos.to_string(),
            replay_rng_pos: replay_pos.to_string(),
        },
    )
}

/// Reads a checkpoint's `learner.json`.
pub fn read_meta(dir: &Path) -> Result<CheckpointMeta> {
    common::read_meta(dir)
}

/// A learner resumed from the checkpoint in folder `dir`.
pub fn load(dir: &Path) -> Result<Learner> {
    let meta = read_meta(dir)?;
    let (Some(&state_dim), Some(&actions)) = (meta.sizes.first(), meta.sizes.last()) else {
        return Err(LearnError::Config("checkpoint has no layer sizes".into()));
    };
    let mut learner = if meta.zones > 0 {
        Learner::new(meta.config.clone(), meta.zones)?
    } else {
        Learner::with_sizes(meta.config.clone(), state_dim, actions)?
    };
    if learner.online().sizes() != meta.sizes {
        return Err(LearnError::Config(
            "checkpoint sizes do not match its config".into(),
        ));
    }
    let (explore_pos, replay_pos) = (
        rng_position(&meta.explore_rng_pos)?,
        rng_position(&meta.replay_rng_pos)?,
    );
    let moments = moments(&learner);
    {
        let (online, target) = learner.networks_mut();
        online.varmap_mut().load(dir.join(ONLINE_FILE))?;
        target.varmap_mut().load(dir.join(TARGET_FILE))?;
    }
    load_named(dir, ADAM_FILE, &moments)?;
    let replay = dir.join(REPLAY_FILE);
    if replay.exists() {
        learner.replay_mut().load(&replay, REPLAY_FILE)?;
    }
    learner.restore_counters(Counters {
        updates: meta.updates,
        explore_steps: meta.explore_steps,
        demonstrated: meta.demonstrated,
        adam_step: meta.adam_step,
    });
    learner.set_rng_positions(explore_pos, replay_pos);
    Ok(learner)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dqn::replay::Transition;

    fn small_config() -> LearnerConfig {
        LearnerConfig {
            hidden: vec![16],
            learning_starts: 4,
            batch_size: 8,
            seed: 11,
            ..LearnerConfig::default()
        }
    }

    fn feed(learner: &mut Learner, n: usize) {
        for k in 0..n {
            let s: Vec<f32> = (0..14).map(|j| ((k * 7 + j) % 10) as f32 / 10.0).collect();
            let t = Transition {
                state: s.clone(),
                action: k % 64,
                reward: -((k % 5) as f32),
                next_state: s.iter().rev().copied().collect(),
                terminal: false,
                truncated: false,
            };
            learner.observe(&t).unwrap();
        }
    }

    #[test]
    fn save_and_resume_give_the_same_q_values_and_training() {
        let mut a = Learner::new(small_config(), 6).unwrap();
        feed(&mut a, 40);
        for _ in 0..10 {
            a.train_step().unwrap().unwrap();
        }
        let dir = tempfile::tempdir().unwrap();
        save(&a, dir.path()).unwrap();
        let mut b = load(dir.path()).unwrap();
        let probe = vec![0.3f32; 14];
        assert_eq!(a.q_values(&probe).unwrap(), b.q_values(&probe).unwrap());
        assert_eq!(
            a.target().flat_weights().unwrap(),
            b.target().flat_weights().unwrap()
        );
        assert_eq!(b.updates(), 10);
        assert_eq!(b.replay().len(), 40);
        for age in [0, 17, 39] {
            assert_eq!(b.replay().recent(age), a.replay().recent(age));
        }
        assert_eq!(read_meta(dir.path()).unwrap().config, small_config());

        // Same replay contents and RNG positions: the next steps agree too.
        let mut a2 = load(dir.path()).unwrap();
        for _ in 0..3 {
            assert_eq!(a2.train_step().unwrap(), b.train_step().unwrap());
        }
        assert_eq!(
            a2.online().flat_weights().unwrap(),
            b.online().flat_weights().unwrap()
        );
    }

    #[test]
    fn missing_or_mismatched_checkpoints_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        assert!(load(dir.path()).is_err());
        let a = Learner::new(small_config(), 6).unwrap();
        save(&a, dir.path()).unwrap();
        // A different network in the weight files.
        let other = Learner::new(
            LearnerConfig {
                hidden: vec![8],
                ..small_config()
            },
            6,
        )
        .unwrap();
        other
            .online()
            .varmap()
            .save(dir.path().join(ONLINE_FILE))
            .unwrap();
        assert!(load(dir.path()).is_err());
    }
}
