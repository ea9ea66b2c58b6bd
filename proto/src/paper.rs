//! The constants of the paper (Wang et al. 2023) that every part of vavswarm measures
//! against: °F/°C, the comfort, relaxed and safe bands, working hours, work days, and the
//! case building's six zones. They live here, in the wire contract, because the plant, the
//! controllers, the recorder and the figures all read them, and a gateway or controller
//! written elsewhere should read the same ones.
//!
//! Bands are in °F, as the paper gives them: (low, high), low the heating set point and high
//! the cooling one.

/// °F per kelvin (and per °C): a temperature difference in K times this is one in °F.
pub const F_PER_K: f64 = 1.8;

/// °F → °C.
pub fn f_to_c(t_f: f64) -> f64 {
    (t_f - 32.0) / 1.8
}

/// °C → °F.
pub fn c_to_f(t_c: f64) -> f64 {
    t_c * 1.8 + 32.0
}

/// The comfort band, °F: the set points of comfort policy ON (71/74 °F), the band of the
/// reward's temperature loss and of the comfort violation figure.
pub const COMFORT_BAND_F: (f64, f64) = (71.0, 74.0);

/// The relaxed comfort band of the second violation figure, °F.
pub const RELAXED_BAND_F: (f64, f64) = (68.0, 77.0);

/// The safe band, °F: the hard limits every set point is kept inside, and the set points of
/// comfort policy OFF.
pub const SAFE_BAND_F: (f64, f64) = (60.0, 90.0);

/// Working hours on work days, h of the day: from 08:00 (inclusive) to 17:00 (exclusive).
pub const WORKING_HOURS: (f64, f64) = (8.0, 17.0);

/// The tolerance of the working-hours test, h: step starts are sums of 1/12 h, so 08:00 may
/// arrive as 7.999999999.
pub const HOUR_TOLERANCE: f64 = 1e-9;

/// `SimTime.day_of_week` of Sunday: the calendar (EnergyPlus's) numbers the days 1 (Sunday)
/// to 7 (Saturday).
pub const SUNDAY: u32 = 1;
/// `SimTime.day_of_week` of Monday.
pub const MONDAY: u32 = 2;
/// `SimTime.day_of_week` of Friday.
pub const FRIDAY: u32 = 6;

/// Whether a day is a work day: Monday to Friday, and not a holiday.
pub fn is_workday(day_of_week: u32, holiday: bool) -> bool {
    (MONDAY..=FRIDAY).contains(&day_of_week) && !holiday
}

/// Whether a step starting at `hour_of_day` (on a work day) is in working hours.
pub fn is_working_hour(hour_of_day: f64) -> bool {
    (WORKING_HOURS.0 - HOUR_TOLERANCE..WORKING_HOURS.1 - HOUR_TOLERANCE).contains(&hour_of_day)
}

/// Zones of the case building's plan A (the paper's open office), one VAV box each.
pub const DEFAULT_ZONES: usize = 6;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_round_trip_and_hit_the_fixed_points() {
        assert_eq!(c_to_f(0.0), 32.0);
        assert_eq!(c_to_f(100.0), 212.0);
        assert_eq!(f_to_c(32.0), 0.0);
        assert!((f_to_c(71.0) - 21.666_666_666_666_67).abs() < 1e-12);
        for t_f in [COMFORT_BAND_F.0, SAFE_BAND_F.1, -40.0] {
            assert!((c_to_f(f_to_c(t_f)) - t_f).abs() < 1e-12);
        }
    }

    #[test]
    fn bands_nest() {
        let inside = |inner: (f64, f64), outer: (f64, f64)| outer.0 < inner.0 && inner.1 < outer.1;
        assert!(inside(COMFORT_BAND_F, RELAXED_BAND_F));
        assert!(inside(RELAXED_BAND_F, SAFE_BAND_F));
    }

    #[test]
    fn work_days_and_working_hours() {
        assert!(!is_workday(SUNDAY, false));
        assert!(is_workday(MONDAY, false) && is_workday(FRIDAY, false));
        assert!(!is_workday(FRIDAY + 1, false), "Saturday");
        assert!(!is_workday(MONDAY, true), "a holiday");
        assert!(is_working_hour(8.0) && is_working_hour(8.0 - 1e-10));
        assert!(is_working_hour(16.99) && !is_working_hour(17.0));
        assert!(!is_working_hour(7.99) && !is_working_hour(f64::NAN));
    }
}
