//! Occupancy scheduling with optimal start, in the manner of ASHRAE Guideline 36: the comfort
//! policy during occupancy on work days, the safe band otherwise, and before occupancy each zone
//! is started as late as still brings it into the comfort band by the time people arrive.
//!
//! Per zone, the controller learns how fast the comfort policy moves the zone towards the band
//! (°F an hour, warming or cooling), against the outdoor temperature: an exponentially weighted
//! mean per 5 °C bin of outdoor dry-bulb, from every step the zone spent outside the band under
//! the comfort policy. Before occupancy it starts the zone once
//! `hour + (distance to the band) / rate + margin >= occupancy start`.
//!
//! Optimal stop (off by default): it also learns how fast a zone drifts when it is off and
//! inside the band, and in the last `max_stop_lead_h` of occupancy hands a zone to the safe
//! band once that drift keeps it inside the band until occupancy ends (plus `stop_margin_h`);
//! a stopped zone that leaves the band anyway is put back on.
//!
//! Read top to bottom: the configuration, the learned rates, then `decide`.

use serde::{Deserialize, Serialize};
use vavswarm_proto::paper::{COMFORT_BAND_F, c_to_f, is_workday};
use vavswarm_proto::v1::{ComfortPolicy, ZoneState};

use crate::controller::{Controller, StepInputs, ZoneDecision};

/// The optimal-start rule's settings (a section of the swarm file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimalStartConfig {
    /// Occupancy on work days: from this hour ...
    pub occupied_from_h: f64,
    /// ... to this one (the comfort policy is stopped at its end).
    pub occupied_to_h: f64,
    /// The comfort band the zone must be in at occupancy, °F.
    pub t_min_f: f64,
    pub t_max_f: f64,
    /// Extra lead on top of the estimated warm-up or cool-down time, h.
    pub margin_h: f64,
    /// The rate assumed before any is learned, °F/h (warming and cooling alike).
    pub initial_rate_f_per_h: f64,
    /// The slowest rate the estimate may fall to, °F/h (bounds the lead).
    pub min_rate_f_per_h: f64,
    /// The longest lead, h: a zone is never started more than this before occupancy.
    pub max_lead_h: f64,
    /// Weight of each new observation in a bin's mean, in (0, 1].
    pub learning_rate: f64,
    /// Optimal stop: stop zones before the end of occupancy when their drift allows.
    pub optimal_stop: bool,
    /// The earliest stop, h before the end of occupancy.
    pub max_stop_lead_h: f64,
    /// How much longer than the rest of occupancy a stopped zone must be expected to stay in
    /// the band, h.
    pub stop_margin_h: f64,
}

impl Default for OptimalStartConfig {
    fn default() -> Self {
        OptimalStartConfig {
            occupied_from_h: 8.0,
            occupied_to_h: 17.0,
            t_min_f: COMFORT_BAND_F.0,
            t_max_f: COMFORT_BAND_F.1,
            margin_h: 0.25,
            initial_rate_f_per_h: 4.0,
            min_rate_f_per_h: 0.5,
            max_lead_h: 5.0,
            learning_rate: 0.2,
            optimal_stop: false,
            max_stop_lead_h: 1.0,
            stop_margin_h: 0.25,
        }
    }
}

impl OptimalStartConfig {
    /// Checks the values, naming the bad field.
    pub fn validate(&self) -> Result<(), String> {
        let hours = 0.0..=24.0;
        if !hours.contains(&self.occupied_from_h) || !hours.contains(&self.occupied_to_h) {
            return Err("occupied_from_h and occupied_to_h must lie in 0-24".into());
        }
        if self.occupied_from_h >= self.occupied_to_h {
            return Err("occupied_from_h must be before occupied_to_h".into());
        }
        if !(self.t_min_f.is_finite() && self.t_max_f.is_finite() && self.t_min_f < self.t_max_f) {
            return Err("t_min_f must be below t_max_f".into());
        }
        for (name, v) in [
            ("margin_h", self.margin_h),
            ("max_lead_h", self.max_lead_h),
            ("max_stop_lead_h", self.max_stop_lead_h),
            ("stop_margin_h", self.stop_margin_h),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name}: {v} must be 0 or more"));
            }
        }
        for (name, v) in [
            ("initial_rate_f_per_h", self.initial_rate_f_per_h),
            ("min_rate_f_per_h", self.min_rate_f_per_h),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name}: {v} must be above 0"));
            }
        }
        if !(self.learning_rate > 0.0 && self.learning_rate <= 1.0) {
            return Err(format!(
                "learning_rate: {} must be in (0, 1]",
                self.learning_rate
            ));
        }
        Ok(())
    }
}

/// Outdoor bins of 5 °C from −30 °C to +50 °C.
const BINS: usize = 16;
const BIN_LOW_C: f64 = -30.0;
const BIN_WIDTH_C: f64 = 5.0;

fn bin_of(outdoor_c: f64) -> usize {
    (((outdoor_c - BIN_LOW_C) / BIN_WIDTH_C).floor().max(0.0) as usize).min(BINS - 1)
}

/// One zone's learned rates: warming and cooling, °F/h, per outdoor bin (`None`: not seen).
#[derive(Debug, Clone, Default)]
struct ZoneRates {
    warming: [Option<f64>; BINS],
    cooling: [Option<f64>; BINS],
    /// Drift when off and inside the band, °F/h, signed (rising positive), per outdoor bin.
    drift: [Option<f64>; BINS],
    /// The previous step's temperature (°F), outdoor bin and whether the zone was on comfort.
    last: Option<(f64, usize, bool)>,
}

impl ZoneRates {
    /// The rate for `bin`: the bin's own, else the nearest learned bin's, else `initial`.
    fn rate(table: &[Option<f64>; BINS], bin: usize, initial: f64) -> f64 {
        (0..BINS)
            .filter_map(|b| table[b].map(|r| (b.abs_diff(bin), r)))
            .min_by_key(|(d, _)| *d)
            .map_or(initial, |(_, r)| r)
    }
}

/// The optimal-start controller.
#[derive(Debug, Clone)]
pub struct OptimalStartController {
    config: OptimalStartConfig,
    zones: Vec<ZoneRates>,
    /// Zone-steps started early (before occupancy), stopped early (before its end), and
    /// rate observations taken.
    early_starts: u64,
    early_stops: u64,
    observations: u64,
}

impl OptimalStartController {
    /// The controller, with no rate learned yet.
    pub fn new(config: OptimalStartConfig) -> Result<Self, String> {
        config.validate()?;
        Ok(OptimalStartController {
            config,
            zones: Vec::new(),
            early_starts: 0,
            early_stops: 0,
            observations: 0,
        })
    }

    /// Takes the step since the last one into the zone's rates: a step spent outside the band
    /// under the comfort policy says how fast the policy moves it.
    fn learn(&mut self, zone: usize, t_f: f64, bin: usize, step_h: f64) {
        let (lo, hi, alpha) = (
            self.config.t_min_f,
            self.config.t_max_f,
            self.config.learning_rate,
        );
        let rates = &mut self.zones[zone];
        if let Some((t0, b0, false)) = rates.last
            && step_h > 0.0
            && (lo..=hi).contains(&t0)
            && t_f.is_finite()
        {
            let drift = (t_f - t0) / step_h;
            let slot = &mut rates.drift[b0];
            *slot = Some(slot.map_or(drift, |r| (1.0 - alpha) * r + alpha * drift));
        }
        if let Some((t0, b0, true)) = rates.last
            && step_h > 0.0
        {
            let moved = (t_f - t0) / step_h;
            let (table, rate) = if t0 < lo {
                (&mut rates.warming, moved)
            } else if t0 > hi {
                (&mut rates.cooling, -moved)
            } else {
                (&mut rates.warming, f64::NAN)
            };
            if rate.is_finite() && rate > 0.0 {
                let slot = &mut table[b0];
                *slot = Some(slot.map_or(rate, |r| (1.0 - alpha) * r + alpha * rate));
                self.observations += 1;
            }
        }
        rates.last = Some((t_f, bin, false));
    }

    /// Hours the comfort policy needs to bring a zone at `t_f` into the band.
    fn lead_h(&self, zone: usize, t_f: f64, bin: usize) -> f64 {
        let c = &self.config;
        let rates = &self.zones[zone];
        let (distance, rate) = if t_f < c.t_min_f {
            (
                c.t_min_f - t_f,
                ZoneRates::rate(&rates.warming, bin, c.initial_rate_f_per_h),
            )
        } else if t_f > c.t_max_f {
            (
                t_f - c.t_max_f,
                ZoneRates::rate(&rates.cooling, bin, c.initial_rate_f_per_h),
            )
        } else {
            return 0.0;
        };
        (distance / rate.max(c.min_rate_f_per_h) + c.margin_h).min(c.max_lead_h)
    }

    /// Hours a zone at `t_f`, inside the band, is expected to stay inside once off, by its
    /// learned drift when off (`None` before one is learned for this outdoor bin).
    fn hours_inside_when_off(&self, zone: usize, t_f: f64, bin: usize) -> Option<f64> {
        let c = &self.config;
        let drift = self.zones[zone].drift[bin]?;
        Some(if drift < 0.0 {
            (t_f - c.t_min_f) / -drift
        } else if drift > 0.0 {
            (c.t_max_f - t_f) / drift
        } else {
            f64::INFINITY
        })
    }

    fn decide_zone(&mut self, i: usize, state: &ZoneState, inputs: &StepInputs) -> ComfortPolicy {
        let site = inputs.site;
        let time = site.time.unwrap_or_default();
        let step_h = time.step_hours;
        let t_f = c_to_f(state.temperature_c);
        let bin = bin_of(site.outdoor_drybulb_c);
        // Whether the zone was on comfort during the step before (a start is kept: a zone
        // that warmed since it was started is not switched off again before occupancy).
        let was_on = self.zones[i].last.is_some_and(|l| l.2);
        if t_f.is_finite() {
            self.learn(i, t_f, bin, step_h);
        }
        let c = &self.config;
        let hour = time.hour_of_day;
        let workday = is_workday(time.day_of_week, time.holiday);
        let left_h = c.occupied_to_h - hour;
        let on = if !workday || hour >= c.occupied_to_h {
            false
        } else if hour >= c.occupied_from_h && left_h <= c.max_stop_lead_h && c.optimal_stop {
            // The end of occupancy: a zone inside the band is stopped once its drift keeps it
            // there to the end (plus the margin), and a stopped one stays off while inside.
            let stop = (c.t_min_f..=c.t_max_f).contains(&t_f)
                && (!was_on
                    || self
                        .hours_inside_when_off(i, t_f, bin)
                        .is_some_and(|h| h >= left_h + c.stop_margin_h));
            self.early_stops += u64::from(stop);
            !stop
        } else if hour >= c.occupied_from_h || was_on {
            true
        } else if t_f.is_finite() {
            // Before occupancy: started once what is left of the morning is the lead.
            let start = hour + step_h + self.lead_h(i, t_f, bin) >= c.occupied_from_h;
            self.early_starts += u64::from(start);
            start
        } else {
            false
        };
        if let Some(last) = self.zones[i].last.as_mut() {
            last.2 = on;
        }
        if on {
            ComfortPolicy::On
        } else {
            ComfortPolicy::Off
        }
    }
}

impl Controller for OptimalStartController {
    fn name(&self) -> &str {
        "optimal-start"
    }

    fn decide(&mut self, inputs: &StepInputs) -> Vec<ZoneDecision> {
        if self.zones.len() < inputs.zones.len() {
            self.zones.resize(inputs.zones.len(), ZoneRates::default());
        }
        inputs
            .zones
            .iter()
            .enumerate()
            .map(|(i, state)| ZoneDecision::Policy(self.decide_zone(i, state, inputs)))
            .collect()
    }

    fn report(&self) -> serde_json::Value {
        let learned: Vec<serde_json::Value> = self
            .zones
            .iter()
            .map(|z| {
                serde_json::json!({
                    "warming_f_per_h": z.warming,
                    "cooling_f_per_h": z.cooling,
                    "drift_off_f_per_h": z.drift,
                })
            })
            .collect();
        serde_json::json!({
            "early_start_zone_steps": self.early_starts,
            "early_stop_zone_steps": self.early_stops,
            "rate_observations": self.observations,
            "rates_by_outdoor_bin_of_5c_from_minus_30c": learned,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vavswarm_proto::paper::f_to_c;
    use vavswarm_proto::v1::{Header, SimTime, SiteObservation};

    fn site(hour: f64, day_of_week: u32, outdoor_c: f64) -> SiteObservation {
        SiteObservation {
            header: Some(Header::default()),
            time: Some(SimTime {
                day_of_week,
                hour_of_day: hour,
                step_hours: 1.0 / 12.0,
                ..Default::default()
            }),
            outdoor_drybulb_c: outdoor_c,
            ..Default::default()
        }
    }

    fn zone(t_f: f64) -> ZoneState {
        ZoneState {
            temperature_c: f_to_c(t_f),
            ..Default::default()
        }
    }

    fn policy(c: &mut OptimalStartController, hour: f64, dow: u32, t_f: f64) -> ZoneDecision {
        let s = site(hour, dow, 0.0);
        let zones = [zone(t_f)];
        c.decide(&StepInputs {
            site: &s,
            zones: &zones,
        })[0]
    }

    const ON: ZoneDecision = ZoneDecision::Policy(ComfortPolicy::On);
    const OFF: ZoneDecision = ZoneDecision::Policy(ComfortPolicy::Off);

    #[test]
    fn comfort_in_occupancy_on_work_days_only_and_a_cold_zone_starts_earlier() {
        let mut c = OptimalStartController::new(OptimalStartConfig::default()).unwrap();
        // Wednesday (4): occupied 08:00-17:00; after, off.
        assert_eq!(policy(&mut c, 9.0, 4, 72.0), ON);
        assert_eq!(policy(&mut c, 17.0, 4, 72.0), OFF);
        // Sunday (1): never.
        assert_eq!(policy(&mut c, 10.0, 1, 60.0), OFF);
        // 07:00 at 69 F: 2 F at 4 F/h is half an hour, plus the margin: not yet.
        let mut c = OptimalStartController::new(OptimalStartConfig::default()).unwrap();
        assert_eq!(policy(&mut c, 7.0, 4, 69.0), OFF);
        // 07:00 at 63 F: 8 F is two hours: started, and kept on once it has warmed.
        let mut c = OptimalStartController::new(OptimalStartConfig::default()).unwrap();
        assert_eq!(policy(&mut c, 7.0, 4, 63.0), ON);
        assert_eq!(policy(&mut c, 7.0 + 1.0 / 12.0, 4, 70.0), ON);
    }

    #[test]
    fn a_slow_zone_learns_its_rate_and_starts_earlier_the_next_morning() {
        let config = OptimalStartConfig::default();
        let mut c = OptimalStartController::new(config).unwrap();
        // A morning where the zone warms 1 F an hour under comfort (observed in occupancy).
        let mut t = 64.0;
        for k in 0..24 {
            let hour = 8.0 + f64::from(k) / 12.0;
            assert_eq!(policy(&mut c, hour, 4, t), ON);
            t += 1.0 / 12.0;
        }
        assert!(c.observations > 20, "{}", c.observations);
        // Next morning at 05:00, 66 F: 5 F at the learned 1 F/h is beyond 3 h away: started.
        assert_eq!(policy(&mut c, 5.0, 5, 66.0), ON);
        // A fresh controller (4 F/h assumed) waits.
        let mut fresh = OptimalStartController::new(OptimalStartConfig::default()).unwrap();
        assert_eq!(policy(&mut fresh, 5.0, 5, 66.0), OFF);
    }

    #[test]
    fn optimal_stop_stops_a_slowly_drifting_zone_early_and_restarts_one_that_leaves_the_band() {
        let config = OptimalStartConfig {
            optimal_stop: true,
            ..OptimalStartConfig::default()
        };
        let mut c = OptimalStartController::new(config).unwrap();
        // Wednesday evening, off from 17:00: the zone drifts down 1 F an hour inside the band.
        let mut t = 73.5;
        for k in 0..12 {
            assert_eq!(policy(&mut c, 17.0 + f64::from(k) / 12.0, 4, t), OFF);
            t -= 1.0 / 12.0;
        }
        // Thursday 16:00 at 73 F: 2 F at 1 F/h is two hours inside, more than the hour left
        // plus the margin: stopped.
        assert_eq!(policy(&mut c, 15.9, 5, 73.0), ON);
        assert_eq!(policy(&mut c, 16.0, 5, 73.0), OFF);
        assert_eq!(policy(&mut c, 16.0 + 1.0 / 12.0, 5, 72.9), OFF);
        // It leaves the band anyway: on again.
        assert_eq!(policy(&mut c, 16.5, 5, 70.8), ON);
        // At 71.5 F the same drift leaves it half an hour inside: not stopped at 16:00.
        let mut d = c.clone();
        assert_eq!(policy(&mut d, 15.9, 6, 71.5), ON);
        assert_eq!(policy(&mut d, 16.0, 6, 71.5), ON);
        // Without optimal stop, on to 17:00.
        let mut plain = OptimalStartController::new(OptimalStartConfig::default()).unwrap();
        assert_eq!(policy(&mut plain, 16.5, 5, 73.0), ON);
    }

    #[test]
    fn bad_settings_are_named() {
        let bad = OptimalStartConfig {
            occupied_from_h: 18.0,
            ..OptimalStartConfig::default()
        };
        assert!(
            OptimalStartController::new(bad)
                .unwrap_err()
                .contains("occupied_from_h")
        );
        let bad = OptimalStartConfig {
            learning_rate: 0.0,
            ..OptimalStartConfig::default()
        };
        assert!(
            OptimalStartController::new(bad)
                .unwrap_err()
                .contains("learning_rate")
        );
    }
}
