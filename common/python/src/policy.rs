//! A trained policy from Python: a learner checkpoint folder (the shipped
//! `deploy/pretrained` is one) acting deterministically, tanh(μ(s)), in the same Rust
//! the evaluator runs, and its ONNX export and model card.

use crate::settings;
use deadend_common::policy::checkpoint::{Pick, checkpoint_folder, load_trained};
use deadend_common::policy::onnx::{self, ModelCard};
use deadend_common::policy::{Policy as RustPolicy, PolicyScratch};
use deadend_common::sim::observation::Variant;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The deterministic actor of a learner checkpoint.
#[pyclass(module = "deadend._native", frozen)]
pub struct Policy {
    policy: RustPolicy,
    observation: Variant,
    folder: PathBuf,
}

impl Policy {
    pub(crate) fn variant(&self) -> Variant {
        self.observation
    }
    pub(crate) fn weights(&self) -> &deadend_common::policy::PolicyWeights {
        self.policy.weights()
    }
}

#[pymethods]
impl Policy {
    /// `checkpoint` is a checkpoint folder or a folder of `step-N` ones, of which
    /// `pick` chooses: "auto" (best if scored, else latest), "best" or "latest".
    #[new]
    #[pyo3(signature = (checkpoint, pick="auto"))]
    fn new(checkpoint: PathBuf, pick: &str) -> PyResult<Self> {
        let pick = match pick {
            "auto" => Pick::Auto,
            "best" => Pick::Best,
            "latest" => Pick::Latest,
            other => {
                return Err(value_error(format!(
                    "pick {other:?}: use auto, best or latest"
                )));
            }
        };
        let folder = checkpoint_folder(&checkpoint, pick).map_err(value_error)?;
        let trained = load_trained(&folder).map_err(value_error)?;
        Ok(Self {
            policy: RustPolicy::new(trained.weights).map_err(value_error)?,
            observation: trained.observation,
            folder,
        })
    }

    /// The observation variant it was trained on, as `observation=` takes it.
    #[getter]
    fn observation(&self) -> String {
        settings::variant_name(self.observation)
    }
    /// The layout's name in checkpoints and ONNX metadata (`clearance40-contact-46`).
    #[getter]
    fn layout(&self) -> &'static str {
        self.observation.layout()
    }
    /// The network's input width.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.policy.obs_dim()
    }
    /// The learner's policy version.
    #[getter]
    fn version(&self) -> u64 {
        self.policy.version()
    }
    /// The checkpoint folder it was read from.
    #[getter]
    fn checkpoint(&self) -> PathBuf {
        self.folder.clone()
    }

    /// Deterministic actions tanh(μ(s)), one row (v̂, δ̂) per observation row. Rows may
    /// be wider than `obs_dim` (the environments' 46): the first `obs_dim` are read.
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let [n, width] = [obs.shape()[0], obs.shape()[1]];
        if width < self.policy.obs_dim() {
            return Err(value_error(format!(
                "observations are {width} wide; the policy reads {} ({})",
                self.policy.obs_dim(),
                self.observation.layout()
            )));
        }
        let obs = obs.as_slice().map_err(value_error)?;
        let mut actions = vec![0.0f32; n * self.policy.act_dim()];
        py.detach(|| {
            self.policy
                .mean_actions(obs, n, &mut PolicyScratch::default(), &mut actions)
        });
        PyArray1::from_vec(py, actions)
            .reshape([n, self.policy.act_dim()])
            .map_err(value_error)
    }

    /// Writes the actor as an ONNX model (what `deadend-eval onnx` writes) to `path`.
    fn export_onnx(&self, path: PathBuf) -> PyResult<()> {
        let bytes = onnx::export_checkpoint(&self.folder).map_err(value_error)?;
        deadend_common::atomic_file::write_atomic(&path, &bytes)
            .map_err(|e| PyOSError::new_err(format!("cannot write {}: {e}", path.display())))
    }

    fn __repr__(&self) -> String {
        format!(
            "Policy({:?}, observation={:?}, version={})",
            self.folder.display().to_string(),
            settings::variant_name(self.observation),
            self.policy.version()
        )
    }
}

fn read_card(path: &Path) -> PyResult<ModelCard> {
    let bytes = std::fs::read(path)
        .map_err(|e| PyOSError::new_err(format!("cannot read {}: {e}", path.display())))?;
    onnx::describe(&bytes).map_err(|e| value_error(format!("{}: {e}", path.display())))
}

/// An exported model's card: layout, slots, input width, action scales, version, and
/// every metadata entry.
#[pyfunction]
pub fn onnx_card(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let card = read_card(&path)?;
    let d = PyDict::new(py);
    d.set_item("layout", &card.layout)?;
    d.set_item(
        "observation",
        card.observation().ok().map(settings::variant_name),
    )?;
    d.set_item("slots", &card.slots)?;
    d.set_item("obs_dim", card.obs_dim)?;
    d.set_item("v_max", card.v_max)?;
    d.set_item("steer_max", card.steer_max)?;
    d.set_item("policy_version", card.policy_version)?;
    d.set_item("metadata", card.metadata.clone())?;
    Ok(d)
}

/// Refuses (ValueError) a model whose observation layout is not `observation`'s (a
/// variant name or a layout name), before a robot feeds it the wrong numbers.
#[pyfunction]
pub fn check_onnx(path: PathBuf, observation: &str) -> PyResult<()> {
    let fed = settings::variant(observation).map_err(value_error)?;
    read_card(&path)?
        .check_observation(fed)
        .map_err(|e| value_error(format!("{}: {e}", path.display())))
}
