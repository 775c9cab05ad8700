//! A learner checkpoint folder as a policy: the actor network of its `model.safetensors`
//! and the observation layout its `meta.json` names, read without libtorch (by the
//! evaluator, the Python package and the ONNX exporter alike).

use super::{Dense, PolicyError, PolicyWeights};
use crate::sim::kinematics::RobotSpec;
use crate::sim::observation::Variant;
use std::path::{Path, PathBuf};

/// Why a checkpoint could not become a policy.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {detail}")]
    Invalid { path: PathBuf, detail: String },
    #[error("{0}")]
    Policy(#[from] PolicyError),
}

/// Which checkpoint of a folder of `step-N` checkpoints to evaluate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Pick {
    /// The best by validation score when any is scored, else the newest.
    #[default]
    Auto,
    /// The best by validation score (success, then fewer collisions, then fewer steps).
    Best,
    /// The newest.
    Latest,
}

/// The checkpoint folder `path` names: itself when it holds `model.safetensors`, else
/// the one `pick` chooses among the `step-N` inside it.
pub fn checkpoint_folder(path: &Path, pick: Pick) -> Result<PathBuf, LoadError> {
    if path.join("model.safetensors").exists() {
        return Ok(path.to_path_buf());
    }
    use crate::net::checkpoint_store::{best, latest};
    let found = match pick {
        Pick::Best => best(path),
        Pick::Latest => latest(path),
        Pick::Auto => best(path).or_else(|_| latest(path)),
    };
    found.map_err(|e| LoadError::Invalid {
        path: path.to_path_buf(),
        detail: e.to_string(),
    })
}

/// A learner checkpoint folder read once: what a policy needs to act as it was trained.
#[derive(Debug, Clone)]
pub struct TrainedPolicy {
    /// The actor network.
    pub weights: PolicyWeights,
    /// The observation layout it was trained on, which it must be fed.
    pub observation: Variant,
    /// The robot its fleet file described (the simulator's JetAcker when it names none).
    pub robot: RobotSpec,
}

/// Reads a learner checkpoint folder: its actor network, observation layout and robot,
/// with `meta.json` read once.
pub fn load_trained(folder: &Path) -> Result<TrainedPolicy, LoadError> {
    let meta = read_meta(folder)?;
    let observation = observation_in(&meta, folder)?;
    let weights = read_actor(folder, &meta, observation)?;
    Ok(TrainedPolicy {
        weights,
        observation,
        robot: robot_in(&meta),
    })
}

/// Reads the actor network of a learner checkpoint folder (`model.safetensors`:
/// `actor.fc{i}.{weight,bias}`, `actor.mean.*`, `actor.log_std.*`; the version from
/// `meta.json`).
pub fn load_policy(folder: &Path) -> Result<PolicyWeights, LoadError> {
    Ok(load_trained(folder)?.weights)
}

fn read_actor(
    folder: &Path,
    meta: &serde_json::Value,
    observation: Variant,
) -> Result<PolicyWeights, LoadError> {
    let model = folder.join("model.safetensors");
    let bytes = std::fs::read(&model).map_err(|source| LoadError::Io {
        path: model.clone(),
        source,
    })?;
    let invalid = |detail: String| LoadError::Invalid {
        path: model.clone(),
        detail,
    };
    let st = safetensors::SafeTensors::deserialize(&bytes)
        .map_err(|e| invalid(format!("not a safetensors file: {e:?}")))?;
    let tensor = |name: &str| -> Result<(Vec<usize>, Vec<f32>), LoadError> {
        let t = st
            .tensor(name)
            .map_err(|_| invalid(format!("tensor {name} missing")))?;
        if t.dtype() != safetensors::Dtype::F32 {
            return Err(invalid(format!(
                "tensor {name} is {:?}, expected F32",
                t.dtype()
            )));
        }
        let data = t
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        Ok((t.shape().to_vec(), data))
    };
    let dense = |prefix: &str| -> Result<Dense, LoadError> {
        let (shape, weight) = tensor(&format!("{prefix}.weight"))?;
        let (_, bias) = tensor(&format!("{prefix}.bias"))?;
        if shape.len() != 2 || bias.len() != shape[0] {
            return Err(invalid(format!(
                "{prefix}: weight {shape:?}, bias {}",
                bias.len()
            )));
        }
        Ok(Dense {
            inputs: shape[1],
            outputs: shape[0],
            weight,
            bias,
        })
    };
    let mut hidden = Vec::new();
    while st
        .tensor(&format!("actor.fc{}.weight", hidden.len()))
        .is_ok()
    {
        hidden.push(dense(&format!("actor.fc{}", hidden.len()))?);
    }
    let mean = dense("actor.mean")?;
    let log_std = dense("actor.log_std")?;
    let w = PolicyWeights {
        incarnation: 0,
        version: meta["policy_version"].as_u64().unwrap_or(0),
        obs_dim: hidden.first().map_or(mean.inputs, |l| l.inputs),
        act_dim: mean.outputs,
        hidden,
        mean,
        log_std,
    };
    w.validate().map_err(|e| invalid(e.to_string()))?;
    if w.obs_dim != observation.dim() {
        return Err(invalid(format!(
            "the network takes {} inputs but its observation layout {} has {}",
            w.obs_dim,
            observation.layout(),
            observation.dim()
        )));
    }
    Ok(w)
}

fn read_meta(folder: &Path) -> Result<serde_json::Value, LoadError> {
    use crate::net::checkpoint_store::{META_FILE, read_meta};
    read_meta(folder).map_err(|e| LoadError::Invalid {
        path: folder.join(META_FILE),
        detail: e.to_string(),
    })
}

/// The observation a checkpoint was trained on (`trained_with.observation` in its
/// `meta.json`; the paper's when it names none), which the evaluator must feed it. A
/// layout this build does not know is refused.
pub fn trained_observation(folder: &Path) -> Result<Variant, LoadError> {
    observation_in(&read_meta(folder)?, folder)
}

fn observation_in(meta: &serde_json::Value, folder: &Path) -> Result<Variant, LoadError> {
    let Some(layout) = meta["trained_with"]["observation"].as_str() else {
        return Ok(Variant::Paper);
    };
    Variant::from_layout(layout).ok_or_else(|| LoadError::Invalid {
        path: folder.join(crate::net::checkpoint_store::META_FILE),
        detail: format!(
            "trained on observation layout {layout:?}; this evaluator feeds {}",
            Variant::ALL.map(Variant::layout).join(" or ")
        ),
    })
}

/// The robot a checkpoint's fleet file describes (`trained_with.fleet.actors.env.robot`).
fn robot_in(meta: &serde_json::Value) -> RobotSpec {
    serde_json::from_value(meta["trained_with"]["fleet"]["actors"]["env"]["robot"].clone())
        .unwrap_or_default()
}
