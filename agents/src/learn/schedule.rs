//! Schedules and TD targets, the same for every learner: ε's and the learning rate's linear
//! decay, and the bootstrapped target r + γ·(1 − terminal)·V(s').

use candle_core::{D, Tensor};

use super::{LearnError, Result};

/// A value going linearly from `start` to `end` over `over` steps, at step `step` (`start`
/// always when `over` is 0): ε's and the learning rate's decay.
pub(crate) fn linear_schedule(start: f64, end: f64, step: u64, over: u64) -> f64 {
    if over == 0 {
        return start;
    }
    start + (end - start) * (step as f64 / over as f64).min(1.0)
}

/// The TD target r + γ·(1 − terminal)·max_a' Q_target(s', a'), `batch`, from the target
/// network's Q-values of the next states, `batch × actions`.
pub(crate) fn td_target(
    rewards: &Tensor,
    not_terminal: &Tensor,
    q_next: &Tensor,
    gamma: f64,
) -> Result<Tensor> {
    let max_q_next = q_next.max(D::Minus1)?; //              max_a' Q_target(s', a')
    let bootstrap = (max_q_next * not_terminal)?.affine(gamma, 0.0)?; // γ·max_a' Q_target(s', a')
    Ok((rewards + bootstrap)?) //                            r + γ·max_a' Q_target(s', a')
}

/// [`td_target`] on plain slices, from the value of each next state (max_a' Q_target(s', a')
/// for the DQN, Q'_i(o', a') for a MADDPG critic).
pub(crate) fn td_targets(
    rewards: &[f32],
    not_terminal: &[f32],
    next_values: &[f32],
    gamma: f64,
) -> Result<Vec<f32>> {
    let b = rewards.len();
    if b == 0 || not_terminal.len() != b || next_values.len() != b {
        return Err(LearnError::Input(format!(
            "TD targets of {b} rewards, {} flags and {} next values",
            not_terminal.len(),
            next_values.len()
        )));
    }
    let gamma = gamma as f32;
    Ok(rewards
        .iter()
        .zip(not_terminal)
        .zip(next_values)
        .map(|((r, nt), q)| r + gamma * nt * q)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn td_target_of_a_hand_made_batch() {
        let dev = &candle_core::Device::Cpu;
        let rewards = Tensor::new(&[1.0f32, -2.0, 0.5], dev).unwrap();
        let not_terminal = Tensor::new(&[1.0f32, 0.0, 1.0], dev).unwrap();
        let q_next = Tensor::new(&[[0.5f32, 3.0], [10.0, 1.0], [-4.0, -1.0]], dev).unwrap();
        let target = td_target(&rewards, &not_terminal, &q_next, 0.9).unwrap();
        // 1 + 0.9·3 = 3.7; terminal: −2; 0.5 + 0.9·(−1) = −0.4.
        let got = target.to_vec1::<f32>().unwrap();
        let flat = td_targets(
            &[1.0, -2.0, 0.5],
            &[1.0, 0.0, 1.0],
            &[3.0, 10.0, -1.0], // the rows' maxima
            0.9,
        );
        for (f, g) in flat.unwrap().iter().zip(&got) {
            assert!((f - g).abs() < 1e-6);
        }
        assert!(td_targets(&[1.0], &[1.0, 1.0], &[0.0], 0.9).is_err());
        for (g, w) in got.iter().zip([3.7f32, -2.0, -0.4]) {
            assert!((g - w).abs() < 1e-6, "{got:?}");
        }
    }

    #[test]
    fn linear_schedules_hold_their_ends() {
        assert_eq!(linear_schedule(1.0, 0.0, 5, 0), 1.0, "no decay");
        assert_eq!(linear_schedule(1.0, 0.0, 0, 10), 1.0);
        assert!((linear_schedule(1.0, 0.0, 5, 10) - 0.5).abs() < 1e-12);
        assert_eq!(
            linear_schedule(1.0, 0.0, 25, 10),
            0.0,
            "held after the decay"
        );
    }
}
