//! Hourly load profiles and the building's thermostat schedule, and their EnergyPlus
//! `Schedule:Compact` form.

use serde::{Deserialize, Serialize};

use super::check::in_range;
use super::text::{Idf, num};

/// A 24-value hourly profile (fraction of design level) for weekdays and for all other days.
/// Value `k` holds from hour `k` to hour `k+1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HourlyProfile {
    /// Monday to Friday, 24 fractions in [0, 1].
    pub weekday: Vec<f64>,
    /// Weekends and holidays, 24 fractions in [0, 1].
    pub weekend: Vec<f64>,
}

impl HourlyProfile {
    fn from_runs(weekday: &[(usize, f64)], weekend: &[(usize, f64)]) -> Self {
        let expand =
            |runs: &[(usize, f64)]| runs.iter().flat_map(|&(n, v)| [v].repeat(n)).collect();
        Self {
            weekday: expand(weekday),
            weekend: expand(weekend),
        }
    }
}

/// Unit of the thermostat temperatures in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TemperatureUnit {
    /// Degrees Celsius.
    #[default]
    C,
    /// Degrees Fahrenheit (converted to °C when the plan is used).
    F,
}

/// The rule-based building schedule: occupied set points on weekdays between
/// `occupied_start` and `occupied_end`, set-back set points at all other times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thermostat {
    /// Unit of the four temperatures below.
    pub unit: TemperatureUnit,
    /// Hour (0..24) the occupied set points begin on weekdays.
    pub occupied_start: u32,
    /// Hour (0..24) the occupied set points end on weekdays.
    pub occupied_end: u32,
    /// Heating set point while occupied.
    pub occupied_heating: f64,
    /// Cooling set point while occupied.
    pub occupied_cooling: f64,
    /// Heating set point otherwise.
    pub setback_heating: f64,
    /// Cooling set point otherwise.
    pub setback_cooling: f64,
}

impl Default for Thermostat {
    fn default() -> Self {
        Self {
            unit: TemperatureUnit::F,
            occupied_start: 3,
            occupied_end: 19,
            occupied_heating: 71.0,
            occupied_cooling: 74.0,
            setback_heating: 65.0,
            setback_cooling: 80.0,
        }
    }
}

/// Heating and cooling set points in °C.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermostatSetpoints {
    /// Heating set point, °C.
    pub heating: f64,
    /// Cooling set point, °C.
    pub cooling: f64,
}

impl Thermostat {
    fn to_c(&self, v: f64) -> f64 {
        match self.unit {
            TemperatureUnit::C => v,
            TemperatureUnit::F => (v - 32.0) * 5.0 / 9.0,
        }
    }

    /// Occupied set points, °C.
    pub fn occupied_c(&self) -> ThermostatSetpoints {
        ThermostatSetpoints {
            heating: self.to_c(self.occupied_heating),
            cooling: self.to_c(self.occupied_cooling),
        }
    }

    /// Set-back set points, °C.
    pub fn setback_c(&self) -> ThermostatSetpoints {
        ThermostatSetpoints {
            heating: self.to_c(self.setback_heating),
            cooling: self.to_c(self.setback_cooling),
        }
    }

    /// Set points in force on a weekday at `hour` (0..24), °C.
    pub fn weekday_at(&self, hour: u32) -> ThermostatSetpoints {
        if (self.occupied_start..self.occupied_end).contains(&hour) {
            self.occupied_c()
        } else {
            self.setback_c()
        }
    }
}

/// All schedules of a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Schedules {
    /// Fraction of design occupancy.
    pub occupancy: HourlyProfile,
    /// Fraction of design lighting power.
    pub lights: HourlyProfile,
    /// Fraction of design plug-load power.
    pub equipment: HourlyProfile,
    /// Zone thermostat set points (the baseline control).
    pub thermostat: Thermostat,
}

impl Default for Schedules {
    fn default() -> Self {
        Self {
            occupancy: HourlyProfile::from_runs(
                &[
                    (6, 0.0),
                    (1, 0.1),
                    (1, 0.2),
                    (4, 0.85),
                    (1, 0.5),
                    (4, 0.85),
                    (1, 0.3),
                    (4, 0.1),
                    (2, 0.05),
                ],
                &[(6, 0.0), (12, 0.05), (6, 0.0)],
            ),
            lights: HourlyProfile::from_runs(
                &[
                    (6, 0.05),
                    (1, 0.1),
                    (1, 0.3),
                    (9, 0.9),
                    (1, 0.5),
                    (2, 0.3),
                    (2, 0.2),
                    (1, 0.1),
                    (1, 0.05),
                ],
                &[(6, 0.05), (12, 0.1), (6, 0.05)],
            ),
            equipment: HourlyProfile::from_runs(
                &[(7, 0.4), (1, 0.6), (9, 0.9), (1, 0.6), (6, 0.4)],
                &[(6, 0.3), (12, 0.35), (6, 0.3)],
            ),
            thermostat: Thermostat::default(),
        }
    }
}

impl Schedules {
    /// Errors are (field, message).
    pub(crate) fn validate(&self) -> Result<(), (String, String)> {
        for (key, p) in [
            ("occupancy", &self.occupancy),
            ("lights", &self.lights),
            ("equipment", &self.equipment),
        ] {
            for (day, values) in [("weekday", &p.weekday), ("weekend", &p.weekend)] {
                let field = format!("schedules.{key}.{day}");
                if values.len() != 24 {
                    return Err((
                        field,
                        format!("has {} values; give 24, one per hour", values.len()),
                    ));
                }
                for (h, v) in values.iter().enumerate() {
                    if !(v.is_finite() && (0.0..=1.0).contains(v)) {
                        return Err((
                            format!("{field}[{h}]"),
                            format!("({v}) must be a fraction in [0, 1]"),
                        ));
                    }
                }
            }
        }
        let t = &self.thermostat;
        let f = |k: &str| format!("schedules.thermostat.{k}");
        if t.occupied_end > 24 {
            return Err((
                f("occupied_end"),
                format!("({}) must be an hour from 0 to 24", t.occupied_end),
            ));
        }
        if t.occupied_start >= t.occupied_end {
            return Err((
                f("occupied_start"),
                format!(
                    "({}) must be before occupied_end ({})",
                    t.occupied_start, t.occupied_end
                ),
            ));
        }
        for (k, v) in [
            ("occupied_heating", t.occupied_heating),
            ("occupied_cooling", t.occupied_cooling),
            ("setback_heating", t.setback_heating),
            ("setback_cooling", t.setback_cooling),
        ] {
            in_range(t.to_c(v), 5.0, 40.0, &f(k)).map_err(|(field, _)| {
                (
                    field,
                    format!(
                        "({v} °{:?}) must lie between 5 °C and 40 °C; check `unit`",
                        t.unit
                    ),
                )
            })?;
        }
        for (label, sp) in [("occupied", t.occupied_c()), ("setback", t.setback_c())] {
            if sp.heating >= sp.cooling {
                return Err((
                    f(&format!("{label}_heating")),
                    format!("must be below {label}_cooling"),
                ));
            }
        }
        Ok(())
    }

    /// Writes the schedule type limits and every schedule the model references.
    pub(crate) fn write(&self, idf: &mut Idf) {
        idf.object(
            "ScheduleTypeLimits",
            &[
                ("Fraction", "Name"),
                ("0", "Lower"),
                ("1", "Upper"),
                ("Continuous", "Numeric Type"),
            ],
        );
        idf.object(
            "ScheduleTypeLimits",
            &[
                ("Temperature", "Name"),
                ("-60", "Lower"),
                ("200", "Upper"),
                ("Continuous", "Numeric Type"),
                ("Temperature", "Unit Type"),
            ],
        );
        idf.object("ScheduleTypeLimits", &[("Any Number", "Name")]);
        idf.object(
            "ScheduleTypeLimits",
            &[
                ("On/Off", "Name"),
                ("0", "Lower"),
                ("1", "Upper"),
                ("Discrete", "Numeric Type"),
            ],
        );
        constant(idf, ALWAYS_ON, "On/Off", 1.0);
        profile(idf, OCCUPANCY, &self.occupancy);
        profile(idf, LIGHTS, &self.lights);
        profile(idf, EQUIPMENT, &self.equipment);
        let t = &self.thermostat;
        thermostat(idf, HEATING_SETPOINTS, t, |s| s.heating);
        thermostat(idf, COOLING_SETPOINTS, t, |s| s.cooling);
    }
}

/// Schedule names the rest of the model refers to.
pub(crate) const ALWAYS_ON: &str = "Always On";
pub(crate) const ACTIVITY: &str = "Activity Level";
pub(crate) const OCCUPANCY: &str = "Occupancy";
pub(crate) const LIGHTS: &str = "Lighting";
pub(crate) const EQUIPMENT: &str = "Equipment";
pub(crate) const HEATING_SETPOINTS: &str = "Heating Setpoints";
pub(crate) const COOLING_SETPOINTS: &str = "Cooling Setpoints";

pub(crate) fn constant(idf: &mut Idf, name: &str, limits: &str, value: f64) {
    idf.object(
        "Schedule:Constant",
        &[
            (name, "Name"),
            (limits, "Schedule Type Limits Name"),
            (&num(value), "Hourly Value"),
        ],
    );
}

/// Hour runs of equal value, as (end hour, value).
fn runs(values: &[f64]) -> Vec<(usize, f64)> {
    let mut out: Vec<(usize, f64)> = Vec::new();
    for (h, &v) in values.iter().enumerate() {
        match out.last_mut() {
            Some(last) if last.1 == v => last.0 = h + 1,
            _ => out.push((h + 1, v)),
        }
    }
    out
}

fn push_day(fields: &mut Vec<String>, days: &str, values: &[f64]) {
    fields.push(format!("For: {days}"));
    for (end, v) in runs(values) {
        fields.push(format!("Until: {end:02}:00"));
        fields.push(num(v));
    }
}

/// Loads: weekday profile also on the summer design day; zero on the winter design day so
/// heating is sized without internal gains (the usual conservative convention).
fn profile(idf: &mut Idf, name: &str, p: &HourlyProfile) {
    let mut fields = vec![name.to_string(), "Fraction".into(), "Through: 12/31".into()];
    push_day(&mut fields, "Weekdays SummerDesignDay", &p.weekday);
    push_day(&mut fields, "WinterDesignDay", &[0.0; 24]);
    push_day(&mut fields, "AllOtherDays", &p.weekend);
    idf.list("Schedule:Compact", &fields);
}

/// Set points: the occupied pattern also holds on both design days, so sizing sees the
/// set points the building runs at.
fn thermostat(
    idf: &mut Idf,
    name: &str,
    t: &Thermostat,
    pick: impl Fn(ThermostatSetpoints) -> f64,
) {
    let weekday: Vec<f64> = (0..24).map(|h| pick(t.weekday_at(h))).collect();
    let other = [pick(t.setback_c()); 24];
    let mut fields = vec![
        name.to_string(),
        "Temperature".into(),
        "Through: 12/31".into(),
    ];
    push_day(
        &mut fields,
        "Weekdays SummerDesignDay WinterDesignDay",
        &weekday,
    );
    push_day(&mut fields, "AllOtherDays", &other);
    idf.list("Schedule:Compact", &fields);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_convert_fahrenheit() {
        let s = Schedules::default();
        s.validate().unwrap();
        let occ = s.thermostat.weekday_at(3);
        assert!((occ.heating - 21.6667).abs() < 1e-3 && (occ.cooling - 23.3333).abs() < 1e-3);
        let back = s.thermostat.weekday_at(19);
        assert!((back.heating - 18.3333).abs() < 1e-3 && (back.cooling - 26.6667).abs() < 1e-3);
        assert_eq!(s.thermostat.weekday_at(2), back);
    }

    #[test]
    fn runs_compress_equal_hours() {
        assert_eq!(
            runs(&[0.0, 0.0, 1.0, 1.0, 0.5]),
            vec![(2, 0.0), (4, 1.0), (5, 0.5)]
        );
    }
}
