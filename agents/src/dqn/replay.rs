//! The DQN's uniform replay buffer (the paper's "memory buffer"): transitions (s, a, r, s')
//! on the shared [`Ring`](crate::learn::replay::Ring), with the target network's values of
//! each stored next state kept between target copies.

use std::path::Path;

use candle_core::{Device, Tensor};
use rand_chacha::ChaCha8Rng;

use crate::learn::checkpoint::{ReplayFile, ReplayRows, save_replay};
use crate::learn::replay::{Ring, Rows};
use crate::learn::{LearnError, Result};

/// One transition (s, a, r, s').
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Transition {
    /// s: the state the action was taken in.
    pub state: Vec<f32>,
    /// a: the joint action.
    pub action: usize,
    /// r: the reward of the step the action led to.
    pub reward: f32,
    /// s': the state the action led to.
    pub next_state: Vec<f32>,
    /// s' ends the task (no bootstrap). Never set for HVAC control.
    pub terminal: bool,
    /// s' is the last state of a run (still bootstrapped; kept for the record).
    pub truncated: bool,
}

/// A sampled batch, flat and row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Batch {
    /// Rows in the batch.
    pub size: usize,
    /// States, `size × dim`.
    pub states: Vec<f32>,
    /// Actions, `size`.
    pub actions: Vec<u32>,
    /// Rewards, `size`.
    pub rewards: Vec<f32>,
    /// Next states, `size × dim`.
    pub next_states: Vec<f32>,
    /// 1 − terminal, `size` (truncated transitions have 1).
    pub not_terminal: Vec<f32>,
    /// Where each row is in the replay buffer (empty for a batch made elsewhere).
    pub slots: Vec<usize>,
}

/// The ring of transitions.
#[derive(Debug, Clone)]
pub(crate) struct ReplayBuffer {
    ring: Ring,
    states: Rows<f32>,
    actions: Rows<u32>,
    rewards: Rows<f32>,
    next_states: Rows<f32>,
    /// The target network's outputs for each stored next state (`capacity × target_width`),
    /// valid where `target_fresh` says so: the target network changes only every
    /// `target_update_every` gradient steps, and in that time a transition is drawn about
    /// batch·period/capacity times (2.6 at the paper's 128·200/10,000), so most rows of a
    /// batch's target pass were already computed.
    target_values: Vec<f32>,
    target_width: usize,
    target_fresh: Vec<bool>,
}

impl ReplayBuffer {
    /// An empty buffer of `capacity` transitions of `dim`-value states.
    pub(crate) fn new(capacity: usize, dim: usize) -> Result<Self> {
        if capacity == 0 || dim == 0 {
            return Err(LearnError::Config(
                "replay capacity and state size must be > 0".into(),
            ));
        }
        Ok(ReplayBuffer {
            ring: Ring::new(capacity)?,
            states: Rows::new(capacity, dim),
            actions: Rows::new(capacity, 1),
            rewards: Rows::new(capacity, 1),
            next_states: Rows::new(capacity, dim),
            target_values: Vec::new(),
            target_width: 0,
            target_fresh: vec![false; capacity],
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
    pub(crate) fn capacity(&self) -> usize {
        self.ring.capacity()
    }

    /// Values per state.
    pub(crate) fn dim(&self) -> usize {
        self.states.width()
    }

    /// Adds a transition, overwriting the oldest when full. Refuses states of the wrong size
    /// and non-finite values.
    pub(crate) fn push(&mut self, t: &Transition) -> Result<()> {
        let dim = self.dim();
        if t.state.len() != dim || t.next_state.len() != dim {
            return Err(LearnError::Input(format!(
                "transition states must have {dim} values"
            )));
        }
        let finite = t.reward.is_finite()
            && t.state.iter().all(|v| v.is_finite())
            && t.next_state.iter().all(|v| v.is_finite());
        if !finite {
            return Err(LearnError::Input(
                "transition has a non-finite value".into(),
            ));
        }
        let action = u32::try_from(t.action)
            .map_err(|_| LearnError::Input(format!("action {} is too large", t.action)))?;
        let i = self.ring.push(t.terminal, t.truncated);
        self.states.set(i, &t.state);
        self.next_states.set(i, &t.next_state);
        self.actions.set(i, &[action]);
        self.rewards.set(i, &[t.reward]);
        self.target_fresh[i] = false;
        Ok(())
    }

    /// Marks the newest transition as the last of its run (a truncation).
    pub(crate) fn mark_last_truncated(&mut self) {
        self.ring.mark_last_truncated();
    }

    /// The transition `age` pushes ago (0 = the newest).
    #[cfg(test)]
    pub(crate) fn recent(&self, age: usize) -> Option<Transition> {
        self.ring.slot_of_age(age).map(|i| self.get(i))
    }

    #[cfg(test)]
    fn get(&self, i: usize) -> Transition {
        let (terminal, truncated) = self.ring.flags(i);
        Transition {
            state: self.states.row(i).to_vec(),
            action: self.actions.row(i)[0] as usize,
            reward: self.rewards.row(i)[0],
            next_state: self.next_states.row(i).to_vec(),
            terminal,
            truncated,
        }
    }

    /// Saves every transition, oldest first, into the replay file `path` (`states`,
    /// `next_states`, `actions`, `rewards`, `flags` = terminal + 2·truncated).
    pub(crate) fn save(&self, path: &Path) -> Result<()> {
        let rows = ReplayRows::of(&self.ring);
        let n = rows.rows;
        let device = Device::Cpu;
        let matrix = |field: &Rows<f32>| {
            Tensor::from_vec(
                ReplayRows::field(&self.ring, field),
                (n, self.dim()),
                &device,
            )
        };
        let fields = vec![
            ("states", matrix(&self.states)?),
            ("next_states", matrix(&self.next_states)?),
            (
                "actions",
                Tensor::from_vec(ReplayRows::field(&self.ring, &self.actions), n, &device)?,
            ),
            (
                "rewards",
                Tensor::from_vec(ReplayRows::field(&self.ring, &self.rewards), n, &device)?,
            ),
        ];
        save_replay(path, rows, fields)
    }

    /// Pushes the transitions of a replay file written by [`ReplayBuffer::save`], oldest
    /// first.
    pub(crate) fn load(&mut self, path: &Path, file: &'static str) -> Result<()> {
        let f = ReplayFile::load(path, file)?;
        let states = f.get("states")?.to_vec2::<f32>()?;
        let next_states = f.get("next_states")?.to_vec2::<f32>()?;
        let actions = f.get("actions")?.to_vec1::<u32>()?;
        let rewards = f.get("rewards")?.to_vec1::<f32>()?;
        let flags = f.flags(&[
            states.len(),
            next_states.len(),
            actions.len(),
            rewards.len(),
        ])?;
        for (i, flag) in flags.into_iter().enumerate() {
            let (terminal, truncated) = ReplayRows::unpack(flag);
            self.push(&Transition {
                state: states[i].clone(),
                action: actions[i] as usize,
                reward: rewards[i],
                next_state: next_states[i].clone(),
                terminal,
                truncated,
            })?;
        }
        Ok(())
    }

    /// `size` transitions drawn uniformly with replacement, or `None` while empty.
    pub(crate) fn sample(&self, size: usize, rng: &mut ChaCha8Rng) -> Option<Batch> {
        let slots = self.ring.sample(size, rng)?;
        Some(Batch {
            size,
            states: self.states.gather(&slots),
            actions: self.actions.gather(&slots),
            rewards: self.rewards.gather(&slots),
            next_states: self.next_states.gather(&slots),
            not_terminal: slots.iter().map(|&i| self.ring.not_terminal(i)).collect(),
            slots,
        })
    }

    /// Drops every kept target value: the target network has changed.
    pub(crate) fn forget_target_values(&mut self) {
        self.target_fresh.fill(false);
    }

    /// The target network's `width` outputs for the next state of each of `slots`, row by
    /// row: kept values where they are fresh, the others from `compute` (given the stale
    /// next states, `n × dim`, and n; it returns `n × width` values), then kept.
    pub(crate) fn target_values(
        &mut self,
        slots: &[usize],
        width: usize,
        compute: impl FnOnce(&[f32], usize) -> Result<Vec<f32>>,
    ) -> Result<Vec<f32>> {
        let len = self.len();
        if let Some(bad) = slots.iter().find(|&&i| i >= len) {
            return Err(LearnError::Input(format!(
                "slot {bad} of a replay buffer holding {len}"
            )));
        }
        if width != self.target_width {
            self.target_width = width;
            self.target_values = vec![0.0; self.capacity() * width];
            self.forget_target_values();
        }
        let mut stale: Vec<usize> = slots
            .iter()
            .copied()
            .filter(|&i| !self.target_fresh[i])
            .collect();
        stale.sort_unstable();
        stale.dedup();
        if !stale.is_empty() {
            let next = self.next_states.gather(&stale);
            let values = compute(&next, stale.len())?;
            if values.len() != stale.len() * width {
                return Err(LearnError::Input(format!(
                    "{} target values for {} states of {width} outputs",
                    values.len(),
                    stale.len()
                )));
            }
            for (&i, row) in stale.iter().zip(values.chunks(width)) {
                self.target_values[i * width..(i + 1) * width].copy_from_slice(row);
                self.target_fresh[i] = true;
            }
        }
        let mut out = Vec::with_capacity(slots.len() * width);
        for &i in slots {
            out.extend_from_slice(&self.target_values[i * width..(i + 1) * width]);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn t(k: usize) -> Transition {
        Transition {
            state: vec![k as f32, 0.0],
            action: k,
            reward: -(k as f32),
            next_state: vec![k as f32 + 1.0, 0.0],
            terminal: false,
            truncated: false,
        }
    }

    #[test]
    fn ring_keeps_the_newest() {
        let mut b = ReplayBuffer::new(3, 2).unwrap();
        assert!(b.is_empty());
        for k in 0..5 {
            b.push(&t(k)).unwrap();
        }
        assert_eq!(b.len(), 3);
        assert_eq!(b.recent(0).unwrap().action, 4);
        assert_eq!(b.recent(2).unwrap().action, 2);
        assert!(b.recent(3).is_none());
        b.mark_last_truncated();
        assert!(b.recent(0).unwrap().truncated);
        assert!(!b.recent(1).unwrap().truncated);
    }

    #[test]
    fn sampling_is_seeded_and_rows_stay_together() {
        let mut b = ReplayBuffer::new(100, 2).unwrap();
        for k in 0..50 {
            b.push(&t(k)).unwrap();
        }
        let one = b.sample(16, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        let two = b.sample(16, &mut ChaCha8Rng::seed_from_u64(7)).unwrap();
        assert_eq!(one, two);
        for r in 0..16 {
            let k = one.actions[r] as f32;
            assert_eq!(one.states[2 * r], k);
            assert_eq!(one.next_states[2 * r], k + 1.0);
            assert_eq!(one.rewards[r], -k);
            assert_eq!(one.not_terminal[r], 1.0);
        }
    }

    #[test]
    fn truncation_still_bootstraps_terminal_does_not() {
        let mut b = ReplayBuffer::new(2, 2).unwrap();
        b.push(&Transition {
            truncated: true,
            ..t(0)
        })
        .unwrap();
        let batch = b.sample(4, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert!(batch.not_terminal.iter().all(|v| *v == 1.0));
        let mut b = ReplayBuffer::new(2, 2).unwrap();
        b.push(&Transition {
            terminal: true,
            ..t(0)
        })
        .unwrap();
        let batch = b.sample(4, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert!(batch.not_terminal.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn bad_transitions_are_refused() {
        let mut b = ReplayBuffer::new(2, 2).unwrap();
        assert!(
            b.push(&Transition {
                state: vec![0.0],
                ..t(0)
            })
            .is_err()
        );
        assert!(
            b.push(&Transition {
                reward: f32::NAN,
                ..t(0)
            })
            .is_err()
        );
        assert!(b.is_empty());
        assert!(b.sample(4, &mut ChaCha8Rng::seed_from_u64(1)).is_none());
        assert!(ReplayBuffer::new(0, 2).is_err());
    }

    #[test]
    fn target_values_are_computed_once_until_forgotten_or_overwritten() {
        let mut b = ReplayBuffer::new(3, 2).unwrap();
        for k in 0..3 {
            b.push(&t(k)).unwrap();
        }
        // A stand-in target pass: each row's outputs are (next state's first value, calls).
        let mut calls = 0;
        let mut pass = |slots: &[usize], b: &mut ReplayBuffer| {
            b.target_values(slots, 2, |next, n| {
                calls += 1;
                assert_eq!(next.len(), n * 2);
                Ok(next.chunks(2).flat_map(|s| [s[0], calls as f32]).collect())
            })
            .unwrap()
        };
        // Duplicates and order kept; the pass sees each stale row once.
        assert_eq!(pass(&[2, 0, 2], &mut b), vec![3.0, 1.0, 1.0, 1.0, 3.0, 1.0]);
        assert_eq!(pass(&[0, 2], &mut b), vec![1.0, 1.0, 3.0, 1.0]); // no call
        assert_eq!(pass(&[1, 0], &mut b), vec![2.0, 2.0, 1.0, 1.0]); // row 1 only
        b.push(&t(7)).unwrap(); // overwrites slot 0
        assert_eq!(pass(&[0, 1], &mut b), vec![8.0, 3.0, 2.0, 2.0]);
        b.forget_target_values();
        assert_eq!(pass(&[1], &mut b), vec![2.0, 4.0]);
        assert!(
            b.target_values(&[3], 2, |_, _| Ok(vec![])).is_err(),
            "slot 3 of 3"
        );
        b.forget_target_values();
        assert!(
            b.target_values(&[1], 2, |_, _| Ok(vec![0.0])).is_err(),
            "one value for a row of two"
        );
    }
}
