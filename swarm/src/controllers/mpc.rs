//! `kind = "mpc"`: a thermal model identified from the bus, then a search over the joint
//! ON/OFF action. Identification is its only learning, so it trains for one epoch, and a
//! shadow MPC needs a model to start from.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use vavswarm_agents::{Controller, MPC_MODEL_FILE, MpcConfig, MpcController};

use super::{Kind, Learning, joint_action_fits, zones_match};

impl Kind for MpcConfig {
    fn build(&self, checkpoint: Option<&Path>) -> Result<Box<dyn Controller>> {
        Ok(Box::new(match checkpoint {
            Some(dir) => MpcController::load(self.clone(), dir)
                .with_context(|| format!("cannot load the MPC checkpoint in {}", dir.display()))?,
            None => MpcController::new(self.clone())?,
        }))
    }

    fn validate(&self, at: &str, zones: usize, run_days: u32, from_checkpoint: bool) -> Result<()> {
        zones_match(at, self.zones, zones)?;
        MpcConfig::validate(self).map_err(|e| anyhow!("{at}: {e}"))?;
        // A run shorter than the identification would end with no model to save.
        if !from_checkpoint && self.identification_days >= f64::from(run_days) {
            bail!(
                "{at}.identification_days: {} days of identification do not fit in the run period of {run_days} day(s); shorten it (and holdout_days) or lengthen scenario.run_period",
                self.identification_days
            );
        }
        joint_action_fits(at, "mpc", zones)
    }

    fn learning(&self) -> Option<Learning> {
        Some(Learning {
            checkpoint_file: MPC_MODEL_FILE,
            replay_file: None,
            max_epochs: Some(1),
            shadow_needs_checkpoint: true,
        })
    }

    /// Keeps the model it was given: no re-identification.
    fn freeze(&mut self) {
        self.refit_every_days = 0.0;
    }

    fn set_seed(&mut self, seed: u64) {
        self.seed = seed;
    }
}
