//! What a Python caller names, turned into the simulator's settings and instances: a
//! tier and a split (training stream or held-out benchmark), an observation layout,
//! conditions by profile, file or keys, and any other [`EnvConfig`] key. Each error
//! names the argument and what it accepts.

use deadend_common::config::actor::training_env;
use deadend_common::sim::conditions::{PROFILES, RobotConditions};
use deadend_common::sim::env::EnvConfig;
use deadend_common::sim::observation::Variant;
use deadend_common::world::generator::{
    BENCHMARK_GENERATIONS, GeneratorConfig, benchmark_specs, generate_all, instance_specs,
};
use deadend_common::world::scenario::{Scenario, Tier};
use deadend_common::world::seeds::{BENCHMARK_SEED, Stream};
use pyo3::prelude::*;
use std::path::Path;

/// How a caller names the conditions: a profile or a TOML file, or the keys themselves
/// (a Python dict, passed as JSON).
pub enum Conditions<'a> {
    Named(&'a str),
    Keys(&'a str),
}

/// The simulator settings: what actors train in unless told otherwise
/// ([`training_env`]: the `clearance-commands` observation, the `progress` reward with
/// its blocked step at −5) on the ideal robot, `config` (JSON of [`EnvConfig`] keys,
/// tables merged key by key) over it, then the observation layout and the conditions
/// when named. The actors' randomised `robot` conditions are left out: they ramp in
/// over an actor's own steps, which a Gymnasium environment does not count, and drawn
/// at full range from the first step they cost most of what a short run learns
/// (docs/experiments/2026-12-23-robot.md, `dr-robot-s0`).
fn ideal_training_env() -> EnvConfig {
    EnvConfig {
        conditions: RobotConditions::default(),
        ..training_env()
    }
}

pub fn env_config(
    observation: Option<&str>,
    conditions: Option<Conditions<'_>>,
    config: Option<&str>,
) -> Result<EnvConfig, String> {
    let keys: serde_json::Value = match config {
        None => serde_json::json!({}),
        Some(json) => serde_json::from_str(json).map_err(|e| format!("config: {e}"))?,
    };
    if !keys.is_object() {
        return Err(format!("config: a mapping of simulator keys, not {keys}"));
    }
    let mut cfg: EnvConfig =
        deadend_common::config::file::load_layered(&ideal_training_env(), None, &keys)
            .map_err(|e| format!("config: {e}"))?;
    if let Some(name) = observation {
        cfg.observation = variant(name)?;
    }
    match conditions {
        None => {}
        Some(Conditions::Named(name)) => {
            cfg.conditions = match RobotConditions::profile(name) {
                Some(c) => c,
                None if Path::new(name).is_file() => {
                    deadend_common::config::file::load(Some(Path::new(name)))
                        .map_err(|e| format!("conditions {name:?}: {e}"))?
                }
                None => {
                    return Err(format!(
                        "conditions {name:?}: not a profile ({}) nor a conditions file",
                        PROFILES.join(", ")
                    ));
                }
            }
        }
        Some(Conditions::Keys(json)) => {
            cfg.conditions = serde_json::from_str(json).map_err(|e| format!("conditions: {e}"))?
        }
    }
    cfg.conditions.validate()?;
    Ok(cfg)
}

/// The observation layout named by its variant (`paper`, `clearance-commands`, …) or by
/// its layout name in checkpoints (`paper-45`, …).
pub fn variant(name: &str) -> Result<Variant, String> {
    serde_json::from_value(serde_json::Value::String(name.to_owned()))
        .ok()
        .or_else(|| Variant::from_layout(name))
        .ok_or_else(|| {
            let names: Vec<String> = Variant::ALL.iter().map(|v| variant_name(*v)).collect();
            format!("observation {name:?}: use one of {}", names.join(", "))
        })
}

/// A layout's variant name, as configs and `observation=` spell it.
pub fn variant_name(v: Variant) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|j| j.as_str().map(str::to_owned))
        .unwrap_or_default()
}

fn tier(name: &str) -> Result<Tier, String> {
    serde_json::from_value(serde_json::Value::String(name.to_owned())).map_err(|_| {
        let names: Vec<&str> = Tier::ALL.iter().map(|t| t.name()).collect();
        format!("tier {name:?}: use one of {}", names.join(", "))
    })
}

/// The instances an environment cycles through. `training`: `count` (default 128, an
/// actor's pool) from the training stream of master seed `seed` (default 0), at `tier`
/// or, unnamed, each drawn from the paper's tiers as training draws them. `benchmark`:
/// the held-out benchmark's five generations (seed [`BENCHMARK_SEED`] unless named),
/// `tier`'s 300 of its 900 when named, the first `count` when given.
pub fn instances(
    split: &str,
    tier_name: Option<&str>,
    count: Option<usize>,
    seed: Option<u64>,
) -> Result<Vec<Scenario>, String> {
    let tier = tier_name.map(tier).transpose()?;
    let cfg = GeneratorConfig::default();
    let specs = match split {
        "training" => {
            let n = count.unwrap_or(128);
            instance_specs(Stream::Training, seed.unwrap_or(0), 0, n, tier, None, &cfg)
        }
        "benchmark" => {
            let mut all: Vec<_> = (0..BENCHMARK_GENERATIONS)
                .flat_map(|g| benchmark_specs(seed.unwrap_or(BENCHMARK_SEED), g))
                .collect();
            if let Some(t) = tier {
                if !Tier::PAPER.contains(&t) {
                    return Err(format!(
                        "tier {:?}: the default benchmark holds the paper's tiers (easy, medium, hard)",
                        t.name()
                    ));
                }
                all.retain(|s| s.tier == t);
            }
            all.truncate(count.unwrap_or(all.len()));
            all
        }
        other => {
            return Err(format!(
                "split {other:?}: use \"training\" (the training stream) or \"benchmark\" (the held-out instances)"
            ));
        }
    };
    if specs.is_empty() {
        return Err("instances: at least one instance is needed".into());
    }
    generate_all(&specs, &cfg).map_err(|e| format!("generating the instances: {e}"))
}

/// The observation layouts: (variant name, layout name, inputs) for each.
#[pyfunction]
pub fn observation_layouts() -> Vec<(String, &'static str, usize)> {
    Variant::ALL
        .iter()
        .map(|&v| (variant_name(v), v.layout(), v.dim()))
        .collect()
}

/// The conditions of a profile (`ideal`, `robot`) as JSON, to read or change a key.
#[pyfunction]
pub fn condition_profile(name: &str) -> PyResult<String> {
    let c = RobotConditions::profile(name).ok_or_else(|| {
        pyo3::exceptions::PyValueError::new_err(format!(
            "profile {name:?}: use one of {}",
            PROFILES.join(", ")
        ))
    })?;
    serde_json::to_string(&c).map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
}
