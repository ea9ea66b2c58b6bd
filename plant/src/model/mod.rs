//! Building models: floor-plan files, weather, and the EnergyPlus input written from them.
//!
//! ```no_run
//! use std::path::Path;
//! use vavswarm_plant::model::{FloorPlan, ModelSpec, RunPeriod, Variant, Weather, expand_objects, write_idf};
//! let plan = FloorPlan::builtin("plan-a")?;
//! let weather = Weather::resolve("greenville")?;
//! let spec = ModelSpec {
//!     plan: &plan,
//!     variant: Variant::Open,
//!     timesteps_per_hour: 12,
//!     run_period: RunPeriod::FULL_YEAR,
//!     design_days_idf: weather.design_days_idf()?,
//! };
//! let idf = write_idf(&spec)?;
//! let expanded = expand_objects(Path::new("/opt/energyplus"), &idf, Path::new("work"))?;
//! let epw = weather.write_epw(Path::new("work"))?;
//! # let _ = (expanded, epw);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod check;
mod envelope;
mod error;
mod expand;
mod floorplan;
mod geometry;
mod hvac;
mod idf;
mod names;
mod schedules;
mod surfaces;
mod text;
mod weather;

#[cfg(test)]
mod tests;

pub use envelope::{
    ConstructionSpec, Envelope, Glazing, Layer, OPAQUE_PRESETS, WINDOW_PRESETS, WindowSpec,
};
pub use error::ModelError;
pub use expand::expand_objects;
pub use floorplan::{
    BoundaryKind, FAN_PART_LOAD_KEYS, FloorPlan, Hvac, Interzone, Loads, PlanError, Variant,
    Window, Windows, Zone,
};
pub use geometry::{Adjacency, Facade, SharedWall, Strip, WallSegment};
pub use hvac::{THERMOSTAT, system_name};
pub use idf::{METERS, ModelSpec, RUN_YEAR, RunPeriod, write_idf};
pub use schedules::{HourlyProfile, Schedules, TemperatureUnit, Thermostat, ThermostatSetpoints};
pub use weather::{Weather, WeatherError};
