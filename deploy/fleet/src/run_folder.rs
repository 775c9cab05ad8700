//! What the fleet keeps in its run folder besides the roles' own files: the roles'
//! TOML, the curriculum tier a resume starts at, where the last progress sample left
//! off, and the Prometheus targets file.

use crate::config::FleetConfig;
use crate::process::Supervised;
use anyhow::Context;
use std::path::Path;

/// The tier a resumed run's curriculum starts at (`RUN_DIR/curriculum.json`).
pub fn saved_tier(run_dir: &Path) -> anyhow::Result<Option<deadend_common::world::scenario::Tier>> {
    let path = run_dir.join("curriculum.json");
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path)?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let tier = v["tier"]
        .as_str()
        .and_then(|t| {
            deadend_common::world::scenario::Tier::ALL
                .into_iter()
                .find(|x| x.name() == t)
        })
        .with_context(|| format!("{}: no valid \"tier\"", path.display()))?;
    Ok(Some(tier))
}

pub fn save_tier(run_dir: &Path, tier: &str) -> anyhow::Result<()> {
    let body = serde_json::json!({ "tier": tier });
    deadend_common::atomic_file::write_atomic(
        &run_dir.join("curriculum.json"),
        serde_json::to_string_pretty(&body)?.as_bytes(),
    )?;
    Ok(())
}

/// Wall time and env steps of the last sample in `progress.jsonl` (zeros if none).
pub fn last_progress(path: &Path) -> (f64, u64) {
    crate::plot::read_progress(path)
        .ok()
        .and_then(|v| v.last().map(|s| (s.t, s.env_steps)))
        .unwrap_or((0.0, 0))
}

/// The commit this tree was built from (`git rev-parse HEAD`, "-dirty" when the tree
/// has changes), or "unknown" outside a git checkout.
fn commit() -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "HEAD"]) {
        Some(h) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{h}-dirty") } else { h }
        }
        None => "unknown".into(),
    }
}

/// Each role's TOML in the run folder: the actors' simulator and pool, the learner's
/// SAC overrides, checkpoint cadence and what the run trains with (recorded in every
/// checkpoint).
pub fn write_role_configs(cfg: &FleetConfig, actor: &Path, learner: &Path) -> anyhow::Result<()> {
    let a = &cfg.actors;
    let mut at = toml::Table::new();
    at.insert("env".into(), toml::Value::try_from(a.env)?);
    at.insert("pool".into(), toml::Value::try_from(a.pool)?);
    std::fs::write(actor, toml::to_string_pretty(&at)?)?;
    let l = &cfg.learner;
    let mut checkpoint = toml::Table::new();
    checkpoint.insert(
        "every_seconds".into(),
        toml::Value::Float(l.checkpoint_every_s),
    );
    checkpoint.insert("keep_last".into(), toml::Value::Integer(l.keep_last as i64));
    let mut trained_with = toml::Table::new();
    trained_with.insert(
        "observation".into(),
        deadend_common::sim::observation::LAYOUT.into(),
    );
    trained_with.insert("reward".into(), toml::Value::try_from(a.env.reward)?);
    trained_with.insert("commit".into(), commit().into());
    trained_with.insert("fleet".into(), toml::Value::try_from(cfg)?);
    let mut lt = toml::Table::new();
    lt.insert("sac".into(), toml::Value::Table(l.sac.clone()));
    lt.insert("checkpoint".into(), toml::Value::Table(checkpoint));
    lt.insert("trained_with".into(), toml::Value::Table(trained_with));
    std::fs::write(learner, toml::to_string_pretty(&lt)?)?;
    Ok(())
}

/// Prometheus file-based discovery (`file_sd_configs`): every process's `/metrics`
/// address with its role, rewritten whenever a restart moves one.
pub fn write_targets<'a>(
    roles: impl Iterator<Item = &'a Supervised>,
    path: &Path,
) -> anyhow::Result<()> {
    let targets: Vec<serde_json::Value> = roles
        .filter_map(|r| {
            let addr = r.metrics?;
            let role = r.spec.name.split('-').next().unwrap_or("").to_string();
            Some(serde_json::json!({
                "targets": [addr.to_string()],
                "labels": {"job": "deadend", "role": role, "instance_name": r.spec.name}
            }))
        })
        .collect();
    deadend_common::atomic_file::write_atomic(
        path,
        serde_json::to_string_pretty(&targets)?.as_bytes(),
    )?;
    Ok(())
}
