//! Adam (Kingma & Ba 2015) over a list of tensors, with its moments kept in the open so
//! checkpoints can save and restore them exactly (tch's optimizer keeps them hidden).
//!
//! m ← β₁m + (1−β₁)g;  v ← β₂v + (1−β₂)g²;  θ ← θ − lr·m̂/(√v̂ + ε),
//! m̂ = m/(1−β₁ᵗ), v̂ = v/(1−β₂ᵗ).
//!
//! The parameters, their gradients and both moments each live in one flat buffer per
//! optimizer, the parameters and gradients as views into it, so a step is one pass
//! ([`fused::adam`]) whatever the number of layers (libtorch's per-op dispatch, not
//! arithmetic, was most of a small network's optimizer time).

use crate::fused;
use tch::Tensor;

/// Moves `params` into one new contiguous buffer, each parameter becoming a view of it
/// (values kept), and returns the buffer. In-place ops on the buffer update them all.
pub fn pack(params: &mut [Tensor]) -> Tensor {
    let total: i64 = params.iter().map(|p| p.numel() as i64).sum();
    let first = params.first().expect("at least one parameter");
    let flat = Tensor::zeros([total], (first.kind(), first.device()));
    let slots = views(&flat, params);
    tch::no_grad(|| {
        for (p, mut view) in params.iter_mut().zip(slots) {
            view.copy_(p);
            // `param.data = view`: the leaf keeps its autograd identity, its storage
            // becomes the buffer's.
            p.set_data(&view);
        }
    });
    flat
}

/// Views of `flat` shaped like `like`, in order.
fn views(flat: &Tensor, like: &[Tensor]) -> Vec<Tensor> {
    let mut offset = 0;
    like.iter()
        .map(|p| {
            let n = p.numel() as i64;
            let v = flat.narrow(0, offset, n).view(p.size().as_slice());
            offset += n;
            v
        })
        .collect()
}

pub struct Adam {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    params: Vec<Tensor>,
    /// Every parameter, concatenated; `params` are views of it.
    flat: Tensor,
    /// Every gradient, concatenated. Either autograd accumulates into it (the parameters'
    /// gradients become views of it once the first backward pass has made them all) or
    /// the caller writes it through [`Adam::gradient_buffer`].
    flat_grad: Tensor,
    grad_views: Vec<Tensor>,
    /// Whether the parameters' autograd gradients live in `flat_grad`.
    bound: bool,
    m: Tensor,
    v: Tensor,
    m_views: Vec<Tensor>,
    v_views: Vec<Tensor>,
    /// Steps taken (t).
    pub step: u64,
}

impl Adam {
    /// PyTorch's defaults: β = (0.9, 0.999), ε = 1e-8. Packs `params` (see [`pack`]).
    pub fn new(mut params: Vec<Tensor>, lr: f64) -> Self {
        let flat = pack(&mut params);
        let m = flat.zeros_like();
        let v = flat.zeros_like();
        let m_views = views(&m, &params);
        let v_views = views(&v, &params);
        let flat_grad = flat.zeros_like();
        let grad_views = views(&flat_grad, &params);
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            params,
            flat,
            flat_grad,
            grad_views,
            bound: false,
            m,
            v,
            m_views,
            v_views,
            step: 0,
        }
    }

    /// All parameters in one buffer, in the order they were given.
    pub fn flat_params(&self) -> &Tensor {
        &self.flat
    }

    /// The gradient buffer as one tensor per parameter, for callers that compute
    /// gradients themselves and then call [`Adam::step_from_buffer`].
    pub fn gradient_buffer(&self) -> &[Tensor] {
        &self.grad_views
    }

    pub fn zero_grad(&mut self) {
        if self.bound {
            let _ = self.flat_grad.zero_();
            return;
        }
        for p in &mut self.params {
            p.zero_grad();
        }
    }

    /// Gives every parameter's autograd gradient a home in the buffer, once all exist.
    fn bind_grads(&mut self) {
        let grads: Vec<Tensor> = self.params.iter().map(|p| p.grad()).collect();
        if grads.iter().any(|g| !g.defined()) {
            return;
        }
        tch::no_grad(|| {
            for (mut g, view) in grads.into_iter().zip(&mut self.grad_views) {
                view.copy_(&g);
                g.set_data(view);
            }
        });
        self.bound = true;
    }

    /// One update from the gradients the last backward pass left on the parameters.
    pub fn step(&mut self) {
        if !self.bound {
            self.bind_grads();
        }
        if self.bound {
            return self.step_from_buffer();
        }
        // Until every parameter has had a gradient, step the ones that have (as PyTorch
        // skips parameters whose gradient is None).
        self.step += 1;
        let c = self.coefficients();
        tch::no_grad(|| {
            for ((p, m), v) in self.params.iter().zip(&self.m_views).zip(&self.v_views) {
                let g = p.grad();
                if g.defined() {
                    fused::adam(p, &g, m, v, c);
                }
            }
        });
    }

    /// One update from the gradient buffer as it stands.
    pub fn step_from_buffer(&mut self) {
        self.step += 1;
        let c = self.coefficients();
        tch::no_grad(|| fused::adam(&self.flat, &self.flat_grad, &self.m, &self.v, c));
    }

    /// Step t's coefficients (after `step` was incremented).
    fn coefficients(&self) -> fused::AdamStep {
        let t = self.step as i32;
        let bc1 = 1.0 - self.beta1.powi(t);
        let bc2 = 1.0 - self.beta2.powi(t);
        fused::AdamStep {
            one_minus_beta1: 1.0 - self.beta1,
            one_minus_beta2: 1.0 - self.beta2,
            step_size: self.lr / bc1,
            bc2_sqrt: bc2.sqrt(),
            eps: self.eps,
        }
    }

    /// One update from a gradient given in full (all parameters, flattened, in order)
    /// instead of one left by backward. An optimizer is driven either this way or by
    /// backward passes, not both.
    pub fn step_with_gradient(&mut self, grad: &Tensor) {
        tch::no_grad(|| self.flat_grad.copy_(grad));
        self.step_from_buffer();
    }

    /// (first moments, second moments), in parameter order.
    pub fn moments(&self) -> (&[Tensor], &[Tensor]) {
        (&self.m_views, &self.v_views)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Kind, nn::OptimizerConfig};

    #[test]
    fn matches_torch_adam_step_for_step() {
        // Minimise ‖Wx + c − y‖² with ours and with libtorch's Adam from the same start.
        let vs_a = tch::nn::VarStore::new(tch::Device::Cpu);
        let vs_b = tch::nn::VarStore::new(tch::Device::Cpu);
        tch::manual_seed(3);
        let wa = vs_a.root().randn("w", &[4, 3], 0.0, 1.0);
        let ca = vs_a.root().randn("c", &[4, 1], 0.0, 1.0);
        let wb = vs_b.root().zeros("w", &[4, 3]);
        let cb = vs_b.root().zeros("c", &[4, 1]);
        tch::no_grad(|| {
            wb.shallow_clone().copy_(&wa);
            cb.shallow_clone().copy_(&ca);
        });
        let x = Tensor::randn([3, 8], (Kind::Float, tch::Device::Cpu));
        let y = Tensor::randn([4, 8], (Kind::Float, tch::Device::Cpu));
        let mut ours = Adam::new(vs_a.trainable_variables(), 0.01);
        let mut theirs = tch::nn::Adam::default().build(&vs_b, 0.01).unwrap();
        for _ in 0..50 {
            ours.zero_grad();
            let la = (wa.matmul(&x) + &ca - &y).square().mean(Kind::Float);
            la.backward();
            ours.step();
            let lb = (wb.matmul(&x) + &cb - &y).square().mean(Kind::Float);
            theirs.backward_step(&lb);
        }
        let diff =
            (&wa - &wb).abs().max().double_value(&[]) + (&ca - &cb).abs().max().double_value(&[]);
        assert!(diff < 1e-5, "max |Δθ| = {diff}");
        assert_eq!(ours.step, 50);
        // The parameters and their gradients really live in the flat buffers.
        let packed = Tensor::cat(&[wa.flatten(0, -1), ca.flatten(0, -1)], 0);
        assert!(ours.flat_params().equal(&packed));
        assert!(ours.bound);
        assert_eq!(
            ca.grad().data_ptr(),
            ours.flat_grad.narrow(0, 12, 4).data_ptr()
        );
    }
}
