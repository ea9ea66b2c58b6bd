//! The DQN learner: ε-greedy action selection from the online network, the replay buffer,
//! one gradient step of the TD loss at a time, Adam, and the target network copied every N
//! updates. Defaults are the paper's hyper-parameter table except where said.
//!
//! The TD loss is the paper's squared error (MSE over the batch, no Huber):
//! L = ([r + γ·max_a' Q_target(s', a')] − Q(s, a))². Truncated transitions (run boundaries)
//! bootstrap; only terminal ones (never in HVAC control) drop the γ term.
//!
//! Reproducible: one seed gives the initial weights, the exploration and the replay sampling,
//! each from its own ChaCha8 stream, so a learner with the same seed fed the same transitions
//! does the same thing (on the same number of compute threads).

use candle_core::Var;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::action;
use super::replay::{Batch, ReplayBuffer, Transition};
use crate::learn::adam::{self, Adam, AdamConfig};
use crate::learn::gradient::{self, TdLoss};
use crate::learn::network::Mlp;
use crate::learn::schedule::{linear_schedule, td_targets};
use crate::learn::{
    DEFAULT_BATCH_SIZE, DEFAULT_EPSILON, DEFAULT_GAMMA, DEFAULT_LEARNING_STARTS, LearnError, Result,
};
use crate::state;

/// Hidden layer widths (the paper: 128 neurons each; its table says 3 layers, counting the output).
pub(crate) const DEFAULT_HIDDEN: [usize; 2] = [128, 128];
/// Adam learning rate.
pub(crate) const DEFAULT_LR: f64 = 1e-3;
/// Gradient steps between copies of the online network into the target network (the
/// paper's text says every 200 iterations; its table says 20).
pub(crate) const DEFAULT_TARGET_UPDATE_EVERY: u64 = 200;

/// How the network's outputs give the Q-value of a joint action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QHead {
    /// The paper's: one output per joint action (2^zones).
    #[default]
    Joint,
    /// Ours: two outputs per zone (OFF, ON), and Q(s, a) = Σ_i q_i(s, a_i). Every
    /// transition teaches every zone's pair, not only the one joint action taken, and the
    /// greedy joint action is each zone's better policy. It assumes the zones' values add up,
    /// which the state (all six temperatures) lets each pair correct for.
    PerZone,
}

/// The learner's hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerConfig {
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// Replay buffer capacity, transitions.
    pub replay_capacity: usize,
    /// Transitions stored before learning starts.
    pub learning_starts: usize,
    /// Batch size.
    pub batch_size: usize,
    /// Adam learning rate (at the first gradient step, with a decay).
    pub lr: f64,
    /// The learning rate after the decay.
    pub lr_end: f64,
    /// Gradient steps over which the learning rate goes linearly from `lr` to `lr_end`
    /// (0: `lr` always, the paper's). A decaying rate settles the policy: with a constant
    /// one our training epochs peaked in epoch 2 and drifted after.
    pub lr_decay_steps: u64,
    /// Adam β1.
    pub beta1: f64,
    /// Adam β2.
    pub beta2: f64,
    /// Adam ε.
    pub adam_eps: f64,
    /// γ.
    pub gamma: f64,
    /// ε at the first action.
    pub epsilon_start: f64,
    /// ε after the decay.
    pub epsilon_end: f64,
    /// Exploring actions over which ε goes linearly from start to end (0: ε = start always).
    pub epsilon_decay_steps: u64,
    /// Gradient steps between target network copies.
    pub target_update_every: u64,
    /// The seed of everything random.
    pub seed: u64,
    /// Joint (the paper's) or per-zone Q-values.
    pub q_head: QHead,
    /// Append the time features to the state (ours; see `state`).
    pub time_features: bool,
    /// The TD loss: the paper's MSE or Huber.
    pub td_loss: TdLoss,
    /// Double DQN (van Hasselt et al. 2016): the online network picks the next action, the
    /// target network values it, instead of the target network's max over its own noisy
    /// estimates, which overrates rarely tried actions.
    pub double: bool,
}

impl Default for LearnerConfig {
    fn default() -> Self {
        LearnerConfig {
            hidden: DEFAULT_HIDDEN.to_vec(),
            replay_capacity: crate::learn::replay::DEFAULT_CAPACITY,
            learning_starts: DEFAULT_LEARNING_STARTS,
            batch_size: DEFAULT_BATCH_SIZE,
            lr: DEFAULT_LR,
            lr_end: DEFAULT_LR,
            lr_decay_steps: 0,
            beta1: adam::DEFAULT_BETA1,
            beta2: adam::DEFAULT_BETA2,
            adam_eps: adam::DEFAULT_EPS,
            gamma: DEFAULT_GAMMA,
            epsilon_start: DEFAULT_EPSILON,
            epsilon_end: DEFAULT_EPSILON,
            epsilon_decay_steps: 0,
            target_update_every: DEFAULT_TARGET_UPDATE_EVERY,
            seed: 0,
            q_head: QHead::Joint,
            time_features: false,
            td_loss: TdLoss::Mse,
            double: false,
        }
    }
}

impl LearnerConfig {
    /// Checks the values.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: &str| Err(LearnError::Config(m.to_string()));
        if self.hidden.contains(&0) {
            return bad("hidden widths must be > 0");
        }
        if self.replay_capacity == 0 || self.batch_size == 0 || self.target_update_every == 0 {
            return bad("replay_capacity, batch_size and target_update_every must be > 0");
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr must be > 0");
        }
        if !(self.lr_end.is_finite() && self.lr_end > 0.0) {
            return bad("lr_end must be > 0");
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma must be in [0, 1]");
        }
        let unit = 0.0..=1.0;
        if !(unit.contains(&self.epsilon_start) && unit.contains(&self.epsilon_end)) {
            return bad("epsilon must be in [0, 1]");
        }
        if !(unit.contains(&self.beta1) && unit.contains(&self.beta2) && self.adam_eps > 0.0) {
            return bad("Adam betas must be in [0, 1] and its eps > 0");
        }
        if let TdLoss::Huber { delta } = self.td_loss
            && !(delta.is_finite() && delta > 0.0)
        {
            return bad("td_loss.delta must be > 0");
        }
        Ok(())
    }
}

impl LearnerConfig {
    /// Adam's hyper-parameters at learning rate `lr`.
    fn adam(&self, lr: f64) -> AdamConfig {
        AdamConfig {
            lr,
            beta1: self.beta1,
            beta2: self.beta2,
            eps: self.adam_eps,
        }
    }
}

/// The index of the first largest value (0 for an empty slice).
fn argmax(values: &[f32]) -> usize {
    values
        .iter()
        .enumerate()
        .fold((0, f32::NEG_INFINITY), |best, (i, &v)| {
            if v > best.1 { (i, v) } else { best }
        })
        .0
}

/// The per-zone head's output for zone `zone` under joint action `action`: the zone's
/// (OFF, ON) pair, picked by its bit.
fn per_zone_output(action: usize, zone: usize) -> usize {
    2 * zone + ((action >> zone) & 1)
}

/// The counters a checkpoint restores.
pub(crate) struct Counters {
    pub updates: u64,
    pub explore_steps: u64,
    pub demonstrated: u64,
    pub adam_step: u64,
}

/// The learner.
pub struct Learner {
    config: LearnerConfig,
    zones: usize,
    online: Mlp,
    target: Mlp,
    adam: Adam,
    replay: ReplayBuffer,
    /// Joint actions (the network's outputs are these or two per zone, by `config.q_head`).
    actions: usize,
    explore_rng: ChaCha8Rng,
    replay_rng: ChaCha8Rng,
    /// Gradient steps done.
    updates: u64,
    /// Exploring actions chosen (drives the ε decay).
    explore_steps: u64,
    /// Actions a demonstrator chose in the learner's place ([`Learner::follow`]).
    demonstrated: u64,
}

impl Learner {
    /// A fresh learner for `zones` zones.
    pub fn new(config: LearnerConfig, zones: usize) -> Result<Self> {
        let actions = action::action_count(zones)?;
        let dim = state::state_dim(zones)
            + if config.time_features {
                state::TIME_FEATURES
            } else {
                0
            };
        Self::build(config, zones, dim, actions)
    }

    /// A learner for a state of `state_dim` values and `actions` actions (a problem other
    /// than the building, e.g. in tests); its [`Learner::zones`] is 0.
    pub(crate) fn with_sizes(
        config: LearnerConfig,
        state_dim: usize,
        actions: usize,
    ) -> Result<Self> {
        Self::build(config, 0, state_dim, actions)
    }

    fn build(
        config: LearnerConfig,
        zones: usize,
        state_dim: usize,
        actions: usize,
    ) -> Result<Self> {
        config.validate()?;
        if state_dim == 0 || actions == 0 {
            return Err(LearnError::Config(
                "state size and action count must be > 0".into(),
            ));
        }
        let outputs = match config.q_head {
            QHead::Joint => actions,
            QHead::PerZone if zones > 0 => 2 * zones,
            QHead::PerZone => {
                return Err(LearnError::Config(
                    "q_head = \"per_zone\" needs a learner built for zones".into(),
                ));
            }
        };
        let sizes = Self::sizes_of(&config, state_dim, outputs);
        let stream = |n: u64| {
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
            rng.set_stream(n);
            rng
        };
        let mut init_rng = stream(0);
        let online = Mlp::new(&sizes, &mut init_rng)?;
        let target = Mlp::new(&sizes, &mut init_rng)?;
        target.copy_from(&online)?;
        let adam = Adam::new(online.vars())?;
        let replay = ReplayBuffer::new(config.replay_capacity, state_dim)?;
        Ok(Learner {
            explore_rng: stream(1),
            replay_rng: stream(2),
            config,
            zones,
            actions,
            online,
            target,
            adam,
            replay,
            updates: 0,
            explore_steps: 0,
            demonstrated: 0,
        })
    }

    fn sizes_of(config: &LearnerConfig, state_dim: usize, actions: usize) -> Vec<usize> {
        let mut sizes = vec![state_dim];
        sizes.extend(&config.hidden);
        sizes.push(actions);
        sizes
    }

    /// Its configuration.
    pub fn config(&self) -> &LearnerConfig {
        &self.config
    }

    /// Zones it controls (0 for a learner made with `Learner::with_sizes`).
    pub fn zones(&self) -> usize {
        self.zones
    }

    /// The online network.
    pub(crate) fn online(&self) -> &Mlp {
        &self.online
    }

    /// The target network.
    pub(crate) fn target(&self) -> &Mlp {
        &self.target
    }

    /// The replay buffer.
    pub(crate) fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// The replay buffer, mutable.
    pub(crate) fn replay_mut(&mut self) -> &mut ReplayBuffer {
        &mut self.replay
    }

    /// Gradient steps done.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Exploring actions chosen so far.
    pub fn explore_steps(&self) -> u64 {
        self.explore_steps
    }

    /// Actions a demonstrator chose so far.
    pub fn demonstrated(&self) -> u64 {
        self.demonstrated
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

    /// The learning rate of the next gradient step.
    pub fn lr(&self) -> f64 {
        let c = &self.config;
        linear_schedule(c.lr, c.lr_end, self.updates, c.lr_decay_steps)
    }

    /// Q-values of every joint action in `state`, from the online network.
    pub(crate) fn q_values(&self, state: &[f32]) -> Result<Vec<f32>> {
        let out = self.online.q_values(state)?;
        Ok(match self.config.q_head {
            QHead::Joint => out,
            QHead::PerZone => (0..self.actions)
                .map(|a| (0..self.zones).map(|i| out[per_zone_output(a, i)]).sum())
                .collect(),
        })
    }

    /// The value of the next state from one row of target-network outputs: its max over
    /// the actions, or (double DQN) its value of the action `chooser`'s row (the online
    /// network's outputs) ranks best.
    fn next_value(&self, target: &[f32], chooser: Option<&[f32]>) -> f32 {
        let width = match self.config.q_head {
            QHead::Joint => target.len(),
            QHead::PerZone => 2,
        };
        let chooser = chooser.unwrap_or(target);
        target
            .chunks(width)
            .zip(chooser.chunks(width))
            .map(|(t, c)| t[argmax(c)])
            .sum()
    }

    /// The network outputs whose sum is Q(s, a), for each action of a batch, flattened.
    fn outputs_of(&self, actions: &[u32]) -> Vec<u32> {
        match self.config.q_head {
            QHead::Joint => actions.to_vec(),
            QHead::PerZone => actions
                .iter()
                .flat_map(|&a| (0..self.zones).map(move |i| per_zone_output(a as usize, i) as u32))
                .collect(),
        }
    }

    /// The greedy action: the first action of highest Q-value.
    pub(crate) fn greedy(&self, state: &[f32]) -> Result<usize> {
        let q = self.q_values(state)?;
        if q.iter().any(|v| !v.is_finite()) {
            return Err(LearnError::Input(
                "network gave a non-finite Q-value".into(),
            ));
        }
        Ok(argmax(&q))
    }

    /// An action for `state`: ε-greedy when `explore`, greedy otherwise. Never waits for
    /// learning: one forward pass of the current online network (or none, when exploring).
    pub(crate) fn act(&mut self, state: &[f32], explore: bool) -> Result<usize> {
        if !explore {
            return self.greedy(state);
        }
        let epsilon = self.epsilon();
        self.explore_steps += 1;
        if self.explore_rng.random::<f64>() < epsilon {
            Ok(self.explore_rng.random_range(0..self.actions))
        } else {
            self.greedy(state)
        }
    }

    /// A demonstrator's `action`, with an `epsilon` chance (unset: the current ε) of a random
    /// one instead (its stored transitions are off-policy data like any other). It counts as
    /// a demonstrated step, not an exploring one: ε decays over the learner's own actions.
    pub(crate) fn follow(&mut self, action: usize, epsilon: Option<f64>) -> usize {
        self.demonstrated += 1;
        if self.explore_rng.random::<f64>() < epsilon.unwrap_or_else(|| self.epsilon()) {
            self.explore_rng.random_range(0..self.actions)
        } else {
            action
        }
    }

    /// Stores a transition.
    pub(crate) fn observe(&mut self, transition: &Transition) -> Result<()> {
        if transition.action >= self.actions {
            return Err(LearnError::Input(format!(
                "action {} out of range",
                transition.action
            )));
        }
        self.replay.push(transition)
    }

    /// Whether enough transitions are stored to learn.
    pub(crate) fn ready(&self) -> bool {
        self.replay.len() >= self.config.learning_starts.max(1)
    }

    /// One gradient step on a sampled batch: its TD loss, or `None` before learning starts.
    pub(crate) fn train_step(&mut self) -> Result<Option<f32>> {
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

    /// One gradient step on `batch`; returns its TD loss (before the step). The gradient is
    /// the hand-written one of [`gradient`](crate::learn::gradient), checked against autograd.
    pub(crate) fn train_on(&mut self, batch: &Batch) -> Result<f32> {
        let b = batch.size;
        let width = *self.target.sizes().last().unwrap_or(&1);
        let target = &self.target;
        let target_pass = |next: &[f32], n: usize| -> Result<Vec<f32>> {
            Ok(gradient::forward(target, next, n)?.q_values().to_vec())
        };
        // A sampled batch reuses what the target network already said about its rows.
        let q_next = if batch.slots.len() == b {
            self.replay
                .target_values(&batch.slots, width, target_pass)?
        } else {
            target_pass(&batch.next_states, b)?
        };
        let chooser = if self.config.double {
            Some(gradient::forward(&self.online, &batch.next_states, b)?)
        } else {
            None
        };
        let max_next: Vec<f32> = q_next
            .chunks(width)
            .enumerate()
            .map(|(r, row)| {
                let online = chooser
                    .as_ref()
                    .map(|c| &c.q_values()[r * width..(r + 1) * width]);
                self.next_value(row, online)
            })
            .collect();
        let targets = td_targets(
            &batch.rewards,
            &batch.not_terminal,
            &max_next,
            self.config.gamma,
        )?;
        let (loss, grads) = gradient::td_loss_gradients(
            &self.online,
            &batch.states,
            &self.outputs_of(&batch.actions),
            &targets,
            self.config.td_loss,
        )?;
        self.adam.step_flat(&grads, &self.config.adam(self.lr()))?;

        self.updates += 1;
        if self.updates.is_multiple_of(self.config.target_update_every) {
            self.target.copy_from(&self.online)?;
            self.replay.forget_target_values();
        }
        Ok(loss)
    }

    /// Parts a checkpoint needs: the Adam moments (m, v) and step.
    pub(crate) fn adam_parts(&self) -> (&[Var], &[Var], u64) {
        (&self.adam.m, &self.adam.v, self.adam.step)
    }

    /// Sets the counters a checkpoint restores.
    pub(crate) fn restore_counters(&mut self, counters: Counters) {
        self.replay.forget_target_values(); // the networks were just loaded
        self.updates = counters.updates;
        self.explore_steps = counters.explore_steps;
        self.demonstrated = counters.demonstrated;
        self.adam.step = counters.adam_step;
    }

    /// Online and target network, mutable (a checkpoint loads them).
    pub(crate) fn networks_mut(&mut self) -> (&mut Mlp, &mut Mlp) {
        (&mut self.online, &mut self.target)
    }

    /// The RNG positions (exploration, replay), so a checkpoint resumes them.
    pub(crate) fn rng_positions(&self) -> (u128, u128) {
        (
            self.explore_rng.get_word_pos(),
            self.replay_rng.get_word_pos(),
        )
    }

    /// Restores the RNG positions.
    pub(crate) fn set_rng_positions(&mut self, explore: u128, replay: u128) {
        self.explore_rng.set_word_pos(explore);
        self.replay_rng.set_word_pos(replay);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small(seed: u64) -> LearnerConfig {
        LearnerConfig {
            hidden: vec![32],
            learning_starts: 16,
            batch_size: 32,
            seed,
            ..LearnerConfig::default()
        }
    }

    fn random_transitions(n: usize, dim: usize, actions: usize, seed: u64) -> Vec<Transition> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| Transition {
                state: (0..dim).map(|_| rng.random::<f32>()).collect(),
                action: rng.random_range(0..actions),
                reward: rng.random::<f32>() - 0.5,
                next_state: (0..dim).map(|_| rng.random::<f32>()).collect(),
                terminal: false,
                truncated: false,
            })
            .collect()
    }

    #[test]
    fn one_gradient_step_moves_q_toward_the_target() {
        // A lone transition with γ = 0: the target is r itself.
        let config = LearnerConfig {
            gamma: 0.0,
            lr: 1e-2,
            ..small(5)
        };
        let mut l = Learner::with_sizes(config, 3, 2).unwrap();
        let s = vec![0.2f32, 0.4, 0.6];
        let before = l.q_values(&s).unwrap()[1];
        let batch = Batch {
            size: 1,
            states: s.clone(),
            actions: vec![1],
            rewards: vec![before + 1.0],
            next_states: s.clone(),
            not_terminal: vec![1.0],
            slots: Vec::new(), // not from the replay: the target pass runs on the batch
        };
        let loss = l.train_on(&batch).unwrap();
        assert!((loss - 1.0).abs() < 1e-4, "loss {loss}");
        assert!(l.q_values(&s).unwrap()[1] > before);
    }

    #[test]
    fn same_seed_same_weights() {
        let data = random_transitions(100, 14, 64, 9);
        let run = |seed: u64| {
            let mut l = Learner::new(small(seed), 6).unwrap();
            let mut actions = Vec::new();
            for t in &data {
                l.observe(t).unwrap();
                actions.push(l.act(&t.state, true).unwrap());
                l.train_step().unwrap();
            }
            (l.online().flat_weights().unwrap(), actions, l.updates())
        };
        let (w1, a1, u1) = run(42);
        let (w2, a2, u2) = run(42);
        assert_eq!(u1, 85);
        assert_eq!((u1, &a1), (u2, &a2));
        assert!(w1 == w2, "same seed, different weights");
        let (w3, _, _) = run(43);
        assert!(w1 != w3);
    }

    #[test]
    fn target_network_is_copied_every_n_updates() {
        let config = LearnerConfig {
            target_update_every: 3,
            ..small(1)
        };
        let mut l = Learner::new(config, 6).unwrap();
        for t in random_transitions(40, 14, 64, 2) {
            l.observe(&t).unwrap();
        }
        let same =
            |l: &Learner| l.online().flat_weights().unwrap() == l.target().flat_weights().unwrap();
        assert!(same(&l));
        l.train_step().unwrap().unwrap();
        l.train_step().unwrap().unwrap();
        assert!(!same(&l));
        l.train_step().unwrap().unwrap();
        assert!(same(&l));
    }

    #[test]
    fn kept_target_values_train_as_a_fresh_target_pass_does() {
        let config = LearnerConfig {
            target_update_every: 7,
            replay_capacity: 64,
            ..small(4)
        };
        let mut kept = Learner::new(config.clone(), 6).unwrap();
        let start = kept.online().flat_weights().unwrap();
        let mut fresh = Learner::new(config, 6).unwrap();
        for (i, t) in random_transitions(100, 14, 64, 9).iter().enumerate() {
            kept.observe(t).unwrap();
            fresh.observe(t).unwrap();
            if i >= 40 {
                kept.train_step().unwrap().unwrap();
                fresh.replay_mut().forget_target_values();
                fresh.train_step().unwrap().unwrap();
            }
        }
        let (a, b) = (
            kept.online().flat_weights().unwrap(),
            fresh.online().flat_weights().unwrap(),
        );
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max);
        assert!(worst < 1e-5, "weights apart by {worst}");
        assert_ne!(a, start, "they learned");
    }

    #[test]
    fn the_learning_rate_decays_linearly_over_gradient_steps() {
        let config = LearnerConfig {
            lr: 1e-3,
            lr_end: 1e-4,
            lr_decay_steps: 10,
            learning_starts: 8,
            batch_size: 8,
            ..small(0)
        };
        let mut l = Learner::new(config, 6).unwrap();
        for t in random_transitions(8, 14, 64, 3) {
            l.observe(&t).unwrap();
        }
        assert_eq!(l.lr(), 1e-3);
        for _ in 0..5 {
            l.train_step().unwrap().unwrap();
        }
        assert!((l.lr() - 5.5e-4).abs() < 1e-12, "{}", l.lr());
        for _ in 0..10 {
            l.train_step().unwrap().unwrap();
        }
        assert!((l.lr() - 1e-4).abs() < 1e-15, "{}", l.lr());
        let constant = Learner::new(small(0), 6).unwrap();
        assert_eq!(constant.lr(), small(0).lr);
        let bad = LearnerConfig {
            lr_end: 0.0,
            ..small(0)
        };
        assert!(Learner::new(bad, 6).is_err());
    }

    #[test]
    fn epsilon_decays_linearly_and_learning_waits() {
        let config = LearnerConfig {
            epsilon_start: 1.0,
            epsilon_end: 0.0,
            epsilon_decay_steps: 10,
            ..small(0)
        };
        let mut l = Learner::new(config, 6).unwrap();
        assert_eq!(l.epsilon(), 1.0);
        for _ in 0..5 {
            l.act(&[0.5; 14], true).unwrap();
        }
        assert!((l.epsilon() - 0.5).abs() < 1e-12);
        for _ in 0..10 {
            l.act(&[0.5; 14], true).unwrap();
        }
        assert_eq!(l.epsilon(), 0.0);
        assert_eq!(l.train_step().unwrap(), None);
        assert!(l.act(&[0.5; 3], true).is_err());
        let bad = Transition {
            action: 64,
            ..random_transitions(1, 14, 64, 0)[0].clone()
        };
        assert!(l.observe(&bad).is_err());
        assert!(
            Learner::new(
                LearnerConfig {
                    gamma: 2.0,
                    ..small(0)
                },
                6
            )
            .is_err()
        );
    }

    /// A contextual bandit: the right action is the bits (s0 > ½, s1 > ½), reward 1 for it and
    /// 0 otherwise. With γ = 0 the network must learn Q(s, a) = [a is right]; its loss falls
    /// and its greedy action becomes the right one.
    #[test]
    fn learns_a_contextual_bandit() {
        let right = |s: &[f32]| usize::from(s[0] > 0.5) | (usize::from(s[1] > 0.5) << 1);
        let config = LearnerConfig {
            hidden: vec![64, 64],
            gamma: 0.0,
            batch_size: 64,
            learning_starts: 64,
            ..LearnerConfig::default()
        };
        let mut l = Learner::with_sizes(config, 4, 4).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut losses = Vec::new();
        for _ in 0..1500 {
            let s: Vec<f32> = (0..4).map(|_| rng.random()).collect();
            let a = rng.random_range(0..4);
            let r = if a == right(&s) { 1.0 } else { 0.0 };
            l.observe(&Transition {
                next_state: s.clone(),
                state: s,
                action: a,
                reward: r,
                terminal: false,
                truncated: false,
            })
            .unwrap();
            if let Some(loss) = l.train_step().unwrap() {
                losses.push(loss);
            }
        }
        let mean = |xs: &[f32]| xs.iter().sum::<f32>() / xs.len() as f32;
        let (first, last) = (mean(&losses[..50]), mean(&losses[losses.len() - 50..]));
        assert!(last < first / 3.0, "loss {first} → {last}");
        let correct = (0..200)
            .filter(|_| {
                let s: Vec<f32> = (0..4).map(|_| rng.random()).collect();
                l.greedy(&s).unwrap() == right(&s)
            })
            .count();
        assert!(correct >= 180, "{correct}/200 greedy actions right");
    }

    #[test]
    fn per_zone_head_sums_zone_values_and_learns_a_per_zone_bandit() {
        // Three zones (state of 2 + 2·3 = 8): zone i's right policy is ON when s[i] > 0.5, and
        // the reward counts the zones whose policy is right, so the values add up by zone.
        let zones = 3;
        let right = |s: &[f32]| (0..zones).fold(0, |a, i| a | (usize::from(s[i] > 0.5) << i));
        let config = LearnerConfig {
            hidden: vec![64, 64],
            gamma: 0.0,
            batch_size: 64,
            learning_starts: 64,
            q_head: QHead::PerZone,
            ..LearnerConfig::default()
        };
        let mut l = Learner::new(config, zones).unwrap();
        assert_eq!(l.online().sizes().last(), Some(&6), "two outputs per zone");
        let dim = state::state_dim(zones);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let state = |rng: &mut ChaCha8Rng| (0..dim).map(|_| rng.random()).collect::<Vec<f32>>();
        // Q of a joint action is the sum of its zones' outputs.
        let s = state(&mut rng);
        let out = l.online().q_values(&s).unwrap();
        let q = l.q_values(&s).unwrap();
        assert_eq!(q.len(), 8);
        let a = 0b101;
        assert!((q[a] - (out[1] + out[2] + out[5])).abs() < 1e-6);
        for _ in 0..2000 {
            let s = state(&mut rng);
            let a = rng.random_range(0..8);
            let hits = (0..zones)
                .filter(|i| (a ^ right(&s)) & (1 << i) == 0)
                .count();
            l.observe(&Transition {
                next_state: s.clone(),
                state: s,
                action: a,
                reward: hits as f32,
                terminal: false,
                truncated: false,
            })
            .unwrap();
            l.train_step().unwrap();
        }
        let correct = (0..200)
            .filter(|_| {
                let s = state(&mut rng);
                l.greedy(&s).unwrap() == right(&s)
            })
            .count();
        assert!(correct >= 180, "{correct}/200 greedy joint actions right");
        // A per-zone head needs zones to split the action by.
        let per_zone = LearnerConfig {
            q_head: QHead::PerZone,
            ..LearnerConfig::default()
        };
        assert!(Learner::with_sizes(per_zone, 4, 4).is_err());
    }

    #[test]
    fn next_values_with_and_without_double_dqn() {
        let joint = Learner::with_sizes(small(0), 3, 3).unwrap();
        let target = [1.0, 5.0, 3.0];
        assert_eq!(joint.next_value(&target, None), 5.0); // the target's own max
        assert_eq!(joint.next_value(&target, Some(&[9.0, 0.0, 0.0])), 1.0); // online's pick
        let per_zone = LearnerConfig {
            q_head: QHead::PerZone,
            ..small(0)
        };
        let two_zones = Learner::new(per_zone, 2).unwrap();
        let target = [1.0, 5.0, 2.0, 0.0]; // (OFF, ON) of zone 0, then of zone 1
        assert_eq!(two_zones.next_value(&target, None), 7.0);
        assert_eq!(
            two_zones.next_value(&target, Some(&[1.0, 0.0, 0.0, 1.0])),
            1.0
        );
    }
}
