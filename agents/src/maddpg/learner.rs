//! The learner: per agent an actor, a critic, their target copies and two Adams; the shared
//! replay; acting; and one gradient step, which updates every agent on one sampled batch.
//!
//! One gradient step, for a batch of joint transitions (o, a, r, o'):
//!
//! 1. target actions a'_j = one-hot argmax π'_j(o'_j) for every agent (the target actors'
//!    greedy actions, as DDPG's μ'(o'); computed once, shared by every critic);
//! 2. for each agent i:
//!    - critic: y_i = r_i + γ·Q'_i(o', a'), loss (Q_i(o, a) − y_i)² (MSE, as the DQN's);
//!    - actor: a_i = straight-through Gumbel-softmax of π_i(o_i), the other agents' actions
//!      from the batch, loss −Q_i(o, a_1…a_i…a_n) + reg·mean(ℓ_i²);
//! 3. every target network: θ' ← (1 − τ)·θ' + τ·θ.
//!
//! Acting (every control step, before learning): each actor on its own observation;
//! exploring, each zone's action is a fair coin with probability ε and otherwise a sample of
//! softmax(ℓ_i) (Gumbel-max) or its argmax; frozen, the argmax.
//!
//! Reproducible: one seed gives the initial weights (stream 0), the exploration (1), the
//! replay sampling (2) and the actor update's Gumbel noise (3).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::gumbel::{argmax_on, gumbel_noise, gumbel_softmax_backward, gumbel_softmax_rows};
use super::observation::{ACTION_DIM, OBS_DIM, critic_input_dim, one_hot};
use super::replay::{JointBatch, JointReplay, JointTransition};
use super::{LearnError, MaddpgConfig, Result};
use crate::learn::adam::{Adam, AdamConfig, blend_into};
use crate::learn::gradient::{
    TdLoss, forward, input_gradient, td_loss_gradients, weight_gradients,
};
use crate::learn::network::{Mlp, parameter_count};
use crate::learn::schedule::{linear_schedule, td_targets};

mod autograd;

/// θ' ← (1 − τ)·θ' + τ·θ for every weight of `target` (same sizes as `online`), in place.
pub(crate) fn soft_update(target: &Mlp, online: &Mlp, tau: f64) -> Result<()> {
    if target.sizes() != online.sizes() {
        return Err(LearnError::Config("networks of different sizes".into()));
    }
    for (t, o) in target.vars().iter().zip(online.vars()) {
        blend_into(t, &o, (1.0 - tau) as f32)?;
    }
    Ok(())
}

/// Columns `start..start + width` of every row of `rows` (`row_width` values a row).
fn columns(rows: &[f32], row_width: usize, start: usize, width: usize) -> Vec<f32> {
    rows.chunks(row_width)
        .flat_map(|row| &row[start..start + width])
        .copied()
        .collect()
}

/// Rows of `left` followed by rows of `right` (both `batch` rows): the critic's [o, a].
fn side_by_side(left: &[f32], right: &[f32], batch: usize) -> Vec<f32> {
    let (l, r) = (left.len() / batch, right.len() / batch);
    left.chunks(l)
        .zip(right.chunks(r))
        .flat_map(|(a, b)| a.iter().chain(b))
        .copied()
        .collect()
}

/// One agent's networks (the DQN's MLP: ReLU between layers, seeded PyTorch-style init).
pub(crate) struct AgentNetworks {
    pub(crate) actor: Mlp,
    pub(crate) target_actor: Mlp,
    pub(crate) critic: Mlp,
    pub(crate) target_critic: Mlp,
    pub(crate) actor_adam: Adam,
    pub(crate) critic_adam: Adam,
}

impl AgentNetworks {
    fn new(actor_sizes: &[usize], critic_sizes: &[usize], rng: &mut ChaCha8Rng) -> Result<Self> {
        let actor = Mlp::new(actor_sizes, rng)?;
        let target_actor = Mlp::new(actor_sizes, rng)?;
        target_actor.copy_from(&actor)?;
        let critic = Mlp::new(critic_sizes, rng)?;
        let target_critic = Mlp::new(critic_sizes, rng)?;
        target_critic.copy_from(&critic)?;
        Ok(AgentNetworks {
            actor_adam: Adam::new(actor.vars())?,
            critic_adam: Adam::new(critic.vars())?,
            actor,
            target_actor,
            critic,
            target_critic,
        })
    }

    /// π_i: local observation (4) → logits [OFF, ON].
    pub(crate) fn actor(&self) -> &Mlp {
        &self.actor
    }

    /// π'_i.
    #[cfg(test)]
    pub(crate) fn target_actor(&self) -> &Mlp {
        &self.target_actor
    }

    /// Q_i: critic input (n·6) → Q.
    pub(crate) fn critic(&self) -> &Mlp {
        &self.critic
    }

    /// Q'_i.
    #[cfg(test)]
    pub(crate) fn target_critic(&self) -> &Mlp {
        &self.target_critic
    }

    /// The four networks with the names a checkpoint gives them.
    pub(crate) fn named_networks(&self) -> [(&'static str, &Mlp); 4] {
        [
            ("actor", &self.actor),
            ("target_actor", &self.target_actor),
            ("critic", &self.critic),
            ("target_critic", &self.target_critic),
        ]
    }
}

/// The losses of one gradient step (before it), averaged over the agents.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct UpdateLosses {
    /// Mean critic TD loss.
    pub critic: f32,
    /// Mean actor loss (−Q plus the logit penalty).
    pub actor: f32,
}

/// The MADDPG learner.
pub struct MaddpgLearner {
    config: MaddpgConfig,
    agents: Vec<AgentNetworks>,
    /// Adam's lr, betas and ε for the actors and for the critics.
    actor_adam_config: AdamConfig,
    critic_adam_config: AdamConfig,
    replay: JointReplay,
    explore_rng: ChaCha8Rng,
    replay_rng: ChaCha8Rng,
    noise_rng: ChaCha8Rng,
    /// Gradient steps done (each updates every agent).
    updates: u64,
    /// Exploring joint actions chosen (drives the ε decay).
    explore_steps: u64,
}

fn mlp_sizes(input: usize, hidden: &[usize], output: usize) -> Vec<usize> {
    let mut sizes = vec![input];
    sizes.extend(hidden);
    sizes.push(output);
    sizes
}

impl MaddpgLearner {
    /// A fresh learner.
    pub fn new(config: MaddpgConfig) -> Result<Self> {
        config.validate()?;
        let stream = |n: u64| {
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
            rng.set_stream(n);
            rng
        };
        let mut init_rng = stream(0);
        let agents = (0..config.zones)
            .map(|_| {
                AgentNetworks::new(
                    &mlp_sizes(OBS_DIM, &config.actor_hidden, ACTION_DIM),
                    &mlp_sizes(critic_input_dim(config.zones), &config.critic_hidden, 1),
                    &mut init_rng,
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let adam = |lr: f64| AdamConfig {
            lr,
            beta1: config.beta1,
            beta2: config.beta2,
            eps: config.adam_eps,
        };
        Ok(MaddpgLearner {
            actor_adam_config: adam(config.actor_lr),
            critic_adam_config: adam(config.critic_lr),
            replay: JointReplay::new(config.replay_capacity, config.zones)?,
            explore_rng: stream(1),
            replay_rng: stream(2),
            noise_rng: stream(3),
            agents,
            config,
            updates: 0,
            explore_steps: 0,
        })
    }

    /// Its configuration.
    pub fn config(&self) -> &MaddpgConfig {
        &self.config
    }

    /// Zones (agents).
    pub fn zones(&self) -> usize {
        self.config.zones
    }

    /// Every agent's networks, in zone order.
    pub(crate) fn agents(&self) -> &[AgentNetworks] {
        &self.agents
    }

    /// The replay.
    pub(crate) fn replay(&self) -> &JointReplay {
        &self.replay
    }

    /// The replay, mutable.
    pub(crate) fn replay_mut(&mut self) -> &mut JointReplay {
        &mut self.replay
    }

    /// Gradient steps done.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Exploring joint actions chosen so far.
    pub fn explore_steps(&self) -> u64 {
        self.explore_steps
    }

    /// Weights and biases of the online actors and critics (targets not counted).
    pub fn parameter_count(&self) -> usize {
        self.agents
            .iter()
            .map(|a| parameter_count(a.actor.sizes()) + parameter_count(a.critic.sizes()))
            .sum()
    }

    /// The current ε.
    pub fn epsilon(&self) -> f64 {
        let c = &self.config;
        linear_schedule(
            c.epsilon_start,
            c.epsilon_end,
            self.explore_steps,
            c.epsilon_decay_steps,
        )
    }

    /// Every actor's logits [OFF, ON] on its zone's part of `observations` (n·4 values).
    pub(crate) fn logits(&self, observations: &[f32]) -> Result<Vec<[f32; ACTION_DIM]>> {
        if observations.len() != self.zones() * OBS_DIM {
            return Err(LearnError::Input(format!(
                "{} observation values for {} zones",
                observations.len(),
                self.zones()
            )));
        }
        let mut all = Vec::with_capacity(self.zones());
        for (agent, obs) in self.agents.iter().zip(observations.chunks(OBS_DIM)) {
            let l = agent.actor.q_values(obs)?;
            if l.len() != ACTION_DIM || l.iter().any(|v| !v.is_finite()) {
                return Err(LearnError::Input("an actor gave non-finite logits".into()));
            }
            all.push([l[0], l[1]]);
        }
        Ok(all)
    }

    /// The greedy joint action (true = ON): each actor's argmax.
    #[cfg(test)]
    pub(crate) fn greedy(&self, observations: &[f32]) -> Result<Vec<bool>> {
        Ok(self
            .logits(observations)?
            .iter()
            .map(|l| argmax_on(l))
            .collect())
    }

    /// A joint action: exploring (ε-coin, else Gumbel-max sample or argmax) or greedy.
    pub(crate) fn act(&mut self, observations: &[f32], explore: bool) -> Result<Vec<bool>> {
        let logits = self.logits(observations)?;
        if !explore {
            return Ok(logits.iter().map(|l| argmax_on(l)).collect());
        }
        let epsilon = self.epsilon();
        self.explore_steps += 1;
        let rng = &mut self.explore_rng;
        Ok(logits
            .iter()
            .map(|l| {
                if rng.random::<f64>() < epsilon {
                    rng.random::<bool>()
                } else if self.config.explore_gumbel {
                    let g = gumbel_noise(rng, ACTION_DIM);
                    argmax_on(&[l[0] + g[0], l[1] + g[1]])
                } else {
                    argmax_on(l)
                }
            })
            .collect())
    }

    /// Q_i(o, a) of critic `zone` for joint `observations` (n·4) and `policies` (n).
    #[cfg(test)]
    pub(crate) fn q_value(
        &self,
        zone: usize,
        observations: &[f32],
        policies: &[bool],
    ) -> Result<f32> {
        let n = self.zones();
        let Some(agent) = self.agents.get(zone) else {
            return Err(LearnError::Input(format!("no agent {zone}")));
        };
        if observations.len() != n * OBS_DIM || policies.len() != n {
            return Err(LearnError::Input(format!("a joint input of {n} zones")));
        }
        use super::observation::{critic_input, joint_one_hot};
        use candle_core::{Device, Tensor};
        let dev = &Device::Cpu;
        let obs = Tensor::from_slice(observations, (1, n * OBS_DIM), dev)?;
        let actions = Tensor::from_vec(joint_one_hot(policies), (1, n * ACTION_DIM), dev)?;
        let q = agent.critic.forward(&critic_input(&obs, &actions)?)?;
        Ok(q.flatten_all()?.to_vec1::<f32>()?[0])
    }

    /// Stores a joint transition.
    pub(crate) fn observe(&mut self, transition: &JointTransition) -> Result<()> {
        self.replay.push(transition)
    }

    /// Whether enough transitions are stored to learn.
    pub(crate) fn ready(&self) -> bool {
        self.replay.len() >= self.config.learning_starts.max(1)
    }

    /// One gradient step of every agent on a sampled batch, or `None` before learning starts.
    pub(crate) fn train_step(&mut self) -> Result<Option<UpdateLosses>> {
        if !self.ready() {
            return Ok(None);
        }
        let Some(batch) = self
            .replay
            .sample(self.config.batch_size, &mut self.replay_rng)
        else {
            return Ok(None);
        };
        self.train_on(&batch).map(Some)
    }

    /// One gradient step of every agent on `batch` (the module's steps 1–3), its gradients
    /// written out by hand (`dqn::gradient`, the Gumbel-softmax's in `gumbel`): at these
    /// sizes candle's autograd spends most of the step on small-tensor bookkeeping.
    /// [`MaddpgLearner::train_on_autograd`] is the same step through autograd, the reference.
    pub(crate) fn train_on(&mut self, batch: &JointBatch) -> Result<UpdateLosses> {
        let (n, b) = (self.zones(), batch.size);
        let c = &self.config;
        let (obs_width, critic_width) = (n * OBS_DIM, critic_input_dim(n));

        // 1. a'_j = one-hot argmax π'_j(o'_j), and the critics' inputs [o, a] row by row.
        let mut next_actions = vec![0.0f32; b * n * ACTION_DIM];
        for (j, agent) in self.agents.iter().enumerate() {
            let local = columns(&batch.next_observations, obs_width, j * OBS_DIM, OBS_DIM);
            let logits = forward(&agent.target_actor, &local, b)?;
            for (r, l) in logits.q_values().chunks(ACTION_DIM).enumerate() {
                let at = r * n * ACTION_DIM + j * ACTION_DIM;
                next_actions[at..at + ACTION_DIM].copy_from_slice(&one_hot(argmax_on(l)));
            }
        }
        let next_input = side_by_side(&batch.next_observations, &next_actions, b);
        let input = side_by_side(&batch.observations, &batch.actions, b);
        let q_sa = vec![0u32; b]; // the critic's one output

        // 2. Each agent's critic, then its actor.
        let mut losses = UpdateLosses::default();
        for (i, agent) in self.agents.iter_mut().enumerate() {
            // y_i = r_i + γ·Q'_i(o', a'); loss (Q_i(o, a) − y_i)².
            let q_next = forward(&agent.target_critic, &next_input, b)?;
            let r_i = columns(&batch.rewards, n, i, 1);
            let y = td_targets(&r_i, &batch.not_terminal, q_next.q_values(), c.gamma)?;
            let (critic_loss, grads) =
                td_loss_gradients(&agent.critic, &input, &q_sa, &y, TdLoss::Mse)?;
            agent
                .critic_adam
                .step_flat(&grads, &self.critic_adam_config)?;

            // a_i from π_i (straight-through Gumbel-softmax), the others' from the batch.
            let local = columns(&batch.observations, obs_width, i * OBS_DIM, OBS_DIM);
            let actor = forward(&agent.actor, &local, b)?;
            let logits = actor.q_values();
            let noise = gumbel_noise(&mut self.noise_rng, b * ACTION_DIM);
            let soft = gumbel_softmax_rows(logits, &noise, c.gumbel_temperature);
            let a_i = obs_width + i * ACTION_DIM;
            let mut joint = input.clone();
            for (row, y) in joint.chunks_mut(critic_width).zip(soft.chunks(ACTION_DIM)) {
                row[a_i..a_i + ACTION_DIM].copy_from_slice(&one_hot(argmax_on(y)));
            }
            let critic = forward(&agent.critic, &joint, b)?;

            // Actor loss −mean Q_i + reg·mean(ℓ²): dL/dQ = −1/b for every row, back through
            // the critic to a_i's columns, through the straight-through softmax to ℓ.
            let d_q = vec![-1.0 / b as f32; b];
            let d_joint = input_gradient(&agent.critic, &critic, &d_q)?;
            let d_soft = columns(&d_joint, critic_width, a_i, ACTION_DIM);
            let mut d_logits = gumbel_softmax_backward(&soft, &d_soft, c.gumbel_temperature);
            let reg = c.actor_logit_reg as f32 / logits.len() as f32;
            for (d, l) in d_logits.iter_mut().zip(logits) {
                *d += 2.0 * reg * l;
            }
            let grads = weight_gradients(&agent.actor, &actor, &d_logits)?;
            agent
                .actor_adam
                .step_flat(&grads, &self.actor_adam_config)?;

            let q_pi = critic.q_values().iter().sum::<f32>() / b as f32;
            let penalty = reg * logits.iter().map(|l| l * l).sum::<f32>();
            losses.critic += critic_loss / n as f32;
            losses.actor += (penalty - q_pi) / n as f32;
        }
        self.soft_update_targets()?;
        Ok(losses)
    }

    /// 3. Every target network: θ' ← (1 − τ)·θ' + τ·θ; one gradient step done.
    fn soft_update_targets(&mut self) -> Result<()> {
        for agent in &self.agents {
            soft_update(&agent.target_actor, &agent.actor, self.config.tau)?;
            soft_update(&agent.target_critic, &agent.critic, self.config.tau)?;
        }
        self.updates += 1;
        Ok(())
    }

    /// Every agent, mutable (a checkpoint loads into them).
    pub(crate) fn agents_mut(&mut self) -> &mut [AgentNetworks] {
        &mut self.agents
    }

    /// Sets the counters a checkpoint restores.
    pub(crate) fn restore_counters(&mut self, updates: u64, explore_steps: u64) {
        self.updates = updates;
        self.explore_steps = explore_steps;
    }

    /// The RNG positions (exploration, replay, Gumbel noise), so a checkpoint resumes them.
    pub(crate) fn rng_positions(&self) -> [u128; 3] {
        [
            self.explore_rng.get_word_pos(),
            self.replay_rng.get_word_pos(),
            self.noise_rng.get_word_pos(),
        ]
    }

    /// Restores the RNG positions.
    pub(crate) fn set_rng_positions(&mut self, [explore, replay, noise]: [u128; 3]) {
        self.explore_rng.set_word_pos(explore);
        self.replay_rng.set_word_pos(replay);
        self.noise_rng.set_word_pos(noise);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maddpg::observation::{critic_input_dim, joint_one_hot};
    use crate::maddpg::replay::random_transitions;

    fn small(zones: usize, seed: u64) -> MaddpgConfig {
        MaddpgConfig {
            zones,
            actor_hidden: vec![8],
            critic_hidden: vec![16],
            batch_size: 8,
            learning_starts: 8,
            seed,
            ..MaddpgConfig::default()
        }
    }

    #[test]
    fn every_critic_sees_every_observation_and_every_action() {
        let l = MaddpgLearner::new(small(3, 1)).unwrap();
        let critic = l.agents()[0].critic();
        assert_eq!(critic.sizes(), &[critic_input_dim(3), 16, 1]);
        assert_eq!(l.agents()[0].actor().sizes(), &[4, 8, 2]);

        let obs: Vec<f32> = (0..12).map(|k| k as f32 / 12.0).collect();
        let policies = [true, false, true];
        // Q_0 is the critic on [o_0, o_1, o_2, a_0, a_1, a_2], laid out by hand here.
        let mut by_hand = obs.clone();
        by_hand.extend([0.0, 1.0, 1.0, 0.0, 0.0, 1.0]);
        let q = l.q_value(0, &obs, &policies).unwrap();
        assert_eq!(q, critic.q_values(&by_hand).unwrap()[0]);

        // Another agent's action, or another agent's observation, changes agent 0's Q.
        let q_other_action = l.q_value(0, &obs, &[true, false, false]).unwrap();
        assert!((q - q_other_action).abs() > 1e-6, "{q} vs {q_other_action}");
        let mut other_obs = obs.clone();
        other_obs[4 + 2] += 0.5; // zone 1's temperature
        let q_other_obs = l.q_value(0, &other_obs, &policies).unwrap();
        assert!((q - q_other_obs).abs() > 1e-6, "{q} vs {q_other_obs}");
        // The actor of agent 0 does not see zone 1.
        assert_eq!(l.logits(&obs).unwrap()[0], l.logits(&other_obs).unwrap()[0]);
        assert!(l.q_value(3, &obs, &policies).is_err());
        assert!(l.q_value(0, &obs[..8], &policies).is_err());
    }

    #[test]
    fn soft_update_moves_targets_by_exactly_tau() {
        let target = Mlp::new(&[4, 8, 2], &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        let online = Mlp::new(&[4, 8, 2], &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
        let (t0, o) = (
            target.flat_weights().unwrap(),
            online.flat_weights().unwrap(),
        );
        soft_update(&target, &online, 0.25).unwrap();
        let t1 = target.flat_weights().unwrap();
        for ((t1, t0), o) in t1.iter().zip(&t0).zip(&o) {
            assert!((t1 - (0.75 * t0 + 0.25 * o)).abs() < 1e-6);
        }
        assert_eq!(online.flat_weights().unwrap(), o, "online untouched");
        let other = Mlp::new(&[4, 2], &mut ChaCha8Rng::seed_from_u64(2)).unwrap();
        assert!(soft_update(&target, &other, 0.1).is_err());

        // In a gradient step: every target ends (1 − τ)·before + τ·(online after).
        let config = MaddpgConfig {
            tau: 0.1,
            ..small(2, 3)
        };
        let mut l = MaddpgLearner::new(config).unwrap();
        for t in random_transitions(20, 2, 4) {
            l.observe(&t).unwrap();
        }
        let before: Vec<Vec<f32>> = l
            .agents()
            .iter()
            .flat_map(|a| [a.target_actor(), a.target_critic()])
            .map(|n| n.flat_weights().unwrap())
            .collect();
        l.train_step().unwrap().unwrap();
        let pairs = l.agents().iter().flat_map(|a| {
            [
                (a.target_actor(), a.actor()),
                (a.target_critic(), a.critic()),
            ]
        });
        for ((target, online), before) in pairs.zip(&before) {
            let (t, o) = (
                target.flat_weights().unwrap(),
                online.flat_weights().unwrap(),
            );
            assert_ne!(&o, before, "the online network learned");
            for ((t, b), o) in t.iter().zip(before).zip(&o) {
                assert!((t - (0.9 * b + 0.1 * o)).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn the_hand_written_step_is_the_autograd_step() {
        // The default networks (128, 128) of six zones, three steps on the same batches.
        let config = MaddpgConfig {
            batch_size: 32,
            learning_starts: 32,
            gumbel_temperature: 0.7,
            actor_logit_reg: 0.1,
            ..MaddpgConfig::default()
        };
        let (mut ours, mut reference) = (
            MaddpgLearner::new(config.clone()).unwrap(),
            MaddpgLearner::new(config).unwrap(),
        );
        for t in random_transitions(64, 6, 9) {
            ours.observe(&t).unwrap();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        for step in 0..3 {
            let batch = ours.replay().sample(32, &mut rng).unwrap();
            let (a, b) = (
                ours.train_on(&batch).unwrap(),
                reference.train_on_autograd(&batch).unwrap(),
            );
            let near = |x: f32, y: f32| (x - y).abs() <= 1e-4 * y.abs().max(1.0);
            assert!(
                near(a.critic, b.critic) && near(a.actor, b.actor),
                "step {step}: {a:?} vs {b:?}"
            );
            for (x, y) in ours.agents().iter().zip(reference.agents()) {
                for ((name, n1), (_, n2)) in x.named_networks().iter().zip(y.named_networks()) {
                    let (w1, w2) = (n1.flat_weights().unwrap(), n2.flat_weights().unwrap());
                    let worst = w1
                        .iter()
                        .zip(&w2)
                        .fold(0.0f32, |m, (p, q)| m.max((p - q).abs()));
                    assert!(
                        worst < 1e-5,
                        "step {step}, {name}: weights differ by {worst}"
                    );
                }
            }
        }
        assert_eq!(ours.rng_positions(), reference.rng_positions());
        assert_eq!(ours.updates(), 3);
        let moved = ours.agents()[0].actor().flat_weights().unwrap();
        let fresh = MaddpgLearner::new(ours.config().clone()).unwrap();
        assert_ne!(
            moved,
            fresh.agents()[0].actor().flat_weights().unwrap(),
            "the actor learned"
        );
    }

    #[test]
    fn acting_is_greedy_when_frozen_and_seeded_when_exploring() {
        let obs = vec![0.5f32; 8];
        let run = |seed: u64| {
            let config = MaddpgConfig {
                epsilon_start: 0.5,
                ..small(2, seed)
            };
            let mut l = MaddpgLearner::new(config).unwrap();
            let greedy = l.greedy(&obs).unwrap();
            assert_eq!(l.act(&obs, false).unwrap(), greedy);
            assert_eq!(l.explore_steps(), 0);
            let explored: Vec<Vec<bool>> = (0..64).map(|_| l.act(&obs, true).unwrap()).collect();
            assert_eq!(l.explore_steps(), 64);
            (greedy, explored)
        };
        let (greedy, explored) = run(5);
        assert_eq!(run(5).1, explored);
        assert!(
            explored.iter().any(|a| *a != greedy),
            "exploration changes actions"
        );
        let mut l = MaddpgLearner::new(small(2, 5)).unwrap();
        assert!(l.act(&[0.5; 4], true).is_err());
        assert!(l.train_step().unwrap().is_none(), "nothing stored yet");
    }

    #[test]
    fn one_gradient_step_moves_the_critic_toward_its_target() {
        // γ = 0 and a lone row: the target is r_i itself.
        let config = MaddpgConfig {
            gamma: 0.0,
            critic_lr: 1e-2,
            ..small(2, 7)
        };
        let mut l = MaddpgLearner::new(config).unwrap();
        let t = &random_transitions(1, 2, 8)[0];
        let q0 = l.q_value(0, &t.observations, &t.actions).unwrap();
        let q1 = l.q_value(1, &t.observations, &t.actions).unwrap();
        let batch = JointBatch {
            size: 1,
            observations: t.observations.clone(),
            actions: joint_one_hot(&t.actions),
            rewards: vec![q0 + 1.0, q1 - 1.0],
            next_observations: t.next_observations.clone(),
            not_terminal: vec![1.0],
        };
        let losses = l.train_on(&batch).unwrap();
        assert!((losses.critic - 1.0).abs() < 1e-4, "{losses:?}");
        assert!(l.q_value(0, &t.observations, &t.actions).unwrap() > q0);
        assert!(l.q_value(1, &t.observations, &t.actions).unwrap() < q1);
        assert_eq!(l.updates(), 1);
    }
}
