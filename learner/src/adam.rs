//! Adam (Kingma & Ba 2015) over a list of tensors, with its moments kept in the open so
//! checkpoints can save and restore them exactly (tch's optimizer keeps them hidden).
//!
//! m ← β₁m + (1−β₁)g;  v ← β₂v + (1−β₂)g²;  θ ← θ − lr·m̂/(√v̂ + ε),
//! m̂ = m/(1−β₁ᵗ), v̂ = v/(1−β₂ᵗ).

use tch::Tensor;

pub struct Adam {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    params: Vec<Tensor>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    /// Steps taken (t).
    pub step: u64,
}

impl Adam {
    /// PyTorch's defaults: β = (0.9, 0.999), ε = 1e-8.
    pub fn new(params: Vec<Tensor>, lr: f64) -> Self {
        let m = params.iter().map(|p| p.zeros_like()).collect();
        let v = params.iter().map(|p| p.zeros_like()).collect();
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            params,
            m,
            v,
            step: 0,
        }
    }

    pub fn zero_grad(&mut self) {
        for p in &mut self.params {
            let mut g = p.grad();
            if g.defined() {
                let _ = g.detach_();
                let _ = g.zero_();
            }
        }
    }

    /// One update from the gradients the last backward pass left on the parameters.
    pub fn step(&mut self) {
        self.step += 1;
        let t = self.step as i32;
        let bc1 = 1.0 - self.beta1.powi(t);
        let bc2 = 1.0 - self.beta2.powi(t);
        let step_size = self.lr / bc1;
        tch::no_grad(|| {
            for ((p, m), v) in self.params.iter_mut().zip(&mut self.m).zip(&mut self.v) {
                let g = p.grad();
                if !g.defined() {
                    continue;
                }
                let _ = m.lerp_(&g, 1.0 - self.beta1);
                let _ = v.lerp_(&g.square(), 1.0 - self.beta2);
                // θ += m / d with d = −(√v/√bc2 + ε)/step_size: the same update in two
                // in-place ops on one temporary instead of four temporaries.
                let mut d = v.sqrt();
                let _ = d.g_mul_scalar_(-1.0 / (step_size * bc2.sqrt()));
                let _ = d.g_add_scalar_(-self.eps / step_size);
                let _ = p.addcdiv_(m, &d);
            }
        });
    }

    /// (first moments, second moments), in parameter order.
    pub fn moments(&self) -> (&[Tensor], &[Tensor]) {
        (&self.m, &self.v)
    }

    /// Restores moments and step count saved from an optimizer over the same shapes.
    pub fn restore(&mut self, m: &[Tensor], v: &[Tensor], step: u64) -> Result<(), String> {
        if m.len() != self.m.len() || v.len() != self.v.len() {
            return Err(format!(
                "optimizer state has {} tensors, this optimizer {}",
                m.len(),
                self.m.len()
            ));
        }
        tch::no_grad(|| {
            for (dst, src) in self.m.iter_mut().zip(m).chain(self.v.iter_mut().zip(v)) {
                if dst.size() != src.size() {
                    return Err(format!("moment shape {:?} vs {:?}", src.size(), dst.size()));
                }
                dst.copy_(src);
            }
            Ok(())
        })?;
        self.step = step;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Kind, nn::OptimizerConfig};

    #[test]
    fn matches_torch_adam_step_for_step() {
        // Minimise ‖Wx − y‖² with ours and with libtorch's Adam from the same start.
        let vs_a = tch::nn::VarStore::new(tch::Device::Cpu);
        let vs_b = tch::nn::VarStore::new(tch::Device::Cpu);
        tch::manual_seed(3);
        let wa = vs_a.root().randn("w", &[4, 3], 0.0, 1.0);
        let wb = vs_b.root().zeros("w", &[4, 3]);
        tch::no_grad(|| wb.shallow_clone().copy_(&wa));
        let x = Tensor::randn([3, 8], (Kind::Float, tch::Device::Cpu));
        let y = Tensor::randn([4, 8], (Kind::Float, tch::Device::Cpu));
        let mut ours = Adam::new(vs_a.trainable_variables(), 0.01);
        let mut theirs = tch::nn::Adam::default().build(&vs_b, 0.01).unwrap();
        for _ in 0..50 {
            ours.zero_grad();
            let la = (wa.matmul(&x) - &y).square().mean(Kind::Float);
            la.backward();
            ours.step();
            let lb = (wb.matmul(&x) - &y).square().mean(Kind::Float);
            theirs.backward_step(&lb);
        }
        let diff = (&wa - &wb).abs().max().double_value(&[]);
        assert!(diff < 1e-5, "max |Δw| = {diff}");
        assert_eq!(ours.step, 50);
    }
}
