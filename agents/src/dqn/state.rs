//! The state (section "System States"): S_t = {O_t, W_t, T_i,t, V_i,t}, each normalised with
//! the paper's ranges to (x − low)/(high − low), so 0–1 inside the range (values outside are
//! kept, not clipped). Layout, for n zones (2 + 2n values, 14 for six):
//!
//! `[O, W, T_0 … T_n−1, V_0 … V_n−1]`
//!
//! - O: outdoor dry-bulb, range 25–110 °F;
//! - W: working hours, 0/1;
//! - T_i: zone i's temperature, range 60–90 °F;
//! - V_i: zone i's comfort policy, 1 = ON, 0 = OFF (or not yet set).

use vavswarm_proto::v1::{ComfortPolicy, SiteObservation, ZoneState};

use super::{DqnError, Result};
use crate::band::c_to_f;

/// Lower end of the outdoor dry-bulb range, °F.
pub const OUTDOOR_LOW_F: f64 = 25.0;
/// Upper end of the outdoor dry-bulb range, °F.
pub const OUTDOOR_HIGH_F: f64 = 110.0;
/// Lower end of the zone temperature range, °F.
pub const ZONE_LOW_F: f64 = 60.0;
/// Upper end of the zone temperature range, °F.
pub const ZONE_HIGH_F: f64 = 90.0;

/// Length of the state vector for `zones` zones: 2 + 2·zones.
pub fn state_dim(zones: usize) -> usize {
    2 + 2 * zones
}

/// `x` mapped from [low, high] to [0, 1].
pub fn normalise(x: f64, low: f64, high: f64) -> f64 {
    (x - low) / (high - low)
}

/// A normalised state vector.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// The values, laid out as the module says.
    pub values: Vec<f32>,
}

impl State {
    /// The state of one step from the site observation and every zone's state, in zone
    /// order. Fails on no zones or a non-finite temperature (a zone never heard from).
    pub fn from_observation(site: &SiteObservation, zones: &[ZoneState]) -> Result<State> {
        if zones.is_empty() {
            return Err(DqnError::Input("a state needs at least one zone".into()));
        }
        if !site.outdoor_drybulb_c.is_finite() {
            return Err(DqnError::Input("outdoor dry-bulb is not finite".into()));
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
                return Err(DqnError::Input(format!(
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
        Ok(State { values })
    }

    /// Number of zones the state describes.
    pub fn zones(&self) -> usize {
        self.values.len().saturating_sub(2) / 2
    }

    /// The comfort policies it carries (true = ON).
    pub fn policies(&self) -> Vec<bool> {
        let n = self.zones();
        self.values[2 + n..].iter().map(|v| *v > 0.5).collect()
    }
}

/// Whether a zone's comfort policy is ON (OFF and not-yet-set count as OFF).
pub fn policy_on(zone: &ZoneState) -> bool {
    zone.policy == i32::from(ComfortPolicy::On)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::band::f_to_c;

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
}
