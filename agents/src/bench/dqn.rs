//! Speed of the learner, for `vavswarm bench dqn`: one gradient step (batch 128,
//! 14 → 128 → 128 → 64, Adam), the same step written with plain candle-nn (`Linear` +
//! `AdamW`) as the baseline measured in the same run, one ε-greedy action and one replay
//! sample. Times are means over many repetitions after a warm-up, in ms.

use std::time::Instant;

use candle_core::{Device, Tensor, Var};
use candle_nn::{Module, Optimizer, VarBuilder, VarMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::dqn::action;
use crate::dqn::learner::{Learner, LearnerConfig};
use crate::dqn::replay::Transition;
use crate::learn::schedule::td_target;
use crate::learn::{LearnError, Result};
use crate::state;

/// What [`measure`] found, ms per call.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DqnTimings {
    /// candle's compute threads during the run.
    pub threads: usize,
    /// One gradient step of our learner (sample, TD target, backward, Adam) on a full
    /// replay buffer, reusing the target values kept since the last target copy.
    pub gradient_step_ms: f64,
    /// The same step with a fresh target pass over the whole batch every time.
    pub gradient_step_fresh_target_ms: f64,
    /// The same step in plain candle-nn: the baseline of the same run.
    pub plain_candle_step_ms: f64,
    /// One ε-greedy action (a forward pass of one state).
    pub action_ms: f64,
    /// One replay sample of 128 transitions.
    pub replay_sample_ms: f64,
    /// The Q-network's parameter count.
    pub parameters: usize,
}

fn mean_ms(n: u32, f: &mut dyn FnMut() -> Result<()>) -> Result<f64> {
    for _ in 0..n / 10 {
        f()?;
    }
    let start = Instant::now();
    for _ in 0..n {
        f()?;
    }
    Ok(start.elapsed().as_secs_f64() * 1e3 / f64::from(n))
}

/// Times the default learner of `zones` zones over `steps` gradient steps.
pub fn measure(steps: u32) -> Result<DqnTimings> {
    let zones = vavswarm_proto::paper::DEFAULT_ZONES;
    let dim = state::state_dim(zones);
    let actions = action::action_count(zones)?;
    let config = LearnerConfig::default();
    let capacity = config.replay_capacity;
    let mut learner = Learner::new(config, zones)?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // A full buffer, as in a run past its first 35 days: a smaller one would see its rows
    // again more often and flatter the kept target values.
    for _ in 0..capacity {
        learner.observe(&Transition {
            state: (0..dim).map(|_| rng.random::<f32>()).collect(),
            action: rng.random_range(0..actions),
            reward: rng.random::<f32>() - 0.5,
            next_state: (0..dim).map(|_| rng.random::<f32>()).collect(),
            terminal: false,
            truncated: false,
        })?;
    }
    let gradient_step_ms = mean_ms(steps, &mut || learner.train_step().map(|_| ()))?;
    let gradient_step_fresh_target_ms = mean_ms(steps, &mut || {
        learner.replay_mut().forget_target_values();
        learner.train_step().map(|_| ())
    })?;
    let state = vec![0.5f32; dim];
    let action_ms = mean_ms(steps * 5, &mut || learner.act(&state, true).map(|_| ()))?;
    let replay_sample_ms = mean_ms(steps * 5, &mut || {
        learner.replay().sample(128, &mut rng);
        Ok(())
    })?;
    let batch = learner
        .replay()
        .sample(128, &mut ChaCha8Rng::seed_from_u64(0))
        .ok_or_else(|| LearnError::Input("empty replay".into()))?;

    // The same step in plain candle-nn: Linear layers from a VarBuilder, AdamW without decay.
    let varmap = VarMap::new();
    let dev = &Device::Cpu;
    let vb = VarBuilder::from_varmap(&varmap, candle_core::DType::F32, dev);
    let layer = |name: &str, i: usize, o: usize| candle_nn::linear(i, o, vb.pp(name));
    let (l1, l2, l3) = (
        layer("l1", dim, 128)?,
        layer("l2", 128, 128)?,
        layer("l3", 128, actions)?,
    );
    let (t1, t2, t3) = (
        layer("t1", dim, 128)?,
        layer("t2", 128, 128)?,
        layer("t3", 128, actions)?,
    );
    let online: Vec<Var> = varmap
        .data()
        .lock()
        .map_err(|_| LearnError::Input("poisoned varmap".into()))?
        .iter()
        .filter(|(k, _)| k.starts_with('l'))
        .map(|(_, v)| v.clone())
        .collect();
    let params = candle_nn::ParamsAdamW {
        lr: 1e-3,
        weight_decay: 0.0,
        ..Default::default()
    };
    let mut opt = candle_nn::AdamW::new(online, params)?;
    let b = batch.size;
    let plain_candle_step_ms = mean_ms(steps, &mut || {
        let s = Tensor::from_slice(&batch.states, (b, dim), dev)?;
        let s2 = Tensor::from_slice(&batch.next_states, (b, dim), dev)?;
        let a = Tensor::from_slice(&batch.actions, (b, 1), dev)?;
        let r = Tensor::from_slice(&batch.rewards, b, dev)?;
        let nt = Tensor::from_slice(&batch.not_terminal, b, dev)?;
        let q_next = t3
            .forward(&t2.forward(&t1.forward(&s2)?.relu()?)?.relu()?)?
            .detach();
        let target = td_target(&r, &nt, &q_next, 0.9)?;
        let q = l3.forward(&l2.forward(&l1.forward(&s)?.relu()?)?.relu()?)?;
        let q_sa = q.gather(&a, 1)?.squeeze(1)?;
        let loss = candle_nn::loss::mse(&q_sa, &target)?;
        opt.backward_step(&loss)?;
        Ok(())
    })?;
    Ok(DqnTimings {
        threads: candle_core::utils::get_num_threads(),
        gradient_step_ms,
        gradient_step_fresh_target_ms,
        plain_candle_step_ms,
        action_ms,
        replay_sample_ms,
        parameters: learner.online().parameter_count(),
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn measures_something() {
        let t = super::measure(20).unwrap();
        assert!(t.gradient_step_ms > 0.0 && t.plain_candle_step_ms > 0.0 && t.action_ms > 0.0);
        assert!(t.gradient_step_fresh_target_ms > 0.0);
        assert_eq!(t.parameters, 26_688);
    }
}
