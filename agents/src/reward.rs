//! The paper's reward, R = −(L_T + L_H + L_E + L_S), one step at a time (section "Reward
//! Mechanism through Loss Function"): what the DQN and MADDPG learn from, the loss the MPC
//! minimises, and the figure of merit the recorder gives every run ([`RecordReward`]). Every
//! term is a pure function named after the paper's symbol; [`reward_terms`] adds them up for
//! one transition.
//!
//! - L_T, per zone, only in working hours: η_T·(T − T_min)² below the comfort band,
//!   η_T·(T − T_max)² above it, 0 inside [71, 74] °F (°F as the paper). The binary variant
//!   L_T′ the paper compares against (1 per zone outside the band) is
//!   [`ComfortLoss::Binary`].
//! - L_H, per zone, at all times: η_H·|H − H_lim| outside 20–80 % RH.
//! - L_E = η_E·E_t, with E_t the step's HVAC electricity **post-normalised** (the paper's
//!   word) by dividing it by a reference step energy: E_t = energy_j / energy_reference_j.
//!   The default reference, 1.19 MJ, is the mean 5-minute step of our baseline year (plan A
//!   open office, Greenville: 124,717 MJ over 105,120 steps), so E_t ≈ 1 on an ordinary
//!   step and η_E·E_t is of the scale of a zone 1 °F outside the band (η_T·1²).
//! - L_S = η_S·Σ_zones (A_i,t XOR A_i,t−1): the comfort policies switched by the action.

use serde::{Deserialize, Serialize};
use vavswarm_proto::paper::{COMFORT_BAND_F, c_to_f};
use vavswarm_proto::v1::{ComfortPolicy, StepRecord};

use crate::controller::StepInputs;
use crate::learn::LearnError;

/// η_E, the paper's energy factor.
pub(crate) const DEFAULT_ETA_E: f64 = 5.0;
/// η_T, the paper's temperature factor.
pub(crate) const DEFAULT_ETA_T: f64 = 5.0;
/// η_H, the paper's humidity factor.
pub(crate) const DEFAULT_ETA_H: f64 = 1.0;
/// η_S, the paper's signal-smoothness factor.
pub(crate) const DEFAULT_ETA_S: f64 = 1.0;
/// T_min, lower edge of the comfort band, °F.
pub(crate) const DEFAULT_T_MIN_F: f64 = COMFORT_BAND_F.0;
/// T_max, upper edge of the comfort band, °F.
pub(crate) const DEFAULT_T_MAX_F: f64 = COMFORT_BAND_F.1;
/// H_min, lower edge of the humidity band, % RH.
pub(crate) const DEFAULT_H_MIN_PCT: f64 = 20.0;
/// H_max, upper edge of the humidity band, % RH.
pub(crate) const DEFAULT_H_MAX_PCT: f64 = 80.0;
/// Reference step energy for the post-normalisation of E_t, J (mean 5-minute baseline step).
pub(crate) const DEFAULT_ENERGY_REFERENCE_J: f64 = 1.19e6;

/// Which temperature loss L_T uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ComfortLoss {
    /// The paper's: η_T times the squared distance to the band's nearer edge.
    #[default]
    Quadratic,
    /// The common one the paper compares against: η_T per zone outside the band.
    Binary,
}

/// The reward's factors and bands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// η_E, energy factor.
    pub eta_e: f64,
    /// η_T, temperature factor.
    pub eta_t: f64,
    /// η_H, humidity factor.
    pub eta_h: f64,
    /// η_S, smoothness factor.
    pub eta_s: f64,
    /// T_min, °F.
    pub t_min_f: f64,
    /// T_max, °F.
    pub t_max_f: f64,
    /// H_min, % RH.
    pub h_min_pct: f64,
    /// H_max, % RH.
    pub h_max_pct: f64,
    /// The step energy that normalises to E_t = 1, J.
    pub energy_reference_j: f64,
    /// Quadratic (the paper's) or binary temperature loss.
    pub comfort_loss: ComfortLoss,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            eta_e: DEFAULT_ETA_E,
            eta_t: DEFAULT_ETA_T,
            eta_h: DEFAULT_ETA_H,
            eta_s: DEFAULT_ETA_S,
            t_min_f: DEFAULT_T_MIN_F,
            t_max_f: DEFAULT_T_MAX_F,
            h_min_pct: DEFAULT_H_MIN_PCT,
            h_max_pct: DEFAULT_H_MAX_PCT,
            energy_reference_j: DEFAULT_ENERGY_REFERENCE_J,
            comfort_loss: ComfortLoss::Quadratic,
        }
    }
}

impl RewardConfig {
    /// Checks the values: finite, non-negative factors, ordered bands, positive reference.
    pub fn validate(&self) -> Result<(), String> {
        let factors = [self.eta_e, self.eta_t, self.eta_h, self.eta_s];
        if factors.iter().any(|f| !f.is_finite() || *f < 0.0) {
            return Err("reward factors must be finite and ≥ 0".into());
        }
        if !(self.t_min_f.is_finite() && self.t_max_f.is_finite() && self.t_min_f <= self.t_max_f) {
            return Err("comfort band needs finite t_min_f ≤ t_max_f".into());
        }
        if !(self.h_min_pct.is_finite()
            && self.h_max_pct.is_finite()
            && self.h_min_pct <= self.h_max_pct)
        {
            return Err("humidity band needs finite h_min_pct ≤ h_max_pct".into());
        }
        if !(self.energy_reference_j.is_finite() && self.energy_reference_j > 0.0) {
            return Err("energy_reference_j must be finite and > 0".into());
        }
        Ok(())
    }
}

/// L_T,i: the paper's temperature loss of one zone at `t_f` °F (0 out of working hours).
pub(crate) fn temperature_loss(config: &RewardConfig, working_hours: bool, t_f: f64) -> f64 {
    if !working_hours {
        return 0.0;
    }
    let outside = if t_f < config.t_min_f {
        t_f - config.t_min_f
    } else if t_f > config.t_max_f {
        t_f - config.t_max_f
    } else {
        return 0.0;
    };
    match config.comfort_loss {
        ComfortLoss::Quadratic => config.eta_t * outside * outside,
        ComfortLoss::Binary => config.eta_t,
    }
}

/// L_H,i: the humidity loss of one zone at `h_pct` % RH (at all hours).
pub(crate) fn humidity_loss(config: &RewardConfig, h_pct: f64) -> f64 {
    if h_pct < config.h_min_pct {
        config.eta_h * (h_pct - config.h_min_pct).abs()
    } else if h_pct > config.h_max_pct {
        config.eta_h * (h_pct - config.h_max_pct).abs()
    } else {
        0.0
    }
}

/// L_E = η_E·E_t, with E_t = `energy_j` / energy_reference_j (the post-normalisation).
pub(crate) fn energy_loss(config: &RewardConfig, energy_j: f64) -> f64 {
    config.eta_e * energy_j / config.energy_reference_j
}

/// L_S = η_S·Σ_i (A_i,t XOR A_i,t−1); `previous` and `current` are the comfort policies
/// (true = ON) before and after the action. Zones beyond the shorter slice do not count.
pub(crate) fn smoothness_loss(config: &RewardConfig, previous: &[bool], current: &[bool]) -> f64 {
    let switched = previous
        .iter()
        .zip(current)
        .filter(|(before, after)| before != after)
        .count();
    config.eta_s * switched as f64
}

/// The four terms of one step's loss; the reward is minus their sum.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RewardTerms {
    /// Σ_zones L_T,i.
    pub l_t: f64,
    /// Σ_zones L_H,i.
    pub l_h: f64,
    /// L_E.
    pub l_e: f64,
    /// L_S.
    pub l_s: f64,
}

impl RewardTerms {
    /// R = −(L_T + L_H + L_E + L_S).
    pub fn reward(&self) -> f64 {
        -(self.l_t + self.l_h + self.l_e + self.l_s)
    }
}

/// What the reward of one transition is computed from: the step the action led to (its zone
/// temperatures and humidities, its working-hours flag and the HVAC electricity of the step)
/// and the comfort policies before and after the action.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RewardInputs<'a> {
    /// Working hours in the step the action led to.
    pub working_hours: bool,
    /// Zone temperatures, °F.
    pub temperatures_f: &'a [f64],
    /// Zone humidities, % RH.
    pub humidities_pct: &'a [f64],
    /// HVAC electricity of the step, J.
    pub energy_j: f64,
    /// Comfort policies before the action (A_t−1), true = ON.
    pub previous_policies: &'a [bool],
    /// Comfort policies the action set (A_t), true = ON.
    pub policies: &'a [bool],
}

/// The four terms for one transition.
pub(crate) fn reward_terms(config: &RewardConfig, inputs: &RewardInputs) -> RewardTerms {
    RewardTerms {
        l_t: inputs
            .temperatures_f
            .iter()
            .map(|t| temperature_loss(config, inputs.working_hours, *t))
            .sum(),
        l_h: inputs
            .humidities_pct
            .iter()
            .map(|h| humidity_loss(config, *h))
            .sum(),
        l_e: energy_loss(config, inputs.energy_j),
        l_s: smoothness_loss(config, inputs.previous_policies, inputs.policies),
    }
}

/// The zone temperatures (°F) and humidities (% RH) a reward is computed from, in zone
/// order; fails if a humidity or the step's energy is not finite (temperatures are checked
/// by the learners' [`State`](crate::state::State)).
pub(crate) fn step_readings(inputs: &StepInputs) -> Result<(Vec<f64>, Vec<f64>), LearnError> {
    let temperatures_f: Vec<f64> = inputs
        .zones
        .iter()
        .map(|z| c_to_f(z.temperature_c))
        .collect();
    let humidities_pct: Vec<f64> = inputs.zones.iter().map(|z| z.rh_pct).collect();
    let readings_finite =
        humidities_pct.iter().all(|h| h.is_finite()) && inputs.site.hvac_energy_j.is_finite();
    if !readings_finite {
        return Err(LearnError::Input(
            "a humidity or the energy is not finite".into(),
        ));
    }
    Ok((temperatures_f, humidities_pct))
}

/// The paper's reward of each step record, in record order (what a step record shows: its
/// zones' readings, its working hours, its own energy, and the comfort policies it switched
/// against the record before), so every controller's run — the schedule's too — gets the
/// same per-step figure of merit. The recorder writes it into `steps.csv`.
#[derive(Debug, Clone)]
pub struct RecordReward {
    config: RewardConfig,
    /// Each zone's last ON/OFF policy (true = ON); `None` before one is seen.
    previous: Vec<Option<bool>>,
}

impl RecordReward {
    /// Before the first record, with the reward's factors and bands.
    pub fn new(config: RewardConfig) -> Self {
        RecordReward {
            config,
            previous: Vec::new(),
        }
    }

    /// R = −(L_T + L_H + L_E + L_S) of the record. A zone without an ON/OFF policy (set
    /// points, schedule fallback) switched nothing.
    pub fn of(&mut self, r: &StepRecord) -> f64 {
        let on = |policy: i32| match ComfortPolicy::try_from(policy) {
            Ok(ComfortPolicy::On) => Some(true),
            Ok(ComfortPolicy::Off) => Some(false),
            _ => None,
        };
        self.previous.resize(r.zones.len(), None);
        let now: Vec<Option<bool>> = r.zones.iter().map(|z| on(z.policy)).collect();
        let policies: Vec<bool> = now.iter().map(|p| p.unwrap_or(false)).collect();
        let previous: Vec<bool> = now
            .iter()
            .zip(&self.previous)
            .map(|(now, before)| match (now, before) {
                (Some(_), Some(b)) => *b,
                (n, _) => n.unwrap_or(false),
            })
            .collect();
        let temperatures_f: Vec<f64> = r.zones.iter().map(|z| c_to_f(z.temperature_c)).collect();
        let humidities_pct: Vec<f64> = r.zones.iter().map(|z| z.rh_pct).collect();
        let terms = reward_terms(
            &self.config,
            &RewardInputs {
                working_hours: r.working_hours,
                temperatures_f: &temperatures_f,
                humidities_pct: &humidities_pct,
                energy_j: r.hvac_energy_j,
                previous_policies: &previous,
                policies: &policies,
            },
        );
        for (slot, now) in self.previous.iter_mut().zip(now) {
            if now.is_some() {
                *slot = now;
            }
        }
        terms.reward()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn temperature_loss_is_quadratic_outside_the_band_and_zero_inside() {
        let c = RewardConfig::default();
        assert_eq!(temperature_loss(&c, true, 71.0), 0.0);
        assert_eq!(temperature_loss(&c, true, 72.5), 0.0);
        assert_eq!(temperature_loss(&c, true, 74.0), 0.0);
        // 69 °F: 2 below 71 → 5·2² = 20; 75.5 °F: 1.5 above 74 → 5·2.25 = 11.25.
        assert!(close(temperature_loss(&c, true, 69.0), 20.0));
        assert!(close(temperature_loss(&c, true, 75.5), 11.25));
        // Not in working hours: no temperature loss at all.
        assert_eq!(temperature_loss(&c, false, 60.0), 0.0);
    }

    #[test]
    fn binary_comfort_loss_counts_zones_outside() {
        let c = RewardConfig {
            comfort_loss: ComfortLoss::Binary,
            ..RewardConfig::default()
        };
        assert_eq!(temperature_loss(&c, true, 72.0), 0.0);
        assert_eq!(temperature_loss(&c, true, 69.0), 5.0);
        assert_eq!(temperature_loss(&c, true, 80.0), 5.0);
        assert_eq!(temperature_loss(&c, false, 80.0), 0.0);
    }

    #[test]
    fn humidity_loss_is_linear_outside_20_to_80() {
        let c = RewardConfig::default();
        assert_eq!(humidity_loss(&c, 50.0), 0.0);
        assert!(close(humidity_loss(&c, 15.0), 5.0));
        assert!(close(humidity_loss(&c, 83.5), 3.5));
    }

    #[test]
    fn energy_loss_is_normalised_by_the_reference() {
        let c = RewardConfig::default();
        assert!(close(energy_loss(&c, 1.19e6), 5.0));
        assert!(close(energy_loss(&c, 0.595e6), 2.5));
        assert_eq!(energy_loss(&c, 0.0), 0.0);
    }

    #[test]
    fn smoothness_loss_counts_switched_zones() {
        let c = RewardConfig::default();
        let before = [true, true, false, false, true, false];
        let after = [true, false, true, false, true, true];
        assert!(close(smoothness_loss(&c, &before, &after), 3.0));
        assert_eq!(smoothness_loss(&c, &before, &before), 0.0);
    }

    #[test]
    fn reward_of_a_hand_computed_step() {
        let c = RewardConfig::default();
        let temperatures_f = [72.0, 70.0, 75.0, 73.0, 71.0, 77.0];
        let humidities_pct = [50.0, 85.0, 50.0, 18.0, 50.0, 50.0];
        let inputs = RewardInputs {
            working_hours: true,
            temperatures_f: &temperatures_f,
            humidities_pct: &humidities_pct,
            energy_j: 2.38e6,
            previous_policies: &[false; 6],
            policies: &[true, true, false, false, false, false],
        };
        let terms = reward_terms(&c, &inputs);
        // L_T = 5·1² (70) + 5·1² (75) + 5·3² (77) = 5 + 5 + 45 = 55.
        assert!(close(terms.l_t, 55.0));
        // L_H = |85 − 80| + |18 − 20| = 5 + 2 = 7.
        assert!(close(terms.l_h, 7.0));
        // L_E = 5 · 2.38/1.19 = 10.
        assert!(close(terms.l_e, 10.0));
        // L_S = 1 · 2 switched.
        assert!(close(terms.l_s, 2.0));
        assert!(close(terms.reward(), -74.0));

        let off_hours = RewardInputs {
            working_hours: false,
            ..inputs
        };
        assert!(close(reward_terms(&c, &off_hours).reward(), -19.0));
    }

    #[test]
    fn config_rejects_unknown_fields_and_bad_values() {
        let parsed: RewardConfig =
            serde_json::from_str(r#"{"eta_e": 2.0, "comfort_loss": "binary"}"#).unwrap();
        assert_eq!(parsed.eta_e, 2.0);
        assert_eq!(parsed.comfort_loss, ComfortLoss::Binary);
        assert_eq!(parsed.eta_t, DEFAULT_ETA_T);
        assert!(serde_json::from_str::<RewardConfig>(r#"{"eta_x": 1.0}"#).is_err());
        assert!(RewardConfig::default().validate().is_ok());
        let bad = RewardConfig {
            energy_reference_j: 0.0,
            ..RewardConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    fn record(zones: &[(f64, ComfortPolicy)], working: bool, energy_j: f64) -> StepRecord {
        use vavswarm_proto::paper::f_to_c;
        StepRecord {
            working_hours: working,
            hvac_energy_j: energy_j,
            zones: zones
                .iter()
                .map(|&(t_f, policy)| vavswarm_proto::v1::ZoneStep {
                    temperature_c: f_to_c(t_f),
                    rh_pct: 50.0,
                    policy: policy.into(),
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn a_record_is_rewarded_against_the_policies_of_the_records_before() {
        use ComfortPolicy::{Off, On, Unspecified};
        let c = RewardConfig::default();
        let mut reward = RecordReward::new(c.clone());
        // First record: nothing to switch against. 75 °F in working hours: 5·1² = 5; energy
        // of one reference step: 5.
        let first = reward.of(&record(&[(72.0, On), (75.0, Off)], true, 1.19e6));
        assert!(close(first, -10.0), "{first}");
        // Zone 0 switches to OFF (1), zone 1 without a policy switches nothing.
        let second = reward.of(&record(&[(72.0, Off), (72.0, Unspecified)], true, 0.0));
        assert!(close(second, -1.0), "{second}");
        // Zone 1 takes ON again: against its last policy seen, OFF, a switch.
        let third = reward.of(&record(&[(72.0, Off), (72.0, On)], false, 0.0));
        assert!(close(third, -1.0), "{third}");
        // The same as the function of the terms, on the same inputs.
        let mut again = RecordReward::new(c.clone());
        let r = record(&[(69.0, On)], true, 2.0e6);
        let terms = reward_terms(
            &c,
            &RewardInputs {
                working_hours: true,
                temperatures_f: &[c_to_f(r.zones[0].temperature_c)],
                humidities_pct: &[50.0],
                energy_j: 2.0e6,
                previous_policies: &[true],
                policies: &[true],
            },
        );
        assert_eq!(again.of(&r), terms.reward());
    }
}
