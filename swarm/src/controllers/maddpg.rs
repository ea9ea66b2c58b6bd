//! `kind = "maddpg"`: the paper's MADDPG, one actor and one centralised critic per zone.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use vavswarm_agents::{Controller, MaddpgConfig, MaddpgController, maddpg_checkpoint};

use super::{Kind, Learning, zones_match};

impl Kind for MaddpgConfig {
    fn build(&self, checkpoint: Option<&Path>) -> Result<Box<dyn Controller>> {
        Ok(Box::new(match checkpoint {
            Some(dir) => {
                // The checkpoint's own hyper-parameters; the swarm file decides only whether
                // it goes on learning.
                let learner = maddpg_checkpoint::load(dir).with_context(|| {
                    format!("cannot load the MADDPG checkpoint in {}", dir.display())
                })?;
                let mut c = MaddpgController::with_learner(learner);
                c.set_training(self.training);
                c
            }
            None => MaddpgController::new(self.clone())?,
        }))
    }

    fn validate(&self, at: &str, zones: usize, _days: u32, _from_checkpoint: bool) -> Result<()> {
        zones_match(at, self.zones, zones)?;
        MaddpgConfig::validate(self).map_err(|e| anyhow!("{at}: {e}"))
    }

    fn learning(&self) -> Option<Learning> {
        Some(Learning {
            checkpoint_file: maddpg_checkpoint::META_FILE,
            replay_file: None,
            max_epochs: None,
            shadow_needs_checkpoint: false,
        })
    }

    fn set_training(&mut self, training: bool) {
        self.training = training;
    }

    fn set_seed(&mut self, seed: u64) {
        self.seed = seed;
    }
}
