//! EnergyPlus 25.2, found or provisioned, and one simulation run step by step.
//!
//! ```no_run
//! use vavswarm_plant::energyplus::{Engine, RunSpec, Simulation};
//! let engine = Engine::find_or_provision()?;
//! let spec = RunSpec::new("model.idf", "weather.epw", "out");
//! let mut sim = Simulation::start(&engine, spec)?;
//! while let Some(obs) = sim.next_observation() {
//!     // look at obs.zones[i].temperature_c, obs.last_step_energy.hvac_j, ...
//!     sim.hold()?; // or sim.actuate(...) with per-zone set points
//! }
//! let summary = sim.finish()?;
//! # Ok::<(), vavswarm_plant::energyplus::EnergyPlusError>(())
//! ```

mod api;
mod errfile;
pub mod handoff;
mod input;
pub mod locate;
pub mod meters;
mod run;
mod simulation;
mod types;

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use api::ApiDataPoint;
pub use errfile::severe_lines;
pub use locate::Source;
pub use run::{Decision, METERS, StepHandler, run};
pub use simulation::Simulation;
pub use types::*;

/// Everything that can go wrong finding, loading or running EnergyPlus.
#[derive(Debug, thiserror::Error)]
pub enum EnergyPlusError {
    /// `ENERGYPLUS_DIR` names a folder without the engine.
    #[error(
        "ENERGYPLUS_DIR={} holds no EnergyPlus {} ({} and Energy+.idd are missing); \
         point it at the folder with libenergyplusapi, or unset it to let vavswarm install one",
        path.display(), locate::REQUIRED_VERSION, locate::LIBRARY_NAME
    )]
    NotAnInstall { path: PathBuf },
    /// Installing from PyPI failed.
    #[error("cannot provision EnergyPlus: {reason}")]
    Provision { reason: String },
    /// The library would not load.
    #[error("cannot load EnergyPlus from {}: {reason}", path.display())]
    Load { path: PathBuf, reason: String },
    /// The library is not 25.2.
    #[error(
        "EnergyPlus in {} is version {found}, vavswarm needs {}; set ENERGYPLUS_DIR to a {} install \
         or unset it to use the provisioned one",
        path.display(), locate::REQUIRED_VERSION, locate::REQUIRED_VERSION
    )]
    WrongVersion { path: PathBuf, found: String },
    /// A file the run needs is missing or unreadable.
    #[error("{what} {}: {reason}", path.display())]
    Input {
        what: &'static str,
        path: PathBuf,
        reason: String,
    },
    /// The model lacks what control needs.
    #[error("the model {} cannot be controlled: {reason}", model.display())]
    Uncontrollable { model: PathBuf, reason: String },
    /// EnergyPlus itself failed (exit code 1).
    #[error("EnergyPlus failed on {}:\n  {}\n(full log: {})", model.display(), severe.join("\n  "), err_file.display())]
    Failed {
        model: PathBuf,
        severe: Vec<String>,
        err_file: PathBuf,
    },
    /// A step's command was not applicable.
    #[error("bad actuation at step {step}: {reason}")]
    Actuation { step: u64, reason: String },
    /// The step handler panicked inside the EnergyPlus callback (caught there).
    #[error("the controller panicked at step {step}: {message}")]
    ControllerPanic { step: u64, message: String },
    /// The simulation thread ended without reporting (should not happen).
    #[error("the simulation thread ended unexpectedly: {0}")]
    Thread(String),
}

/// A loaded EnergyPlus 25.2 engine. Cheap to clone; many runs may use one engine, each on its
/// own thread.
#[derive(Clone)]
pub struct Engine {
    api: Arc<api::Api>,
    source: Source,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("dir", &self.api.dir())
            .field("version", &self.api.version())
            .field("source", &self.source)
            .finish()
    }
}

impl Engine {
    /// Finds EnergyPlus 25.2 (see [`locate`]) or installs it into the cache, then loads it.
    pub fn find_or_provision() -> Result<Engine, EnergyPlusError> {
        let (dir, source) = locate::find_or_provision()?;
        Ok(Engine {
            api: api::Api::load(&dir)?,
            source,
        })
    }

    /// Loads the engine from a given install folder.
    pub fn from_dir(dir: &Path) -> Result<Engine, EnergyPlusError> {
        if !locate::is_install(dir) {
            return Err(EnergyPlusError::NotAnInstall {
                path: dir.to_path_buf(),
            });
        }
        Ok(Engine {
            api: api::Api::load(dir)?,
            source: Source::Environment,
        })
    }

    /// The install folder (holds `energyplus`, `ExpandObjects`, `Energy+.idd`).
    pub fn dir(&self) -> &Path {
        self.api.dir()
    }

    /// The engine's version string.
    pub fn version(&self) -> String {
        self.api.version()
    }

    /// Where the engine was found.
    pub fn source(&self) -> Source {
        self.source
    }

    /// The plain `energyplus` command of this install (for comparisons and benchmarks).
    pub fn cli(&self) -> PathBuf {
        self.dir().join("energyplus")
    }
}
