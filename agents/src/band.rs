//! The paper's logical → physical action: a comfort policy (CCR ON/OFF) becomes a pair of
//! set points, every set point is kept inside the safe band, and a zone's temperature against
//! its set points says what its VAV box is doing.
//!
//! The bands are defined in °F, as the paper gives them ([`vavswarm_proto::paper`]);
//! everything that leaves this module is in °C, as the wire contract carries it.

use vavswarm_proto::paper::{
    self, COMFORT_BAND_F, HOUR_TOLERANCE, SAFE_BAND_F, WORKING_HOURS, f_to_c,
};
use vavswarm_proto::v1::{ComfortPolicy, PhysicalStatus, Setpoints, SimTime};

use crate::schedule::{BandF, BuildingSchedule};

/// A set point this close to a safe edge (°C) is snapped onto it without counting as
/// clamped: a controller's own °F → °C conversion may differ from ours in the last bits.
const CLAMP_TOLERANCE_C: f64 = 1e-6;

/// A band in °F as set points in °C.
pub(crate) fn band_setpoints(band: BandF) -> Setpoints {
    Setpoints {
        heating_c: f_to_c(band.heating_f),
        cooling_c: f_to_c(band.cooling_f),
    }
}

/// A zone's policy (true = ON) as the wire carries it.
pub(crate) fn to_policy(on: bool) -> ComfortPolicy {
    if on {
        ComfortPolicy::On
    } else {
        ComfortPolicy::Off
    }
}

/// The set points of a comfort policy: ON = 71/74 °F, OFF = the safe band 60/90 °F.
/// `Unspecified` has no set points.
pub(crate) fn policy_setpoints(policy: ComfortPolicy) -> Option<Setpoints> {
    match policy {
        ComfortPolicy::On => Some(band_setpoints(BandF {
            heating_f: COMFORT_BAND_F.0,
            cooling_f: COMFORT_BAND_F.1,
        })),
        ComfortPolicy::Off => Some(safe_band()),
        ComfortPolicy::Unspecified => None,
    }
}

/// The safe band 60–90 °F as set points in °C.
pub(crate) fn safe_band() -> Setpoints {
    band_setpoints(BandF {
        heating_f: SAFE_BAND_F.0,
        cooling_f: SAFE_BAND_F.1,
    })
}

/// Forces set points into the safe band (the hard constraint) and makes heating ≤ cooling.
/// A NaN heating set point becomes the band's lower edge, a NaN cooling one its upper edge;
/// crossed set points (heating above cooling) both become their midpoint. Returns the safe
/// set points and whether anything had to change.
pub(crate) fn clamp_to_safe_band(setpoints: Setpoints) -> (Setpoints, bool) {
    let safe = safe_band();
    let clamp_one = |value: f64, if_nan: f64| -> (f64, bool) {
        if value.is_nan() {
            return (if_nan, true);
        }
        let clamped = value.clamp(safe.heating_c, safe.cooling_c);
        (clamped, (clamped - value).abs() > CLAMP_TOLERANCE_C)
    };
    let (mut heating_c, heating_clamped) = clamp_one(setpoints.heating_c, safe.heating_c);
    let (mut cooling_c, cooling_clamped) = clamp_one(setpoints.cooling_c, safe.cooling_c);
    let crossed = heating_c > cooling_c;
    if crossed {
        // Both are inside the band, so their midpoint is too.
        let mid_c = 0.5 * (heating_c + cooling_c);
        heating_c = mid_c;
        cooling_c = mid_c;
    }
    (
        Setpoints {
            heating_c,
            cooling_c,
        },
        heating_clamped || cooling_clamped || crossed,
    )
}

/// What a VAV box does at `temperature_c` under `setpoints`: below the heating set point it
/// heats, above the cooling set point it cools, in between it idles. `Unspecified` when the
/// temperature or a set point is NaN.
pub(crate) fn physical_status(temperature_c: f64, setpoints: &Setpoints) -> PhysicalStatus {
    if temperature_c.is_nan() || setpoints.heating_c.is_nan() || setpoints.cooling_c.is_nan() {
        PhysicalStatus::Unspecified
    } else if temperature_c < setpoints.heating_c {
        PhysicalStatus::Heating
    } else if temperature_c > setpoints.cooling_c {
        PhysicalStatus::Cooling
    } else {
        PhysicalStatus::Idle
    }
}

/// Whether the simulator's calendar says work day: Monday–Friday and not a holiday.
pub(crate) fn is_workday(time: &SimTime) -> bool {
    paper::is_workday(time.day_of_week, time.holiday)
}

/// Whether the step starting `hours_ahead` hours after the start of `time`'s step falls in
/// working hours (work days 08:00–17:00, as the plant sets `SiteObservation.working_hours`).
/// For forecasts: the flag of the current step should be taken from the site itself. A
/// later day's holiday is not known and taken as no holiday; a NaN hour is never working.
pub(crate) fn working_hours_ahead(time: &SimTime, hours_ahead: f64) -> bool {
    let hour = time.hour_of_day + hours_ahead;
    if !hour.is_finite() {
        return false;
    }
    // The same tolerance as the plant: step starts are sums of 1/12 h.
    let days = ((hour + HOUR_TOLERANCE) / 24.0).floor();
    let hour = hour - 24.0 * days;
    let day = SimTime {
        // day_of_week runs 1..=7; keep it there whatever the offset.
        day_of_week: ((i64::from(time.day_of_week) - 1 + days as i64).rem_euclid(7) + 1) as u32,
        holiday: time.holiday && days == 0.0,
        ..*time
    };
    is_workday(&day) && paper::is_working_hour(hour)
}

/// Hours from the start of `time`'s step to the start of working hours: 0 inside them, the
/// hours to the next work day's 08:00 otherwise (a later day's holiday is not known and taken
/// as no holiday). NaN for a NaN hour.
pub(crate) fn hours_until_working(time: &SimTime) -> f64 {
    if !time.hour_of_day.is_finite() {
        return f64::NAN;
    }
    for days in 0..8u32 {
        let day = SimTime {
            day_of_week: (time.day_of_week + 6 + days) % 7 + 1,
            holiday: time.holiday && days == 0,
            ..*time
        };
        let offset = 24.0 * f64::from(days) - time.hour_of_day;
        if is_workday(&day) && offset + WORKING_HOURS.1 > HOUR_TOLERANCE {
            return (offset + WORKING_HOURS.0).max(0.0);
        }
    }
    f64::INFINITY // no work day in a week: a calendar without Mondays to Fridays
}

/// The building schedule's set points (°C, inside the safe band) for a step starting at
/// `time`. A NaN hour of day falls on the setback band, as every comparison with it fails.
pub(crate) fn schedule_setpoints(schedule: &BuildingSchedule, time: &SimTime) -> Setpoints {
    let band = schedule.band(is_workday(time), time.hour_of_day);
    clamp_to_safe_band(band_setpoints(band)).0
}

#[cfg(test)]
mod tests {
    use super::*;
    use vavswarm_proto::paper::c_to_f;

    fn assert_f(value_c: f64, expected_f: f64) {
        assert!(
            (c_to_f(value_c) - expected_f).abs() < 1e-9,
            "{} °F, expected {expected_f} °F",
            c_to_f(value_c)
        );
    }

    #[test]
    fn policies_map_to_the_papers_bands() {
        assert_eq!(to_policy(true), ComfortPolicy::On);
        assert_eq!(to_policy(false), ComfortPolicy::Off);
        let on = policy_setpoints(ComfortPolicy::On).unwrap();
        assert_f(on.heating_c, 71.0);
        assert_f(on.cooling_c, 74.0);
        let off = policy_setpoints(ComfortPolicy::Off).unwrap();
        assert_f(off.heating_c, 60.0);
        assert_f(off.cooling_c, 90.0);
        assert_eq!(policy_setpoints(ComfortPolicy::Unspecified), None);
    }

    #[test]
    fn set_points_outside_the_safe_band_are_clamped() {
        let (sp, clamped) = clamp_to_safe_band(Setpoints {
            heating_c: f_to_c(50.0),
            cooling_c: f_to_c(100.0),
        });
        assert!(clamped);
        assert_f(sp.heating_c, 60.0);
        assert_f(sp.cooling_c, 90.0);

        let inside = Setpoints {
            heating_c: f_to_c(68.0),
            cooling_c: f_to_c(78.0),
        };
        assert_eq!(clamp_to_safe_band(inside), (inside, false));
        // The edges themselves are allowed.
        assert_eq!(clamp_to_safe_band(safe_band()), (safe_band(), false));
    }

    #[test]
    fn nan_and_crossed_set_points_are_made_safe() {
        let (sp, clamped) = clamp_to_safe_band(Setpoints {
            heating_c: f64::NAN,
            cooling_c: f64::NAN,
        });
        assert!(clamped);
        assert_eq!(sp, safe_band());

        let (sp, clamped) = clamp_to_safe_band(Setpoints {
            heating_c: f64::INFINITY,
            cooling_c: f64::NEG_INFINITY,
        });
        assert!(clamped);
        assert!(sp.heating_c <= sp.cooling_c);
        assert_f(sp.heating_c, 75.0);

        let (sp, clamped) = clamp_to_safe_band(Setpoints {
            heating_c: 24.0,
            cooling_c: 22.0,
        });
        assert!(clamped);
        assert!((sp.heating_c - 23.0).abs() < 1e-12 && (sp.cooling_c - 23.0).abs() < 1e-12);
    }

    #[test]
    fn status_follows_the_temperature_against_the_set_points() {
        let sp = Setpoints {
            heating_c: 21.0,
            cooling_c: 24.0,
        };
        assert_eq!(physical_status(20.0, &sp), PhysicalStatus::Heating);
        assert_eq!(physical_status(21.0, &sp), PhysicalStatus::Idle);
        assert_eq!(physical_status(24.5, &sp), PhysicalStatus::Cooling);
        assert_eq!(physical_status(f64::NAN, &sp), PhysicalStatus::Unspecified);
    }

    #[test]
    fn working_hours_ahead_follow_the_calendar_across_midnight() {
        let friday_7 = SimTime {
            day_of_week: 6,
            hour_of_day: 7.0,
            ..Default::default()
        };
        assert!(!working_hours_ahead(&friday_7, 0.0));
        assert!(working_hours_ahead(&friday_7, 1.0), "08:00 is in");
        assert!(
            working_hours_ahead(&friday_7, 9.0 + 55.0 / 60.0),
            "16:55 is in"
        );
        assert!(!working_hours_ahead(&friday_7, 10.0), "17:00 is out");
        // Friday 07:00 + 25 h = Saturday 08:00; + 73 h = Monday 08:00.
        assert!(!working_hours_ahead(&friday_7, 25.0));
        assert!(working_hours_ahead(&friday_7, 73.0));
        // Saturday 23:00 + 9 h = Sunday 08:00: still no work.
        let saturday_23 = SimTime {
            day_of_week: 7,
            hour_of_day: 23.0,
            ..Default::default()
        };
        assert!(!working_hours_ahead(&saturday_23, 9.0));
        assert!(working_hours_ahead(&saturday_23, 33.0), "Monday 08:00");
        let holiday = SimTime {
            holiday: true,
            ..friday_7
        };
        assert!(!working_hours_ahead(&holiday, 1.0));
        assert!(!working_hours_ahead(&friday_7, f64::NAN));
    }

    #[test]
    fn schedule_follows_the_calendar() {
        let schedule = BuildingSchedule::default();
        let monday_10 = SimTime {
            day_of_week: 2,
            hour_of_day: 10.0,
            ..Default::default()
        };
        let sp = schedule_setpoints(&schedule, &monday_10);
        assert_f(sp.heating_c, 71.0);
        assert_f(sp.cooling_c, 74.0);
        let holiday = SimTime {
            holiday: true,
            ..monday_10
        };
        assert_f(schedule_setpoints(&schedule, &holiday).heating_c, 65.0);
        let sunday = SimTime {
            day_of_week: 1,
            ..monday_10
        };
        assert_f(schedule_setpoints(&schedule, &sunday).cooling_c, 80.0);
    }

    #[test]
    fn hours_until_working_counts_to_the_next_work_days_eight_oclock() {
        let at = |day_of_week: u32, hour_of_day: f64, holiday: bool| SimTime {
            day_of_week,
            hour_of_day,
            holiday,
            ..Default::default()
        };
        let monday = paper::MONDAY;
        let friday = paper::FRIDAY;
        assert_eq!(hours_until_working(&at(monday, 6.5, false)), 1.5);
        assert_eq!(hours_until_working(&at(monday, 8.0, false)), 0.0);
        assert_eq!(hours_until_working(&at(monday, 16.9, false)), 0.0);
        assert_eq!(hours_until_working(&at(monday, 17.0, false)), 15.0);
        assert_eq!(hours_until_working(&at(friday, 17.0, false)), 63.0);
        assert_eq!(hours_until_working(&at(1, 23.0, false)), 9.0); // Sunday night
        assert_eq!(hours_until_working(&at(monday, 7.0, true)), 25.0); // a holiday Monday
        assert!(hours_until_working(&at(monday, f64::NAN, false)).is_nan());
    }
}
