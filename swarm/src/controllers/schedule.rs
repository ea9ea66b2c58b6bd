//! `kind = "schedule"`: the building's own rule (or another schedule) as the controller.

use std::path::Path;

use anyhow::{Result, anyhow};
use vavswarm_agents::{BuildingSchedule, Controller, ScheduleController};

use super::Kind;

impl Kind for BuildingSchedule {
    fn build(&self, _checkpoint: Option<&Path>) -> Result<Box<dyn Controller>> {
        Ok(Box::new(ScheduleController::new(*self)))
    }

    fn validate(&self, at: &str, _zones: usize, _days: u32, _from_checkpoint: bool) -> Result<()> {
        BuildingSchedule::validate(self).map_err(|e| anyhow!("{at}: {e}"))
    }
}
