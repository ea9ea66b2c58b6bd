//! The paper's reward is the building's: R = −(L_T + L_H + L_E + L_S), computed with the
//! functions of [`crate::reward`] from the same readings. MADDPG learns one critic
//! per agent, so each agent needs a reward r_i; [`RewardSplit`] says how R is shared.
//!
//! - [`RewardSplit::Team`] (the default): r_i = R for every agent. The zones are one
//!   cooperative team, and L_E is the building's HVAC electricity, which no reading
//!   attributes to a zone. With a shared reward every agent maximises the paper's objective
//!   itself; the credit of agent i's action is what its critic learns, since the critic sees
//!   every action and ∂Q_i/∂a_i is agent i's marginal effect on the team's return.
//! - [`RewardSplit::Zone`]: r_i = −(L_T,i + L_H,i + L_S,i + L_E / n), so Σ_i r_i = R. Each
//!   critic's target is less noisy (other zones' discomfort is not in it), but each agent
//!   then weighs the energy its own ON costs at 1/n of what the building pays: a
//!   general-sum game that tilts towards comfort. Kept as an option to compare.

use serde::{Deserialize, Serialize};

use super::Result;
use crate::controller::StepInputs;
use crate::reward::{
    RewardConfig, RewardInputs, RewardTerms, humidity_loss, reward_terms, smoothness_loss,
    step_readings, temperature_loss,
};

/// How the building's reward is shared between the agents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardSplit {
    /// Every agent gets the building's reward R.
    #[default]
    Team,
    /// Agent i gets its zone's L_T, L_H and L_S and an equal share of L_E.
    Zone,
}

/// The building's reward terms and every agent's reward for the transition that ended in
/// `inputs`: `previous` are the policies before the action (A_t−1), `policies` the ones it
/// set (A_t). Fails if a humidity or the energy is not finite.
pub(crate) fn agent_rewards(
    config: &RewardConfig,
    split: RewardSplit,
    inputs: &StepInputs,
    previous: &[bool],
    policies: &[bool],
) -> Result<(RewardTerms, Vec<f32>)> {
    let (temperatures_f, humidities_pct) = step_readings(inputs)?;
    let working_hours = inputs.site.working_hours;
    let terms = reward_terms(
        config,
        &RewardInputs {
            working_hours,
            temperatures_f: &temperatures_f,
            humidities_pct: &humidities_pct,
            energy_j: inputs.site.hvac_energy_j,
            previous_policies: previous,
            policies,
        },
    );
    let n = temperatures_f.len();
    let rewards = match split {
        RewardSplit::Team => vec![terms.reward() as f32; n],
        RewardSplit::Zone => (0..n)
            .map(|i| {
                let l_t = temperature_loss(config, working_hours, temperatures_f[i]);
                let l_h = humidity_loss(config, humidities_pct[i]);
                let (before, after) = (previous.get(i..=i), policies.get(i..=i));
                let l_s = smoothness_loss(config, before.unwrap_or(&[]), after.unwrap_or(&[]));
                -(l_t + l_h + l_s + terms.l_e / n as f64) as f32
            })
            .collect(),
    };
    Ok((terms, rewards))
}

#[cfg(test)]
mod tests {
    use super::*;
    use vavswarm_proto::paper::f_to_c;
    use vavswarm_proto::v1::{SiteObservation, ZoneState};

    #[test]
    fn team_gets_r_and_zone_shares_sum_to_r() {
        let config = RewardConfig::default();
        let site = SiteObservation {
            working_hours: true,
            hvac_energy_j: 3.0 * config.energy_reference_j, // L_E = 15
            ..SiteObservation::default()
        };
        // Zone 0: 70 °F (L_T = 5); zone 1: 85 % RH (L_H = 5); zone 2 switched (L_S = 1).
        let zones: Vec<ZoneState> = [(70.0, 50.0), (72.0, 85.0), (72.0, 50.0)]
            .iter()
            .enumerate()
            .map(|(i, (t_f, rh))| ZoneState {
                zone: i as u32,
                temperature_c: f_to_c(*t_f),
                rh_pct: *rh,
                ..ZoneState::default()
            })
            .collect();
        let inputs = StepInputs {
            site: &site,
            zones: &zones,
        };
        let (previous, policies) = ([true, true, false], [true, true, true]);
        let (terms, team) =
            agent_rewards(&config, RewardSplit::Team, &inputs, &previous, &policies).unwrap();
        assert!((terms.reward() + 26.0).abs() < 1e-6, "{terms:?}");
        assert_eq!(team, vec![-26.0; 3]);
        let (_, zone) =
            agent_rewards(&config, RewardSplit::Zone, &inputs, &previous, &policies).unwrap();
        let want = [-(5.0 + 5.0), -(5.0 + 5.0), -(1.0 + 5.0)];
        for (got, want) in zone.iter().zip(want) {
            assert!((got - want).abs() < 1e-4, "{zone:?}");
        }
        assert!((zone.iter().sum::<f32>() + 26.0).abs() < 1e-4);

        let nan = SiteObservation {
            hvac_energy_j: f64::NAN,
            ..site
        };
        let inputs = StepInputs {
            site: &nan,
            zones: &zones,
        };
        assert!(agent_rewards(&config, RewardSplit::Team, &inputs, &previous, &policies).is_err());
    }
}
