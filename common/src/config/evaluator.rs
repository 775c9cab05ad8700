//! The long-lived evaluator's settings (`deadend-eval --config`, watch mode): which
//! checkpoint folder it watches and the validation slice it scores each checkpoint on.
//! The benchmark mode (`deadend-eval --method ...`) takes flags only.

use super::transport::TransportConfig;
use super::{ConfigError, DEFAULT_METRICS_ADDR};
use crate::sim::conditions::RobotConditions;
use crate::world::scenario::Tier;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Watch mode; every default is the value shown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WatchSettings {
    /// The learner's checkpoint folder to watch (none: required).
    pub dir: Option<PathBuf>,
    /// Folder for the watcher's own output ("runs/eval-watch").
    pub out: PathBuf,
    /// Master seed of the validation slice: the training stream, never the benchmark's
    /// (7777).
    pub validation_seed: u64,
    /// Instances in the slice, laid out like benchmark generations of 180 (900: large
    /// enough to tell checkpoints apart above 99 %).
    pub validation_instances: usize,
    /// The slice covers every tier from easy through this one ("hard": the paper's
    /// three; "extreme": all five, generations of 300).
    pub validation_last_tier: Tier,
    /// Seconds between looks at the folder (5).
    pub interval_s: f64,
    /// Worker threads (1: the watcher shares the machine with the learner and actors).
    pub threads: usize,
    /// `/metrics` address ("127.0.0.1:0").
    pub metrics_addr: String,
    /// Across hosts: pull each new checkpoint from the learner's zenoh queryable over
    /// this transport (its namespace and endpoints; the backend is zenoh whatever is
    /// set) into `dir`, instead of reading the learner's folder (none: read `dir`).
    pub pull: Option<TransportConfig>,
    /// Select for a robot: score each checkpoint under these conditions too (the keys of
    /// `[actors.env.conditions]`, fixed: no `randomise`), and record the worse of the
    /// ideal robot's score and theirs, which `best` then ranks by (none: the ideal
    /// robot's alone). The actors' default is the `robot` profile
    /// ([`crate::config::actor::training_conditions`]), so the default selects for it;
    /// `robot = "ideal"` selects on the ideal robot alone.
    #[serde(
        serialize_with = "crate::sim::conditions::write_robot_or_ideal",
        deserialize_with = "crate::sim::conditions::robot_or_profile"
    )]
    pub robot: Option<RobotConditions>,
}

impl Default for WatchSettings {
    fn default() -> Self {
        Self {
            dir: None,
            out: "runs/eval-watch".into(),
            validation_seed: 7777,
            validation_instances: 900,
            validation_last_tier: Tier::Hard,
            interval_s: 5.0,
            threads: 1,
            metrics_addr: DEFAULT_METRICS_ADDR.into(),
            pull: None,
            robot: Some(RobotConditions::robot()),
        }
    }
}

impl WatchSettings {
    /// The validation slice and robot the scores are measured on, as JSON: two
    /// evaluators whose slices are equal score checkpoints comparably (a learner ranks
    /// only its run's slice's scores: docs/eval.md "Remote scores").
    pub fn slice(&self) -> serde_json::Value {
        let mut s = serde_json::json!({
            "validation_seed": self.validation_seed,
            "validation_instances": self.validation_instances,
            "validation_last_tier": self.validation_last_tier,
        });
        if let Some(r) = &self.robot {
            s["robot"] = serde_json::to_value(r).unwrap_or_default();
        }
        s
    }

    /// Refuses settings the watcher cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::new("evaluator", m));
        if self.dir.is_none() {
            return bad("dir (the checkpoint folder to watch: deadend-eval watch DIR) is required");
        }
        if self.validation_instances == 0 {
            return bad("validation_instances must be ≥ 1");
        }
        if !(self.interval_s.is_finite() && self.interval_s > 0.0) {
            return bad("interval_s must be > 0");
        }
        if self.threads == 0 {
            return bad("threads must be ≥ 1");
        }
        if let Some(r) = &self.robot {
            if let Err(e) = r.validate() {
                return bad(&format!("robot: {e}"));
            }
            if r.randomise {
                return bad("robot.randomise: a robot to select for has fixed conditions");
            }
        }
        Ok(())
    }
}
