//! The binary action's relaxation. MADDPG's actor gradient needs ∂Q/∂a_i flowing back into
//! the actor, which a discrete ON/OFF does not have. As the original MADDPG code does for
//! discrete actions, the actor update uses the **Gumbel-softmax** of the actor's logits ℓ,
//!
//! y = softmax((ℓ + g) / temperature),  g = −ln(−ln u),  u ~ U(0, 1),
//!
//! **straight-through**: the critic is fed the one-hot of argmax y (so it only ever sees
//! one-hot actions, the ones in the replay and the ones the building runs), while the
//! gradient is that of the soft y.
//!
//! Acting: argmax(ℓ + g) is a sample of softmax(ℓ) (the Gumbel-max trick), the exploring
//! action; argmax ℓ is the greedy one (ties go to OFF).

use candle_core::{D, Device, Tensor};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::Result;
use super::observation::ACTION_DIM;

/// Smallest uniform drawn, so g stays finite (|g| < 28).
const UNIFORM_FLOOR: f64 = 1e-12;

/// A Gumbel(0, 1) value from a uniform `u` in (0, 1): −ln(−ln u).
pub(crate) fn gumbel_from_uniform(u: f64) -> f64 {
    -(-u.ln()).ln()
}

/// `n` Gumbel(0, 1) values from `rng`.
pub(crate) fn gumbel_noise(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n)
        .map(|_| {
            let u = rng
                .random::<f64>()
                .clamp(UNIFORM_FLOOR, 1.0 - UNIFORM_FLOOR);
            gumbel_from_uniform(u) as f32
        })
        .collect()
}

/// softmax((`logits` + `noise`) / `temperature`) along the last dimension (differentiable).
pub(crate) fn gumbel_softmax(logits: &Tensor, noise: &Tensor, temperature: f64) -> Result<Tensor> {
    let perturbed = (logits + noise)?.affine(1.0 / temperature, 0.0)?;
    Ok(candle_nn::ops::softmax(&perturbed, D::Minus1)?)
}

/// The one-hot, `batch × 2`, of each row's argmax (ties → OFF). No gradient.
pub(crate) fn hard_one_hot(x: &Tensor) -> Result<Tensor> {
    let rows = x.to_dtype(candle_core::DType::F32)?.to_vec2::<f32>()?;
    let hot: Vec<f32> = rows
        .iter()
        .flat_map(|row| super::observation::one_hot(argmax_on(row)))
        .collect();
    Ok(Tensor::from_vec(
        hot,
        (rows.len(), ACTION_DIM),
        &Device::Cpu,
    )?)
}

/// Straight-through: the value of [`hard_one_hot`]`(soft)`, the gradient of `soft`
/// (hard − soft is detached and added to soft).
pub(crate) fn straight_through(soft: &Tensor) -> Result<Tensor> {
    let offset = (hard_one_hot(soft)? - soft.detach())?;
    Ok((offset + soft)?)
}

/// [`gumbel_softmax`] on plain rows of two: softmax((ℓ + g) / temperature) of each row of
/// `logits` (`batch × 2`, row-major) with `noise` of the same shape.
pub(crate) fn gumbel_softmax_rows(logits: &[f32], noise: &[f32], temperature: f64) -> Vec<f32> {
    let scale = (1.0 / temperature) as f32;
    let mut soft = Vec::with_capacity(logits.len());
    for (l, g) in logits.chunks(ACTION_DIM).zip(noise.chunks(ACTION_DIM)) {
        let u: Vec<f32> = l.iter().zip(g).map(|(l, g)| (l + g) * scale).collect();
        let top = u.iter().fold(f32::NEG_INFINITY, |m, &x| m.max(x));
        let e: Vec<f32> = u.iter().map(|x| (x - top).exp()).collect();
        let sum: f32 = e.iter().sum();
        soft.extend(e.iter().map(|e| e / sum));
    }
    soft
}

/// The logits' gradient through [`gumbel_softmax_rows`], given its output `soft` and the
/// loss's gradient `d_soft` of it: dℓ_k = y_k·(dy_k − Σ_j y_j·dy_j) / temperature. With the
/// straight-through estimator the one-hot's gradient is `d_soft`.
pub(crate) fn gumbel_softmax_backward(soft: &[f32], d_soft: &[f32], temperature: f64) -> Vec<f32> {
    let scale = (1.0 / temperature) as f32;
    let mut d_logits = Vec::with_capacity(soft.len());
    for (y, dy) in soft.chunks(ACTION_DIM).zip(d_soft.chunks(ACTION_DIM)) {
        let dot: f32 = y.iter().zip(dy).map(|(y, dy)| y * dy).sum();
        d_logits.extend(y.iter().zip(dy).map(|(y, dy)| y * (dy - dot) * scale));
    }
    d_logits
}

/// Whether a row [OFF, ON] of logits (or probabilities) says ON: strictly larger ON.
pub(crate) fn argmax_on(row: &[f32]) -> bool {
    row.len() == ACTION_DIM && row[1] > row[0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn close(a: &[f32], b: &[f32]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6)
    }

    #[test]
    fn gumbel_values_of_hand_picked_uniforms() {
        // u = e^(−1): −ln(−ln u) = −ln 1 = 0; u = exp(−e^(−2)): −ln(e^(−2)) = 2.
        assert!(gumbel_from_uniform((-1.0f64).exp()).abs() < 1e-12);
        assert!((gumbel_from_uniform((-(-2.0f64).exp()).exp()) - 2.0).abs() < 1e-12);
        let g = gumbel_noise(&mut ChaCha8Rng::seed_from_u64(1), 10_000);
        assert!(g.iter().all(|x| x.is_finite()));
        // Gumbel(0, 1) has mean γ_Euler ≈ 0.5772.
        let mean = g.iter().sum::<f32>() / g.len() as f32;
        assert!((mean - 0.5772).abs() < 0.05, "mean {mean}");
        assert_eq!(g, gumbel_noise(&mut ChaCha8Rng::seed_from_u64(1), 10_000));
    }

    #[test]
    fn gumbel_softmax_of_hand_cases() {
        let dev = &Device::Cpu;
        // Logits [0, ln 3], no noise, temperature 1: [1/4, 3/4]; temperature 0.5: [1/10, 9/10].
        let logits = Tensor::new(&[[0f32, 3f32.ln()]], dev).unwrap();
        let zero = Tensor::zeros((1, 2), candle_core::DType::F32, dev).unwrap();
        let y = gumbel_softmax(&logits, &zero, 1.0).unwrap();
        assert!(close(&y.to_vec2::<f32>().unwrap()[0], &[0.25, 0.75]));
        let y = gumbel_softmax(&logits, &zero, 0.5).unwrap();
        assert!(close(&y.to_vec2::<f32>().unwrap()[0], &[0.1, 0.9]));
        // Noise [ln 9, 0] tips it to OFF: logits + g = [ln 9, ln 3] → [3/4, 1/4].
        let noise = Tensor::new(&[[9f32.ln(), 0.0]], dev).unwrap();
        let y = gumbel_softmax(&logits, &noise, 1.0).unwrap();
        assert!(close(&y.to_vec2::<f32>().unwrap()[0], &[0.75, 0.25]));
        // Hard one-hot per row; a tie is OFF.
        let rows = Tensor::new(&[[0.2f32, 0.8], [0.9, 0.1], [0.5, 0.5]], dev).unwrap();
        assert_eq!(
            hard_one_hot(&rows).unwrap().to_vec2::<f32>().unwrap(),
            vec![vec![0., 1.], vec![1., 0.], vec![1., 0.]]
        );
        assert!(argmax_on(&[-1.0, 2.0]) && !argmax_on(&[2.0, -1.0]) && !argmax_on(&[1.0, 1.0]));
    }

    #[test]
    fn plain_rows_equal_the_tensor_version_and_its_gradient() {
        let dev = &Device::Cpu;
        let (logits, noise) = (
            [0.3f32, -0.4, 0.1, 0.6, -2.0, 3.0],
            [0.5f32, -0.2, 0.0, 0.3, 1.0, -1.0],
        );
        let weights = [1.0f32, 3.0, -2.0, 0.5, 0.25, -1.5];
        let var = candle_core::Var::from_slice(&logits, (3, 2), dev).unwrap();
        let noise_t = Tensor::from_slice(&noise, (3, 2), dev).unwrap();
        let soft_t = gumbel_softmax(var.as_tensor(), &noise_t, 0.7).unwrap();
        let loss = (&soft_t * Tensor::from_slice(&weights, (3, 2), dev).unwrap())
            .unwrap()
            .sum_all()
            .unwrap();
        let reference = loss.backward().unwrap();
        let soft = gumbel_softmax_rows(&logits, &noise, 0.7);
        assert!(close(
            &soft,
            &soft_t.flatten_all().unwrap().to_vec1::<f32>().unwrap()
        ));
        let d_logits = gumbel_softmax_backward(&soft, &weights, 0.7);
        let expected = reference
            .get(var.as_tensor())
            .unwrap()
            .flatten_all()
            .unwrap();
        assert!(
            close(&d_logits, &expected.to_vec1::<f32>().unwrap()),
            "{d_logits:?}"
        );
        assert!(d_logits.iter().any(|g| g.abs() > 1e-3));
    }

    #[test]
    fn straight_through_is_one_hot_forward_and_soft_backward() {
        let dev = &Device::Cpu;
        let logits = candle_core::Var::new(&[[0.3f32, -0.4], [0.1, 0.6]], dev).unwrap();
        let noise = Tensor::new(&[[0.5f32, -0.2], [0.0, 0.3]], dev).unwrap();
        let weights = Tensor::new(&[[1.0f32, 3.0], [-2.0, 0.5]], dev).unwrap();
        let soft = gumbel_softmax(logits.as_tensor(), &noise, 0.7).unwrap();
        let st = straight_through(&soft).unwrap();
        assert_eq!(
            st.to_vec2::<f32>().unwrap(),
            vec![vec![1., 0.], vec![0., 1.]],
            "forward: one-hot"
        );
        let grad = |y: &Tensor| {
            let loss = (y * &weights).unwrap().sum_all().unwrap();
            let grads = loss.backward().unwrap();
            let g = grads.get(logits.as_tensor()).unwrap().to_vec2::<f32>();
            g.unwrap().concat()
        };
        let (g_st, g_soft) = (grad(&st), grad(&soft));
        assert!(close(&g_st, &g_soft), "{g_st:?} vs {g_soft:?}");
        assert!(g_st.iter().any(|g| g.abs() > 1e-3), "a gradient flows");
    }
}
