//! What a run takes and what each control step exposes. SI units throughout.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use vavswarm_proto::paper;

/// One simulation to run: an EnergyPlus 25.2 model (IDF or epJSON), its weather and where the
/// output goes.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The model, `.idf` or `.epJSON`. `HVACTemplate:*` objects are expanded by EnergyPlus.
    pub model: PathBuf,
    /// The EPW weather file.
    pub weather: PathBuf,
    /// Folder for EnergyPlus's output files (created if missing).
    pub output_dir: PathBuf,
    /// Zones to control, in this order; `None` takes every zone of the model that has a
    /// dual set-point thermostat, in the model's order.
    pub zones: Option<Vec<String>>,
}

impl RunSpec {
    /// A run of every controllable zone of `model`.
    pub fn new(
        model: impl Into<PathBuf>,
        weather: impl Into<PathBuf>,
        output_dir: impl Into<PathBuf>,
    ) -> Self {
        RunSpec {
            model: model.into(),
            weather: weather.into(),
            output_dir: output_dir.into(),
            zones: None,
        }
    }
}

/// A zone the run controls, as EnergyPlus knows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZoneInfo {
    /// The zone's name in the model.
    pub name: String,
    /// Floor area, m² (EnergyPlus's own figure; NaN, written null, where no model says: a
    /// real zone).
    #[serde(deserialize_with = "nan_if_null")]
    pub floor_area_m2: f64,
    /// Air volume, m³ (NaN, written null, where unknown).
    #[serde(deserialize_with = "nan_if_null")]
    pub volume_m3: f64,
}

/// A number written as null (serde_json's NaN) read back as NaN (`deserialize_with`).
pub fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The simulation calendar, from EnergyPlus itself (never from an assumed year).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimTime {
    pub month: u8,
    pub day: u8,
    /// 1 Sunday .. 7 Saturday.
    pub day_of_week: u8,
    /// Whether EnergyPlus marks the day as a holiday or special day.
    pub holiday: bool,
    pub day_of_year: u16,
    /// Hour of day at the START of the step, fractional (e.g. 8.25 for 08:15).
    pub hour_of_day: f64,
    /// Length of the step, hours.
    pub step_hours: f64,
}

impl SimTime {
    /// Monday to Friday and not a holiday.
    pub fn is_workday(&self) -> bool {
        paper::is_workday(u32::from(self.day_of_week), self.holiday)
    }

    /// Whether the step starts in the paper's working hours (08:00–17:00 on a work day).
    pub fn in_working_hours(&self) -> bool {
        self.is_workday() && paper::is_working_hour(self.hour_of_day)
    }
}

/// Outdoor conditions at the step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Site {
    pub outdoor_drybulb_c: f64,
    pub outdoor_rh_pct: f64,
}

/// One zone at the start of a step (its state at the end of the previous one).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ZoneReading {
    /// Zone mean air temperature, °C.
    pub temperature_c: f64,
    /// Zone air relative humidity, %.
    pub rh_pct: f64,
    /// Heating set point in force during the previous step, °C.
    pub heating_setpoint_c: f64,
    /// Cooling set point in force during the previous step, °C.
    pub cooling_setpoint_c: f64,
}

/// Electricity used in one step, J (EnergyPlus meters, per zone time step).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StepEnergy {
    /// `Electricity:HVAC`: everything HVAC.
    pub hvac_j: f64,
    /// `Heating:Electricity`.
    pub heating_j: f64,
    /// `Cooling:Electricity`.
    pub cooling_j: f64,
    /// `Fans:Electricity`.
    pub fans_j: f64,
}

impl std::ops::AddAssign for StepEnergy {
    fn add_assign(&mut self, other: StepEnergy) {
        self.hvac_j += other.hvac_j;
        self.heating_j += other.heating_j;
        self.cooling_j += other.cooling_j;
        self.fans_j += other.fans_j;
    }
}

/// What a controller sees at the start of control step `step`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Control step within the run period, from 0 (sizing and warm-up never count).
    pub step: u64,
    pub time: SimTime,
    pub site: Site,
    /// One reading per controlled zone, in [`RunSummary::zones`] order.
    pub zones: Vec<ZoneReading>,
    /// Electricity used during the previous step (zero at step 0).
    pub last_step_energy: StepEnergy,
}

/// Heating and cooling set points for one zone, °C.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ZoneSetpoints {
    pub heating_c: f64,
    pub cooling_c: f64,
}

impl ZoneSetpoints {
    /// From °F, the unit the paper speaks.
    pub fn from_fahrenheit(heating_f: f64, cooling_f: f64) -> Self {
        ZoneSetpoints {
            heating_c: paper::f_to_c(heating_f),
            cooling_c: paper::f_to_c(cooling_f),
        }
    }
}

/// What a controller asks of each zone for one step: explicit set points, or `None` to hand
/// the zone back to the model's own thermostat schedule.
pub type Actuation = Vec<Option<ZoneSetpoints>>;

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// The controlled zones, in observation order.
    pub zones: Vec<ZoneInfo>,
    /// Control steps observed.
    pub steps: u64,
    /// Steps per hour of the model.
    pub steps_per_hour: u32,
    /// Electricity over every simulated step of the run period, J.
    pub energy: StepEnergy,
    /// Whether the controller stopped the run before the end of the run period.
    pub stopped_early: bool,
    /// EnergyPlus's output folder.
    pub output_dir: PathBuf,
    /// Warnings EnergyPlus wrote to its error file.
    pub warnings: u32,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_points_from_fahrenheit() {
        let sp = ZoneSetpoints::from_fahrenheit(71.0, 90.0);
        assert!((sp.heating_c - 21.6667).abs() < 1e-4);
        assert!((paper::c_to_f(sp.cooling_c) - 90.0).abs() < 1e-12);
    }

    #[test]
    fn workdays_follow_energyplus_day_numbers() {
        let mut t = SimTime {
            month: 1,
            day: 2,
            day_of_week: 2,
            holiday: false,
            day_of_year: 2,
            hour_of_day: 8.0,
            step_hours: 1.0 / 12.0,
        };
        assert!(t.is_workday() && t.in_working_hours());
        t.hour_of_day = 17.0;
        assert!(!t.in_working_hours());
        t.day_of_week = 1; // Sunday
        assert!(!t.is_workday());
        t.day_of_week = 3;
        t.holiday = true;
        assert!(!t.is_workday());
    }
}
