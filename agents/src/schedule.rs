//! The case building's own rule-based thermostat schedule: the baseline every controller is
//! measured against. Weekdays 03:00–19:00 heating 71 °F / cooling 74 °F; all other hours,
//! weekends and holidays 65 °F / 80 °F.

use serde::{Deserialize, Serialize};
use vavswarm_proto::paper::COMFORT_BAND_F;

/// A dual set point in °F (the unit the paper and the building's operators use).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BandF {
    pub heating_f: f64,
    pub cooling_f: f64,
}

/// The building schedule: an occupied band on work days between two hours, a setback band
/// otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BuildingSchedule {
    /// First hour of the occupied band on work days (inclusive).
    pub occupied_from_h: f64,
    /// Hour the occupied band ends on work days (exclusive).
    pub occupied_to_h: f64,
    pub occupied: BandF,
    pub setback: BandF,
}

impl Default for BuildingSchedule {
    fn default() -> Self {
        BuildingSchedule {
            occupied_from_h: 3.0,
            occupied_to_h: 19.0,
            occupied: BandF {
                heating_f: COMFORT_BAND_F.0,
                cooling_f: COMFORT_BAND_F.1,
            },
            setback: BandF {
                heating_f: 65.0,
                cooling_f: 80.0,
            },
        }
    }
}

impl BuildingSchedule {
    /// Checks the hours (0–24, from before to) and the bands (finite, heating ≤ cooling);
    /// the zone agents clamp any band into the safe band 60–90 °F.
    pub fn validate(&self) -> Result<(), String> {
        if !(0.0..=24.0).contains(&self.occupied_from_h)
            || !(0.0..=24.0).contains(&self.occupied_to_h)
            || self.occupied_from_h >= self.occupied_to_h
        {
            return Err(format!(
                "occupied_from_h {} and occupied_to_h {} must be hours 0-24, from before to",
                self.occupied_from_h, self.occupied_to_h
            ));
        }
        for (name, band) in [("occupied", self.occupied), ("setback", self.setback)] {
            if !(band.heating_f.is_finite()
                && band.cooling_f.is_finite()
                && band.heating_f <= band.cooling_f)
            {
                return Err(format!(
                    "{name}: heating_f {} must be finite and at most cooling_f {}",
                    band.heating_f, band.cooling_f
                ));
            }
        }
        Ok(())
    }

    /// The band for a step starting at `hour_of_day` (fractional) of a day that is or is not a
    /// work day (Monday–Friday, not a holiday: take that from the simulator's calendar).
    pub fn band(&self, workday: bool, hour_of_day: f64) -> BandF {
        // A small tolerance: step starts are sums of 1/12 h and must not miss 03:00.
        let occupied = workday
            && hour_of_day >= self.occupied_from_h - 1e-9
            && hour_of_day < self.occupied_to_h - 1e-9;
        if occupied {
            self.occupied
        } else {
            self.setback
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weekdays_are_occupied_from_three_to_nineteen() {
        let s = BuildingSchedule::default();
        assert_eq!(s.band(true, 2.9167), s.setback);
        assert_eq!(s.band(true, 3.0), s.occupied);
        assert_eq!(
            s.band(true, 3.0 - 1e-12),
            s.occupied,
            "float sums of steps land on 3:00"
        );
        assert_eq!(s.band(true, 18.9167), s.occupied);
        assert_eq!(s.band(true, 19.0), s.setback);
        assert_eq!(s.band(false, 10.0), s.setback);
        assert_eq!(
            s.occupied,
            BandF {
                heating_f: 71.0,
                cooling_f: 74.0
            }
        );
        assert_eq!(
            s.setback,
            BandF {
                heating_f: 65.0,
                cooling_f: 80.0
            }
        );
    }

    #[test]
    fn validation_names_the_bad_field() {
        assert!(BuildingSchedule::default().validate().is_ok());
        let late = BuildingSchedule {
            occupied_from_h: 19.0,
            occupied_to_h: 3.0,
            ..Default::default()
        };
        assert!(late.validate().unwrap_err().contains("occupied_from_h"));
        let inverted = BuildingSchedule {
            setback: BandF {
                heating_f: 80.0,
                cooling_f: 65.0,
            },
            ..Default::default()
        };
        assert!(inverted.validate().unwrap_err().starts_with("setback"));
    }
}
