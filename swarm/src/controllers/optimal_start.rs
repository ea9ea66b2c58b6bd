//! `kind = "optimal-start"`: occupancy scheduling with optimal start.

use std::path::Path;

use anyhow::{Result, anyhow};
use vavswarm_agents::{Controller, OptimalStartConfig, OptimalStartController};

use super::Kind;

impl Kind for OptimalStartConfig {
    fn build(&self, _checkpoint: Option<&Path>) -> Result<Box<dyn Controller>> {
        Ok(Box::new(
            OptimalStartController::new(self.clone()).map_err(|e| anyhow!(e))?,
        ))
    }

    fn validate(&self, at: &str, _zones: usize, _days: u32, _from_checkpoint: bool) -> Result<()> {
        OptimalStartConfig::validate(self).map_err(|e| anyhow!("{at}: {e}"))
    }
}
