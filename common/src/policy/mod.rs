//! The SAC actor in pure Rust, for actors and evaluators that must not link libtorch:
//! an MLP (ReLU hidden layers) with two heads, mean μ(s) and log σ(s) clamped to
//! [−5, 2], acting through a tanh squash:
//!
//! deterministic a = tanh(μ(s)); sampled a = tanh(μ(s) + σ(s)·ε), ε ~ N(0, I).
//!
//! Layers are applied to a whole batch of observations at once with one GEMM each
//! (`matrixmultiply`), so an actor stepping N envs pays one pass per layer, not N.
//! Weights travel as a [`PolicyWeights`] message ([`crate::wire::policy_weights`]); a
//! learner checkpoint becomes one through [`checkpoint`], and an ONNX model through
//! [`onnx`].

pub mod checkpoint;
pub mod onnx;
mod onnx_proto;

use crate::sim::gaussian::StandardNormal32;
use rand::RngCore;

/// log σ is clamped to this range (as in the learner).
pub const LOG_STD_MIN: f32 = -5.0;
pub const LOG_STD_MAX: f32 = 2.0;

/// One fully connected layer, stored as torch's `Linear` stores it: `weight` is
/// `[outputs][inputs]` row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    pub inputs: usize,
    pub outputs: usize,
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

impl Dense {
    /// y = x·Wᵀ + b for a batch `x` of `n` rows (`n × inputs`), into `y` (`n × outputs`).
    fn forward(&self, x: &[f32], n: usize, y: &mut Vec<f32>) {
        // The unsafe product below reads x and W by these strides: a short input would be
        // read out of bounds, so it is checked in release builds too (W's and b's lengths
        // are checked once, when `Policy::new` validates the weights).
        assert_eq!(x.len(), n * self.inputs, "input batch shape");
        y.clear();
        y.resize(n * self.outputs, 0.0);
        for row in y.chunks_exact_mut(self.outputs) {
            row.copy_from_slice(&self.bias);
        }
        // SAFETY: the strides describe x (n × inputs, row-major), Wᵀ (inputs × outputs,
        // read from W's row-major storage) and y (n × outputs, row-major), all in bounds.
        unsafe {
            matrixmultiply::sgemm(
                n,
                self.inputs,
                self.outputs,
                1.0,
                x.as_ptr(),
                self.inputs as isize,
                1,
                self.weight.as_ptr(),
                1,
                self.inputs as isize,
                1.0,
                y.as_mut_ptr(),
                self.outputs as isize,
                1,
            );
        }
    }
}

/// The actor's parameters and the policy version they belong to.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyWeights {
    /// Which learner process sent them: it rises with every (re)start, so a resumed
    /// learner's weights win over what the previous one sent even though its version
    /// count restarts from the checkpoint's (see [`PolicyWeights::supersedes`]).
    pub incarnation: u64,
    pub version: u64,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub hidden: Vec<Dense>,
    pub mean: Dense,
    pub log_std: Dense,
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PolicyError {
    #[error("weights message: {0}")]
    Malformed(String),
    #[error("layer {layer}: {detail}")]
    Shape { layer: String, detail: String },
}

impl PolicyWeights {
    /// Whether these weights should replace ones of `(incarnation, version)`: a newer
    /// learner incarnation always wins, within one the version must not go back.
    pub fn supersedes(&self, incarnation: u64, version: u64) -> bool {
        (self.incarnation, self.version) >= (incarnation, version)
    }

    /// Checks that the layers chain: obs → hidden… → (mean, log σ) of `act_dim`.
    pub fn validate(&self) -> Result<(), PolicyError> {
        let shape = |layer: &str, detail: String| PolicyError::Shape {
            layer: layer.into(),
            detail,
        };
        let mut width = self.obs_dim;
        for (i, l) in self.hidden.iter().enumerate() {
            if l.inputs != width {
                return Err(shape(
                    &format!("hidden {i}"),
                    format!("takes {} inputs, gets {width}", l.inputs),
                ));
            }
            width = l.outputs;
        }
        for (name, head) in [("mean", &self.mean), ("log_std", &self.log_std)] {
            if head.inputs != width || head.outputs != self.act_dim {
                return Err(shape(
                    name,
                    format!(
                        "is {}→{}, expected {width}→{}",
                        head.inputs, head.outputs, self.act_dim
                    ),
                ));
            }
        }
        for (i, l) in self
            .hidden
            .iter()
            .chain([&self.mean, &self.log_std])
            .enumerate()
        {
            if l.weight.len() != l.inputs * l.outputs || l.bias.len() != l.outputs {
                return Err(shape(
                    &format!("#{i}"),
                    "parameter count does not match its shape".into(),
                ));
            }
            if l.weight.iter().chain(&l.bias).any(|x| !x.is_finite()) {
                return Err(shape(&format!("#{i}"), "holds NaN or ∞".into()));
            }
        }
        Ok(())
    }
}

/// Reusable buffers for batched inference.
#[derive(Debug, Default, Clone)]
pub struct PolicyScratch {
    a: Vec<f32>,
    b: Vec<f32>,
    mean: Vec<f32>,
    log_std: Vec<f32>,
}

impl PolicyScratch {
    /// μ(s) of the last [`Policy::heads`] call (`n × act_dim`).
    pub fn mean(&self) -> &[f32] {
        &self.mean
    }
    /// Clamped log σ(s) of the last [`Policy::heads`] call.
    pub fn log_std(&self) -> &[f32] {
        &self.log_std
    }
}

/// The actor network, ready to act.
#[derive(Debug, Clone)]
pub struct Policy {
    weights: PolicyWeights,
    normal: StandardNormal32,
}

impl Policy {
    pub fn new(weights: PolicyWeights) -> Result<Self, PolicyError> {
        weights.validate()?;
        Ok(Self {
            weights,
            normal: StandardNormal32::default(),
        })
    }

    pub fn weights(&self) -> &PolicyWeights {
        &self.weights
    }
    pub fn incarnation(&self) -> u64 {
        self.weights.incarnation
    }
    pub fn version(&self) -> u64 {
        self.weights.version
    }
    pub fn obs_dim(&self) -> usize {
        self.weights.obs_dim
    }
    pub fn act_dim(&self) -> usize {
        self.weights.act_dim
    }

    /// μ(s) and clamped log σ(s) for `n` observations (`obs` is `n` rows of equal width
    /// at least `obs_dim`: the network reads each row's first `obs_dim`, so rows stored
    /// [`crate::OBS_DIM`] wide feed a narrower layout's policy as they are); the results
    /// stay in `scratch.mean` / `scratch.log_std` (`n × act_dim` each).
    pub fn heads(&self, obs: &[f32], n: usize, scratch: &mut PolicyScratch) {
        let dim = self.weights.obs_dim;
        let width = obs.len().checked_div(n).unwrap_or(dim);
        assert!(
            width >= dim && obs.len() == n * width,
            "observation batch shape: {} values for {n} rows of at least {dim}",
            obs.len()
        );
        let PolicyScratch {
            a,
            b,
            mean,
            log_std,
        } = scratch;
        a.clear();
        if width == dim {
            a.extend_from_slice(obs);
        } else {
            for row in obs.chunks_exact(width) {
                a.extend_from_slice(&row[..dim]);
            }
        }
        for layer in &self.weights.hidden {
            layer.forward(a, n, b);
            for x in b.iter_mut() {
                *x = x.max(0.0); // ReLU
            }
            std::mem::swap(a, b);
        }
        self.weights.mean.forward(a, n, mean);
        self.weights.log_std.forward(a, n, log_std);
        for x in log_std.iter_mut() {
            *x = x.clamp(LOG_STD_MIN, LOG_STD_MAX);
        }
    }

    /// Deterministic actions tanh(μ(s)) into `actions` (`n × act_dim`).
    pub fn mean_actions(
        &self,
        obs: &[f32],
        n: usize,
        scratch: &mut PolicyScratch,
        actions: &mut [f32],
    ) {
        self.heads(obs, n, scratch);
        for (a, m) in actions.iter_mut().zip(&scratch.mean) {
            *a = m.tanh();
        }
    }

    /// Sampled actions tanh(μ(s) + σ(s)·ε) with ε drawn from `rng`, into `actions`.
    pub fn sample_actions<R: RngCore>(
        &self,
        obs: &[f32],
        n: usize,
        rng: &mut R,
        scratch: &mut PolicyScratch,
        actions: &mut [f32],
    ) {
        self.heads(obs, n, scratch);
        for ((a, m), ls) in actions.iter_mut().zip(&scratch.mean).zip(&scratch.log_std) {
            let eps = self.normal.sample(rng);
            *a = (m + ls.exp() * eps).tanh();
        }
    }

    /// Sampled actions for given noise ε (`n × act_dim`), for tests against the learner.
    pub fn actions_with_noise(
        &self,
        obs: &[f32],
        n: usize,
        eps: &[f32],
        scratch: &mut PolicyScratch,
        actions: &mut [f32],
    ) {
        self.heads(obs, n, scratch);
        for (((a, m), ls), e) in actions
            .iter_mut()
            .zip(&scratch.mean)
            .zip(&scratch.log_std)
            .zip(eps)
        {
            *a = (m + ls.exp() * e).tanh();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn dense(inputs: usize, outputs: usize, seed: f32) -> Dense {
        Dense {
            inputs,
            outputs,
            weight: (0..inputs * outputs)
                .map(|i| ((i as f32 * 0.37 + seed).sin()) * 0.3)
                .collect(),
            bias: (0..outputs)
                .map(|i| (i as f32 + seed).cos() * 0.1)
                .collect(),
        }
    }

    fn weights() -> PolicyWeights {
        PolicyWeights {
            incarnation: 0,
            version: 9,
            obs_dim: 5,
            act_dim: 2,
            hidden: vec![dense(5, 7, 0.1), dense(7, 6, 0.2)],
            mean: dense(6, 2, 0.3),
            log_std: dense(6, 2, 0.4),
        }
    }

    /// The same network written as plain loops, one observation at a time.
    fn naive(w: &PolicyWeights, x: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let lin = |l: &Dense, x: &[f32]| -> Vec<f32> {
            (0..l.outputs)
                .map(|o| {
                    l.bias[o]
                        + (0..l.inputs)
                            .map(|i| l.weight[o * l.inputs + i] * x[i])
                            .sum::<f32>()
                })
                .collect()
        };
        let mut h = x.to_vec();
        for l in &w.hidden {
            h = lin(l, &h).into_iter().map(|v| v.max(0.0)).collect();
        }
        let ls = lin(&w.log_std, &h)
            .into_iter()
            .map(|v| v.clamp(LOG_STD_MIN, LOG_STD_MAX))
            .collect();
        (lin(&w.mean, &h), ls)
    }

    #[test]
    fn batched_gemm_matches_per_row_loops() {
        let p = Policy::new(weights()).unwrap();
        let n = 13;
        let obs: Vec<f32> = (0..n * 5).map(|i| (i as f32 * 0.71).sin() * 3.0).collect();
        let mut s = PolicyScratch::default();
        p.heads(&obs, n, &mut s);
        for r in 0..n {
            let (m, ls) = naive(p.weights(), &obs[r * 5..r * 5 + 5]);
            for k in 0..2 {
                assert!((s.mean[r * 2 + k] - m[k]).abs() < 1e-5);
                assert!((s.log_std[r * 2 + k] - ls[k]).abs() < 1e-5);
            }
        }
        let mut acts = vec![0.0; n * 2];
        p.mean_actions(&obs, n, &mut s, &mut acts);
        assert!(acts.iter().all(|a| a.abs() < 1.0));
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        let mut sampled = vec![0.0; n * 2];
        p.sample_actions(&obs, n, &mut rng, &mut s, &mut sampled);
        assert_ne!(sampled, acts);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        let mut again = vec![0.0; n * 2];
        p.sample_actions(&obs, n, &mut rng, &mut s, &mut again);
        assert_eq!(sampled, again, "same seed, same actions");
    }

    #[test]
    fn wider_rows_feed_their_first_obs_dim_values() {
        let p = Policy::new(weights()).unwrap();
        let n = 4;
        let obs: Vec<f32> = (0..n * 5).map(|i| (i as f32 * 0.37).cos()).collect();
        // The same rows stored 7 wide, the two extra values large enough to show if read.
        let wide: Vec<f32> = obs
            .chunks_exact(5)
            .flat_map(|r| r.iter().copied().chain([50.0, -50.0]))
            .collect();
        let (mut s, mut w) = (PolicyScratch::default(), PolicyScratch::default());
        p.heads(&obs, n, &mut s);
        p.heads(&wide, n, &mut w);
        assert_eq!(s.mean, w.mean);
        assert_eq!(s.log_std, w.log_std);
        let narrow =
            std::panic::catch_unwind(|| p.heads(&obs[..n * 4], n, &mut PolicyScratch::default()));
        assert!(narrow.is_err(), "rows narrower than obs_dim are refused");
    }

    #[test]
    fn weights_round_trip_and_refusals() {
        let w = weights();
        let b = w.to_bytes();
        assert_eq!(PolicyWeights::from_bytes(&b).unwrap(), w);
        assert!(PolicyWeights::from_bytes(&b[..b.len() - 4]).is_err());
        let mut bad = b.clone();
        bad[0] = b'X';
        assert!(PolicyWeights::from_bytes(&bad).is_err());
        let mut nan = w.clone();
        nan.mean.weight[0] = f32::NAN;
        assert!(PolicyWeights::from_bytes(&nan.to_bytes()).is_err());
        let mut wrong = w.clone();
        wrong.mean.inputs = 7;
        assert!(matches!(wrong.validate(), Err(PolicyError::Shape { .. })));
        // The incarnation travels, and a newer one wins over a higher version.
        let restarted = PolicyWeights {
            incarnation: 9,
            version: 1,
            ..w.clone()
        };
        let back = PolicyWeights::from_bytes(&restarted.to_bytes()).unwrap();
        assert_eq!(back.incarnation, 9);
        assert!(back.supersedes(8, 5_000));
        assert!(!w.supersedes(w.incarnation, w.version + 1));
        assert!(w.supersedes(w.incarnation, w.version));
    }
}
