//! One week of a run, like the paper's training monitor: stacked panels sharing the time axis.
//!
//! - [`WeekSeries`]: the steps to show;
//! - [`from_steps_csv`]: reads them from a run's `steps.csv`;
//! - [`draw`]: the figure.

mod draw;
mod steps_csv;

pub use draw::draw;
pub use steps_csv::from_steps_csv;

/// The steps of one stretch of a run (usually a week), one entry per step in every vector.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WeekSeries {
    /// What the stretch is, for the title, e.g. `"days 9–15 (9 Jan – 15 Jan)"`.
    pub start_label: String,
    /// Simulation hours since 1 January 00:00, non-decreasing.
    pub hours: Vec<f64>,
    /// Outdoor dry-bulb temperature, °C.
    pub outdoor_c: Vec<f64>,
    /// Whether the step is in working hours.
    pub working: Vec<bool>,
    /// HVAC electric energy of the step, J.
    pub hvac_j: Vec<f64>,
    /// One name per zone.
    pub zone_names: Vec<String>,
    /// Per zone, the air temperature of each step, °C.
    pub zone_temp_c: Vec<Vec<f64>>,
    /// Per zone, the comfort policy of each step: `Some(true)` ON (71–74 °F), `Some(false)`
    /// OFF (60–90 °F), `None` unspecified.
    pub zone_policy_on: Vec<Vec<Option<bool>>>,
    /// Reward of each step, if recorded.
    pub reward: Option<Vec<f64>>,
}

impl WeekSeries {
    /// Checks the lengths and the time axis; the message says what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.hours.len();
        if n == 0 {
            return Err("the series has no steps".into());
        }
        if let Some(i) = self.hours.iter().position(|h| !h.is_finite()) {
            return Err(format!(
                "hours[{i}] is {}, not a finite number",
                self.hours[i]
            ));
        }
        if let Some(i) = self.hours.windows(2).position(|w| w[1] < w[0]) {
            return Err(format!(
                "hours must not decrease, but hours[{}] = {} follows {}",
                i + 1,
                self.hours[i + 1],
                self.hours[i]
            ));
        }
        let lens = [
            ("outdoor_c", self.outdoor_c.len()),
            ("working", self.working.len()),
            ("hvac_j", self.hvac_j.len()),
            ("reward", self.reward.as_ref().map_or(n, Vec::len)),
        ];
        for (name, len) in lens {
            if len != n {
                return Err(format!("hours has {n} values but {name} has {len}"));
            }
        }
        let zones = self.zone_names.len();
        if zones == 0 {
            return Err("the series has no zones".into());
        }
        if self.zone_temp_c.len() != zones || self.zone_policy_on.len() != zones {
            return Err(format!(
                "{zones} zone names but {} temperature series and {} policy series",
                self.zone_temp_c.len(),
                self.zone_policy_on.len()
            ));
        }
        for (z, name) in self.zone_names.iter().enumerate() {
            let (t, p) = (self.zone_temp_c[z].len(), self.zone_policy_on[z].len());
            if t != n || p != n {
                return Err(format!(
                    "hours has {n} values but zone {name:?} has {t} temperatures and {p} policies"
                ));
            }
        }
        Ok(())
    }

    /// The typical step length, hours (the median gap; 0.25 h for a single step).
    pub fn step_hours(&self) -> f64 {
        let mut gaps: Vec<f64> = self
            .hours
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|g| *g > 0.0)
            .collect();
        if gaps.is_empty() {
            return 0.25;
        }
        gaps.sort_by(f64::total_cmp);
        gaps[gaps.len() / 2]
    }
}

/// Each zone's mean air temperature over the series (°C, finite values only; NaN for a zone
/// with none), over all steps or, with `working_only`, over working hours.
pub fn mean_temperatures(series: &WeekSeries, working_only: bool) -> Vec<f64> {
    series
        .zone_temp_c
        .iter()
        .map(|temps| {
            let (sum, count) = temps
                .iter()
                .zip(series.working.iter().chain(std::iter::repeat(&false)))
                .filter(|(t, w)| t.is_finite() && (**w || !working_only))
                .fold((0.0, 0usize), |(s, c), (t, _)| (s + t, c + 1));
            if count == 0 {
                f64::NAN
            } else {
                sum / count as f64
            }
        })
        .collect()
}

const MONTHS: [(&str, u32); 12] = [
    ("Jan", 31),
    ("Feb", 28),
    ("Mar", 31),
    ("Apr", 30),
    ("May", 31),
    ("Jun", 30),
    ("Jul", 31),
    ("Aug", 31),
    ("Sep", 30),
    ("Oct", 31),
    ("Nov", 30),
    ("Dec", 31),
];

/// `"9 Jan"` for day of year 9 of a year without 29 February (the weather file's year).
pub fn date_label(day_of_year: u32) -> String {
    let mut d = day_of_year.max(1);
    for (month, len) in MONTHS.iter().cycle().take(24) {
        if d <= *len {
            return format!("{d} {month}");
        }
        d -= len;
    }
    format!("day {day_of_year}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_of_a_year_without_leap_day() {
        assert_eq!(date_label(1), "1 Jan");
        assert_eq!(date_label(31), "31 Jan");
        assert_eq!(date_label(32), "1 Feb");
        assert_eq!(date_label(60), "1 Mar");
        assert_eq!(date_label(365), "31 Dec");
    }
}
