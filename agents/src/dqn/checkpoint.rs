//! Checkpoints: a learner saved to a folder and resumed from it.
//!
//! - `online.safetensors`, `target.safetensors`: the two networks (candle `VarMap` save/load,
//!   names `layer{i}.weight` / `layer{i}.bias`);
//! - `adam.safetensors`: Adam's moments (`m.<name>`, `v.<name>`);
//! - `learner.json`: [`CheckpointMeta`], the configuration, the counters (gradient steps,
//!   exploring actions, Adam's step), ε and the RNG positions, written last.
//!
//! - `replay.safetensors`: the replay buffer's transitions, oldest first (`states`,
//!   `next_states`, `actions`, `rewards`, `flags` = terminal + 2·truncated), so training
//!   resumed in the next epoch's run samples the memory the last one ended with. A
//!   checkpoint without it resumes with an empty buffer.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use super::learner::{Learner, LearnerConfig};
use super::replay::{ReplayBuffer, Transition};
use super::{DqnError, Result};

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
    /// Adam's step count.
    pub adam_step: u64,
    /// ε when saved (for the record; it follows from the counters).
    pub epsilon: f64,
    /// Position of the exploration RNG (a u128 as text).
    pub explore_rng_pos: String,
    /// Position of the replay-sampling RNG (a u128 as text).
    pub replay_rng_pos: String,
}

/// Turns an I/O error on `path` into a [`DqnError::Io`].
pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> DqnError + '_ {
    move |source| DqnError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Saves `learner` into folder `dir` (created if missing), overwriting an older checkpoint.
pub fn save(learner: &Learner, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    learner.online().varmap().save(dir.join(ONLINE_FILE))?;
    learner.target().varmap().save(dir.join(TARGET_FILE))?;
    let (m, v, adam_step) = learner.adam_parts();
    let mut moments: HashMap<String, Tensor> = HashMap::new();
    for (((name, _), m), v) in learner.online().named_vars().iter().zip(m).zip(v) {
        moments.insert(format!("m.{name}"), m.as_tensor().clone());
        moments.insert(format!("v.{name}"), v.as_tensor().clone());
    }
    candle_core::safetensors::save(&moments, dir.join(ADAM_FILE))?;
    save_replay(learner.replay(), &dir.join(REPLAY_FILE))?;
    let (explore_pos, replay_pos) = learner.rng_positions();
    let meta = CheckpointMeta {
        format_version: FORMAT_VERSION,
        config: learner.config().clone(),
        zones: learner.zones(),
        sizes: learner.online().sizes().to_vec(),
        updates: learner.updates(),
        explore_steps: learner.explore_steps(),
        adam_step,
        epsilon: learner.epsilon(),
        explore_rng_pos: explore_pos.to_string(),
        replay_rng_pos: replay_pos.to_string(),
    };
    let path = dir.join(META_FILE);
    let json = serde_json::to_string_pretty(&meta)?;
    std::fs::write(&path, json).map_err(io_err(&path))?;
    Ok(())
}

/// The buffer's transitions, oldest first, as the tensors of [`REPLAY_FILE`].
fn save_replay(replay: &ReplayBuffer, path: &Path) -> Result<()> {
    let (mut states, mut next_states, mut actions, mut rewards, mut flags) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for age in (0..replay.len()).rev() {
        let Some(t) = replay.recent(age) else {
            continue;
        };
        states.extend_from_slice(&t.state);
        next_states.extend_from_slice(&t.next_state);
        actions.push(t.action as u32);
        rewards.push(t.reward);
        flags.push(u8::from(t.terminal) + 2 * u8::from(t.truncated));
    }
    let rows = actions.len();
    let dim = replay.dim();
    let device = Device::Cpu;
    let tensors: HashMap<String, Tensor> = [
        ("states", Tensor::from_vec(states, (rows, dim), &device)?),
        (
            "next_states",
            Tensor::from_vec(next_states, (rows, dim), &device)?,
        ),
        ("actions", Tensor::from_vec(actions, rows, &device)?),
        ("rewards", Tensor::from_vec(rewards, rows, &device)?),
        ("flags", Tensor::from_vec(flags, rows, &device)?),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    candle_core::safetensors::save(&tensors, path)?;
    Ok(())
}

/// Pushes the transitions of a [`REPLAY_FILE`] into `replay`, oldest first.
fn load_replay(replay: &mut ReplayBuffer, path: &Path) -> Result<()> {
    let tensors = candle_core::safetensors::load(path, &Device::Cpu)?;
    let get = |name: &str| {
        tensors
            .get(name)
            .ok_or_else(|| DqnError::Config(format!("{REPLAY_FILE} has no {name}")))
    };
    let states = get("states")?.to_vec2::<f32>()?;
    let next_states = get("next_states")?.to_vec2::<f32>()?;
    let actions = get("actions")?.to_vec1::<u32>()?;
    let rewards = get("rewards")?.to_vec1::<f32>()?;
    let flags = get("flags")?.to_vec1::<u8>()?;
    let rows = actions.len();
    if [states.len(), next_states.len(), rewards.len(), flags.len()] != [rows; 4] {
        return Err(DqnError::Config(format!(
            "{REPLAY_FILE}: its tensors have different lengths"
        )));
    }
    for i in 0..rows {
        replay.push(&Transition {
            state: states[i].clone(),
            action: actions[i] as usize,
            reward: rewards[i],
            next_state: next_states[i].clone(),
            terminal: flags[i] & 1 != 0,
            truncated: flags[i] & 2 != 0,
        })?;
    }
    Ok(())
}

/// Reads a checkpoint's `learner.json`.
pub fn read_meta(dir: &Path) -> Result<CheckpointMeta> {
    let path = dir.join(META_FILE);
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    let meta: CheckpointMeta = serde_json::from_str(&text)?;
    if meta.format_version != FORMAT_VERSION {
        return Err(DqnError::Config(format!(
            "checkpoint format {} (this build reads {FORMAT_VERSION})",
            meta.format_version
        )));
    }
    Ok(meta)
}

/// A learner resumed from the checkpoint in folder `dir`.
pub fn load(dir: &Path) -> Result<Learner> {
    let meta = read_meta(dir)?;
    let (Some(&state_dim), Some(&actions)) = (meta.sizes.first(), meta.sizes.last()) else {
        return Err(DqnError::Config("checkpoint has no layer sizes".into()));
    };
    let mut learner = if meta.zones > 0 {
        Learner::new(meta.config.clone(), meta.zones)?
    } else {
        Learner::with_sizes(meta.config.clone(), state_dim, actions)?
    };
    if learner.online().sizes() != meta.sizes {
        return Err(DqnError::Config(
            "checkpoint sizes do not match its config".into(),
        ));
    }
    let parse = |s: &str| {
        s.parse::<u128>()
            .map_err(|_| DqnError::Config(format!("bad RNG position {s:?}")))
    };
    let (explore_pos, replay_pos) = (parse(&meta.explore_rng_pos)?, parse(&meta.replay_rng_pos)?);
    let names: Vec<String> = learner
        .online()
        .named_vars()
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    {
        let (online, target, m, v) = learner.networks_mut();
        online.varmap_mut().load(dir.join(ONLINE_FILE))?;
        target.varmap_mut().load(dir.join(TARGET_FILE))?;
        let moments = candle_core::safetensors::load(dir.join(ADAM_FILE), &Device::Cpu)?;
        for ((name, m), v) in names.iter().zip(m).zip(v) {
            for (prefix, var) in [("m", m), ("v", v)] {
                let key = format!("{prefix}.{name}");
                let tensor = moments
                    .get(&key)
                    .ok_or_else(|| DqnError::Config(format!("{ADAM_FILE} has no {key}")))?;
                var.set(tensor)?;
            }
        }
    }
    let replay = dir.join(REPLAY_FILE);
    if replay.exists() {
        load_replay(learner.replay_mut(), &replay)?;
    }
    learner.restore_counters(meta.updates, meta.explore_steps, meta.adam_step);
    learner.set_rng_positions(explore_pos, replay_pos);
    Ok(learner)
}

#[cfg(test)]
mod tests {
    use super::*;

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
