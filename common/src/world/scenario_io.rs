//! Reading and writing scenario files, with errors that name the file and the field,
//! and atomic writes (temporary file, fsync, rename) so nothing is ever half-written.

use crate::world::scenario::{SCENARIO_SCHEMA, Scenario, ScenarioSet};
use std::fs;
use std::path::{Path, PathBuf};

/// Problems with a scenario file.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioFileError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: malformed scenario file: {source}")]
    Parse {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{path}: field `schema` is {found:?}, expected {SCENARIO_SCHEMA:?}")]
    Schema { path: PathBuf, found: String },
    #[error("{path}: scenario {index} ({id}): {problem}")]
    Invalid {
        path: PathBuf,
        index: usize,
        id: String,
        problem: String,
    },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: contains no scenarios")]
    Empty { path: PathBuf },
}

fn check(s: &Scenario) -> Result<(), String> {
    if s.seed_trajectory.len() != s.controls.len() + 1 {
        return Err(format!(
            "field `seed_trajectory` has {} poses, expected {} (one more than `controls`)",
            s.seed_trajectory.len(),
            s.controls.len() + 1
        ));
    }
    if s.controls.is_empty() {
        return Err("field `controls` is empty".into());
    }
    for (k, c) in s.controls.iter().enumerate() {
        if !(c.v.is_finite() && c.steer.is_finite() && c.v.abs() <= 1.0 && c.steer.abs() <= 1.0) {
            return Err(format!(
                "field `controls[{k}]` = ({}, {}) is outside [-1, 1]²",
                c.v, c.steer
            ));
        }
    }
    let finite = [s.start.x, s.start.y, s.start.theta, s.goal.x, s.goal.y];
    if finite.iter().any(|v| !v.is_finite()) {
        return Err("field `start` or `goal` is not finite".into());
    }
    for (k, w) in s.obstacles.walls.iter().enumerate() {
        let vals = [w.x, w.y, w.yaw, w.length, w.thickness, w.height];
        if vals.iter().any(|v| !v.is_finite()) || w.length <= 0.0 || w.thickness <= 0.0 {
            return Err(format!(
                "field `obstacles.walls[{k}]` has a non-finite or non-positive value"
            ));
        }
    }
    for (k, c) in s.obstacles.cylinders.iter().enumerate() {
        if ![c.x, c.y, c.radius, c.height].iter().all(|v| v.is_finite()) || c.radius <= 0.0 {
            return Err(format!(
                "field `obstacles.cylinders[{k}]` has a non-finite or non-positive value"
            ));
        }
    }
    Ok(())
}

/// Reads and validates a scenario file.
pub fn load(path: &Path) -> Result<ScenarioSet, ScenarioFileError> {
    let text = fs::read_to_string(path).map_err(|source| ScenarioFileError::Read {
        path: path.into(),
        source,
    })?;
    let set: ScenarioSet =
        serde_json::from_str(&text).map_err(|source| ScenarioFileError::Parse {
            path: path.into(),
            source,
        })?;
    if set.schema != SCENARIO_SCHEMA {
        return Err(ScenarioFileError::Schema {
            path: path.into(),
            found: set.schema,
        });
    }
    if set.scenarios.is_empty() {
        return Err(ScenarioFileError::Empty { path: path.into() });
    }
    for (index, s) in set.scenarios.iter().enumerate() {
        check(s).map_err(|problem| ScenarioFileError::Invalid {
            path: path.into(),
            index,
            id: s.id.clone(),
            problem,
        })?;
    }
    Ok(set)
}

/// Writes `bytes` to `path` atomically (see [`crate::atomic_file`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ScenarioFileError> {
    crate::atomic_file::write_atomic(path, bytes).map_err(|source| ScenarioFileError::Write {
        path: path.into(),
        source,
    })
}

/// Serialises scenarios into a scenario file.
pub fn to_json(scenarios: Vec<Scenario>) -> Vec<u8> {
    let set = ScenarioSet {
        schema: SCENARIO_SCHEMA.to_string(),
        scenarios,
    };
    serde_json::to_vec_pretty(&set).expect("scenarios serialise")
}
