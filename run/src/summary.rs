//! `summary.json` of a swarm run (the recorder's, through the bus or in process): one typed
//! schema for the recorder that writes it and for every command that reads it back (the
//! launcher's report, train, compare and study tables, the benchmarks).

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use vavswarm_agents::KpiSummary;

/// A run's `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub run_id: String,
    /// Which of the episode's steps the records hold.
    pub records: Records,
    /// The KPIs of the records, per episode.
    pub kpis: KpiSummary,
    /// The paper's reward over the recorded steps.
    pub reward: RewardTotals,
    /// Messages dropped on the way.
    pub dropped_messages: DroppedMessages,
    /// The shadow controllers' agreement with the commanding one, by shadow (with shadows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shadows: Option<serde_json::Value>,
}

/// Which of the episode's steps the records hold.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Records {
    /// Steps recorded.
    pub steps: u64,
    /// Steps the episode had.
    pub of: u64,
    /// The steps not recorded, as inclusive ranges.
    pub missing: Vec<(u64, u64)>,
    /// Records that came more than once.
    pub repeated: u64,
}

/// The paper's reward over the recorded steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RewardTotals {
    #[serde(deserialize_with = "nan_f64")]
    pub mean_per_step: f64,
    #[serde(deserialize_with = "nan_f64")]
    pub sum: f64,
    pub steps: u64,
}

/// Messages dropped on the way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct DroppedMessages {
    /// By the zone agents (their counts at the last record).
    pub by_zone_agents: u64,
    /// Records the recorder could not decode.
    pub undecodable_at_recorder: u64,
}

impl Summary {
    /// Reads the `summary.json` at `path`; the error names the file.
    pub fn read(path: &Path) -> Result<Summary> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{} is not a run's summary.json", path.display()))
    }

    /// Writes it to `path`, whole or not at all, its keys in the order every summary.json has
    /// had (sorted, as a JSON object of serde_json's).
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::write_json(path, &serde_json::to_value(self)?)
    }

    /// The KPIs of the first (in a swarm run, the only) episode.
    pub fn episode(&self) -> Option<&vavswarm_agents::EpisodeKpis> {
        self.kpis.episodes.first()
    }

    /// The first episode's HVAC electricity, MJ.
    pub fn hvac_mj(&self) -> Option<f64> {
        self.episode().and_then(|e| e.energy.hvac_mj)
    }
}

fn nan_f64<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}
