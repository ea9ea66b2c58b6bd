//! The ring every replay buffer is built on: the last `capacity` rows, the oldest
//! overwritten first, sampled uniformly with replacement by a seeded RNG (so a seed fixes the
//! batches). A replay keeps its fields as [`Rows`] (flat, `width` values a row, so a batch is
//! a few copies) and asks its [`Ring`] which slot a push writes, which slots a batch reads,
//! and whether a row ended its run.
//!
//! Run (episode) boundaries are **truncations**: the simulated year stops, the building does
//! not. A truncated row still bootstraps from its next state; only a `terminal` one (which
//! HVAC control never has) does not.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{LearnError, Result};

/// Default capacity, transitions (the paper's buffer size).
pub(crate) const DEFAULT_CAPACITY: usize = 10_000;

/// The slots of a ring and each row's end flags.
#[derive(Debug, Clone)]
pub(crate) struct Ring {
    capacity: usize,
    /// Where the next row goes.
    next: usize,
    len: usize,
    terminal: Vec<bool>,
    truncated: Vec<bool>,
}

impl Ring {
    /// An empty ring of `capacity` rows.
    pub(crate) fn new(capacity: usize) -> Result<Self> {
        if capacity == 0 {
            return Err(LearnError::Config("replay capacity must be > 0".into()));
        }
        Ok(Ring {
            capacity,
            next: 0,
            len: 0,
            terminal: vec![false; capacity],
            truncated: vec![false; capacity],
        })
    }

    /// Rows held.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Its capacity.
    pub(crate) fn capacity(&self) -> usize {
        self.capacity
    }

    /// Claims the slot of a new row with these flags, overwriting the oldest when full;
    /// returns it (the caller writes the row's fields there).
    pub(crate) fn push(&mut self, terminal: bool, truncated: bool) -> usize {
        let i = self.next;
        self.terminal[i] = terminal;
        self.truncated[i] = truncated;
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        i
    }

    /// Marks the newest row as the last of its run (a truncation).
    pub(crate) fn mark_last_truncated(&mut self) {
        if self.len > 0 {
            let last = (self.next + self.capacity - 1) % self.capacity;
            self.truncated[last] = true;
        }
    }

    /// The slot of the row pushed `age` pushes ago (0 = the newest).
    pub(crate) fn slot_of_age(&self, age: usize) -> Option<usize> {
        (age < self.len).then(|| (self.next + self.capacity - 1 - age) % self.capacity)
    }

    /// Every held slot, oldest first (the order a checkpoint writes them in).
    pub(crate) fn oldest_first(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.len).rev().filter_map(|age| self.slot_of_age(age))
    }

    /// Row `i`'s flags: (terminal, truncated).
    pub(crate) fn flags(&self, i: usize) -> (bool, bool) {
        (self.terminal[i], self.truncated[i])
    }

    /// 1 − terminal of row `i`, the factor on its bootstrap.
    pub(crate) fn not_terminal(&self, i: usize) -> f32 {
        if self.terminal[i] { 0.0 } else { 1.0 }
    }

    /// `size` slots drawn uniformly with replacement (one RNG draw each, in order), or
    /// `None` while empty.
    pub(crate) fn sample(&self, size: usize, rng: &mut ChaCha8Rng) -> Option<Vec<usize>> {
        if self.len == 0 || size == 0 {
            return None;
        }
        Some((0..size).map(|_| rng.random_range(0..self.len)).collect())
    }
}

/// One field of a replay, `width` values a row, rows stored flat.
#[derive(Debug, Clone)]
pub(crate) struct Rows<T> {
    width: usize,
    data: Vec<T>,
}

impl<T: Copy + Default> Rows<T> {
    /// Room for `capacity` rows of `width` values.
    pub(crate) fn new(capacity: usize, width: usize) -> Self {
        Rows {
            width,
            data: vec![T::default(); capacity * width],
        }
    }

    /// Values per row.
    pub(crate) fn width(&self) -> usize {
        self.width
    }

    /// Row `i`.
    pub(crate) fn row(&self, i: usize) -> &[T] {
        &self.data[i * self.width..(i + 1) * self.width]
    }

    /// Writes row `i` (`values` must be `width` long: the replays check before).
    pub(crate) fn set(&mut self, i: usize, values: &[T]) {
        self.data[i * self.width..(i + 1) * self.width].copy_from_slice(values);
    }

    /// Rows `slots`, one after the other, appended to `out`.
    pub(crate) fn gather_into(&self, slots: &[usize], out: &mut Vec<T>) {
        for &i in slots {
            out.extend_from_slice(self.row(i));
        }
    }

    /// Rows `slots`, one after the other.
    pub(crate) fn gather(&self, slots: &[usize]) -> Vec<T> {
        let mut out = Vec::with_capacity(slots.len() * self.width);
        self.gather_into(slots, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_ring_keeps_the_newest_and_ages_from_the_last_push() {
        let mut ring = Ring::new(3).unwrap();
        let mut rows = Rows::<u32>::new(3, 2);
        for k in 0..5u32 {
            let i = ring.push(k == 1, false);
            rows.set(i, &[k, 10 * k]);
        }
        assert_eq!((ring.len(), ring.capacity()), (3, 3));
        let at = |age| ring.slot_of_age(age).map(|i| rows.row(i)[0]);
        assert_eq!(
            (at(0), at(1), at(2), at(3)),
            (Some(4), Some(3), Some(2), None)
        );
        let oldest: Vec<u32> = ring.oldest_first().map(|i| rows.row(i)[0]).collect();
        assert_eq!(oldest, vec![2, 3, 4]);
        ring.mark_last_truncated();
        let newest = ring.slot_of_age(0).unwrap();
        assert_eq!(ring.flags(newest), (false, true));
        assert_eq!(ring.flags(ring.slot_of_age(1).unwrap()), (false, false));
        assert!(Ring::new(0).is_err());
    }

    #[test]
    fn sampling_draws_once_per_row_and_is_seeded() {
        let mut ring = Ring::new(10).unwrap();
        assert!(ring.sample(4, &mut ChaCha8Rng::seed_from_u64(1)).is_none());
        for _ in 0..6 {
            ring.push(false, false);
        }
        let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(3), ChaCha8Rng::seed_from_u64(3));
        let slots = ring.sample(16, &mut a).unwrap();
        let by_hand: Vec<usize> = (0..16).map(|_| b.random_range(0..6)).collect();
        assert_eq!(slots, by_hand);
        assert_eq!(a.get_word_pos(), b.get_word_pos());
        assert!(ring.sample(0, &mut a).is_none());
        let mut rows = Rows::<f32>::new(10, 2);
        rows.set(4, &[1.0, 2.0]);
        rows.set(1, &[3.0, 4.0]);
        assert_eq!(rows.gather(&[4, 1, 4]), vec![1.0, 2.0, 3.0, 4.0, 1.0, 2.0]);
        assert_eq!(rows.width(), 2);
    }
}
