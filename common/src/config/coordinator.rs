//! The curriculum coordinator's settings (`deadend-coordinator --config`), for fleets
//! whose roles run as separate pods; `deadend-fleet` runs the same coordinator in its
//! own process and needs none of this.

use super::DEFAULT_METRICS_ADDR;
use super::transport::TransportConfig;
use crate::curriculum::CurriculumConfig;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Everything the coordinator process needs; every default is the value shown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CoordinatorConfig {
    pub curriculum: CurriculumConfig,
    pub transport: TransportConfig,
    /// Folder of `curriculum.json`, the tier reached, so a restarted coordinator goes
    /// on from it (none: not kept).
    pub state_dir: Option<PathBuf>,
    /// `/metrics` address ("127.0.0.1:0").
    pub metrics_addr: String,
}

impl Default for CoordinatorConfig {
    fn default() -> Self {
        Self {
            curriculum: CurriculumConfig::default(),
            transport: TransportConfig::default(),
            state_dir: None,
            metrics_addr: DEFAULT_METRICS_ADDR.into(),
        }
    }
}
