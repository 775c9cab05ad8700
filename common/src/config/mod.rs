//! Every role's settings, as plain serde data in one place: what a process reads from
//! `--config FILE`, what its flags override and what `deadend-fleet` writes into a run
//! folder for each process it starts. No role logic and no libtorch here, so the fleet
//! builds a learner's config without linking the learner.
//!
//! ```text
//! role            struct                         file the fleet writes
//! deadend-actor   actor::ActorConfig             RUN/roles/actor-A.toml
//! deadend-replay  replay::ServiceConfig          RUN/roles/shard-I.toml
//! deadend-learner learner::LearnerConfig         RUN/roles/learner.toml
//! deadend-eval    evaluator::WatchSettings       RUN/roles/evaluator.toml
//! deadend-router  router::RouterConfig           RUN/roles/router.toml (across hosts)
//! deadend-coordinator coordinator::CoordinatorConfig  (pods only: deploy/k8s)
//! every role      transport::TransportConfig     (inside each)
//! ```
//!
//! A setting is read in three layers, each over the one before: the built-in default
//! (or a preset), the file, the command line ([`file::load_layered`]). A flag is a field
//! of the role's clap struct named after the dotted key it sets, so every flag keeps its
//! own `--help` line and no role copies values by hand.

pub mod actor;
pub mod coordinator;
pub mod evaluator;
pub mod file;
pub mod learner;
pub mod replay;
pub mod router;
pub mod transport;

/// Where a role serves `/metrics` unless told otherwise: loopback, a free port
/// (announced on its ready line).
pub const DEFAULT_METRICS_ADDR: &str = "127.0.0.1:0";

/// A setting that cannot work, named.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid {role} config: {detail}")]
pub struct ConfigError {
    pub role: &'static str,
    pub detail: String,
}

impl ConfigError {
    pub(crate) fn new(role: &'static str, detail: impl Into<String>) -> Self {
        Self {
            role,
            detail: detail.into(),
        }
    }
}
