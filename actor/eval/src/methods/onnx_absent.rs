//! `methods::onnx` in a build without the `onnx` feature (the main job's, deploy/run.sh:
//! tract is a fifth of a cold build and the main job runs no ONNX file). The same names,
//! so the command line compiles unchanged; no model can be loaded, so none is ever held,
//! and `--method onnx` and `deadend-eval onnx` say which build has them.

use super::{Method, Sensing};
use deadend_common::policy::onnx::ModelCard;
use deadend_common::sim::observation::Variant;
use deadend_common::world::scenario::Scenario;
use std::convert::Infallible;
use std::path::{Path, PathBuf};

/// Whether this build runs ONNX models: not this one.
pub const BUILT: bool = false;

/// Why an ONNX file could not become a policy: here, always the build.
#[derive(Debug, thiserror::Error)]
pub enum OnnxLoadError {
    #[error(
        "{path}: this deadend-eval was built without its `onnx` feature (tract), as \
         deploy/run.sh builds it; `cargo build --release -p deadend-eval` has it"
    )]
    NotBuilt { path: PathBuf },
}

/// An ONNX model: never made in this build (`Infallible` has no value).
#[derive(Debug, Clone)]
pub struct OnnxModel {
    pub path: PathBuf,
    pub card: ModelCard,
    pub observation: Variant,
    never: Infallible,
}

impl OnnxModel {
    /// Refuses every file: this build cannot run one.
    pub fn load(path: &Path) -> Result<Self, OnnxLoadError> {
        Err(OnnxLoadError::NotBuilt { path: path.into() })
    }
}

/// Acts with a model's output: as unmade as the model.
#[derive(Debug, Clone)]
pub struct OnnxPolicy {
    never: Infallible,
}

impl OnnxPolicy {
    pub fn new(model: &OnnxModel) -> Self {
        match model.never {}
    }
}

impl Method for OnnxPolicy {
    fn reset(&mut self, _scenario: &Scenario) {}

    fn act(&mut self, _s: &Sensing) -> [f32; 2] {
        match self.never {}
    }
}

/// The largest difference between a model's actions and the Rust policy's.
pub fn max_difference(
    model: &OnnxModel,
    _weights: &deadend_common::policy::PolicyWeights,
    _n: usize,
    _seed: u64,
) -> anyhow::Result<f32> {
    match model.never {}
}
