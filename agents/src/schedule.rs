//! The case building's own rule-based thermostat schedule: the baseline every controller is
//! measured against. Weekdays 03:00–19:00 heating 71 °F / cooling 74 °F; all other hours,
//! weekends and holidays 65 °F / 80 °F.

use serde::{Deserialize, Serialize};

/// A dual set point in °F (the unit the paper and the building's operators use).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BandF {
    pub heating_f: f64,
    pub cooling_f: f64,
}

/// The building schedule: an occupied band on work days between two hours, a setback band
/// otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
                heating_f: 71.0,
                cooling_f: 74.0,
            },
            setback: BandF {
                heating_f: 65.0,
                cooling_f: 80.0,
            },
        }
    }
}

impl BuildingSchedule {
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
}
