//! The shared replay of joint transitions (o_1…o_n, a_1…a_n, r_1…r_n, o'_1…o'_n): one ring
//! for all agents, so a batch row gives every critic the same joint step. Laid out as the
//! DQN's [`ReplayBuffer`](crate::dqn::replay::ReplayBuffer) (flat rows, uniform sampling
//! with replacement from a seeded RNG, run ends are truncations that still bootstrap), but
//! a row holds n actions (one-hot) and n rewards, which the DQN's single action and
//! single reward cannot.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::observation::{ACTION_DIM, OBS_DIM, joint_one_hot};
use super::{DqnError, Result};

/// One joint transition.
#[derive(Debug, Clone, PartialEq)]
pub struct JointTransition {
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
pub struct JointBatch {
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
pub struct JointReplay {
    capacity: usize,
    zones: usize,
    observations: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_observations: Vec<f32>,
    terminal: Vec<bool>,
    truncated: Vec<bool>,
    next: usize,
    len: usize,
}

impl JointReplay {
    /// An empty ring of `capacity` transitions of `zones` agents.
    pub fn new(capacity: usize, zones: usize) -> Result<Self> {
        if capacity == 0 || zones == 0 {
            return Err(DqnError::Config(
                "replay_capacity and zones must be > 0".into(),
            ));
        }
        Ok(JointReplay {
            capacity,
            zones,
            observations: vec![0.0; capacity * zones * OBS_DIM],
            actions: vec![0.0; capacity * zones * ACTION_DIM],
            rewards: vec![0.0; capacity * zones],
            next_observations: vec![0.0; capacity * zones * OBS_DIM],
            terminal: vec![false; capacity],
            truncated: vec![false; capacity],
            next: 0,
            len: 0,
        })
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Its capacity.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    fn rows(&self, i: usize) -> [std::ops::Range<usize>; 3] {
        let (o, a, r) = (self.zones * OBS_DIM, self.zones * ACTION_DIM, self.zones);
        [i * o..(i + 1) * o, i * a..(i + 1) * a, i * r..(i + 1) * r]
    }

    /// Adds a transition, overwriting the oldest when full. Refuses wrong sizes and
    /// non-finite values.
    pub fn push(&mut self, t: &JointTransition) -> Result<()> {
        let n = self.zones;
        let sizes_ok = t.observations.len() == n * OBS_DIM
            && t.next_observations.len() == n * OBS_DIM
            && t.actions.len() == n
            && t.rewards.len() == n;
        if !sizes_ok {
            return Err(DqnError::Input(format!(
                "a joint transition of {n} zones needs {} observation values, {n} actions \
                 and {n} rewards",
                n * OBS_DIM
            )));
        }
        let finite = [&t.observations, &t.next_observations, &t.rewards]
            .iter()
            .all(|values| values.iter().all(|v| v.is_finite()));
        if !finite {
            return Err(DqnError::Input("transition has a non-finite value".into()));
        }
        let i = self.next;
        let [o, a, r] = self.rows(i);
        self.observations[o.clone()].copy_from_slice(&t.observations);
        self.next_observations[o].copy_from_slice(&t.next_observations);
        self.actions[a].copy_from_slice(&joint_one_hot(&t.actions));
        self.rewards[r].copy_from_slice(&t.rewards);
        self.terminal[i] = t.terminal;
        self.truncated[i] = t.truncated;
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        Ok(())
    }

    /// Marks the newest transition as the last of its run (a truncation).
    pub fn mark_last_truncated(&mut self) {
        if self.len > 0 {
            let last = (self.next + self.capacity - 1) % self.capacity;
            self.truncated[last] = true;
        }
    }

    /// The transition `age` pushes ago (0 = the newest).
    pub fn recent(&self, age: usize) -> Option<JointTransition> {
        if age >= self.len {
            return None;
        }
        let i = (self.next + self.capacity - 1 - age) % self.capacity;
        let [o, a, r] = self.rows(i);
        Some(JointTransition {
            observations: self.observations[o.clone()].to_vec(),
            actions: self.actions[a]
                .chunks(ACTION_DIM)
                .map(|h| h[1] > 0.5)
                .collect(),
            rewards: self.rewards[r].to_vec(),
            next_observations: self.next_observations[o].to_vec(),
            terminal: self.terminal[i],
            truncated: self.truncated[i],
        })
    }

    /// `size` transitions drawn uniformly with replacement, or `None` while empty.
    pub fn sample(&self, size: usize, rng: &mut ChaCha8Rng) -> Option<JointBatch> {
        if self.len == 0 || size == 0 {
            return None;
        }
        let mut batch = JointBatch {
            size,
            ..JointBatch::default()
        };
        for _ in 0..size {
            let i = rng.random_range(0..self.len);
            let [o, a, r] = self.rows(i);
            batch
                .observations
                .extend_from_slice(&self.observations[o.clone()]);
            batch
                .next_observations
                .extend_from_slice(&self.next_observations[o]);
            batch.actions.extend_from_slice(&self.actions[a]);
            batch.rewards.extend_from_slice(&self.rewards[r]);
            batch
                .not_terminal
                .push(if self.terminal[i] { 0.0 } else { 1.0 });
        }
        Some(batch)
    }
}

/// `n` joint transitions of `zones` zones with uniform random values (rewards in ±0.5),
/// seeded: the benchmark's and the tests' filler.
pub fn random_transitions(n: usize, zones: usize, seed: u64) -> Vec<JointTransition> {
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
