//! The controller kinds a swarm file can name: one table, `kinds!` below, lists each kind
//! once (its name in a swarm file, its variant of [`ControllerSpec`], its settings type), and
//! each kind's own file says everything else about it by implementing `Kind`: how it is
//! built and loaded, how its settings are checked, whether and how it learns, its seed, how
//! it is frozen. Adding a controller is its own file here plus one line in the table.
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

mod dqn;
mod maddpg;
mod mpc;
mod optimal_start;
mod pid;
mod schedule;

use std::path::Path;

use anyhow::{Result, anyhow};
use serde::{Deserialize, Serialize};
use vavswarm_agents::{
    BuildingSchedule, Controller, DqnConfig, MaddpgConfig, MpcConfig, OptimalStartConfig,
    PidConfig, RewardConfig,
};

/// What a controller kind is, beyond its settings: implemented once per kind, in its file.
pub(crate) trait Kind {
    /// Makes the controller, from the checkpoint folder `checkpoint` if given.
    fn build(&self, checkpoint: Option<&Path>) -> Result<Box<dyn Controller>>;

    /// Checks the settings against a swarm of `zones` zones whose run lasts `run_days` days
    /// (`at`: where the settings are in the file; `from_checkpoint`: whether it starts from
    /// one).
    fn validate(&self, at: &str, zones: usize, run_days: u32, from_checkpoint: bool) -> Result<()>;

    /// How it learns across epochs, for the kinds that do.
    fn learning(&self) -> Option<Learning> {
        None
    }

    /// Switches a learning controller to training or frozen.
    fn set_training(&mut self, _training: bool) {}

    /// Makes it a controller that never learns (a shadow); by default, frozen.
    fn freeze(&mut self) {
        self.set_training(false);
    }

    /// Sets the seed of every random choice of the controller.
    fn set_seed(&mut self, _seed: u64) {}

    /// The reward settings the recorder scores every step with (the paper's by default).
    fn reward(&self) -> RewardConfig {
        RewardConfig::default()
    }
}

/// How a learning kind learns: what its checkpoint holds and how long it learns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Learning {
    /// The file a checkpoint folder of this kind must hold.
    pub checkpoint_file: &'static str,
    /// The file of its checkpoint that holds the replay buffer, if it saves one.
    pub replay_file: Option<&'static str>,
    /// At most this many training epochs (the MPC's identification is one), if bounded.
    pub max_epochs: Option<u32>,
    /// Whether a shadow of this kind needs a checkpoint to control with (it cannot learn from
    /// commands no zone applies).
    pub shadow_needs_checkpoint: bool,
}

/// `zones = N` of a kind's settings against the swarm's zone count.
pub(crate) fn zones_match(at: &str, n: usize, zones: usize) -> Result<()> {
    if n == zones {
        Ok(())
    } else {
        Err(anyhow!(
            "{at}.zones: {n} but zones.count is {zones} (give zones = {zones} in [{at}])"
        ))
    }
}

/// A kind that searches the 2^zones joint actions: how many zones it can take.
pub(crate) fn joint_action_fits(at: &str, kind: &str, zones: usize) -> Result<()> {
    if zones > 16 {
        anyhow::bail!(
            "{at}.kind = {kind:?} searches the 2^zones joint actions: {zones} zones is too many (at most 16)"
        );
    }
    Ok(())
}

/// The table: each kind once, as `Variant(Settings) = "name"`, with its doc. It makes
/// [`ControllerSpec`], [`KINDS`] and the dispatch to each kind's [`Kind`].
macro_rules! kinds {
    ($($(#[$doc:meta])* $variant:ident($settings:ty) = $name:literal,)*) => {
        /// A controller and its settings.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind")]
        pub enum ControllerSpec {
            $($(#[$doc])* #[serde(rename = $name)] $variant($settings),)*
            /// No controller: every zone follows its fall-back schedule.
            #[serde(rename = "none")]
            None,
        }

        /// The kinds, as a swarm file names them.
        pub(crate) const KINDS: &[&str] = &[$($name,)* "none"];

        impl ControllerSpec {
            /// The kind's name in a swarm file.
            pub fn kind(&self) -> &'static str {
                match self {
                    $(ControllerSpec::$variant(_) => $name,)*
                    ControllerSpec::None => "none",
                }
            }

            /// The default settings of kind `kind`.
            pub fn of_kind(kind: &str) -> Result<ControllerSpec> {
                Ok(match kind {
                    $($name => ControllerSpec::$variant(<$settings>::default()),)*
                    "none" => ControllerSpec::None,
                    other => anyhow::bail!(
                        "{other:?} is not a controller kind; the known ones are {}",
                        KINDS.join(", ")
                    ),
                })
            }

            fn as_kind(&self) -> Option<&dyn Kind> {
                match self {
                    $(ControllerSpec::$variant(settings) => Some(settings),)*
                    ControllerSpec::None => None,
                }
            }

            fn as_kind_mut(&mut self) -> Option<&mut dyn Kind> {
                match self {
                    $(ControllerSpec::$variant(settings) => Some(settings),)*
                    ControllerSpec::None => None,
                }
            }
        }
    };
}

kinds! {
    /// A rule-based schedule: comfort band in occupied hours, a setback band otherwise (by
    /// default the building's own).
    Schedule(BuildingSchedule) = "schedule",
    /// Occupancy scheduling with optimal start (ASHRAE Guideline 36's manner): each zone's
    /// comfort policy started as late as its learned warm-up or cool-down rate allows.
    OptimalStart(OptimalStartConfig) = "optimal-start",
    /// One PID loop per zone on the comfort margin, its output time-proportioned into the
    /// comfort policy.
    Pid(PidConfig) = "pid",
    /// A thermal model identified from the bus and a search over the joint ON/OFF action.
    Mpc(MpcConfig) = "mpc",
    /// The paper's MADDPG: one actor per zone, a centralised critic per zone.
    Maddpg(MaddpgConfig) = "maddpg",
    /// The paper's deep Q-network over the joint ON/OFF action (and our options to it).
    Dqn(DqnConfig) = "dqn",
}

impl Default for ControllerSpec {
    fn default() -> Self {
        ControllerSpec::Schedule(BuildingSchedule::default())
    }
}

impl ControllerSpec {
    /// Makes the controller, from the checkpoint in `checkpoint` if given (resume training, or
    /// evaluate); `None` for kind `none`.
    pub fn build(&self, checkpoint: Option<&Path>) -> Result<Option<Box<dyn Controller>>> {
        self.as_kind().map(|k| k.build(checkpoint)).transpose()
    }

    /// How it learns across epochs, for the kinds that do: `vavswarm train` runs those.
    pub fn learning(&self) -> Option<Learning> {
        self.as_kind().and_then(Kind::learning)
    }

    /// Whether it learns across epochs (and so has a checkpoint).
    pub fn learns(&self) -> bool {
        self.learning().is_some()
    }

    /// The file a checkpoint of this kind must hold, for the kinds that have one.
    pub fn checkpoint_file(&self) -> Option<&'static str> {
        self.learning().map(|l| l.checkpoint_file)
    }

    /// The file of its checkpoint that holds the replay buffer, for a learner that saves one.
    pub fn replay_file(&self) -> Option<&'static str> {
        self.learning().and_then(|l| l.replay_file)
    }

    /// Switches a learning controller to training or frozen (the MPC has no such switch:
    /// without a model it identifies one, with one it only controls).
    pub fn set_training(&mut self, training: bool) {
        if let Some(k) = self.as_kind_mut() {
            k.set_training(training);
        }
    }

    /// Makes it a controller that never learns, as a shadow must be (its commands are not
    /// applied, so it would learn from another controller's doing).
    pub fn freeze(&mut self) {
        if let Some(k) = self.as_kind_mut() {
            k.freeze();
        }
    }

    /// Sets the seed of every random choice of the controller.
    pub fn set_seed(&mut self, seed: u64) {
        if let Some(k) = self.as_kind_mut() {
            k.set_seed(seed);
        }
    }

    /// The paper's reward settings the recorder scores every step with: the DQN's own, the
    /// paper's defaults for every other kind.
    pub fn reward(&self) -> RewardConfig {
        self.as_kind().map(Kind::reward).unwrap_or_default()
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
        match self.as_kind() {
            Some(k) => k.validate(at, zones, run_days, from_checkpoint),
            None => Ok(()),
        }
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
    fn every_kind_in_the_table_parses_builds_validates_and_says_how_it_learns() {
        for kind in KINDS {
            let spec = ControllerSpec::of_kind(kind).unwrap();
            assert_eq!(spec.kind(), *kind);
            let table: toml::Table = format!("kind = {kind:?}").parse().unwrap();
            assert_eq!(spec_from_table(table, "controller").unwrap(), spec);
            spec.validate("controller", 6, 365, false)
                .unwrap_or_else(|e| panic!("{kind}: {e}"));
            let built = spec.build(None).unwrap_or_else(|e| panic!("{kind}: {e:#}"));
            assert_eq!(built.is_some(), *kind != "none", "{kind}");
            if let Some(learning) = spec.learning() {
                assert!(learning.checkpoint_file.ends_with(".json"), "{kind}");
                let mut frozen = spec.clone();
                frozen.freeze();
                frozen
                    .validate("controller", 6, 365, true)
                    .unwrap_or_else(|e| panic!("{kind} frozen: {e}"));
            }
        }
        let learners: Vec<&str> = KINDS
            .iter()
            .filter(|k| ControllerSpec::of_kind(k).unwrap().learns())
            .copied()
            .collect();
        assert_eq!(learners, ["mpc", "maddpg", "dqn"]);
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
