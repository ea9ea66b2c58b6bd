//! `summary.json`, one versioned file for both kinds of run: `{"version": 1, "run": "swarm",
//! ...}` from a swarm's recorder (through the bus or in process) and `{"version": 1, "run":
//! "simulate", ...}` from `vavswarm simulate`, each body typed here for the command that writes
//! it and for every command that reads it back (the launcher's report, train, compare and
//! study tables, the benchmarks).
//!
//! A summary.json with no `version` was written before the field was added (its body is
//! version 1's) and still reads; one of a later version is refused with a message saying so.

use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use serde::{Deserialize, Serialize};
use vavswarm_agents::KpiSummary;
use vavswarm_plant::scenario::Scenario;

/// The layout version this build writes and reads.
pub const SUMMARY_VERSION: u64 = 1;

/// A swarm run's `summary.json` (`"run": "swarm"`).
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
    /// Reads the swarm run's `summary.json` at `path`; the error names the file, and says so
    /// when it is a simulation's.
    pub fn read(path: &Path) -> Result<Summary> {
        match RunSummary::read(path)? {
            RunSummary::Swarm(summary) => Ok(*summary),
            RunSummary::Simulate(_) => bail!(
                "{} is the summary of a `vavswarm simulate` run, not of a swarm's",
                path.display()
            ),
        }
    }

    /// Writes it to `path`, whole or not at all, its keys sorted.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::write_json(path, &versioned("swarm", self)?)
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

/// Who set the thermostats in a simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Control {
    /// The model's own thermostat schedule (no actuation at all).
    Model,
    /// vavswarm's copy of the building schedule, written through the actuators every step.
    Schedule,
}

/// HVAC electricity of a simulation, MJ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnergyMj {
    pub hvac: f64,
    pub heating: f64,
    pub cooling: f64,
    pub fans: f64,
    /// HVAC electricity not in the three (e.g. pumps, heat rejection); zero for our plans.
    pub other: f64,
}

/// One zone's figures in a simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZoneFigure {
    pub name: String,
    #[serde(deserialize_with = "nan_f64")]
    pub floor_area_m2: f64,
    #[serde(deserialize_with = "nan_f64")]
    pub mean_temperature_f: f64,
}

/// `vavswarm simulate`'s `summary.json` (`"run": "simulate"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulateSummary {
    pub scenario: Scenario,
    pub location: String,
    pub control: Control,
    pub energyplus_version: String,
    pub days: u32,
    pub steps: u64,
    pub steps_per_hour: u32,
    pub energy_mj: EnergyMj,
    /// HVAC electricity per floor area, kWh/m².
    #[serde(deserialize_with = "nan_f64")]
    pub energy_kwh_per_m2: f64,
    pub zones: Vec<ZoneFigure>,
    /// Mean zone temperature over zones and steps, °F.
    #[serde(deserialize_with = "nan_f64")]
    pub mean_temperature_f: f64,
    /// Mean instantaneous spread between the warmest and the coldest zone, °F.
    #[serde(deserialize_with = "nan_f64")]
    pub delta_t_f: f64,
    /// Mean instantaneous variance of the zone temperatures, °F².
    #[serde(deserialize_with = "nan_f64")]
    pub variance_f2: f64,
    /// Wall-clock seconds of the EnergyPlus run.
    pub seconds: f64,
}

impl SimulateSummary {
    /// Writes it to `path`, whole or not at all, its keys sorted.
    pub fn write(&self, path: &Path) -> Result<()> {
        crate::write_json(path, &self.to_json()?)
    }

    /// What [`write`](Self::write) writes: the body with its version and kind.
    pub fn to_json(&self) -> Result<serde_json::Value> {
        versioned("simulate", self)
    }
}

/// A `summary.json` of either kind of run.
#[derive(Debug, Clone, PartialEq)]
pub enum RunSummary {
    Swarm(Box<Summary>),
    Simulate(Box<SimulateSummary>),
}

impl RunSummary {
    /// Reads the `summary.json` at `path`, of either kind; the error names the file and what
    /// is wrong with it.
    pub fn read(path: &Path) -> Result<RunSummary> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let not = || format!("{} is not a run's summary.json", path.display());
        let value: serde_json::Value = serde_json::from_str(&text).with_context(not)?;
        let version = value
            .get("version")
            .map_or(Some(SUMMARY_VERSION), |v| v.as_u64());
        match version {
            Some(SUMMARY_VERSION) => {}
            Some(v) => bail!(
                "{} has summary version {v}, and this vavswarm reads version {SUMMARY_VERSION}: \
                 read it with the vavswarm that wrote it, or rerun the run",
                path.display()
            ),
            None => bail!("{}: `version` is not a whole number", path.display()),
        }
        // Before the version field, the body told the kind: a simulation names its scenario.
        let kind = match value.get("run") {
            Some(kind) => kind.as_str().map(str::to_owned),
            None if value.get("scenario").is_some() => Some("simulate".into()),
            None => Some("swarm".into()),
        };
        match kind.as_deref() {
            Some("swarm") => Ok(RunSummary::Swarm(Box::new(
                serde_json::from_value(value).with_context(not)?,
            ))),
            Some("simulate") => Ok(RunSummary::Simulate(Box::new(
                serde_json::from_value(value).with_context(not)?,
            ))),
            _ => bail!(
                "{}: `run` is {}, and a summary is a \"swarm\" or a \"simulate\" run's",
                path.display(),
                value["run"]
            ),
        }
    }
}

/// `body` with the version and the kind of run beside its own keys (sorted).
fn versioned(run: &str, body: &impl Serialize) -> Result<serde_json::Value> {
    let mut value = serde_json::to_value(body)?;
    let object = value
        .as_object_mut()
        .context("a summary's body is a JSON object")?;
    object.insert("version".into(), SUMMARY_VERSION.into());
    object.insert("run".into(), run.into());
    Ok(value)
}

fn nan_f64<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A January week's summary.json of a swarm run, written before the version field.
    const UNVERSIONED: &str = include_str!("testdata/summary.json");

    fn write(dir: &Path, text: &str) -> std::path::PathBuf {
        let path = dir.join("summary.json");
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn a_summary_written_before_versions_reads_and_is_rewritten_with_one() {
        let dir = tempfile::tempdir().unwrap();
        let old = Summary::read(&write(dir.path(), UNVERSIONED)).unwrap();
        assert!(old.hvac_mj().is_some());
        let path = dir.path().join("again.json");
        old.write(&path).unwrap();
        let value = crate::read_json(&path).unwrap();
        assert_eq!(value["version"], SUMMARY_VERSION);
        assert_eq!(value["run"], "swarm");
        assert_eq!(Summary::read(&path).unwrap(), old);
    }

    #[test]
    fn a_later_version_or_an_unknown_kind_is_refused_saying_why() {
        let dir = tempfile::tempdir().unwrap();
        let mut value: serde_json::Value = serde_json::from_str(UNVERSIONED).unwrap();
        value["version"] = 2.into();
        let path = write(dir.path(), &value.to_string());
        let e = format!("{:#}", Summary::read(&path).unwrap_err());
        assert!(e.contains("has summary version 2"), "{e}");
        value["version"] = 1.into();
        value["run"] = "study".into();
        let path = write(dir.path(), &value.to_string());
        let e = format!("{:#}", Summary::read(&path).unwrap_err());
        assert!(e.contains("`run` is \"study\""), "{e}");
    }

    #[test]
    fn a_simulation_summary_is_not_taken_for_a_swarms() {
        let dir = tempfile::tempdir().unwrap();
        let simulate = SimulateSummary {
            scenario: Scenario::default(),
            location: "greenville".into(),
            control: Control::Model,
            energyplus_version: "25.2.0".into(),
            days: 1,
            steps: 288,
            steps_per_hour: 12,
            energy_mj: EnergyMj {
                hvac: 1.0,
                heating: 0.5,
                cooling: 0.25,
                fans: 0.25,
                other: 0.0,
            },
            energy_kwh_per_m2: 0.1,
            zones: vec![ZoneFigure {
                name: "Zone 1".into(),
                floor_area_m2: f64::NAN,
                mean_temperature_f: 72.0,
            }],
            mean_temperature_f: 72.0,
            delta_t_f: 0.5,
            variance_f2: 0.1,
            seconds: 2.0,
        };
        let path = dir.path().join("summary.json");
        simulate.write(&path).unwrap();
        let e = format!("{:#}", Summary::read(&path).unwrap_err());
        assert!(
            e.contains("`vavswarm simulate` run, not of a swarm's"),
            "{e}"
        );
        let RunSummary::Simulate(back) = RunSummary::read(&path).unwrap() else {
            panic!("read back as a swarm's summary");
        };
        assert!(back.zones[0].floor_area_m2.is_nan());
        assert_eq!(back.steps, simulate.steps);
    }
}
