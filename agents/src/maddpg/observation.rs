//! What each network sees. Agent i's **local observation** is four values taken from the
//! DQN's normalised state ([`crate::dqn::state`]), so both algorithms see the same numbers:
//!
//! `o_i = [O, W, T_i, V_i]` (outdoor dry-bulb, working hours, zone i's temperature, zone i's
//! comfort policy), laid out zone after zone in a joint observation of n·4 values.
//!
//! An action is one-hot over [OFF, ON]: OFF = `[1, 0]`, ON = `[0, 1]` (so logit 1 is ON).
//! The **critic input** of every agent is the same joint vector of n·(4 + 2) values (36 for
//! six zones): all observations, then all actions,
//!
//! `[o_0, o_1, …, o_n−1, a_0, a_1, …, a_n−1]`.

use candle_core::Tensor;

use super::Result;
use crate::state::State;

/// Values of a local observation.
pub(crate) const OBS_DIM: usize = 4;
/// Values of an action: one-hot [OFF, ON] (and the actor's two logits).
pub(crate) const ACTION_DIM: usize = 2;

/// Length of the critic input for `zones` zones: zones·(4 + 2).
pub(crate) fn critic_input_dim(zones: usize) -> usize {
    zones * (OBS_DIM + ACTION_DIM)
}

/// Every zone's local observation, zone after zone (`zones·4` values), from the state of
/// a step.
pub(crate) fn local_observations(state: &State) -> Vec<f32> {
    let n = state.zones();
    let (outdoor, working) = (state.values[0], state.values[1]);
    (0..n)
        .flat_map(|i| {
            [
                outdoor,
                working,
                state.values[2 + i],
                state.values[2 + n + i],
            ]
        })
        .collect()
}

/// The one-hot action of a comfort policy (true = ON).
pub(crate) fn one_hot(on: bool) -> [f32; ACTION_DIM] {
    if on { [0.0, 1.0] } else { [1.0, 0.0] }
}

/// Every zone's one-hot action, zone after zone (`zones·2` values).
pub(crate) fn joint_one_hot(policies: &[bool]) -> Vec<f32> {
    policies.iter().flat_map(|on| one_hot(*on)).collect()
}

/// The critic input, `batch × zones·6`, from joint observations `batch × zones·4` and joint
/// one-hot actions `batch × zones·2`.
pub(crate) fn critic_input(observations: &Tensor, actions: &Tensor) -> Result<Tensor> {
    Ok(Tensor::cat(&[observations, actions], 1)?)
}

/// Zone `zone`'s columns, `batch × width`, of a joint tensor of `width` values per zone.
pub(crate) fn zone_columns(joint: &Tensor, zone: usize, width: usize) -> Result<Tensor> {
    Ok(joint.narrow(1, zone * width, width)?)
}

/// Joint actions `batch × zones·2` with zone `zone`'s replaced by `action`, `batch × 2`
/// (the actor update: agent i's action from its current actor, the others' from the replay).
pub(crate) fn with_action(actions: &Tensor, zone: usize, action: &Tensor) -> Result<Tensor> {
    let width = actions.dim(1)?;
    let start = zone * ACTION_DIM;
    let mut parts = Vec::with_capacity(3);
    if start > 0 {
        parts.push(actions.narrow(1, 0, start)?);
    }
    parts.push(action.clone());
    let end = start + ACTION_DIM;
    if end < width {
        parts.push(actions.narrow(1, end, width - end)?);
    }
    Ok(Tensor::cat(&parts, 1)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;
    use vavswarm_proto::paper::f_to_c;
    use vavswarm_proto::v1::{ComfortPolicy, SiteObservation, ZoneState};

    #[test]
    fn local_observations_pick_the_zones_values_of_the_dqn_state() {
        let site = SiteObservation {
            outdoor_drybulb_c: f_to_c(67.5),
            working_hours: true,
            ..SiteObservation::default()
        };
        let zones: Vec<ZoneState> = [(60.0, true), (75.0, false), (90.0, true)]
            .iter()
            .enumerate()
            .map(|(i, (t_f, on))| ZoneState {
                zone: i as u32,
                temperature_c: f_to_c(*t_f),
                policy: if *on {
                    ComfortPolicy::On
                } else {
                    ComfortPolicy::Off
                }
                .into(),
                ..ZoneState::default()
            })
            .collect();
        let state = State::from_observation(&site, &zones).unwrap();
        let obs = local_observations(&state);
        let want = [
            0.5, 1.0, 0.0, 1.0, // zone 0: 60 °F, ON
            0.5, 1.0, 0.5, 0.0, // zone 1: 75 °F, OFF
            0.5, 1.0, 1.0, 1.0, // zone 2: 90 °F, ON
        ];
        assert_eq!(obs.len(), 12);
        for (got, want) in obs.iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{obs:?}");
        }
    }

    #[test]
    fn the_critic_input_holds_every_observation_then_every_action() {
        let dev = &Device::Cpu;
        // Two zones, one row: o_0 = [1, 2, 3, 4], o_1 = [5, 6, 7, 8]; zone 0 ON, zone 1 OFF.
        let obs = Tensor::new(&[[1f32, 2., 3., 4., 5., 6., 7., 8.]], dev).unwrap();
        let actions = Tensor::from_slice(&joint_one_hot(&[true, false]), (1, 4), dev).unwrap();
        let input = critic_input(&obs, &actions).unwrap();
        assert_eq!(critic_input_dim(2), 12);
        assert_eq!(
            input.to_vec2::<f32>().unwrap(),
            vec![vec![1., 2., 3., 4., 5., 6., 7., 8., 0., 1., 1., 0.]]
        );
        // Replacing zone 1's action touches its two columns only.
        let on = Tensor::new(&[[0f32, 1.]], dev).unwrap();
        let replaced = with_action(&actions, 1, &on).unwrap();
        assert_eq!(
            replaced.to_vec2::<f32>().unwrap(),
            vec![vec![0., 1., 0., 1.]]
        );
        let replaced = with_action(&actions, 0, &Tensor::new(&[[1f32, 0.]], dev).unwrap());
        assert_eq!(
            replaced.unwrap().to_vec2::<f32>().unwrap(),
            vec![vec![1., 0., 1., 0.]]
        );
        let o1 = zone_columns(&obs, 1, OBS_DIM).unwrap();
        assert_eq!(o1.to_vec2::<f32>().unwrap(), vec![vec![5., 6., 7., 8.]]);
    }
}
