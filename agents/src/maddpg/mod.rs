//! MADDPG (Lowe et al. 2017, "Multi-Agent Actor-Critic for Mixed Cooperative-Competitive
//! Environments"), the multi-agent baseline of the paper's comparison table (31.15 % saving,
//! "17,410 × 12" parameters), as plain Rust on candle like [`crate::dqn`]: the paper's
//! reward ([`crate::reward`]), and the MLP, gradients, Adam, replay ring, checkpoint files
//! and error type of [`crate::learn`].
//!
//! One agent per zone. Agent i has an **actor** π_i(o_i) from its local observation
//! o_i = [O, W, T_i, V_i] to two logits [OFF, ON], and a **centralised critic**
//! Q_i(o_1…o_n, a_1…a_n) that sees every agent's observation and (one-hot) action: that is
//! what makes it MADDPG rather than n independent DDPGs. Acting needs only the actors.
//!
//! Read the files in this order:
//!
//! - this file: the hyper-parameters ([`MaddpgConfig`]), with defaults and meanings;
//! - [`observation`]: local observations, the one-hot actions, the critic's input layout;
//! - [`gumbel`]: the binary action's relaxation (Gumbel-softmax, straight-through);
//! - [`reward`]: the paper's team reward and how it is split between agents;
//! - [`replay`]: the shared replay of joint transitions;
//! - [`learner`]: the networks, acting, and the update (critic TD step, actor step through
//!   the critic, soft target updates);
//! - [`checkpoint`]: save a learner and load it (frozen for evaluation, or to resume);
//! - [`agent`]: [`agent::MaddpgController`], the learner as a
//!   [`Controller`](crate::controller::Controller).
//!
//! Sizes. The default actor, 4 → 128 → 128 → 2, has 17,410 parameters: exactly the paper's
//! per-network figure. The paper does not say what its twelve networks are; our six actors
//! and six critics (36 → 128 → 128 → 1, 21,377 each) make 232,722 online parameters, against
//! the paper's 12 × 17,410 = 208,920.
//!
//! Threads: as for the DQN, run with `RAYON_NUM_THREADS=1` (the matrices are small).
//! Errors are the learning code's ([`LearnError`]): tensor, I/O, JSON, configuration, input.

pub(crate) mod agent;
pub mod checkpoint;
pub(crate) mod gumbel;
pub(crate) mod learner;
pub(crate) mod observation;
pub(crate) mod replay;
pub(crate) mod reward;

use serde::{Deserialize, Serialize};
use vavswarm_proto::paper::DEFAULT_ZONES;

pub(crate) use crate::learn::{LearnError, Result};
use crate::reward::RewardConfig;
pub use agent::MaddpgController;
pub use reward::RewardSplit;
/// Gradient steps (each one update of every agent) per control step.
pub(crate) const DEFAULT_GRADIENT_STEPS_PER_STEP: u32 = 1;
/// Actor hidden widths: 4 → 128 → 128 → 2 is the paper's 17,410 parameters.
pub(crate) const DEFAULT_ACTOR_HIDDEN: [usize; 2] = [128, 128];
/// Critic hidden widths: (n·4 + n·2) → 128 → 128 → 1.
pub(crate) const DEFAULT_CRITIC_HIDDEN: [usize; 2] = [128, 128];
/// Adam learning rate of the actors.
pub(crate) const DEFAULT_ACTOR_LR: f64 = 1e-3;
/// Adam learning rate of the critics.
pub(crate) const DEFAULT_CRITIC_LR: f64 = 1e-3;
/// τ: target ← (1 − τ)·target + τ·online after every gradient step.
pub(crate) const DEFAULT_TAU: f64 = 0.01;
/// Temperature of the Gumbel-softmax in the actor update.
pub(crate) const DEFAULT_GUMBEL_TEMPERATURE: f64 = 1.0;
/// Factor on every reward stored for learning (the policy it leads to is the same): it
/// brings Q to the scale of a freshly initialised critic's outputs, which Adam at
/// lr 1e-3 reaches far sooner (see the toy test: at 1 the same run learns much less).
pub(crate) const DEFAULT_REWARD_SCALE: f64 = 0.1;
/// Weight of the mean squared logits in the actor loss (the original MADDPG code's 1e-3),
/// which keeps the logits from growing without bound once an action wins.
pub(crate) const DEFAULT_ACTOR_LOGIT_REG: f64 = 1e-3;

/// MADDPG's hyper-parameters and controller settings (a section of the swarm file). Unset
/// fields take the defaults; unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaddpgConfig {
    /// Zones controlled, one agent each.
    pub zones: usize,
    /// Learn online (explore, store, train) or act greedily and frozen.
    pub training: bool,
    /// Gradient steps per learning control step (each updates every agent once).
    pub gradient_steps_per_step: u32,
    /// Learn on every `learn_every`-th control step only (1: every step, like the DQN). The
    /// original MADDPG code learns every 100 steps; a larger value trades sample reuse for
    /// epoch time, which for MADDPG is almost all learning.
    pub learn_every: u32,
    /// How the building's reward is shared between the agents.
    pub reward_split: RewardSplit,
    /// The paper's reward (factors, bands, energy reference).
    pub reward: RewardConfig,
    /// Factor on the rewards stored for learning (stats keep the paper's scale).
    pub reward_scale: f64,
    /// Actor hidden widths (input 4, output 2 logits).
    pub actor_hidden: Vec<usize>,
    /// Critic hidden widths (input zones·6, output 1).
    pub critic_hidden: Vec<usize>,
    /// Adam learning rate of the actors.
    pub actor_lr: f64,
    /// Adam learning rate of the critics.
    pub critic_lr: f64,
    /// Adam β1.
    pub beta1: f64,
    /// Adam β2.
    pub beta2: f64,
    /// Adam ε.
    pub adam_eps: f64,
    /// γ, discount factor.
    pub gamma: f64,
    /// τ of the soft target updates.
    pub tau: f64,
    /// Joint transitions per gradient step.
    pub batch_size: usize,
    /// Replay capacity, joint transitions.
    pub replay_capacity: usize,
    /// Joint transitions stored before the first gradient step.
    pub learning_starts: usize,
    /// Gumbel-softmax temperature in the actor update.
    pub gumbel_temperature: f64,
    /// Weight of the mean squared logits in the actor loss.
    pub actor_logit_reg: f64,
    /// When exploring, sample each action from its actor's softmax (Gumbel-max) instead of
    /// taking the argmax.
    pub explore_gumbel: bool,
    /// ε at the first step: the chance that a zone's action is a fair coin.
    pub epsilon_start: f64,
    /// ε after the decay.
    pub epsilon_end: f64,
    /// Exploring steps over which ε goes linearly from start to end (0: ε = start always).
    pub epsilon_decay_steps: u64,
    /// The seed of everything random.
    pub seed: u64,
}

impl Default for MaddpgConfig {
    fn default() -> Self {
        use crate::learn::{self, adam};
        MaddpgConfig {
            zones: DEFAULT_ZONES,
            training: true,
            gradient_steps_per_step: DEFAULT_GRADIENT_STEPS_PER_STEP,
            learn_every: 1,
            reward_split: RewardSplit::Team,
            reward: RewardConfig::default(),
            reward_scale: DEFAULT_REWARD_SCALE,
            actor_hidden: DEFAULT_ACTOR_HIDDEN.to_vec(),
            critic_hidden: DEFAULT_CRITIC_HIDDEN.to_vec(),
            actor_lr: DEFAULT_ACTOR_LR,
            critic_lr: DEFAULT_CRITIC_LR,
            beta1: adam::DEFAULT_BETA1,
            beta2: adam::DEFAULT_BETA2,
            adam_eps: adam::DEFAULT_EPS,
            // As the DQN, so the two rows of the table differ in the algorithm only.
            gamma: learn::DEFAULT_GAMMA,
            tau: DEFAULT_TAU,
            batch_size: learn::DEFAULT_BATCH_SIZE,
            replay_capacity: learn::replay::DEFAULT_CAPACITY,
            learning_starts: learn::DEFAULT_LEARNING_STARTS,
            gumbel_temperature: DEFAULT_GUMBEL_TEMPERATURE,
            actor_logit_reg: DEFAULT_ACTOR_LOGIT_REG,
            explore_gumbel: true,
            epsilon_start: learn::DEFAULT_EPSILON,
            epsilon_end: learn::DEFAULT_EPSILON,
            epsilon_decay_steps: 0,
            seed: 0,
        }
    }
}

impl MaddpgConfig {
    /// Checks every value; the error names the first bad field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, rule: &str| Err(LearnError::Config(format!("{field} {rule}")));
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let unit = |x: f64| (0.0..=1.0).contains(&x);
        if self.zones == 0 {
            return bad("zones", "must be > 0");
        }
        if self.learn_every == 0 {
            return bad("learn_every", "must be > 0 (1 learns every control step)");
        }
        if let Err(why) = self.reward.validate() {
            return bad("reward:", &why);
        }
        if self.actor_hidden.contains(&0) {
            return bad("actor_hidden", "widths must be > 0");
        }
        if self.critic_hidden.contains(&0) {
            return bad("critic_hidden", "widths must be > 0");
        }
        let rates = [("actor_lr", self.actor_lr), ("critic_lr", self.critic_lr)];
        let rates = rates.into_iter().chain([
            ("adam_eps", self.adam_eps),
            ("gumbel_temperature", self.gumbel_temperature),
            ("reward_scale", self.reward_scale),
        ]);
        for (field, value) in rates {
            if !positive(value) {
                return bad(field, "must be finite and > 0");
            }
        }
        for (field, value) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            if !(0.0..1.0).contains(&value) {
                return bad(field, "must be in [0, 1)");
            }
        }
        for (field, value) in [
            ("gamma", self.gamma),
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
        ] {
            if !unit(value) {
                return bad(field, "must be in [0, 1]");
            }
        }
        if !(positive(self.tau) && self.tau <= 1.0) {
            return bad("tau", "must be in (0, 1]");
        }
        if !(self.actor_logit_reg.is_finite() && self.actor_logit_reg >= 0.0) {
            return bad("actor_logit_reg", "must be finite and ≥ 0");
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be > 0");
        }
        if self.replay_capacity == 0 {
            return bad("replay_capacity", "must be > 0");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_defaults_parse_and_bad_fields_are_named() {
        let c = MaddpgConfig::default();
        assert!(c.validate().is_ok());
        assert_eq!((c.tau, c.gamma, c.batch_size), (0.01, 0.9, 128));
        let parsed: MaddpgConfig = serde_json::from_str(
            r#"{"tau": 0.05, "actor_hidden": [32], "reward_split": "zone", "reward": {"eta_s": 2.0}}"#,
        )
        .unwrap();
        assert_eq!(parsed.tau, 0.05);
        assert_eq!(parsed.actor_hidden, vec![32]);
        assert_eq!(parsed.reward_split, RewardSplit::Zone);
        assert_eq!(parsed.reward.eta_s, 2.0);
        assert_eq!(parsed.critic_hidden, DEFAULT_CRITIC_HIDDEN.to_vec());
        assert!(serde_json::from_str::<MaddpgConfig>(r#"{"taus": 0.1}"#).is_err());

        let named = |c: MaddpgConfig| match c.validate() {
            Err(LearnError::Config(m)) => m,
            other => panic!("expected a config error, got {other:?}"),
        };
        let d = MaddpgConfig::default;
        assert!(named(MaddpgConfig { tau: 0.0, ..d() }).starts_with("tau "));
        assert!(named(MaddpgConfig { tau: 1.5, ..d() }).starts_with("tau "));
        assert!(
            named(MaddpgConfig {
                critic_lr: f64::NAN,
                ..d()
            })
            .starts_with("critic_lr ")
        );
        assert!(named(MaddpgConfig { zones: 0, ..d() }).starts_with("zones "));
        assert!(named(MaddpgConfig { beta2: 1.0, ..d() }).starts_with("beta2 "));
        assert!(
            named(MaddpgConfig {
                actor_hidden: vec![64, 0],
                ..d()
            })
            .starts_with("actor_hidden ")
        );
        let bad_reward = MaddpgConfig {
            reward: RewardConfig {
                energy_reference_j: 0.0,
                ..RewardConfig::default()
            },
            ..d()
        };
        assert!(named(bad_reward).starts_with("reward: "));
    }
}
