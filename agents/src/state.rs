//! The paper's state (section "System States"), which the DQN learns on and MADDPG's local
//! observations are cut from: S_t = {O_t, W_t, T_i,t, V_i,t}, each normalised with
//! the paper's ranges to (x − low)/(high − low), so 0–1 inside the range (values outside are
//! kept, not clipped). Layout, for n zones (2 + 2n values, 14 for six):
//!
//! `[O, W, T_0 … T_n−1, V_0 … V_n−1]`
//!
//! - O: outdoor dry-bulb, range 25–110 °F;
//! - W: working hours, 0/1;
//! - T_i: zone i's temperature, range 60–90 °F;
//! - V_i: zone i's comfort policy, 1 = ON, 0 = OFF (or not yet set).
//!
//! Optionally (ours, `time_features`), three more at the end, [`TIME_FEATURES`]: the hours to
//! the next working hours' start over 72 (0 inside them, capped at 1; 63 h is Friday 17:00
//! to Monday 08:00), and the hour of day as sin and cos. The paper's state cannot tell 07:55
//! from 02:00, so no policy on it can learn to pre-heat before 08:00.

use vavswarm_proto::paper::{SAFE_BAND_F, c_to_f};
use vavswarm_proto::v1::{ComfortPolicy, SiteObservation, ZoneState};

use crate::band::hours_until_working;
use crate::learn::{LearnError, Result};

/// Values the optional time features add to the state.
pub(crate) const TIME_FEATURES: usize = 3;
/// Hours to working hours that map to 1 (longer waits are capped there).
pub(crate) const UNTIL_WORKING_SCALE_H: f64 = 72.0;

/// Lower end of the outdoor dry-bulb range, °F.
pub(crate) const OUTDOOR_LOW_F: f64 = 25.0;
/// Upper end of the outdoor dry-bulb range, °F.
pub(crate) const OUTDOOR_HIGH_F: f64 = 110.0;
/// Lower end of the zone temperature range, °F: the safe band's.
pub(crate) const ZONE_LOW_F: f64 = SAFE_BAND_F.0;
/// Upper end of the zone temperature range, °F.
pub(crate) const ZONE_HIGH_F: f64 = SAFE_BAND_F.1;

/// Length of the state vector for `zones` zones: 2 + 2·zones.
pub(crate) fn state_dim(zones: usize) -> usize {
    2 + 2 * zones
}

/// `x` mapped from [low, high] to [0, 1].
pub(crate) fn normalise(x: f64, low: f64, high: f64) -> f64 {
    (x - low) / (high - low)
}

/// A normalised state vector.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct State {
    /// The values, laid out as the module says.
    pub values: Vec<f32>,
    zones: usize,
}

impl State {
    /// The state of one step from the site observation and every zone's state, in zone
    /// order. Fails on no zones or a non-finite temperature (a zone never heard from).
    pub(crate) fn from_observation(site: &SiteObservation, zones: &[ZoneState]) -> Result<State> {
        if zones.is_empty() {
            return Err(LearnError::Input("a state needs at least one zone".into()));
        }
        if !site.outdoor_drybulb_c.is_finite() {
            return Err(LearnError::Input("outdoor dry-bulb is not finite".into()));
        }
        let mut values = Vec::with_capacity(state_dim(zones.len()));
        values.push(normalise(
            c_to_f(site.outdoor_drybulb_c),
            OUTDOOR_LOW_F,
            OUTDOOR_HIGH_F,
        ) as f32);
        values.push(if site.working_hours { 1.0 } else { 0.0 });
        for zone in zones {
            if !zone.temperature_c.is_finite() {
                return Err(LearnError::Input(format!(
                    "zone {} temperature is not finite",
                    zone.zone
                )));
            }
            values.push(normalise(c_to_f(zone.temperature_c), ZONE_LOW_F, ZONE_HIGH_F) as f32);
        }
        values.extend(
            zones
                .iter()
                .map(|z| if policy_on(z) { 1.0f32 } else { 0.0 }),
        );
        Ok(State {
            values,
            zones: zones.len(),
        })
    }

    /// The state with the [`TIME_FEATURES`] of `site`'s step appended.
    pub(crate) fn with_time(mut self, site: &SiteObservation) -> Result<State> {
        let time = site
            .time
            .ok_or_else(|| LearnError::Input("the site observation has no time".into()))?;
        let until = hours_until_working(&time);
        if !until.is_finite() {
            return Err(LearnError::Input(format!(
                "no working hours ahead of hour {} (day of week {})",
                time.hour_of_day, time.day_of_week
            )));
        }
        let angle = std::f64::consts::TAU * time.hour_of_day / 24.0;
        self.values.extend([
            (until / UNTIL_WORKING_SCALE_H).min(1.0) as f32,
            angle.sin() as f32,
            angle.cos() as f32,
        ]);
        Ok(self)
    }

    /// Number of zones the state describes.
    pub(crate) fn zones(&self) -> usize {
        self.zones
    }

    /// The comfort policies it carries (true = ON).
    pub(crate) fn policies(&self) -> Vec<bool> {
        let n = self.zones;
        self.values[2 + n..2 + 2 * n]
            .iter()
            .map(|v| *v > 0.5)
            .collect()
    }
}

/// Whether a zone's comfort policy is ON (OFF and not-yet-set count as OFF).
pub(crate) fn policy_on(zone: &ZoneState) -> bool {
    zone.policy == i32::from(ComfortPolicy::On)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vavswarm_proto::paper::f_to_c;

    fn zone(i: u32, t_f: f64, policy: ComfortPolicy) -> ZoneState {
        ZoneState {
            zone: i,
            temperature_c: f_to_c(t_f),
            rh_pct: 50.0,
            policy: policy.into(),
            ..ZoneState::default()
        }
    }

    #[test]
    fn fourteen_values_normalised_with_the_papers_ranges() {
        let site = SiteObservation {
            outdoor_drybulb_c: f_to_c(67.5),
            working_hours: true,
            ..SiteObservation::default()
        };
        let temps = [60.0, 75.0, 90.0, 72.0, 66.0, 84.0];
        let zones: Vec<ZoneState> = (0..6)
            .map(|i| {
                let p = if i % 2 == 0 {
                    ComfortPolicy::On
                } else {
                    ComfortPolicy::Off
                };
                zone(i as u32, temps[i], p)
            })
            .collect();
        let s = State::from_observation(&site, &zones).unwrap();
        let expected = [
            0.5, 1.0, // (67.5 − 25)/85, working
            0.0, 0.5, 1.0, 0.4, 0.2, 0.8, // (T − 60)/30
            1.0, 0.0, 1.0, 0.0, 1.0, 0.0,
        ];
        assert_eq!(s.values.len(), 14);
        assert_eq!(state_dim(6), 14);
        for (got, want) in s.values.iter().zip(expected) {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
        assert_eq!(s.zones(), 6);
        assert_eq!(s.policies(), vec![true, false, true, false, true, false]);
    }

    #[test]
    fn unspecified_policy_is_off_and_nan_is_refused() {
        let site = SiteObservation::default();
        let s =
            State::from_observation(&site, &[zone(0, 72.0, ComfortPolicy::Unspecified)]).unwrap();
        assert_eq!(s.values[1], 0.0);
        assert_eq!(s.values[3], 0.0);
        let mut bad = zone(0, 72.0, ComfortPolicy::On);
        bad.temperature_c = f64::NAN;
        assert!(State::from_observation(&site, &[bad]).is_err());
        assert!(State::from_observation(&site, &[]).is_err());
    }

    #[test]
    fn time_features_tell_how_long_until_work() {
        use vavswarm_proto::v1::SimTime;
        let zones: Vec<ZoneState> = (0..6).map(|i| zone(i, 70.0, ComfortPolicy::On)).collect();
        let site = |day_of_week: u32, hour_of_day: f64| SiteObservation {
            time: Some(SimTime {
                day_of_week,
                hour_of_day,
                ..Default::default()
            }),
            ..SiteObservation::default()
        };
        let features = |day: u32, hour: f64| {
            let s = State::from_observation(&site(day, hour), &zones)
                .unwrap()
                .with_time(&site(day, hour))
                .unwrap();
            assert_eq!(s.values.len(), state_dim(6) + TIME_FEATURES);
            assert_eq!(
                s.policies(),
                vec![true; 6],
                "the policies stay where they were"
            );
            s.values[14..].to_vec()
        };
        // Monday (2) 06:00: 2 h to work, sin/cos of a quarter day.
        let f = features(2, 6.0);
        assert!((f[0] - 2.0 / 72.0).abs() < 1e-6 && (f[1] - 1.0).abs() < 1e-6 && f[2].abs() < 1e-6);
        assert_eq!(features(2, 9.0)[0], 0.0);
        assert!((features(6, 17.0)[0] - 63.0 / 72.0).abs() < 1e-6); // Friday evening
        let no_time = SiteObservation::default();
        let s = State::from_observation(&no_time, &zones).unwrap();
        assert!(s.with_time(&no_time).is_err());
    }
}
