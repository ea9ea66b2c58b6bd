//! The shared replay of joint transitions (o_1…o_n, a_1…a_n, r_1…r_n, o'_1…o'_n): one ring
//! for all agents, so a batch row gives every critic the same joint step. It is built on the
//! learners' [`Ring`] as the DQN's replay is, but a row holds n actions (one-hot) and n
//! rewards, which the DQN's single action and single reward cannot.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::observation::{ACTION_DIM, OBS_DIM, joint_one_hot};
use super::{LearnError, Result};
use crate::learn::replay::{Ring, Rows};

/// One joint transition.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct JointTransition {
    /// Every zone's local observation, zone after zone (n·4).
    pub observations: Vec<f32>,
    /// Every zone's action (true = ON), n.
    pub actions: Vec<bool>,
    /// Every agent's reward, n.
    pub rewards: Vec<f32>,
    /// The observations the actions led to (n·4).
    pub next_observations: Vec<f32>,
    /// The next observations end the task (no bootstrap). Never set for HVAC control.
    pub terminal: bool,
    /// The next observations are the last of a run (still bootstrapped).
    pub truncated: bool,
}

/// A sampled batch, flat and row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct JointBatch {
    /// Rows.
    pub size: usize,
    /// Observations, `size × n·4`.
    pub observations: Vec<f32>,
    /// One-hot actions, `size × n·2`.
    pub actions: Vec<f32>,
    /// Rewards, `size × n`.
    pub rewards: Vec<f32>,
    /// Next observations, `size × n·4`.
    pub next_observations: Vec<f32>,
    /// 1 − terminal, `size`.
    pub not_terminal: Vec<f32>,
}

/// The ring of joint transitions.
#[derive(Debug, Clone)]
pub(crate) struct JointReplay {
    ring: Ring,
    zones: usize,
    observations: Rows<f32>,
    actions: Rows<f32>,
    rewards: Rows<f32>,
    next_observations: Rows<f32>,
}

impl JointReplay {
    /// An empty ring of `capacity` transitions of `zones` agents.
    pub(crate) fn new(capacity: usize, zones: usize) -> Result<Self> {
        if capacity == 0 || zones == 0 {
            return Err(LearnError::Config(
                "replay_capacity and zones must be > 0".into(),
            ));
        }
        Ok(JointReplay {
            ring: Ring::new(capacity)?,
            zones,
            observations: Rows::new(capacity, zones * OBS_DIM),
            actions: Rows::new(capacity, zones * ACTION_DIM),
            rewards: Rows::new(capacity, zones),
            next_observations: Rows::new(capacity, zones * OBS_DIM),
        })
    }

    /// Transitions held.
    pub(crate) fn len(&self) -> usize {
        self.ring.len()
    }

    /// Whether it holds none.
    #[cfg(test)]
    pub(crate) fn is_empty(&self) -> bool {
        self.ring.len() == 0
    }

    /// Its capacity.
    #[cfg(test)]
    pub(crate) fn capacity(&self) -> usize {
        self.ring.capacity()
    }

    /// Adds a transition, overwriting the oldest when full. Refuses wrong sizes and
    /// non-finite values.
    pub(crate) fn push(&mut self, t: &JointTransition) -> Result<()> {
        let n = self.zones;
        let sizes_ok = t.observations.len() == n * OBS_DIM
            && t.next_observations.len() == n * OBS_DIM
            && t.actions.len() == n
            && t.rewards.len() == n;
        if !sizes_ok {
            return Err(LearnError::Input(format!(
                "a joint transition of {n} zones needs {} observation values, {n} actions \
                 and {n} rewards",
                n * OBS_DIM
            )));
        }
        let finite = [&t.observations, &t.next_observations, &t.rewards]
            .iter()
            .all(|values| values.iter().all(|v| v.is_finite()));
        if !finite {
            return Err(LearnError::Input(
                "transition has a non-finite value".into(),
            ));
        }
        let i = self.ring.push(t.terminal, t.truncated);
        self.observations.set(i, &t.observations);
        self.next_observations.set(i, &t.next_observations);
        self.actions.set(i, &joint_one_hot(&t.actions));
        self.rewards.set(i, &t.rewards);
        Ok(())
    }

    /// Marks the newest transition as the last of its run (a truncation).
    pub(crate) fn mark_last_truncated(&mut self) {
        self.ring.mark_last_truncated();
    }

    /// The transition `age` pushes ago (0 = the newest).
    #[cfg(test)]
    pub(crate) fn recent(&self, age: usize) -> Option<JointTransition> {
        let i = self.ring.slot_of_age(age)?;
        let (terminal, truncated) = self.ring.flags(i);
        Some(JointTransition {
            observations: self.observations.row(i).to_vec(),
            actions: self
                .actions
                .row(i)
                .chunks(ACTION_DIM)
                .map(|h| h[1] > 0.5)
                .collect(),
            rewards: self.rewards.row(i).to_vec(),
            next_observations: self.next_observations.row(i).to_vec(),
            terminal,
            truncated,
        })
    }

    /// `size` transitions drawn uniformly with replacement, or `None` while empty.
    pub(crate) fn sample(&self, size: usize, rng: &mut ChaCha8Rng) -> Option<JointBatch> {
        let slots = self.ring.sample(size, rng)?;
        Some(JointBatch {
            size,
            observations: self.observations.gather(&slots),
            actions: self.actions.gather(&slots),
            rewards: self.rewards.gather(&slots),
            next_observations: self.next_observations.gather(&slots),
            not_terminal: slots.iter().map(|&i| self.ring.not_terminal(i)).collect(),
        })
    }
}

/// `n` joint transitions of `zones` zones with uniform random values (rewards in ±0.5),
/// seeded: the benchmark's and the tests' filler.
pub(crate) fn random_transitions(n: usize, zones: usize, seed: u64) -> Vec<JointTransition> {
    use rand::SeedableRng;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let obs = OBS_DIM;
    (0..n)
        .map(|_| JointTransition {
            observations: (0..zones * obs).map(|_| rng.random()).collect(),
            actions: (0..zones).map(|_| rng.random()).collect(),
            rewards: (0..zones).map(|_| rng.random::<f32>() - 0.5).collect(),
            next_observations: (0..zones * obs).map(|_| rng.random()).collect(),
            terminal: false,
            truncated: false,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Transition `k` of two zones: zone 0 ON iff k is odd, zone 1 always OFF.
    fn t(k: usize) -> JointTransition {
        let k_f = k as f32;
        JointTransition {
            observations: vec![k_f, 0.0, 0.0, 0.0, k_f, 1.0, 1.0, 1.0],
            actions: vec![k % 2 == 1, false],
            rewards: vec![-k_f, -2.0 * k_f],
            next_observations: vec![k_f + 1.0; 8],
            terminal: false,
            truncated: false,
        }
    }

    #[test]
    fn ring_keeps_the_newest_and_rows_stay_together() {
        let mut b = JointReplay::new(3, 2).unwrap();
        assert!(b.is_empty());
        for k in 0..5 {
            b.push(&t(k)).unwrap();
        }
        assert_eq!((b.len(), b.capacity()), (3, 3));
        assert_eq!(b.recent(0).unwrap(), t(4));
        assert_eq!(b.recent(2).unwrap(), t(2));
        assert!(b.recent(3).is_none());
        b.mark_last_truncated();
        assert!(b.recent(0).unwrap().truncated && !b.recent(1).unwrap().truncated);

        let one = b.sample(16, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        assert_eq!(
            one,
            b.sample(16, &mut ChaCha8Rng::seed_from_u64(7)).unwrap()
        );
        for row in 0..16 {
            let k = one.observations[8 * row];
            assert_eq!(one.rewards[2 * row..2 * row + 2], [-k, -2.0 * k]);
            let on = k as usize % 2 == 1;
            let zone0 = if on { [0.0, 1.0] } else { [1.0, 0.0] };
            assert_eq!(one.actions[4 * row..4 * row + 2], zone0);
            assert_eq!(one.actions[4 * row + 2..4 * row + 4], [1.0, 0.0]);
            assert_eq!(one.next_observations[8 * row], k + 1.0);
            assert_eq!(one.not_terminal[row], 1.0);
        }
    }

    #[test]
    fn bad_transitions_are_refused() {
        let mut b = JointReplay::new(2, 2).unwrap();
        let short = JointTransition {
            rewards: vec![0.0],
            ..t(0)
        };
        assert!(b.push(&short).is_err());
        let nan = JointTransition {
            observations: vec![f32::NAN; 8],
            ..t(0)
        };
        assert!(b.push(&nan).is_err());
        assert!(b.is_empty());
        assert!(b.sample(4, &mut ChaCha8Rng::seed_from_u64(0)).is_none());
        assert!(JointReplay::new(0, 2).is_err());
        let terminal = JointTransition {
            terminal: true,
            ..t(0)
        };
        b.push(&terminal).unwrap();
        let batch = b.sample(3, &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        assert_eq!(batch.not_terminal, vec![0.0; 3]);
    }
}
