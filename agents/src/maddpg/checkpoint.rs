//! Checkpoints, in the layout every learner's has (`crate::learn::checkpoint`): a learner
//! saved to a folder and loaded from it, to evaluate it frozen or to resume training.
//!
//! - `networks.safetensors`: every agent's four networks, named
//!   `agent{i}.{actor,target_actor,critic,target_critic}.layer{k}.{weight,bias}`;
//! - `adam.safetensors`: the Adam moments, `agent{i}.{actor,critic}.{m,v}.layer{k}.…`;
//! - `maddpg.json`: [`CheckpointMeta`], the configuration, the counters and the RNG
//!   positions, written last.
//!
//! The replay is not saved yet, against the rule of `crate::learn::checkpoint`: a resumed
//! learner refills it and waits for `learning_starts` transitions again before its next
//! gradient step. Saving it would change what every multi-epoch MADDPG training learns (and
//! the comparison's MADDPG figures), so it waits for a change that re-runs those.

use std::path::Path;

use candle_core::Var;
use serde::{Deserialize, Serialize};

use super::learner::MaddpgLearner;
use super::{LearnError, MaddpgConfig, Result};
use crate::learn::checkpoint::{
    self as common, Meta, create_dir, load_named, rng_position, save_named, write_meta,
};

/// Version of the checkpoint layout.
pub const FORMAT_VERSION: u32 = 1;
/// The JSON file's name.
pub const META_FILE: &str = "maddpg.json";
/// The networks' file.
pub const NETWORKS_FILE: &str = "networks.safetensors";
/// Adam's moments' file.
pub const ADAM_FILE: &str = "adam.safetensors";

/// What `maddpg.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// The learner's configuration.
    pub config: MaddpgConfig,
    /// Online parameters (actors and critics), for the record.
    pub parameters: usize,
    /// Gradient steps done.
    pub updates: u64,
    /// Exploring joint actions chosen.
    pub explore_steps: u64,
    /// Adam's step count per agent: (actor, critic).
    pub adam_steps: Vec<(u64, u64)>,
    /// Positions of the exploration, replay and Gumbel-noise RNGs (u128s as text).
    pub rng_positions: [String; 3],
}

impl Meta for CheckpointMeta {
    const FILE: &'static str = META_FILE;
    const VERSION: u32 = FORMAT_VERSION;
    fn format_version(&self) -> u32 {
        self.format_version
    }
}

/// Every variable of the learner a checkpoint holds, by name: (networks, Adam moments).
type Named = Vec<(String, Var)>;

fn named_vars(learner: &MaddpgLearner) -> (Named, Named) {
    let (mut networks, mut moments) = (Vec::new(), Vec::new());
    for (i, agent) in learner.agents().iter().enumerate() {
        for (role, net) in agent.named_networks() {
            for (name, var) in net.named_vars() {
                networks.push((format!("agent{i}.{role}.{name}"), var));
            }
        }
        for (role, net, adam) in [
            ("actor", agent.actor(), &agent.actor_adam),
            ("critic", agent.critic(), &agent.critic_adam),
        ] {
            let names = net.named_vars().into_iter().map(|(name, _)| name);
            for ((name, m), v) in names.zip(&adam.m).zip(&adam.v) {
                moments.push((format!("agent{i}.{role}.m.{name}"), m.clone()));
                moments.push((format!("agent{i}.{role}.v.{name}"), v.clone()));
            }
        }
    }
    (networks, moments)
}

/// Saves `learner` into folder `dir` (created if missing), overwriting an older checkpoint.
pub fn save(learner: &MaddpgLearner, dir: &Path) -> Result<()> {
    create_dir(dir)?;
    let (networks, moments) = named_vars(learner);
    for (vars, file) in [(networks, NETWORKS_FILE), (moments, ADAM_FILE)] {
        save_named(&vars, &dir.join(file))?;
    }
    let meta = CheckpointMeta {
        format_version: FORMAT_VERSION,
        config: learner.config().clone(),
        parameters: learner.parameter_count(),
        updates: learner.updates(),
        explore_steps: learner.explore_steps(),
        adam_steps: learner
            .agents()
            .iter()
            .map(|a| (a.actor_adam.step, a.critic_adam.step))
            .collect(),
        rng_positions: learner.rng_positions().map(|p| p.to_string()),
    };
    write_meta(dir, &meta)
}

/// Reads a checkpoint's `maddpg.json`.
pub fn read_meta(dir: &Path) -> Result<CheckpointMeta> {
    common::read_meta(dir)
}

/// A learner loaded from the checkpoint in folder `dir`, with its configuration (training
/// as saved; [`MaddpgController::load_frozen`](super::agent::MaddpgController::load_frozen)
/// freezes it).
pub fn load(dir: &Path) -> Result<MaddpgLearner> {
    let meta = read_meta(dir)?;
    let mut learner = MaddpgLearner::new(meta.config.clone())?;
    if meta.adam_steps.len() != learner.zones() {
        return Err(LearnError::Config(
            "checkpoint has Adam steps for another number of agents".into(),
        ));
    }
    let mut positions = [0u128; 3];
    for (p, text) in positions.iter_mut().zip(&meta.rng_positions) {
        *p = rng_position(text)?;
    }
    let (networks, moments) = named_vars(&learner);
    for (vars, file) in [(networks, NETWORKS_FILE), (moments, ADAM_FILE)] {
        load_named(dir, file, &vars)?;
    }
    for (agent, (actor, critic)) in learner.agents_mut().iter_mut().zip(&meta.adam_steps) {
        agent.actor_adam.step = *actor;
        agent.critic_adam.step = *critic;
    }
    learner.restore_counters(meta.updates, meta.explore_steps);
    learner.set_rng_positions(positions);
    Ok(learner)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{Controller, StepInputs, ZoneDecision};
    use crate::maddpg::agent::MaddpgController;
    use crate::maddpg::agent::tests::{Toy, toy_config};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn small(seed: u64) -> MaddpgConfig {
        MaddpgConfig {
            actor_hidden: vec![16],
            critic_hidden: vec![32],
            learning_starts: 16,
            batch_size: 16,
            ..toy_config(seed)
        }
    }

    #[test]
    fn a_saved_controller_loads_frozen_with_the_same_greedy_actions() {
        let mut trained = MaddpgController::new(small(9)).unwrap();
        let mut toy = Toy::new();
        for _ in 0..80 {
            toy.run(&mut trained);
        }
        assert!(trained.learner().updates() > 0);
        let dir = tempfile::tempdir().unwrap();
        trained.save(dir.path()).unwrap();
        let loaded = MaddpgController::load_frozen(dir.path()).unwrap();
        assert!(!loaded.training());

        let (a, b) = (trained.learner(), loaded.learner());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut seen = std::collections::HashSet::new();
        for _ in 0..200 {
            let obs: Vec<f32> = (0..24).map(|_| rng.random()).collect();
            let greedy = a.greedy(&obs).unwrap();
            assert_eq!(greedy, b.greedy(&obs).unwrap());
            assert_eq!(a.logits(&obs).unwrap(), b.logits(&obs).unwrap());
            seen.insert(greedy);
        }
        assert!(
            seen.len() > 1,
            "the probes reach more than one joint action"
        );
        for (x, y) in a.agents().iter().zip(b.agents()) {
            for ((_, n), (_, m)) in x.named_networks().iter().zip(y.named_networks()) {
                assert_eq!(n.flat_weights().unwrap(), m.flat_weights().unwrap());
            }
        }
        assert_eq!(
            (b.updates(), b.explore_steps()),
            (a.updates(), a.explore_steps())
        );
        assert_eq!(b.rng_positions(), a.rng_positions());
        let meta = read_meta(dir.path()).unwrap();
        assert_eq!(meta.config, small(9));
        assert_eq!(meta.parameters, a.parameter_count());

        // Frozen: the same decisions as the trained controller set frozen, step by step.
        let mut frozen = MaddpgController::with_learner(load(dir.path()).unwrap());
        frozen.set_training(false);
        let mut reloaded = MaddpgController::load_frozen(dir.path()).unwrap();
        let mut toy = Toy::new();
        for _ in 0..50 {
            let (site, zones) = (toy.site(), toy.zones());
            let theirs = reloaded.decide(&StepInputs {
                site: &site,
                zones: &zones,
            });
            let ours = toy.run(&mut frozen); // decides on the same site and zones
            let ours: Vec<ZoneDecision> = ours
                .into_iter()
                .map(|on| ZoneDecision::Policy(crate::band::to_policy(on)))
                .collect();
            assert_eq!(theirs, ours);
        }
        assert_eq!(
            reloaded.learner().updates(),
            a.updates(),
            "frozen: no learning"
        );
    }

    #[test]
    fn missing_or_mismatched_checkpoints_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        assert!(load(dir.path()).is_err());
        let a = MaddpgLearner::new(small(1)).unwrap();
        save(&a, dir.path()).unwrap();
        assert!(load(dir.path()).is_ok());
        // Networks of other sizes in the weight file.
        let other = MaddpgLearner::new(MaddpgConfig {
            critic_hidden: vec![8],
            ..small(1)
        })
        .unwrap();
        let other_dir = tempfile::tempdir().unwrap();
        save(&other, other_dir.path()).unwrap();
        std::fs::copy(
            other_dir.path().join(NETWORKS_FILE),
            dir.path().join(NETWORKS_FILE),
        )
        .unwrap();
        assert!(load(dir.path()).is_err());
    }
}
