//! Adam (Kingma & Ba), written out so its moments can be checkpointed. Each step reads its
//! lr, betas and ε from an [`AdamConfig`] (the DQN makes one per step for its decaying
//! rate; MADDPG keeps one per optimiser).
//!
//! Each variable's update runs as three candle in-place ops over its storage (first moment,
//! second moment, the step), one pass each, rather than a dozen tensor ops that each
//! allocate a result (`vavswarm bench dqn` times a gradient step).

use candle_core::backprop::GradStore;
use candle_core::{CpuStorage, InplaceOp2, InplaceOp3, Layout, Tensor, Var};

use super::Result;

/// Adam β1 (the paper's and PyTorch's default).
pub(crate) const DEFAULT_BETA1: f64 = 0.9;
/// Adam β2.
pub(crate) const DEFAULT_BETA2: f64 = 0.999;
/// Adam ε (in the denominator).
pub(crate) const DEFAULT_EPS: f64 = 1e-8;

/// One Adam step's hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct AdamConfig {
    /// Learning rate.
    pub(crate) lr: f64,
    /// β1, the first moment's decay.
    pub(crate) beta1: f64,
    /// β2, the second moment's decay.
    pub(crate) beta2: f64,
    /// ε, in the denominator.
    pub(crate) eps: f64,
}

/// The optimiser's state: a first and second moment per variable, and the step count.
pub(crate) struct Adam {
    vars: Vec<Var>,
    pub(crate) m: Vec<Var>,
    pub(crate) v: Vec<Var>,
    pub(crate) step: u64,
}

impl Adam {
    pub(crate) fn new(vars: Vec<Var>) -> Result<Self> {
        let zeros =
            |var: &Var| -> Result<Var> { Ok(Var::zeros(var.shape(), var.dtype(), var.device())?) };
        let m = vars.iter().map(zeros).collect::<Result<Vec<_>>>()?;
        let v = vars.iter().map(zeros).collect::<Result<Vec<_>>>()?;
        Ok(Adam {
            vars,
            m,
            v,
            step: 0,
        })
    }

    /// One step with candle's autograd gradients; a variable without one is left alone.
    pub(crate) fn step(&mut self, grads: &GradStore, c: &AdamConfig) -> Result<()> {
        let per_var: Vec<Option<Tensor>> = self
            .vars
            .iter()
            .map(|var| grads.get(var.as_tensor()).cloned())
            .collect();
        self.apply(&per_var, c)
    }

    /// One step with every variable's gradient, flattened row-major, in variable order.
    pub(crate) fn step_flat(&mut self, grads: &[Vec<f32>], c: &AdamConfig) -> Result<()> {
        let per_var = self
            .vars
            .iter()
            .zip(grads)
            .map(|(var, g)| Ok(Some(Tensor::from_slice(g, var.shape(), var.device())?)))
            .collect::<Result<Vec<_>>>()?;
        self.apply(&per_var, c)
    }

    fn apply(&mut self, grads: &[Option<Tensor>], c: &AdamConfig) -> Result<()> {
        self.step += 1;
        let t = self.step as i32;
        let lr_t = c.lr * (1.0 - c.beta2.powi(t)).sqrt() / (1.0 - c.beta1.powi(t));
        let first = Moment {
            beta: c.beta1 as f32,
            square: false,
        };
        let second = Moment {
            beta: c.beta2 as f32,
            square: true,
        };
        let update = Update {
            lr: lr_t as f32,
            eps: c.eps as f32,
        };
        for (((var, m), v), g) in self.vars.iter().zip(&self.m).zip(&self.v).zip(grads) {
            let Some(g) = g else { continue };
            m.as_tensor().inplace_op2(g, &first)?;
            v.as_tensor().inplace_op2(g, &second)?;
            var.as_tensor()
                .inplace_op3(m.as_tensor(), v.as_tensor(), &update)?;
        }
        Ok(())
    }
}

/// `target` ← keep·`target` + (1 − keep)·`source`, in place (MADDPG's soft target update:
/// keep = 1 − τ); the same pass as Adam's first moment.
pub(crate) fn blend_into(target: &Var, source: &Var, keep: f32) -> Result<()> {
    let blend = Moment {
        beta: keep,
        square: false,
    };
    target.as_tensor().inplace_op2(source.as_tensor(), &blend)?;
    Ok(())
}

/// A contiguous f32 tensor's values.
fn values<'a>(storage: &'a CpuStorage, layout: &Layout) -> candle_core::Result<&'a [f32]> {
    match (storage, layout.contiguous_offsets()) {
        (CpuStorage::F32(data), Some((start, end))) => Ok(&data[start..end]),
        _ => Err(candle_core::Error::Msg(
            "Adam needs contiguous f32 tensors".into(),
        )),
    }
}

fn values_mut<'a>(
    storage: &'a mut CpuStorage,
    layout: &Layout,
) -> candle_core::Result<&'a mut [f32]> {
    match (storage, layout.contiguous_offsets()) {
        (CpuStorage::F32(data), Some((start, end))) => Ok(&mut data[start..end]),
        _ => Err(candle_core::Error::Msg(
            "Adam needs contiguous f32 tensors".into(),
        )),
    }
}

/// m ← β·m + (1 − β)·g, or with g² for the second moment.
struct Moment {
    beta: f32,
    square: bool,
}

impl InplaceOp2 for Moment {
    fn name(&self) -> &'static str {
        "adam-moment"
    }

    fn cpu_fwd(
        &self,
        s1: &mut CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<()> {
        let grad = values(s2, l2)?;
        let moment = values_mut(s1, l1)?;
        for (m, g) in moment.iter_mut().zip(grad) {
            let g = if self.square { g * g } else { *g };
            let next = self.beta * *m + (1.0 - self.beta) * g;
            // A moment whose gradient stays 0 (a dead ReLU, an action not sampled) decays
            // into subnormal floats, which x86 computes far slower: flush them to 0.
            *m = if next.abs() < f32::MIN_POSITIVE {
                0.0
            } else {
                next
            };
        }
        Ok(())
    }
}

/// θ ← θ − lr_t·m / (√v + ε), lr_t carrying the bias corrections.
struct Update {
    lr: f32,
    eps: f32,
}

impl InplaceOp3 for Update {
    fn name(&self) -> &'static str {
        "adam-update"
    }

    fn cpu_fwd(
        &self,
        s1: &mut CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<()> {
        let (m, v) = (values(s2, l2)?, values(s3, l3)?);
        let theta = values_mut(s1, l1)?;
        for ((p, m), v) in theta.iter_mut().zip(m).zip(v) {
            *p -= self.lr * m / (v.sqrt() + self.eps);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn two_steps_by_hand() {
        let dev = &Device::Cpu;
        let var = Var::from_tensor(&Tensor::new(&[1.0f32, -2.0], dev).unwrap()).unwrap();
        let mut adam = Adam::new(vec![var.clone()]).unwrap();
        let c = AdamConfig {
            lr: 1e-3,
            beta1: DEFAULT_BETA1,
            beta2: DEFAULT_BETA2,
            eps: DEFAULT_EPS,
        };
        let g = [0.5f32, -1.0];
        adam.step_flat(&[g.to_vec()], &c).unwrap();
        adam.step_flat(&[g.to_vec()], &c).unwrap();
        // Reference: the textbook recurrences in f64.
        let (b1, b2, lr, eps) = (c.beta1, c.beta2, c.lr, c.eps);
        for (i, (p0, g)) in [1.0f64, -2.0].iter().zip(g).enumerate() {
            let (mut p, mut m, mut v, g) = (*p0, 0.0, 0.0, f64::from(g));
            for t in 1..=2 {
                m = b1 * m + (1.0 - b1) * g;
                v = b2 * v + (1.0 - b2) * g * g;
                let lr_t = lr * (1.0 - b2.powi(t)).sqrt() / (1.0 - b1.powi(t));
                p -= lr_t * m / (v.sqrt() + eps);
            }
            let got = f64::from(var.as_tensor().to_vec1::<f32>().unwrap()[i]);
            assert!((got - p).abs() < 1e-6, "param {i}: {got} vs {p}");
        }
        assert_eq!(adam.step, 2);
    }
}
