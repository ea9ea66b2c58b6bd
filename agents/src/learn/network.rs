//! The MLP every learner is made of: the DQN's Q-network (section "DRL Model Design": from
//! the state to one Q-value per joint action, default 14 → 128 → 128 → 64), MADDPG's actors
//! and critics. ReLU between layers, none after the last. Weights live in a candle
//! [`VarMap`] (so they save and load as safetensors) under `layer{i}.weight` (out × in, as
//! PyTorch lays them out) and `layer{i}.bias`.
//!
//! Initialisation is ours, from a seeded RNG, because candle's CPU RNG cannot be seeded:
//! PyTorch's default for `nn.Linear`, U(−1/√fan_in, 1/√fan_in) for weights and biases.

use candle_core::{Device, Tensor, Var};
use candle_nn::{Linear, Module, VarMap};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{LearnError, Result};

/// Number of weights and biases of an MLP with these layer sizes (input, hidden…, output).
pub(crate) fn parameter_count(sizes: &[usize]) -> usize {
    sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
}

/// An MLP.
pub(crate) struct Mlp {
    sizes: Vec<usize>,
    varmap: VarMap,
    /// (weight, bias) per layer, in order.
    vars: Vec<(Var, Var)>,
    layers: Vec<Linear>,
}

impl Mlp {
    /// A network of layer sizes `sizes` (input, hidden…, output), initialised from `rng`.
    pub(crate) fn new(sizes: &[usize], rng: &mut ChaCha8Rng) -> Result<Self> {
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(LearnError::Config(format!("bad layer sizes {sizes:?}")));
        }
        let varmap = VarMap::new();
        let mut vars = Vec::new();
        let mut layers = Vec::new();
        for (i, w) in sizes.windows(2).enumerate() {
            let (fan_in, fan_out) = (w[0], w[1]);
            let bound = 1.0 / (fan_in as f32).sqrt();
            let mut uniform = |n: usize| -> Vec<f32> {
                (0..n).map(|_| rng.random_range(-bound..bound)).collect()
            };
            let weight = Var::from_tensor(&Tensor::from_vec(
                uniform(fan_out * fan_in),
                (fan_out, fan_in),
                &Device::Cpu,
            )?)?;
            let bias =
                Var::from_tensor(&Tensor::from_vec(uniform(fan_out), fan_out, &Device::Cpu)?)?;
            {
                let mut data = varmap
                    .data()
                    .lock()
                    .map_err(|_| LearnError::Config("poisoned var map".into()))?;
                data.insert(format!("layer{i}.weight"), weight.clone());
                data.insert(format!("layer{i}.bias"), bias.clone());
            }
            layers.push(Linear::new(
                weight.as_tensor().clone(),
                Some(bias.as_tensor().clone()),
            ));
            vars.push((weight, bias));
        }
        Ok(Mlp {
            sizes: sizes.to_vec(),
            varmap,
            vars,
            layers,
        })
    }

    /// Outputs (Q-values, logits), `batch × outputs`, of inputs `batch × input`.
    pub(crate) fn forward(&self, states: &Tensor) -> Result<Tensor> {
        let mut x = states.clone();
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(&x)?;
            if i < last {
                x = x.relu()?;
            }
        }
        Ok(x)
    }

    /// The outputs of one input (a state, an observation).
    pub(crate) fn q_values(&self, state: &[f32]) -> Result<Vec<f32>> {
        if state.len() != self.sizes[0] {
            return Err(LearnError::Input(format!(
                "state has {} values, the network takes {}",
                state.len(),
                self.sizes[0]
            )));
        }
        let x = Tensor::from_slice(state, (1, state.len()), &Device::Cpu)?;
        Ok(self.forward(&x)?.squeeze(0)?.to_vec1::<f32>()?)
    }

    /// Every trainable variable, in layer order (weight, bias, weight, bias, …).
    pub(crate) fn vars(&self) -> Vec<Var> {
        self.vars
            .iter()
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect()
    }

    /// Every trainable variable with its name (`layer{i}.weight`, `layer{i}.bias`).
    pub(crate) fn named_vars(&self) -> Vec<(String, Var)> {
        self.vars
            .iter()
            .enumerate()
            .flat_map(|(i, (w, b))| {
                [
                    (format!("layer{i}.weight"), w.clone()),
                    (format!("layer{i}.bias"), b.clone()),
                ]
            })
            .collect()
    }

    /// The var map (names as the module says), for saving and loading.
    pub(crate) fn varmap(&self) -> &VarMap {
        &self.varmap
    }

    /// The var map, mutable (loading writes into it).
    pub(crate) fn varmap_mut(&mut self) -> &mut VarMap {
        &mut self.varmap
    }

    /// Layer sizes.
    pub(crate) fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Number of weights and biases.
    pub(crate) fn parameter_count(&self) -> usize {
        parameter_count(&self.sizes)
    }

    /// Copies every weight of `other` (same sizes) into this network.
    pub(crate) fn copy_from(&self, other: &Mlp) -> Result<()> {
        if self.sizes != other.sizes {
            return Err(LearnError::Config("networks of different sizes".into()));
        }
        for (dst, src) in self.vars().iter().zip(other.vars()) {
            dst.set(&src.as_tensor().copy()?)?;
        }
        Ok(())
    }

    /// All weights flattened, in layer order (for comparing two networks).
    #[cfg(test)]
    pub(crate) fn flat_weights(&self) -> Result<Vec<f32>> {
        let mut out = Vec::with_capacity(self.parameter_count());
        for var in self.vars() {
            out.extend(
                var.as_tensor()
                    .flatten_all()?
                    .to_dtype(candle_core::DType::F32)?
                    .to_vec1::<f32>()?,
            );
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn parameter_count_of_the_papers_sizes() {
        // 14·128+128 + 128·128+128 + 128·64+64 = 1,920 + 16,512 + 8,256 = 26,688. The paper
        // says "approximately 18,818": no MLP 14 → 128 → … → 64 gives that (the 14 → 128 → 128
        // body alone is 18,432), so we keep the sizes the paper's table gives.
        assert_eq!(parameter_count(&[14, 128, 128, 64]), 26_688);
        let net = Mlp::new(&[14, 128, 128, 64], &mut ChaCha8Rng::seed_from_u64(0)).unwrap();
        assert_eq!(net.parameter_count(), 26_688);
        assert_eq!(net.flat_weights().unwrap().len(), 26_688);
    }

    #[test]
    fn seeded_init_and_copy() {
        let a = Mlp::new(&[4, 8, 2], &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        let b = Mlp::new(&[4, 8, 2], &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        let c = Mlp::new(&[4, 8, 2], &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
        assert_eq!(a.flat_weights().unwrap(), b.flat_weights().unwrap());
        assert_ne!(a.flat_weights().unwrap(), c.flat_weights().unwrap());
        let bound = 1.0 / 2.0; // 1/√4 for the first layer
        assert!(
            a.vars()[0]
                .as_tensor()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
                .iter()
                .all(|w| w.abs() <= bound)
        );
        c.copy_from(&a).unwrap();
        assert_eq!(a.flat_weights().unwrap(), c.flat_weights().unwrap());
        let q = a.q_values(&[0.1, 0.2, 0.3, 0.4]).unwrap();
        assert_eq!(q.len(), 2);
        assert!(a.q_values(&[0.1]).is_err());
        assert!(Mlp::new(&[4], &mut ChaCha8Rng::seed_from_u64(0)).is_err());
    }
}
