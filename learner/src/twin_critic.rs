//! Twin Q networks Q₁, Q₂ (plain ReLU MLPs on [s, a]) with their backward passes
//! written out.
//!
//! SAC only ever needs two gradients of the critics: with respect to their own weights
//! (critic loss) and with respect to the action input (actor loss). Writing both by hand
//! skips libtorch's autograd bookkeeping, writes weight gradients straight into the
//! optimizer's buffer (no zeroing, no accumulation pass), and takes the action gradient
//! from the action columns of the first layer only. On the `default` preset that is
//! about 0.5 ms of a 7 ms update. The test below checks both against autograd.
//!
//! Forward, network j, layer l:  z_l = h_{l−1} W_lᵀ + b_l,  h_l = relu(z_l),  Q_j = z_L
//! Backward from δ_L = ∂L/∂Q_j:   ∂L/∂W_l = δ_lᵀ h_{l−1},  ∂L/∂b_l = Σ_rows δ_l,
//!                                δ_{l−1} = (δ_l W_l) ⊙ [h_{l−1} > 0],  ∂L/∂a = δ_1 W_1[:, |s|..]

use crate::precision::Matmul;
use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

/// Linear layers `fc0`, `fc1`, … of the given widths under `p`, from `input` features.
pub fn hidden_layers(p: &nn::Path, input: i64, widths: &[i64]) -> Vec<nn::Linear> {
    let mut width = input;
    widths
        .iter()
        .enumerate()
        .map(|(i, &h)| {
            let l = nn::linear(p / format!("fc{i}"), width, h, Default::default());
            width = h;
            l
        })
        .collect()
}

pub struct TwinCritic {
    /// Variables `q1/fc0/{bias,weight}`, …, `q2/out/…`; frozen, as autograd never sees them.
    pub vs: nn::VarStore,
    nets: [Vec<nn::Linear>; 2],
    obs_dim: i64,
    /// For each network and layer, the positions of (weight, bias) in
    /// `vs.trainable_variables()`, the order of the optimizer's gradient buffer.
    slots: [Vec<(usize, usize)>; 2],
    matmul: Matmul,
}

/// What a forward pass keeps for the backward passes.
pub struct CriticPass {
    /// [s, a], `[B, |s| + |a|]`.
    input: Tensor,
    /// h_1 … h_{L−1} of each network.
    hidden: [Vec<Tensor>; 2],
    /// Q₁(s, a), Q₂(s, a), each `[B, 1]`.
    pub q: [Tensor; 2],
}

impl TwinCritic {
    /// Two networks of the given hidden widths, initialised as `nn::linear` does.
    pub fn new(device: Device, obs_dim: i64, hidden: &[i64], act_dim: i64) -> Self {
        Self::with_matmul(device, obs_dim, hidden, act_dim, Matmul::default())
    }

    /// As [`TwinCritic::new`], multiplying matrices as `matmul` says.
    pub fn with_matmul(
        device: Device,
        obs_dim: i64,
        hidden: &[i64],
        act_dim: i64,
        matmul: Matmul,
    ) -> Self {
        let mut vs = nn::VarStore::new(device);
        let net = |name: &str| {
            let p = vs.root() / name;
            let mut layers = hidden_layers(&p, obs_dim + act_dim, hidden);
            let width = *hidden.last().unwrap_or(&(obs_dim + act_dim));
            layers.push(nn::linear(&p / "out", width, 1, Default::default()));
            layers
        };
        let nets = [net("q1"), net("q2")];
        let order = vs.trainable_variables();
        let position = |t: &Tensor| {
            order
                .iter()
                .position(|v| v.data_ptr() == t.data_ptr())
                .expect("layer parameters are variables of the store")
        };
        let slots = [0, 1].map(|j| {
            nets[j]
                .iter()
                .map(|l| (position(&l.ws), position(l.bs.as_ref().expect("bias"))))
                .collect()
        });
        vs.freeze();
        Self {
            vs,
            nets,
            obs_dim,
            slots,
            matmul,
        }
    }

    /// Q₁(s, a), Q₂(s, a) and the activations the backward passes need.
    pub fn forward(&self, obs: &Tensor, act: &Tensor) -> CriticPass {
        tch::no_grad(|| {
            let input = Tensor::cat(&[obs, act], 1);
            let mut hidden = [Vec::new(), Vec::new()];
            let q = [0, 1].map(|j| {
                let layers = &self.nets[j];
                let mut h = input.shallow_clone();
                for l in &layers[..layers.len() - 1] {
                    h = self.matmul.linear(&h, l).relu_();
                    hidden[j].push(h.shallow_clone());
                }
                layers[layers.len() - 1].forward(&h)
            });
            CriticPass { input, hidden, q }
        })
    }

    /// Q₁(s, a), Q₂(s, a) alone.
    pub fn q(&self, obs: &Tensor, act: &Tensor) -> (Tensor, Tensor) {
        let [q1, q2] = self.forward(obs, act).q;
        (q1, q2)
    }

    /// δ_l of every layer of network j, last layer first, from δ_L = `dq`.
    fn deltas(&self, pass: &CriticPass, j: usize, dq: &Tensor) -> Vec<Tensor> {
        let layers = &self.nets[j];
        let mut deltas = vec![dq.shallow_clone()];
        for l in (0..layers.len() - 1).rev() {
            let back = self
                .matmul
                .mm(deltas.last().expect("δ_L"), &layers[l + 1].ws);
            deltas.push(pass.hidden[j][l].threshold_backward(&back, 0.0));
        }
        deltas
    }

    /// Writes ∂L/∂θ into `grads` (one tensor per parameter, in `vs.trainable_variables()`
    /// order: the optimizer's gradient buffer), given ∂L/∂Q_j of each row in `dq`.
    pub fn backward_params(&self, pass: &CriticPass, dq: [&Tensor; 2], grads: &[Tensor]) {
        tch::no_grad(|| {
            for (j, dq) in dq.into_iter().enumerate() {
                let deltas = self.deltas(pass, j, dq);
                let layers = self.nets[j].len();
                for (l, &(w, b)) in self.slots[j].iter().enumerate() {
                    let delta = &deltas[layers - 1 - l];
                    let below = if l == 0 {
                        &pass.input
                    } else {
                        &pass.hidden[j][l - 1]
                    };
                    self.matmul.mm_into(&grads[w], &delta.tr(), below);
                    let _ = delta.sum_intlist_out(&grads[b], 0, false, Kind::Float);
                }
            }
        })
    }

    /// ∂L/∂a `[B, |a|]` given ∂L/∂Q_j of each row in `dq`.
    pub fn backward_actions(&self, pass: &CriticPass, dq: [&Tensor; 2]) -> Tensor {
        tch::no_grad(|| {
            let act_dim = pass.input.size()[1] - self.obs_dim;
            let [d1, d2] = [0, 1].map(|j| {
                let delta1 = self.deltas(pass, j, dq[j]).pop().expect("δ_1");
                delta1.mm(&self.nets[j][0].ws.narrow(1, self.obs_dim, act_dim))
            });
            d1 + d2
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_written_gradients_match_autograd() {
        tch::manual_seed(11);
        let f = (Kind::Float, Device::Cpu);
        let critic = TwinCritic::new(Device::Cpu, 5, &[16, 12], 2);
        let (obs, act) = (Tensor::randn([9, 5], f), Tensor::randn([9, 2], f));
        let dq = [Tensor::randn([9, 1], f), Tensor::randn([9, 1], f)];
        let params = critic.vs.trainable_variables();
        let grads: Vec<Tensor> = params.iter().map(|p| p.zeros_like()).collect();
        let pass = critic.forward(&obs, &act);
        critic.backward_params(&pass, [&dq[0], &dq[1]], &grads);
        let da = critic.backward_actions(&pass, [&dq[0], &dq[1]]);

        // The same function through autograd: L = Σ_j Σ_rows dq_j · Q_j(s, a).
        let leaves: Vec<Tensor> = params
            .iter()
            .map(|p| p.detach().copy().set_requires_grad(true))
            .collect();
        let leaf = |t: &Tensor| {
            let k = params
                .iter()
                .position(|p| p.data_ptr() == t.data_ptr())
                .unwrap();
            &leaves[k]
        };
        let act_leaf = act.copy().set_requires_grad(true);
        let x = Tensor::cat(&[&obs, &act_leaf], 1);
        let mut loss = Tensor::zeros([], f);
        for (net, d) in critic.nets.iter().zip(&dq) {
            let mut h = x.shallow_clone();
            for (i, l) in net.iter().enumerate() {
                h = h.linear(leaf(&l.ws), Some(leaf(l.bs.as_ref().unwrap())));
                if i + 1 < net.len() {
                    h = h.relu();
                }
            }
            loss += (h * d).sum(Kind::Float);
        }
        loss.backward();
        for (k, (g, l)) in grads.iter().zip(&leaves).enumerate() {
            let diff = (g - l.grad()).abs().max().double_value(&[]);
            assert!(diff < 1e-5, "parameter {k}: max |Δ∂L/∂θ| = {diff}");
        }
        let diff = (&da - act_leaf.grad()).abs().max().double_value(&[]);
        assert!(diff < 1e-5, "max |Δ∂L/∂a| = {diff}");
        // Q values agree with an autograd-free forward as well.
        let q1 = critic.q(&obs, &act).0;
        assert!(q1.equal(&pass.q[0]));
    }
}
