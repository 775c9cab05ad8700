//! The learned SAC policy under evaluation: the deterministic action tanh(μ(s)), run in
//! pure Rust from a learner checkpoint, a local folder or one pulled from the learner's
//! zenoh queryable (`latest`, `best`, `step/N`).

use super::{Method, Sensing};
pub use deadend_common::policy::checkpoint::{
    LoadError, Pick, TrainedPolicy, checkpoint_folder, load_policy, load_trained,
    trained_observation,
};
use deadend_common::policy::{Policy, PolicyError, PolicyScratch, PolicyWeights};
use deadend_common::world::scenario::Scenario;

/// Acts with tanh(μ(s)).
#[derive(Debug, Clone)]
pub struct LearnedPolicy {
    policy: Policy,
    scratch: PolicyScratch,
    action: [f32; 2],
}

impl LearnedPolicy {
    pub fn new(weights: PolicyWeights) -> Result<Self, PolicyError> {
        Ok(Self {
            policy: Policy::new(weights)?,
            scratch: PolicyScratch::default(),
            action: [0.0; 2],
        })
    }
    pub fn version(&self) -> u64 {
        self.policy.version()
    }
}

impl Method for LearnedPolicy {
    fn reset(&mut self, _scenario: &Scenario) {}

    fn act(&mut self, s: &Sensing) -> [f32; 2] {
        self.policy
            .mean_actions(s.obs, 1, &mut self.scratch, &mut self.action);
        self.action
    }
}
