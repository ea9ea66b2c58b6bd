//! The plant's and the controller's reports at the end of a run (`plant.json`,
//! `controller.json`): typed for the nodes that write them and for every command that reads
//! them back.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use vavswarm_plant::energyplus::{ZoneInfo, nan_if_null};

use crate::files::{percentile, write_json};

/// What the plant reports when the episode is over (`plant.json`), bus or no bus.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlantReport {
    /// Steps the run reached: the records made, and one more when it was stopped early (the
    /// step the stop arrived at is not simulated).
    pub steps: u64,
    /// Step records made (and published), one for each step simulated.
    pub records: u64,
    pub zones: Vec<ZoneInfo>,
    /// EnergyPlus's own total of the HVAC electricity (a site's: its meter's), J; null when
    /// unknown (a site without a meter).
    #[serde(deserialize_with = "nan_if_null")]
    pub hvac_energy_j: f64,
    /// The sum of the records' HVAC electricity, in step order, J: what the recorder's total
    /// must equal to the bit when it holds every record (null when unknown).
    #[serde(deserialize_with = "nan_if_null")]
    pub records_energy_j: f64,
    /// Zone-steps whose actuation did not come (previous set points held).
    pub missed_zone_steps: u64,
    /// Zone-steps whose actuation followed the zone's fall-back schedule.
    pub fallback_zone_steps: u64,
    pub stopped_early: bool,
    /// The step this plant carried on from after re-running its journal (it was restarted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resumed_at_step: Option<u64>,
    /// The steps the episode was to have (0: until stopped, a site on the wall clock).
    #[serde(default)]
    pub planned_steps: u64,
    /// Why the episode ended early, when a stop request ended it (its reason: the launcher's
    /// "interrupted" on Ctrl-C, or a node out of restarts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_request: Option<String>,
    /// Zone actuations refused before they were journaled or applied (not finite, crossed, or
    /// outside the safe band): each zone-step so refused is also a missed one.
    #[serde(default)]
    pub refused_actuations: u64,
    /// STOPs put on the bus by someone other than this plant, ignored.
    #[serde(default)]
    pub foreign_stops: u64,
    /// Steps whose records were lost (the recorder away longer than its backlog), as ranges.
    #[serde(default)]
    pub lost_records: Vec<(u64, u64)>,
    /// The first step the recorder said it did not hold, at the end.
    #[serde(default)]
    pub recorder_holds: u64,
    /// Median and 99th percentile of the barrier wait, µs (lock-step only).
    pub barrier_wait_p50_us: f64,
    pub barrier_wait_p99_us: f64,
    pub seconds: f64,
}

impl PlantReport {
    /// The run folder's file.
    pub const FILE: &str = "plant.json";

    /// Reads `plant.json` in the run folder `run_dir`; the error names the file.
    pub fn read(run_dir: &Path) -> Result<PlantReport> {
        read_typed(&run_dir.join(Self::FILE), "the plant's report")
    }

    /// Writes it to the run folder `run_dir`, whole or not at all.
    pub fn write(&self, run_dir: &Path) -> Result<()> {
        write_json(&run_dir.join(Self::FILE), self)
    }
}

/// What the commanding controller reports when the episode is over (`controller.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerReport {
    /// The swarm file's `controller.kind`.
    pub kind: String,
    /// The controller's own name for itself.
    pub name: String,
    /// Where its checkpoint was saved (learning controllers).
    pub checkpoint: Option<PathBuf>,
    /// The checkpoint it started from.
    pub started_from: Option<PathBuf>,
    /// Time to decide a step.
    pub decide_us: Quantiles,
    /// Time spent after each decision (learning).
    pub after_decision_us: Quantiles,
    /// The controller's own figures, by kind (a learner's updates and parameters, say).
    pub controller: serde_json::Value,
}

impl ControllerReport {
    /// The run folder's file.
    pub const FILE: &str = "controller.json";

    /// Reads `controller.json` in the run folder `run_dir`; the error names the file.
    pub fn read(run_dir: &Path) -> Result<ControllerReport> {
        read_typed(&run_dir.join(Self::FILE), "the controller's report")
    }

    /// Writes it to the run folder `run_dir`, whole or not at all, its keys sorted.
    pub fn write(&self, run_dir: &Path) -> Result<()> {
        write_json(&run_dir.join(Self::FILE), &serde_json::to_value(self)?)
    }

    /// The controller's parameter count, when it reports one (learning controllers).
    pub fn parameters(&self) -> Option<u64> {
        self.controller["parameters"].as_u64()
    }
}

/// Median and 99th percentile of per-step times, µs (null with no steps).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    pub p50: Option<f64>,
    pub p99: Option<f64>,
    pub steps: usize,
}

impl Quantiles {
    /// The quantiles of `samples` (sorted here).
    pub fn of(samples: &mut [f64]) -> Quantiles {
        samples.sort_by(f64::total_cmp);
        Quantiles {
            p50: percentile(samples, 0.5),
            p99: percentile(samples, 0.99),
            steps: samples.len(),
        }
    }
}

pub(crate) fn read_typed<T: DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not {what}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_controller_report_round_trips_and_reads_its_parameters() {
        let dir = tempfile::tempdir().unwrap();
        let report = ControllerReport {
            kind: "dqn".into(),
            name: "DQN".into(),
            checkpoint: Some(dir.path().join("checkpoint")),
            started_from: None,
            decide_us: Quantiles::of(&mut [3.0, 1.0, 2.0]),
            after_decision_us: Quantiles::of(&mut []),
            controller: serde_json::json!({"parameters": 1234}),
        };
        report.write(dir.path()).unwrap();
        let back = ControllerReport::read(dir.path()).unwrap();
        assert_eq!(back, report);
        assert_eq!(back.parameters(), Some(1234));
        assert_eq!(back.decide_us.p50, Some(2.0));
        assert_eq!(back.after_decision_us.p99, None);
    }

    #[test]
    fn a_truncated_plant_report_is_refused_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("plant.json"), r#"{"stopped_early": false}"#).unwrap();
        let e = format!("{:#}", PlantReport::read(dir.path()).unwrap_err());
        assert!(e.contains("plant.json is not the plant's report"), "{e}");
    }
}
