//! MADDPG's gradient step through candle's autograd: the reference the hand-written step
//! ([`MaddpgLearner::train_on`]) is tested against, and the baseline `vavswarm bench
//! maddpg` times it against. Its random draws are the hand-written step's, in the same order.

use candle_core::{Device, Tensor};

use super::super::gumbel::{gumbel_noise, gumbel_softmax, hard_one_hot, straight_through};
use super::super::observation::{ACTION_DIM, OBS_DIM, critic_input, with_action, zone_columns};
use super::super::replay::JointBatch;
use super::{MaddpgLearner, Result, UpdateLosses};
use crate::learn::schedule::td_target;

impl MaddpgLearner {
    /// [`MaddpgLearner::train_on`] through candle's autograd.
    pub(crate) fn train_on_autograd(&mut self, batch: &JointBatch) -> Result<UpdateLosses> {
        let (n, b, dev) = (self.zones(), batch.size, &Device::Cpu);
        let c = &self.config;
        let obs = Tensor::from_slice(&batch.observations, (b, n * OBS_DIM), dev)?;
        let next_obs = Tensor::from_slice(&batch.next_observations, (b, n * OBS_DIM), dev)?;
        let actions = Tensor::from_slice(&batch.actions, (b, n * ACTION_DIM), dev)?;
        let rewards = Tensor::from_slice(&batch.rewards, (b, n), dev)?;
        let not_terminal = Tensor::from_slice(&batch.not_terminal, b, dev)?;

        // 1. a'_j = one-hot argmax π'_j(o'_j), and the critics' inputs.
        let mut next_actions = Vec::with_capacity(n);
        for (j, agent) in self.agents.iter().enumerate() {
            let logits = agent
                .target_actor
                .forward(&zone_columns(&next_obs, j, OBS_DIM)?)?;
            next_actions.push(hard_one_hot(&logits)?);
        }
        let next_input = critic_input(&next_obs, &Tensor::cat(&next_actions, 1)?)?;
        let input = critic_input(&obs, &actions)?;

        // 2. Each agent's critic, then its actor.
        let mut losses = UpdateLosses::default();
        for (i, agent) in self.agents.iter_mut().enumerate() {
            // y_i = r_i + γ·Q'_i(o', a') (the DQN's TD target; the max over one column is it).
            let q_next = agent.target_critic.forward(&next_input)?.detach();
            let r_i = rewards.narrow(1, i, 1)?.squeeze(1)?;
            let y = td_target(&r_i, &not_terminal, &q_next, c.gamma)?;
            let q = agent.critic.forward(&input)?.squeeze(1)?;
            let critic_loss = candle_nn::loss::mse(&q, &y)?;
            let grads = critic_loss.backward()?;
            agent.critic_adam.step(&grads, &self.critic_adam_config)?;

            // a_i from π_i (straight-through Gumbel-softmax), the others' from the batch.
            let logits = agent.actor.forward(&zone_columns(&obs, i, OBS_DIM)?)?;
            let noise = gumbel_noise(&mut self.noise_rng, b * ACTION_DIM);
            let noise = Tensor::from_vec(noise, (b, ACTION_DIM), dev)?;
            let a_i = straight_through(&gumbel_softmax(&logits, &noise, c.gumbel_temperature)?)?;
            let joint = critic_input(&obs, &with_action(&actions, i, &a_i)?)?;
            let q_pi = agent.critic.forward(&joint)?;
            let penalty = (logits.sqr()?.mean_all()? * c.actor_logit_reg)?;
            let actor_loss = (q_pi.mean_all()?.neg()? + penalty)?;
            let grads = actor_loss.backward()?;
            agent.actor_adam.step(&grads, &self.actor_adam_config)?;

            losses.critic += critic_loss.to_scalar::<f32>()? / n as f32;
            losses.actor += actor_loss.to_scalar::<f32>()? / n as f32;
        }

        self.soft_update_targets()?;
        Ok(losses)
    }
}
