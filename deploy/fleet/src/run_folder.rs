//! What the fleet keeps in its run folder besides the roles' own files (their TOML is
//! [`crate::role_specs`]'s): what the run trains with, the curriculum tier a resume starts at, where the last progress sample left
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

/// Appends the source this start ran from to `RUN_DIR/commit.txt`: the time and the
/// commit ([`commit`]), one line per start (a resume adds a line), so that
/// `deadend-fleet --config RUN_DIR/config.toml` runs it again from the same source.
pub fn record_commit(run_dir: &Path) -> anyhow::Result<()> {
    use std::io::Write;
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let path = run_dir.join("commit.txt");
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut f| writeln!(f, "{secs} {}", commit()))
        .with_context(|| format!("cannot write {}", path.display()))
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

/// What the run trains with, copied by the learner into every checkpoint's meta.json
/// (`trained_with`): the observation layout (evaluators feed a policy the one it was
/// trained on), the reward, the commit and the whole fleet file.
pub fn trained_with(cfg: &FleetConfig) -> anyhow::Result<toml::Table> {
    let a = &cfg.actors;
    let mut t = toml::Table::new();
    t.insert("observation".into(), a.env.observation.layout().into());
    t.insert("reward".into(), toml::Value::try_from(a.env.reward)?);
    t.insert("commit".into(), commit().into());
    t.insert("fleet".into(), toml::Value::try_from(cfg)?);
    Ok(t)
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
            // Every series carries its `role` label already (RoleMetrics).
            Some(serde_json::json!({
                "targets": [addr.to_string()],
                "labels": {"job": "deadend", "instance_name": r.spec.name}
            }))
        })
        .collect();
    deadend_common::atomic_file::write_atomic(
        path,
        serde_json::to_string_pretty(&targets)?.as_bytes(),
    )?;
    Ok(())
}

/// Appends one JSON line to `path` (`chaos.jsonl`, `restarts.jsonl`).
pub fn append_line(path: &Path, line: &serde_json::Value) -> anyhow::Result<()> {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    writeln!(f, "{line}").with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
