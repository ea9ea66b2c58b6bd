//! The MLP's forward pass and its gradients written out by hand, because they are cheaper
//! than candle's autograd at these sizes. For the TD loss only the outputs that make up
//! Q(s, a) of the action taken have a gradient (one for the joint head, one per zone for the
//! per-zone head), so the output layer's gradient is a few rows per sample (a scatter, not a
//! matmul), and the bias additions and column sums that candle runs as slow broadcast
//! kernels are plain loops here. The dense products (a hidden layer forward and backward)
//! stay candle matmuls.
//!
//! For a layer z = h·Wᵀ + b with upstream gradient dz (batch × out):
//! dW = dzᵀ·h, db = Σ_rows dz, dh = dz·W, and through the ReLU dz_prev = dh ⊙ [h > 0].
//! The loss is the paper's MSE, L = mean_r (Q(s_r, a_r) − y_r)², so dL/dQ(s_r, a_r) =
//! 2·(Q(s_r, a_r) − y_r)/batch; or the Huber loss of DQN's original paper (Mnih et al. 2015,
//! "error clipping"), quadratic within δ and linear beyond, so dL/dQ = clamp(d, −δ, δ)/batch.
//! A test checks every gradient against candle's autograd.

use candle_core::{CpuStorage, Device, Storage, Tensor};

use super::network::Mlp;
use super::{LearnError, Result};

/// Every layer's output of a forward pass (after the ReLU for hidden layers), row-major
/// `batch × width`, the last one being the Q-values; the input comes first.
pub(crate) struct Activations {
    /// Input, hidden outputs…, Q-values.
    pub layers: Vec<Vec<f32>>,
}

impl Activations {
    /// The Q-values, `batch × actions`.
    pub(crate) fn q_values(&self) -> &[f32] {
        self.layers.last().map_or(&[], Vec::as_slice)
    }
}

fn matrix(data: &[f32], rows: usize, cols: usize) -> Result<Tensor> {
    Ok(Tensor::from_slice(data, (rows, cols), &Device::Cpu)?)
}

fn flat(t: &Tensor) -> Result<Vec<f32>> {
    Ok(t.flatten_all()?.to_vec1::<f32>()?)
}

/// `f` of a tensor's values, read where they are (a copy only for a tensor that is not a
/// contiguous f32 one on the CPU): copying every product out and back in would be a large
/// share of a gradient step (`vavswarm bench dqn` times one).
fn with_values<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Result<R> {
    {
        let (storage, layout) = t.storage_and_layout();
        if let (Storage::Cpu(CpuStorage::F32(data)), Some((start, end))) =
            (&*storage, layout.contiguous_offsets())
        {
            return Ok(f(&data[start..end]));
        }
    }
    Ok(f(&flat(t)?))
}

/// A forward pass of `states` (`batch × input`, row-major) that keeps every layer's output.
pub(crate) fn forward(net: &Mlp, states: &[f32], batch: usize) -> Result<Activations> {
    let sizes = net.sizes();
    if states.len() != batch * sizes[0] {
        return Err(LearnError::Input(format!(
            "{} state values for a batch of {batch} states of {}",
            states.len(),
            sizes[0]
        )));
    }
    let vars = net.vars();
    let last = sizes.len() - 2;
    let mut layers = vec![states.to_vec()];
    let mut input = matrix(states, batch, sizes[0])?;
    for (i, pair) in vars.chunks(2).enumerate() {
        let (weight, bias) = (&pair[0], &pair[1]);
        let product = input.matmul(&weight.as_tensor().t()?)?;
        let relu = i < last;
        let out = with_values(bias.as_tensor(), |bias| {
            with_values(&product, |z| {
                let mut out = Vec::with_capacity(z.len());
                for row in z.chunks(bias.len()) {
                    out.extend(row.iter().zip(bias).map(|(z, b)| {
                        let z = z + b;
                        if relu { z.max(0.0) } else { z }
                    }));
                }
                out
            })
        })??;
        if relu {
            input = matrix(&out, batch, sizes[i + 1])?;
        }
        layers.push(out);
    }
    Ok(Activations { layers })
}

/// The gradient `d` through a ReLU whose output was `h`: 0 where the ReLU was off. A select,
/// not a conditional store, so loops over it compile to a vector mask: a conditional store
/// is a branch per value, mispredicted on about half of them.
fn through_relu_at(d: f32, h: f32) -> f32 {
    if h <= 0.0 { 0.0 } else { d }
}

/// [`through_relu_at`] over a row, in place.
fn through_relu(d: &mut [f32], h: &[f32]) {
    for (d, h) in d.iter_mut().zip(h) {
        *d = through_relu_at(*d, *h);
    }
}

/// The TD loss of a batch.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum TdLoss {
    /// The paper's squared error.
    #[default]
    Mse,
    /// Huber: ½d² for |d| ≤ delta, delta·(|d| − ½delta) beyond; large TD errors (a zone far
    /// out of the band on a Monday morning) then pull no harder than `delta`.
    Huber {
        /// Where the loss turns linear, in reward units.
        delta: f32,
    },
}

impl TdLoss {
    /// The loss of one TD error `d` and its derivative.
    fn of(self, d: f32) -> (f32, f32) {
        match self {
            TdLoss::Mse => (d * d, 2.0 * d),
            TdLoss::Huber { delta } if d.abs() <= delta => (0.5 * d * d, d),
            TdLoss::Huber { delta } => (delta * (d.abs() - 0.5 * delta), delta * d.signum()),
        }
    }
}

/// The TD loss of Q(s_r, a_r) against `targets` and its gradient for every variable of
/// `net`, in [`Mlp::vars`] order (weight, bias, weight, bias, …), each flattened
/// row-major. Q(s_r, a_r) is the sum of the network outputs `outputs[r·k..(r+1)·k]` of row
/// r, k = outputs per target: one (the joint action) or one per zone (a per-zone head).
pub(crate) fn td_loss_gradients(
    net: &Mlp,
    states: &[f32],
    outputs: &[u32],
    targets: &[f32],
    td_loss: TdLoss,
) -> Result<(f32, Vec<Vec<f32>>)> {
    let batch = targets.len();
    if batch == 0 || outputs.is_empty() || !outputs.len().is_multiple_of(batch) {
        return Err(LearnError::Input(format!(
            "{} outputs for {batch} targets: need the same number of outputs per target, \
             at least one target",
            outputs.len()
        )));
    }
    let per_row = outputs.len() / batch;
    let sizes = net.sizes();
    let n_out = *sizes.last().unwrap_or(&0);
    if let Some(bad) = outputs.iter().find(|&&a| a as usize >= n_out) {
        return Err(LearnError::Input(format!(
            "output {bad} out of range 0..{n_out}"
        )));
    }
    let act = forward(net, states, batch)?;
    let vars = net.vars();
    let layers = vars.len() / 2;
    let picked = |r: usize| &outputs[r * per_row..(r + 1) * per_row];

    // dL/dQ(s_r, a_r): the gradient of each output of row r that Q(s_r, a_r) sums.
    let q = act.q_values();
    let mut loss = 0.0f32;
    let dq: Vec<f32> = (0..batch)
        .map(|r| {
            let q_sa: f32 = picked(r).iter().map(|&j| q[r * n_out + j as usize]).sum();
            let (l, dl) = td_loss.of(q_sa - targets[r]);
            loss += l;
            dl / batch as f32
        })
        .collect();
    loss /= batch as f32;

    let mut grads = vec![Vec::new(); vars.len()];
    // Output layer: a scatter of the scaled input row into each picked output's row.
    let width = sizes[layers - 1];
    let input = &act.layers[layers - 1];
    let mut d_weight = vec![0.0f32; n_out * width];
    let mut d_bias = vec![0.0f32; n_out];
    for (r, &g) in dq.iter().enumerate() {
        for &j in picked(r) {
            let j = j as usize;
            d_bias[j] += g;
            let row = &mut d_weight[j * width..(j + 1) * width];
            for (w, h) in row.iter_mut().zip(&input[r * width..(r + 1) * width]) {
                *w += g * h;
            }
        }
    }
    grads[2 * (layers - 1)] = d_weight;
    grads[2 * (layers - 1) + 1] = d_bias;
    if layers == 1 {
        return Ok((loss, grads));
    }
    // dz of the last hidden layer: dQ times the picked outputs' weight rows, through the ReLU.
    let mut dz = vec![0.0f32; batch * width];
    with_values(vars[2 * (layers - 1)].as_tensor(), |weight| {
        for (r, &g) in dq.iter().enumerate() {
            let out = &mut dz[r * width..(r + 1) * width];
            for &j in picked(r) {
                let w_row = &weight[j as usize * width..(j as usize + 1) * width];
                for (d, w) in out.iter_mut().zip(w_row) {
                    *d += g * w;
                }
            }
            through_relu(out, &input[r * width..(r + 1) * width]);
        }
    })?;
    backward_from(net, &act, dz, layers - 2, Want::Weights, &mut grads)?;
    Ok((loss, grads))
}

/// What a backward pass is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Want {
    /// Every variable's gradient (a network being trained).
    Weights,
    /// Only the input's gradient (a network that passes a gradient through, as MADDPG's
    /// critic does to its actor): the weight products are skipped.
    Input,
}

/// The gradient of every variable of `net`, in [`Mlp::vars`] order, for `d_outputs`,
/// the loss's gradient of every output of the forward pass `act` (`batch × outputs`,
/// row-major).
pub(crate) fn weight_gradients(
    net: &Mlp,
    act: &Activations,
    d_outputs: &[f32],
) -> Result<Vec<Vec<f32>>> {
    let mut grads = vec![Vec::new(); net.vars().len()];
    dense_backward(net, act, d_outputs, Want::Weights, &mut grads)?;
    Ok(grads)
}

/// The gradient of the input (`batch × input`) for `d_outputs` as in [`weight_gradients`],
/// without the weight products: a network that only passes a gradient on, as MADDPG's
/// critic does to its actor.
pub(crate) fn input_gradient(net: &Mlp, act: &Activations, d_outputs: &[f32]) -> Result<Vec<f32>> {
    dense_backward(net, act, d_outputs, Want::Input, &mut [])
}

fn dense_backward(
    net: &Mlp,
    act: &Activations,
    d_outputs: &[f32],
    want: Want,
    grads: &mut [Vec<f32>],
) -> Result<Vec<f32>> {
    let sizes = net.sizes();
    if act.layers.len() != sizes.len() || d_outputs.len() != act.q_values().len() {
        return Err(LearnError::Input(format!(
            "{} output gradients for a forward pass of {} outputs through {} layers",
            d_outputs.len(),
            act.q_values().len(),
            act.layers.len()
        )));
    }
    backward_from(net, act, d_outputs.to_vec(), sizes.len() - 2, want, grads)
}

/// Layers `top` down to 0: `dz` is the loss's gradient of layer `top`'s output before its
/// ReLU. Writes each layer's weight and bias gradients into `grads` (for [`Want::Weights`])
/// and returns the input's gradient (for [`Want::Input`], else empty). Dense products go
/// through candle.
fn backward_from(
    net: &Mlp,
    act: &Activations,
    mut dz: Vec<f32>,
    top: usize,
    want: Want,
    grads: &mut [Vec<f32>],
) -> Result<Vec<f32>> {
    let sizes = net.sizes();
    let vars = net.vars();
    let batch = dz.len() / sizes[top + 1];
    for i in (0..=top).rev() {
        let (fan_in, fan_out) = (sizes[i], sizes[i + 1]);
        let d_bias = (want == Want::Weights).then(|| {
            let mut d_bias = vec![0.0f32; fan_out];
            for row in dz.chunks(fan_out) {
                for (b, d) in d_bias.iter_mut().zip(row) {
                    *b += d;
                }
            }
            d_bias
        });
        let dz_t = Tensor::from_vec(dz, (batch, fan_out), &Device::Cpu)?;
        if let Some(d_bias) = d_bias {
            // The layer's input again as a tensor: keeping the forward pass's tensors alive
            // instead was no faster (`vavswarm bench dqn`).
            let input = matrix(&act.layers[i], batch, fan_in)?;
            grads[2 * i] = flat(&dz_t.t()?.matmul(&input)?)?;
            grads[2 * i + 1] = d_bias;
            if i == 0 {
                return Ok(Vec::new());
            }
        }
        let dh = dz_t.matmul(vars[2 * i].as_tensor())?;
        if i == 0 {
            return flat(&dh);
        }
        // dh through the ReLU, read out of the product in the same pass.
        dz = with_values(&dh, |dh| {
            dh.iter()
                .zip(&act.layers[i])
                .map(|(d, h)| through_relu_at(*d, *h))
                .collect()
        })?;
    }
    Ok(Vec::new())
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Var;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The same loss through candle's autograd, the reference: Q(s_r, a_r) as the row sum
    /// of the outputs times a mask that counts how often each output is picked.
    fn autograd(
        net: &Mlp,
        states: &[f32],
        outputs: &[u32],
        targets: &[f32],
        td_loss: TdLoss,
    ) -> (f32, Vec<Vec<f32>>) {
        let b = targets.len();
        let (k, n_out) = (outputs.len() / b, *net.sizes().last().unwrap());
        let dev = &Device::Cpu;
        let mut mask = vec![0.0f32; b * n_out];
        for (i, &j) in outputs.iter().enumerate() {
            mask[(i / k) * n_out + j as usize] += 1.0;
        }
        let x = Tensor::from_slice(states, (b, net.sizes()[0]), dev).unwrap();
        let m = Tensor::from_slice(&mask, (b, n_out), dev).unwrap();
        let y = Tensor::from_slice(targets, b, dev).unwrap();
        let q_sa = (net.forward(&x).unwrap() * m).unwrap().sum(1).unwrap();
        let loss = match td_loss {
            TdLoss::Mse => candle_nn::loss::mse(&q_sa, &y).unwrap(),
            TdLoss::Huber { delta } => {
                let d = (q_sa - y).unwrap().abs().unwrap();
                let quadratic = d.clamp(0.0f32, delta).unwrap();
                let linear = (d - &quadratic).unwrap();
                let l = ((quadratic.sqr().unwrap() * 0.5).unwrap()
                    + (linear * f64::from(delta)).unwrap())
                .unwrap();
                l.mean_all().unwrap()
            }
        };
        let grads = loss.backward().unwrap();
        let per_var = net
            .vars()
            .iter()
            .map(|v: &Var| flat(grads.get(v.as_tensor()).unwrap()).unwrap())
            .collect();
        (loss.to_scalar::<f32>().unwrap(), per_var)
    }

    fn case(sizes: &[usize], batch: usize, per_row: usize, seed: u64) {
        case_with(sizes, batch, per_row, seed, TdLoss::Mse);
    }

    fn case_with(sizes: &[usize], batch: usize, per_row: usize, seed: u64, td_loss: TdLoss) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let net = Mlp::new(sizes, &mut rng).unwrap();
        let states: Vec<f32> = (0..batch * sizes[0])
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let n_out = *sizes.last().unwrap() as u32;
        let outputs: Vec<u32> = (0..batch * per_row)
            .map(|_| rng.random_range(0..n_out))
            .collect();
        let targets: Vec<f32> = (0..batch).map(|_| rng.random_range(-5.0..5.0)).collect();
        let (loss, grads) = td_loss_gradients(&net, &states, &outputs, &targets, td_loss).unwrap();
        let (ref_loss, ref_grads) = autograd(&net, &states, &outputs, &targets, td_loss);
        assert!(
            (loss - ref_loss).abs() <= 1e-5 * ref_loss.abs().max(1.0),
            "{loss} vs {ref_loss}"
        );
        assert_eq!(grads.len(), ref_grads.len());
        for (i, (g, r)) in grads.iter().zip(&ref_grads).enumerate() {
            assert_eq!(g.len(), r.len(), "var {i}");
            let scale = r.iter().fold(0.0f32, |m, x| m.max(x.abs())).max(1e-6);
            let worst = g
                .iter()
                .zip(r)
                .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
            assert!(
                worst <= 1e-4 * scale,
                "var {i}: worst difference {worst}, scale {scale}"
            );
        }
        let q = forward(&net, &states, batch).unwrap();
        let x = Tensor::from_slice(&states, (batch, sizes[0]), &Device::Cpu).unwrap();
        let reference = flat(&net.forward(&x).unwrap()).unwrap();
        for (a, b) in q.q_values().iter().zip(&reference) {
            assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0));
        }
    }

    #[test]
    fn values_are_read_in_place_or_copied_in_row_major_order() {
        let t =
            Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0], (2, 3), &Device::Cpu).unwrap();
        let sum = with_values(&t, |v| v.iter().sum::<f32>()).unwrap();
        assert_eq!(sum, 21.0);
        // A transposed view is not contiguous: its values come copied, in its own order.
        let seen = with_values(&t.t().unwrap(), <[f32]>::to_vec).unwrap();
        assert_eq!(seen, vec![1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
    }

    #[test]
    fn gradients_equal_candles_autograd() {
        case(&[14, 128, 128, 64], 128, 1, 1); // the paper's joint head
        case(&[14, 128, 128, 12], 128, 6, 2); // a per-zone head: six outputs per row
        case(&[5, 7, 3], 9, 1, 3); // one hidden layer, repeated actions likely
        case(&[4, 6, 5, 8, 2], 3, 2, 4); // three hidden layers, an output picked twice
        case(&[3, 4], 5, 1, 5); // no hidden layer
        // Huber with targets of ±5 around outputs near 0: both of its pieces are used.
        case_with(&[14, 128, 128, 12], 64, 6, 6, TdLoss::Huber { delta: 1.0 });
        case_with(&[5, 7, 3], 9, 1, 7, TdLoss::Huber { delta: 2.5 });
    }

    /// The dense backward against autograd on loss = Σ outputs ⊙ G, whose output gradient is G.
    fn dense_case(sizes: &[usize], batch: usize, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let net = Mlp::new(sizes, &mut rng).unwrap();
        let n_out = *sizes.last().unwrap();
        let mut values =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
        let (states, g) = (values(batch * sizes[0]), values(batch * n_out));
        let dev = &Device::Cpu;
        let x = Var::from_tensor(&Tensor::from_slice(&states, (batch, sizes[0]), dev).unwrap())
            .unwrap();
        let g_t = Tensor::from_slice(&g, (batch, n_out), dev).unwrap();
        let loss = (net.forward(x.as_tensor()).unwrap() * g_t)
            .unwrap()
            .sum_all()
            .unwrap();
        let reference = loss.backward().unwrap();
        let act = forward(&net, &states, batch).unwrap();
        let weights = weight_gradients(&net, &act, &g).unwrap();
        let input = vec![input_gradient(&net, &act, &g).unwrap()];
        let mut expected: Vec<Vec<f32>> = net
            .vars()
            .iter()
            .map(|v| flat(reference.get(v.as_tensor()).unwrap()).unwrap())
            .collect();
        let ours: Vec<&Vec<f32>> = weights.iter().chain(&input).collect();
        expected.push(flat(reference.get(x.as_tensor()).unwrap()).unwrap());
        assert_eq!(ours.len(), expected.len());
        for (i, (a, r)) in ours.iter().zip(&expected).enumerate() {
            assert_eq!(a.len(), r.len(), "gradient {i}");
            let scale = r.iter().fold(0.0f32, |m, x| m.max(x.abs())).max(1e-6);
            for (a, r) in a.iter().zip(r) {
                assert!((a - r).abs() <= 1e-4 * scale, "gradient {i}: {a} vs {r}");
            }
        }
        assert!(input_gradient(&net, &act, &g[1..]).is_err());
        assert!(weight_gradients(&net, &act, &g[1..]).is_err());
    }

    #[test]
    fn dense_backward_equals_candles_autograd() {
        dense_case(&[36, 128, 128, 1], 128, 11); // MADDPG's critic
        dense_case(&[4, 128, 128, 2], 128, 12); // MADDPG's actor
        dense_case(&[5, 7, 3], 9, 13);
        dense_case(&[3, 4], 5, 14); // no hidden layer
    }

    #[test]
    fn bad_inputs_are_errors() {
        let net = Mlp::new(&[3, 4, 2], &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        let g = |s: &[f32], o: &[u32], t: &[f32]| td_loss_gradients(&net, s, o, t, TdLoss::Mse);
        assert!(g(&[0.0; 3], &[2], &[0.0]).is_err()); // output 2 of 2
        assert!(g(&[0.0; 3], &[0], &[]).is_err());
        assert!(g(&[0.0; 6], &[0, 1, 0], &[0.0, 0.0]).is_err()); // 3 for 2
        assert!(g(&[0.0; 2], &[0], &[0.0]).is_err());
    }
}
