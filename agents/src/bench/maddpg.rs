//! Speed of MADDPG's gradient step, for `vavswarm bench maddpg`: the hand-written step
//! ([`MaddpgLearner::train_on`]) against the same step through candle's autograd
//! ([`MaddpgLearner::train_on_autograd`]), the baseline measured in the same run, on the
//! default networks (six agents, 4 → 128 → 128 → 2 actors, 36 → 128 → 128 → 1 critics,
//! batch 128). Times are means after a warm-up, in ms; the two steps alternate in blocks so
//! background load falls on both.

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::learn::{LearnError, Result};
use crate::maddpg::MaddpgConfig;
use crate::maddpg::learner::MaddpgLearner;
use crate::maddpg::observation::OBS_DIM;
use crate::maddpg::replay::random_transitions;

/// What [`measure`] found.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MaddpgTimings {
    /// candle's compute threads during the run.
    pub threads: usize,
    /// One gradient step of every agent, hand-written gradients, ms.
    pub gradient_step_ms: f64,
    /// The same step through candle's autograd, ms: the baseline.
    pub autograd_step_ms: f64,
    /// One exploring joint action (six actor forward passes), ms.
    pub action_ms: f64,
    /// Online actors' and critics' weights.
    pub parameters: usize,
}

/// Times `steps` gradient steps of each kind (and actions) on a learner of the defaults.
pub fn measure(steps: u32) -> Result<MaddpgTimings> {
    let config = MaddpgConfig::default();
    let zones = config.zones;
    let (mut ours, mut reference) = (
        MaddpgLearner::new(config.clone())?,
        MaddpgLearner::new(config.clone())?,
    );
    for t in random_transitions(1000, zones, 1) {
        ours.observe(&t)?;
        reference.observe(&t)?;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let batch = ours
        .replay()
        .sample(config.batch_size, &mut rng)
        .ok_or_else(|| LearnError::Input("empty replay".into()))?;
    let steps = steps.max(10);
    let block = (steps / 5).max(2);
    let (mut hand, mut auto) = (0.0, 0.0);
    ours.train_on(&batch)?;
    reference.train_on_autograd(&batch)?;
    for _ in 0..steps.div_ceil(block) {
        let start = Instant::now();
        for _ in 0..block {
            ours.train_on(&batch)?;
        }
        hand += start.elapsed().as_secs_f64();
        let start = Instant::now();
        for _ in 0..block {
            reference.train_on_autograd(&batch)?;
        }
        auto += start.elapsed().as_secs_f64();
    }
    let timed = f64::from(steps.div_ceil(block) * block);
    let observations = vec![0.5f32; zones * OBS_DIM];
    let start = Instant::now();
    for _ in 0..steps * 5 {
        ours.act(&observations, true)?;
    }
    let action_ms = start.elapsed().as_secs_f64() * 1e3 / f64::from(steps * 5);
    Ok(MaddpgTimings {
        threads: candle_core::utils::get_num_threads(),
        gradient_step_ms: hand * 1e3 / timed,
        autograd_step_ms: auto * 1e3 / timed,
        action_ms,
        parameters: ours.parameter_count(),
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn measures_something() {
        let t = super::measure(10).unwrap();
        assert!(t.gradient_step_ms > 0.0 && t.autograd_step_ms > 0.0 && t.action_ms > 0.0);
        // Six actors of 4 → 128 → 128 → 2 (17,410 each, the paper's) and six critics.
        assert_eq!(t.parameters, 6 * 17_410 + 6 * (37 * 128 + 129 * 128 + 129));
    }
}
