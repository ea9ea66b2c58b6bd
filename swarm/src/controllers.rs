//! The controller kinds a swarm file can name, and the one place that makes a controller from
//! its settings. Adding a controller is one variant here and one arm in each `match` below.
//!
//! In a swarm file a controller is a table tagged by `kind`, the kind's own fields beside it:
//!
//! ```toml
//! [controller]
//! kind = "dqn"
//! training = true
//! [controller.reward]
//! eta_t = 20.0
//! ```

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use serde::{Deserialize, Serialize};
use vavswarm_agents::{
    BuildingSchedule, Controller, DqnConfig, DqnController, MaddpgConfig, MaddpgController,
    MpcConfig, MpcController, OptimalStartConfig, OptimalStartController, PidConfig, PidController,
    RewardConfig, ScheduleController, dqn_checkpoint, maddpg_checkpoint,
};

/// A controller and its settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ControllerSpec {
    /// A rule-based schedule: comfort band in occupied hours, a setback band otherwise (by
    /// default the building's own).
    Schedule(BuildingSchedule),
    /// One PID loop per zone on the comfort margin, its output time-proportioned into the
    /// comfort policy.
    Pid(PidConfig),
    /// Occupancy scheduling with optimal start (ASHRAE Guideline 36's manner): each zone's
    /// comfort policy started as late as its learned warm-up or cool-down rate allows.
    #[serde(rename = "optimal-start")]
    OptimalStart(OptimalStartConfig),
    /// A thermal model identified from the bus and a search over the joint ON/OFF action.
    Mpc(MpcConfig),
    /// The paper's MADDPG: one actor per zone, a centralised critic per zone.
    Maddpg(MaddpgConfig),
    /// The paper's deep Q-network over the joint ON/OFF action (and our options to it).
    Dqn(DqnConfig),
    /// No controller: every zone follows its fall-back schedule.
    None,
}

impl Default for ControllerSpec {
    fn default() -> Self {
        ControllerSpec::Schedule(BuildingSchedule::default())
    }
}

/// The kinds, as a swarm file names them.
pub(crate) const KINDS: &[&str] = &[
    "schedule",
    "optimal-start",
    "pid",
    "mpc",
    "maddpg",
    "dqn",
    "none",
];

impl ControllerSpec {
    /// The kind's name in a swarm file.
    pub fn kind(&self) -> &'static str {
        match self {
            ControllerSpec::Schedule(_) => "schedule",
            ControllerSpec::Pid(_) => "pid",
            ControllerSpec::OptimalStart(_) => "optimal-start",
            ControllerSpec::Mpc(_) => "mpc",
            ControllerSpec::Maddpg(_) => "maddpg",
            ControllerSpec::Dqn(_) => "dqn",
            ControllerSpec::None => "none",
        }
    }

    /// The default settings of kind `kind`.
    pub fn of_kind(kind: &str) -> Result<ControllerSpec> {
        Ok(match kind {
            "schedule" => ControllerSpec::default(),
            "pid" => ControllerSpec::Pid(PidConfig::default()),
            "optimal-start" => ControllerSpec::OptimalStart(OptimalStartConfig::default()),
            "mpc" => ControllerSpec::Mpc(MpcConfig::default()),
            "maddpg" => ControllerSpec::Maddpg(MaddpgConfig::default()),
            "dqn" => ControllerSpec::Dqn(DqnConfig::default()),
            "none" => ControllerSpec::None,
            other => anyhow::bail!(
                "{other:?} is not a controller kind; the known ones are {}",
                KINDS.join(", ")
            ),
        })
    }

    /// Makes the controller, from the checkpoint in `checkpoint` if given (resume training, or
    /// evaluate); `None` for kind `none`.
    pub fn build(&self, checkpoint: Option<&Path>) -> Result<Option<Box<dyn Controller>>> {
        let loading = |what: &str, dir: &Path| {
            format!("cannot load the {what} checkpoint in {}", dir.display())
        };
        Ok(Some(match self {
            ControllerSpec::Schedule(schedule) => Box::new(ScheduleController::new(*schedule)),
            ControllerSpec::Pid(config) => {
                Box::new(PidController::new(config.clone()).map_err(|e| anyhow!(e))?)
            }
            ControllerSpec::OptimalStart(config) => {
                Box::new(OptimalStartController::new(config.clone()).map_err(|e| anyhow!(e))?)
            }
            ControllerSpec::Mpc(config) => Box::new(match checkpoint {
                Some(dir) => {
                    MpcController::load(config.clone(), dir).with_context(|| loading("MPC", dir))?
                }
                None => MpcController::new(config.clone())?,
            }),
            ControllerSpec::Dqn(config) => Box::new(match checkpoint {
                Some(dir) => {
                    let learner = dqn_checkpoint::load(dir).with_context(|| loading("DQN", dir))?;
                    tracing::info!(checkpoint = %dir.display(), gradient_steps = learner.updates(), "DQN resumed");
                    DqnController::with_learner(config.clone(), learner)?
                }
                None => DqnController::new(config.clone())?,
            }),
            ControllerSpec::Maddpg(config) => Box::new(match checkpoint {
                Some(dir) => {
                    // The checkpoint's own hyper-parameters; the swarm file decides only
                    // whether it goes on learning.
                    let learner =
                        maddpg_checkpoint::load(dir).with_context(|| loading("MADDPG", dir))?;
                    let mut c = MaddpgController::with_learner(learner);
                    c.set_training(config.training);
                    c
                }
                None => MaddpgController::new(config.clone())?,
            }),
            ControllerSpec::None => return Ok(None),
        }))
    }

    /// Whether it learns across epochs (and so has a checkpoint): `vavswarm train` runs it.
    pub fn learns(&self) -> bool {
        self.checkpoint_file().is_some()
    }

    /// The file a checkpoint of this kind must hold, for the kinds that have one.
    pub fn checkpoint_file(&self) -> Option<&'static str> {
        match self {
            ControllerSpec::Dqn(_) => Some(dqn_checkpoint::META_FILE),
            ControllerSpec::Maddpg(_) => Some(maddpg_checkpoint::META_FILE),
            ControllerSpec::Mpc(_) => Some(vavswarm_agents::MPC_MODEL_FILE),
            _ => None,
        }
    }

    /// The file of its checkpoint that holds the replay buffer, for a learner that saves one.
    pub fn replay_file(&self) -> Option<&'static str> {
        match self {
            ControllerSpec::Dqn(_) => Some(dqn_checkpoint::REPLAY_FILE),
            _ => None,
        }
    }

    /// Switches a learning controller to training or frozen. The MPC has no such switch:
    /// without a model it identifies one (its "training"), with one it only controls.
    pub fn set_training(&mut self, training: bool) {
        match self {
            ControllerSpec::Dqn(c) => c.training = training,
            ControllerSpec::Maddpg(c) => c.training = training,
            _ => {}
        }
    }

    /// Makes it a controller that never learns, as a shadow must be (its commands are not
    /// applied, so it would learn from another controller's doing): learners frozen, and an
    /// MPC that keeps the model it was given (no re-identification).
    pub fn freeze(&mut self) {
        self.set_training(false);
        if let ControllerSpec::Mpc(c) = self {
            c.refit_every_days = 0.0;
        }
    }

    /// Sets the seed of every random choice of the controller.
    pub fn set_seed(&mut self, seed: u64) {
        match self {
            ControllerSpec::Dqn(c) => c.learner.seed = seed,
            ControllerSpec::Maddpg(c) => c.seed = seed,
            ControllerSpec::Mpc(c) => c.seed = seed,
            _ => {}
        }
    }

    /// The paper's reward settings the recorder scores every step with: the DQN's own, the
    /// paper's defaults for every other kind.
    pub fn reward(&self) -> RewardConfig {
        match self {
            ControllerSpec::Dqn(c) => c.reward.clone(),
            _ => Default::default(),
        }
    }

    /// Checks the settings against a swarm of `zones` zones whose run lasts `run_days` days;
    /// `at` is where the settings are in the file (`controller`, `compare[2]`), `from_checkpoint`
    /// whether the controller starts from one.
    pub fn validate(
        &self,
        at: &str,
        zones: usize,
        run_days: u32,
        from_checkpoint: bool,
    ) -> Result<()> {
        let zones_match = |n: usize| {
            if n == zones {
                Ok(())
            } else {
                Err(anyhow!(
                    "{at}.zones: {n} but zones.count is {zones} (give zones = {zones} in [{at}])"
                ))
            }
        };
        match self {
            ControllerSpec::Schedule(schedule) => {
                schedule.validate().map_err(|e| anyhow!("{at}: {e}"))?
            }
            ControllerSpec::Pid(c) => {
                zones_match(c.zones)?;
                c.validate().map_err(|e| anyhow!("{at}: {e}"))?;
            }
            ControllerSpec::OptimalStart(c) => c.validate().map_err(|e| anyhow!("{at}: {e}"))?,
            ControllerSpec::Mpc(c) => {
                zones_match(c.zones)?;
                c.validate().map_err(|e| anyhow!("{at}: {e}"))?;
                // A run shorter than the identification would end with no model to save.
                if !from_checkpoint && c.identification_days >= f64::from(run_days) {
                    anyhow::bail!(
                        "{at}.identification_days: {} days of identification do not fit in the run period of {run_days} day(s); shorten it (and holdout_days) or lengthen scenario.run_period",
                        c.identification_days
                    );
                }
            }
            ControllerSpec::Maddpg(c) => {
                zones_match(c.zones)?;
                c.validate().map_err(|e| anyhow!("{at}: {e}"))?;
            }
            ControllerSpec::Dqn(c) => {
                zones_match(c.zones)?;
                c.reward
                    .validate()
                    .map_err(|e| anyhow!("{at}.reward: {e}"))?;
                c.learner
                    .validate()
                    .map_err(|e| anyhow!("{at}.learner: {e}"))?;
                if let Some(d) = &c.demonstration {
                    d.rule
                        .validate()
                        .map_err(|e| anyhow!("{at}.demonstration.rule: {e}"))?;
                    if let Some(e) = d.epsilon
                        && !(0.0..=1.0).contains(&e)
                    {
                        anyhow::bail!("{at}.demonstration.epsilon: {e} must lie in 0-1");
                    }
                }
            }
            ControllerSpec::None => {}
        }
        if matches!(self, ControllerSpec::Dqn(_) | ControllerSpec::Mpc(_)) && zones > 16 {
            anyhow::bail!(
                "{at}.kind = {:?} searches the 2^zones joint actions: {zones} zones is too many (at most 16)",
                self.kind()
            );
        }
        Ok(())
    }
}

/// Reads a controller table: its `kind` (default `schedule`) and that kind's fields, with
/// messages that say where in the file (`at`) a bad field is.
pub(crate) fn spec_from_table(mut table: toml::Table, at: &str) -> Result<ControllerSpec, String> {
    let kind = match table.get("kind") {
        None => "schedule".to_string(),
        Some(toml::Value::String(kind)) => kind.clone(),
        Some(other) => {
            return Err(format!(
                "{at}.kind: {other} is not a controller kind's name"
            ));
        }
    };
    if !KINDS.contains(&kind.as_str()) {
        return Err(format!(
            "{at}.kind: {kind:?} is not a controller kind; the known ones are {}",
            KINDS.join(", ")
        ));
    }
    table.insert("kind".into(), toml::Value::String(kind.clone()));
    ControllerSpec::deserialize(toml::Value::Table(table))
        .map_err(|e| format!("[{at}] (kind = {kind:?}): {}", e.message().trim_end()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_has_a_name_and_defaults_that_validate() {
        for kind in KINDS {
            let spec = ControllerSpec::of_kind(kind).unwrap();
            assert_eq!(spec.kind(), *kind);
            spec.validate("controller", 6, 365, false)
                .unwrap_or_else(|e| panic!("{kind}: {e}"));
        }
        let err = ControllerSpec::of_kind("dqn9").unwrap_err().to_string();
        assert!(
            err.contains("schedule, optimal-start, pid, mpc, maddpg, dqn, none"),
            "{err}"
        );
    }

    #[test]
    fn a_table_reads_as_its_kind_and_names_a_bad_field() {
        let table = |text: &str| text.parse::<toml::Table>().unwrap();
        let spec =
            spec_from_table(table("kind = \"dqn\"\ntraining = false\n"), "controller").unwrap();
        assert!(matches!(&spec, ControllerSpec::Dqn(c) if !c.training));
        assert_eq!(
            spec_from_table(table(""), "controller").unwrap(),
            ControllerSpec::default()
        );
        let err =
            spec_from_table(table("kind = \"pid\"\ntrainin = true\n"), "compare[1]").unwrap_err();
        assert!(
            err.contains("compare[1]") && err.contains("trainin"),
            "{err}"
        );
        let err = spec_from_table(table("kind = \"dqn9\"\n"), "controller").unwrap_err();
        assert!(
            err.contains("controller.kind") && err.contains("maddpg"),
            "{err}"
        );
    }

    #[test]
    fn a_spec_written_out_reads_back_the_same() {
        for kind in KINDS {
            let mut spec = ControllerSpec::of_kind(kind).unwrap();
            spec.set_seed(7);
            spec.set_training(false);
            let text = toml::to_string(&spec).unwrap();
            let back = spec_from_table(text.parse().unwrap(), "controller").unwrap();
            assert_eq!(back, spec, "{text}");
        }
    }
}
