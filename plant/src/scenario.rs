//! A scenario: which building (a floor plan and its variant, or the user's own model), where
//! (weather), when (run period) and how finely (steps per hour). Preparing one writes the
//! EnergyPlus model (cached by content) and the weather file, ready to run.

use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::energyplus::{Engine, RunSpec, locate};
use crate::model::{self, FloorPlan, ModelSpec, Variant, Weather};

/// What can be wrong with a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{field}: {reason}")]
    Field { field: &'static str, reason: String },
    #[error(transparent)]
    Plan(#[from] model::PlanError),
    #[error(transparent)]
    Weather(#[from] model::WeatherError),
    #[error(transparent)]
    Model(#[from] model::ModelError),
    #[error("cannot write {}: {reason}", path.display())]
    Io { path: PathBuf, reason: String },
}

/// A month and day, written `MM-DD` (e.g. `01-04`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct MonthDay {
    pub month: u32,
    pub day: u32,
}

const DAYS_IN_MONTH: [u32; 12] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];

impl MonthDay {
    /// Day of a non-leap year, 1..=365.
    pub fn day_of_year(self) -> u32 {
        DAYS_IN_MONTH[..(self.month - 1) as usize]
            .iter()
            .sum::<u32>()
            + self.day
    }
}

impl FromStr for MonthDay {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("{s:?} is not a date: write MM-DD, e.g. 01-04");
        let (m, d) = s.trim().split_once(['-', '/']).ok_or_else(bad)?;
        let (month, day): (u32, u32) =
            (m.parse().map_err(|_| bad())?, d.parse().map_err(|_| bad())?);
        if !(1..=12).contains(&month) || day < 1 || day > DAYS_IN_MONTH[(month - 1) as usize] {
            return Err(format!("{s:?} is not a day of a (non-leap) year"));
        }
        Ok(MonthDay { month, day })
    }
}

impl TryFrom<String> for MonthDay {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl From<MonthDay> for String {
    fn from(d: MonthDay) -> String {
        format!("{:02}-{:02}", d.month, d.day)
    }
}

impl std::fmt::Display for MonthDay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:02}-{:02}", self.month, self.day)
    }
}

/// The simulated days, both ends included.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunPeriod {
    pub begin: MonthDay,
    pub end: MonthDay,
}

impl RunPeriod {
    /// January 1 to December 31.
    pub const FULL_YEAR: RunPeriod = RunPeriod {
        begin: MonthDay { month: 1, day: 1 },
        end: MonthDay { month: 12, day: 31 },
    };

    /// Number of simulated days.
    pub fn days(&self) -> u32 {
        self.end.day_of_year() + 1 - self.begin.day_of_year()
    }
}

/// Which building to simulate, where, when and how finely.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A shipped plan (`plan-a`, `plan-b`) or a floor-plan TOML file.
    #[serde(default = "default_plan")]
    pub plan: String,
    /// `open` (air boundaries between zones) or `closed` (solid partitions); default: the
    /// plan's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<Variant>,
    /// Instead of a plan: an EnergyPlus 25.2 model of your own (IDF or epJSON, with dual
    /// set-point thermostats). Its own run period and time step are used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
    /// A short location name (`greenville`, `phoenix`, ...) or an EPW file.
    #[serde(default = "default_location")]
    pub location: String,
    #[serde(default = "default_period")]
    pub run_period: RunPeriod,
    /// Control steps per hour (EnergyPlus zone time steps): 1, 2, 3, 4, 5, 6, 10, 12, ... 60.
    #[serde(default = "default_steps")]
    pub steps_per_hour: u32,
}

fn default_plan() -> String {
    "plan-a".into()
}
fn default_location() -> String {
    "greenville".into()
}
fn default_period() -> RunPeriod {
    RunPeriod::FULL_YEAR
}
fn default_steps() -> u32 {
    12
}

impl Default for Scenario {
    /// The paper's case: plan A open office in Greenville, a full year at 5-minute steps.
    fn default() -> Self {
        Scenario {
            plan: default_plan(),
            variant: None,
            model: None,
            location: default_location(),
            run_period: default_period(),
            steps_per_hour: default_steps(),
        }
    }
}

/// A scenario ready to run: files written, paths known.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The plan, when the scenario names one.
    pub plan: Option<FloorPlan>,
    pub variant: Option<Variant>,
    /// The EnergyPlus model to run (expanded, no templates left for our plans).
    pub model: PathBuf,
    /// The EPW file.
    pub weather: PathBuf,
    /// The location's name.
    pub location: String,
}

impl Prepared {
    /// A run of this scenario writing EnergyPlus's files into `output_dir`.
    pub fn run_spec(&self, output_dir: impl Into<PathBuf>) -> RunSpec {
        RunSpec::new(self.model.clone(), self.weather.clone(), output_dir)
    }
}

impl Scenario {
    /// Checks the fields that do not need files.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let field = |field, reason: String| Err(ScenarioError::Field { field, reason });
        if !(1..=60).contains(&self.steps_per_hour) || 60 % self.steps_per_hour != 0 {
            return field(
                "steps_per_hour",
                format!(
                    "{} must divide 60 (1, 2, 3, 4, 5, 6, 10, 12, 15, 20, 30 or 60)",
                    self.steps_per_hour
                ),
            );
        }
        if self.run_period.end < self.run_period.begin {
            return field(
                "run_period",
                format!(
                    "end {} is before begin {}",
                    self.run_period.end, self.run_period.begin
                ),
            );
        }
        Ok(())
    }

    /// Writes (or finds in the cache) the model and the weather file.
    pub fn prepare(&self, engine: &Engine) -> Result<Prepared, ScenarioError> {
        self.validate()?;
        let cache = locate::cache_home();
        let weather = Weather::resolve(&self.location)?;
        let weather_path = weather.write_epw(&cache.join("weather"))?;
        if let Some(model) = &self.model {
            return Ok(Prepared {
                plan: None,
                variant: None,
                model: model.clone(),
                weather: weather_path,
                location: weather.name().to_string(),
            });
        }
        let plan = if Path::new(&self.plan).is_file() {
            FloorPlan::load(&self.plan)?
        } else if FloorPlan::builtin_names().contains(&self.plan.as_str()) {
            FloorPlan::builtin(&self.plan)?
        } else {
            return Err(ScenarioError::Field {
                field: "plan",
                reason: format!(
                    "{:?} is neither a built-in plan ({}) nor a floor-plan file",
                    self.plan,
                    FloorPlan::builtin_names().join(", ")
                ),
            });
        };
        let variant = self.variant.unwrap_or_else(|| plan.default_variant());
        let spec = ModelSpec {
            plan: &plan,
            variant,
            timesteps_per_hour: self.steps_per_hour,
            run_period: model::RunPeriod {
                begin_month: self.run_period.begin.month,
                begin_day: self.run_period.begin.day,
                end_month: self.run_period.end.month,
                end_day: self.run_period.end.day,
            },
            design_days_idf: weather.design_days_idf()?,
        };
        let idf = model::write_idf(&spec)?;
        let model = cached_expansion(engine, &cache.join("models"), &idf)?;
        Ok(Prepared {
            plan: Some(plan),
            variant: Some(variant),
            model,
            weather: weather_path,
            location: weather.name().to_string(),
        })
    }
}

/// Expands the templates of `idf` once per distinct text; later calls reuse the file.
fn cached_expansion(engine: &Engine, cache: &Path, idf: &str) -> Result<PathBuf, ScenarioError> {
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    idf.hash(&mut hasher);
    engine.version().hash(&mut hasher);
    let dir = cache.join(format!("{:016x}", hasher.finish()));
    let path = dir.join("model.idf");
    if path.is_file() {
        return Ok(path);
    }
    let io = |path: &Path, e: std::io::Error| ScenarioError::Io {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let work = dir.with_extension(format!("work-{}", crate::files::unique_suffix()));
    std::fs::create_dir_all(&work).map_err(|e| io(&work, e))?;
    let expanded = model::expand_objects(engine.dir(), idf, &work)?;
    std::fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
    std::fs::write(dir.join("unexpanded.idf"), idf).map_err(|e| io(&dir, e))?;
    // Whole or not at all, so a parallel process never reads half a model.
    crate::files::write_whole(&path, expanded.as_bytes()).map_err(|e| io(&path, e))?;
    let _ = std::fs::remove_dir_all(&work);
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_parse_and_count() {
        let p = RunPeriod {
            begin: "01-04".parse().unwrap(),
            end: "01-06".parse().unwrap(),
        };
        assert_eq!(p.days(), 3);
        assert_eq!(RunPeriod::FULL_YEAR.days(), 365);
        assert!("02-30".parse::<MonthDay>().is_err());
        assert!("13-01".parse::<MonthDay>().is_err());
        assert!("jan 4".parse::<MonthDay>().unwrap_err().contains("MM-DD"));
    }

    #[test]
    fn bad_fields_are_named() {
        let s = Scenario {
            steps_per_hour: 7,
            ..Scenario::default()
        };
        assert!(
            s.validate()
                .unwrap_err()
                .to_string()
                .starts_with("steps_per_hour")
        );
        let text = "plan = \"plan-a\"\nrun_period = { begin = \"03-01\", end = \"02-01\" }\n";
        let s: Scenario = toml::from_str(text).unwrap();
        assert!(
            s.validate()
                .unwrap_err()
                .to_string()
                .starts_with("run_period")
        );
        let err = toml::from_str::<Scenario>("plann = \"plan-a\"")
            .unwrap_err()
            .to_string();
        assert!(err.contains("plann"), "{err}");
    }
}
