//! An exported ONNX policy (`deadend-eval onnx`, [`deadend_common::policy::onnx`]) run
//! by tract, a reader nobody here wrote: the evaluator scores what a robot would run,
//! and `deadend-eval onnx` checks an export against the Rust policy with it.

use super::{Method, Sensing};
use deadend_common::policy::onnx::{ModelCard, OnnxError, describe};
use deadend_common::sim::observation::Variant;
use deadend_common::world::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tract_onnx::prelude::*;

/// Whether this build runs ONNX models (the `onnx` feature; `onnx_absent.rs` without it).
pub const BUILT: bool = true;

/// Why an ONNX file could not become a policy.
#[derive(Debug, thiserror::Error)]
pub enum OnnxLoadError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Card { path: PathBuf, source: OnnxError },
    #[error("{path}: tract cannot run it: {detail}")]
    Tract { path: PathBuf, detail: String },
}

/// An ONNX model read and checked: its card, its bytes, the layout it is fed, and
/// tract's plan for one observation at a time (what a policy runs).
#[derive(Debug, Clone)]
pub struct OnnxModel {
    pub path: PathBuf,
    pub card: ModelCard,
    pub observation: Variant,
    bytes: Arc<Vec<u8>>,
    single: OnnxPlan,
}

impl OnnxModel {
    /// Reads `path`; a model without deadend's metadata, or for an observation layout
    /// this build does not know, is refused.
    pub fn load(path: &Path) -> Result<Self, OnnxLoadError> {
        let bytes = std::fs::read(path).map_err(|source| OnnxLoadError::Io {
            path: path.into(),
            source,
        })?;
        let card_error = |source| OnnxLoadError::Card {
            path: path.into(),
            source,
        };
        let card = describe(&bytes).map_err(card_error)?;
        let observation = card.observation().map_err(card_error)?;
        // tract refuses now, not in a worker
        let single = build_plan(path, &bytes, card.obs_dim, 1)?;
        Ok(Self {
            path: path.into(),
            card,
            observation,
            bytes: Arc::new(bytes),
            single,
        })
    }

    /// tract's plan for batches of `batch` observations.
    pub fn plan(&self, batch: usize) -> Result<OnnxPlan, OnnxLoadError> {
        build_plan(&self.path, &self.bytes, self.card.obs_dim, batch)
    }
}

fn build_plan(
    path: &Path,
    mut bytes: &[u8],
    dim: usize,
    batch: usize,
) -> Result<OnnxPlan, OnnxLoadError> {
    let tract = |e: anyhow::Error| OnnxLoadError::Tract {
        path: path.into(),
        detail: format!("{e:#}"),
    };
    let plan = tract_onnx::onnx()
        .model_for_read(&mut bytes)
        .and_then(|m| m.with_input_fact(0, f32::fact([batch, dim]).into()))
        .and_then(|m| m.into_optimized())
        .and_then(|m| m.into_runnable())
        .map_err(tract)?;
    Ok(OnnxPlan { plan, batch, dim })
}

/// A runnable plan for a fixed batch size.
#[derive(Clone)]
pub struct OnnxPlan {
    plan: Arc<TypedRunnableModel>,
    batch: usize,
    dim: usize,
}

impl std::fmt::Debug for OnnxPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxPlan")
            .field("batch", &self.batch)
            .field("dim", &self.dim)
            .finish_non_exhaustive()
    }
}

impl OnnxPlan {
    /// The actions (`batch × 2`) for `batch` observations of `dim` numbers each.
    pub fn run(&self, obs: &[f32]) -> anyhow::Result<Vec<f32>> {
        self.run_with(obs, |actions| actions.to_vec())
    }

    /// Hands the actions to `read` without collecting them (tract takes its input
    /// tensor by value, so that one copy per call stays).
    fn run_with<T>(&self, obs: &[f32], read: impl FnOnce(&[f32]) -> T) -> anyhow::Result<T> {
        let input = Tensor::from_shape(&[self.batch, self.dim], obs)?;
        let out = self.plan.run(tvec!(input.into_tvalue()))?;
        let actions = out[0].to_plain_array_view::<f32>()?;
        Ok(match actions.as_slice() {
            Some(contiguous) => read(contiguous),
            None => read(&actions.iter().copied().collect::<Vec<f32>>()),
        })
    }
}

/// Acts with the model's output, as a robot running the file would.
#[derive(Debug, Clone)]
pub struct OnnxPolicy {
    plan: OnnxPlan,
}

impl OnnxPolicy {
    /// Shares the model's plan (built once, at [`OnnxModel::load`]).
    pub fn new(model: &OnnxModel) -> Self {
        Self {
            plan: model.single.clone(),
        }
    }
}

impl Method for OnnxPolicy {
    fn reset(&mut self, _scenario: &Scenario) {}

    fn act(&mut self, s: &Sensing) -> [f32; 2] {
        self.plan
            .run_with(&s.obs[..self.plan.dim], |a| [a[0], a[1]])
            .expect("a plan tract built runs on its own input shape")
    }
}

/// The largest difference between the model's actions (run by tract) and the Rust
/// policy's tanh(μ(s)) on `n` observations drawn with `seed`, each slot within the range
/// its name says it takes (scan bins 0–4 m, the goal's bearing as cos and sin, …).
pub fn max_difference(
    model: &OnnxModel,
    weights: &deadend_common::policy::PolicyWeights,
    n: usize,
    seed: u64,
) -> anyhow::Result<f32> {
    use deadend_common::policy::{Policy, PolicyScratch};
    use rand::{Rng, SeedableRng};
    let dim = model.card.obs_dim;
    anyhow::ensure!(
        weights.obs_dim == dim,
        "the model takes {dim} inputs, the checkpoint's network {}",
        weights.obs_dim
    );
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut obs = Vec::with_capacity(n * dim);
    for _ in 0..n {
        let bearing: f32 = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
        for slot in &model.card.slots {
            obs.push(match slot.as_str() {
                "goal_distance" => rng.random_range(0.0..8.0),
                "goal_cos" => bearing.cos(),
                "goal_sin" => bearing.sin(),
                "blocked_steps_over_limit" => rng.random_range(0.0..1.0),
                s if s.starts_with("omega_") => rng.random_range(-3.0..3.0),
                s if s.starts_with("v_") || s.starts_with("command_") => {
                    rng.random_range(-1.0..1.0)
                }
                _ => rng.random_range(0.0..4.0), // a scan bin, clipped at 4 m
            });
        }
    }
    let onnx = model.plan(n)?.run(&obs)?;
    let policy = Policy::new(weights.clone())?;
    let mut native = vec![0.0; n * weights.act_dim];
    policy.mean_actions(&obs, n, &mut PolicyScratch::default(), &mut native);
    Ok(onnx
        .iter()
        .zip(&native)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max))
}
