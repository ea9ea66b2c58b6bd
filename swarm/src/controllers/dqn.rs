//! `kind = "dqn"`: the paper's deep Q-network over the joint ON/OFF action. Its reward
//! settings are also the ones the recorder scores the run with.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use vavswarm_agents::{Controller, DqnConfig, DqnController, RewardConfig, dqn_checkpoint};

use super::{Kind, Learning, joint_action_fits, zones_match};

impl Kind for DqnConfig {
    fn build(&self, checkpoint: Option<&Path>) -> Result<Box<dyn Controller>> {
        Ok(Box::new(match checkpoint {
            Some(dir) => {
                let learner = dqn_checkpoint::load(dir).with_context(|| {
                    format!("cannot load the DQN checkpoint in {}", dir.display())
                })?;
                tracing::info!(checkpoint = %dir.display(), gradient_steps = learner.updates(), "DQN resumed");
                DqnController::with_learner(self.clone(), learner)?
            }
            None => DqnController::new(self.clone())?,
        }))
    }

    fn validate(&self, at: &str, zones: usize, _days: u32, _from_checkpoint: bool) -> Result<()> {
        zones_match(at, self.zones, zones)?;
        self.reward
            .validate()
            .map_err(|e| anyhow!("{at}.reward: {e}"))?;
        self.learner
            .validate()
            .map_err(|e| anyhow!("{at}.learner: {e}"))?;
        if let Some(d) = &self.demonstration {
            d.rule
                .validate()
                .map_err(|e| anyhow!("{at}.demonstration.rule: {e}"))?;
            if let Some(e) = d.epsilon
                && !(0.0..=1.0).contains(&e)
            {
                bail!("{at}.demonstration.epsilon: {e} must lie in 0-1");
            }
        }
        joint_action_fits(at, "dqn", zones)
    }

    fn learning(&self) -> Option<Learning> {
        Some(Learning {
            checkpoint_file: dqn_checkpoint::META_FILE,
            replay_file: Some(dqn_checkpoint::REPLAY_FILE),
            max_epochs: None,
            shadow_needs_checkpoint: false,
        })
    }

    fn set_training(&mut self, training: bool) {
        self.training = training;
    }

    fn set_seed(&mut self, seed: u64) {
        self.learner.seed = seed;
    }

    fn reward(&self) -> RewardConfig {
        self.reward.clone()
    }
}
