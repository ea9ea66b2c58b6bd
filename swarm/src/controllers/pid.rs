//! `kind = "pid"`: one PID loop per zone, its output time-proportioned.

use std::path::Path;

use anyhow::{Result, anyhow};
use vavswarm_agents::{Controller, PidConfig, PidController};

use super::{Kind, zones_match};

impl Kind for PidConfig {
    fn build(&self, _checkpoint: Option<&Path>) -> Result<Box<dyn Controller>> {
        Ok(Box::new(
            PidController::new(self.clone()).map_err(|e| anyhow!(e))?,
        ))
    }

    fn validate(&self, at: &str, zones: usize, _days: u32, _from_checkpoint: bool) -> Result<()> {
        zones_match(at, self.zones, zones)?;
        PidConfig::validate(self).map_err(|e| anyhow!("{at}: {e}"))
    }
}
