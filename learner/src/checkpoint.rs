//! Learner checkpoints: one folder per update count, `DIR/step-000012000/`, holding
//! `model.safetensors` (actor, critics, target critics, log α, every Adam moment; readable
//! by Python's `safetensors`/`torch`) and `meta.json` (config, counters, metrics). A
//! checkpoint is written into a hidden `.partial` folder, fsynced and renamed, so a crash
//! leaves the previous ones intact. Retention keeps the last N and the best by
//! evaluation score.

use crate::sac::{Sac, SacConfig};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use tch::Tensor;

pub const FORMAT: &str = "deadend-sac-checkpoint/1";
use deadend_common::net::checkpoint_store::{META_FILE as META, MODEL_FILE as MODEL};

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {detail}")]
    Invalid { path: PathBuf, detail: String },
    #[error(transparent)]
    Store(#[from] deadend_common::net::checkpoint_store::StoreError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn invalid(path: &Path, detail: impl Into<String>) -> CheckpointError {
    CheckpointError::Invalid {
        path: path.to_path_buf(),
        detail: detail.into(),
    }
}

/// `meta.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    pub format: String,
    pub config: SacConfig,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Critic updates done.
    pub updates: u64,
    /// Policy version last broadcast.
    pub policy_version: u64,
    /// Adam step counts: actor, critic, α.
    pub adam_steps: [u64; 3],
    /// Evaluation score when one was measured (higher is better).
    pub eval_score: Option<f64>,
    /// Free-form counters (env steps, losses, ...).
    pub metrics: BTreeMap<String, f64>,
    /// What the run trained with, as whoever started the learner described it: the
    /// observation layout (`observation`), the reward, the commit, the fleet config.
    /// Evaluators refuse a checkpoint whose `observation` differs from theirs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trained_with: Option<serde_json::Value>,
}

fn named(sac: &Sac) -> Vec<(String, Tensor)> {
    let mut out = Vec::new();
    let mut add_store = |prefix: &str, vs: &tch::nn::VarStore| {
        let mut vars: Vec<_> = vs.variables().into_iter().collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        for (n, t) in vars {
            out.push((format!("{prefix}{n}"), t));
        }
    };
    add_store("", &sac.actor_vs);
    add_store("critic.", &sac.critic.vs);
    add_store("critic_target.", &sac.critic_target.vs);
    out.push(("log_alpha".into(), sac.log_alpha.shallow_clone()));
    for (name, opt) in [
        ("actor", &sac.actor_opt),
        ("critic", &sac.critic_opt),
        ("alpha", &sac.alpha_opt),
    ] {
        let (m, v) = opt.moments();
        for (i, t) in m.iter().enumerate() {
            out.push((format!("adam.{name}.m.{i:03}"), t.shallow_clone()));
        }
        for (i, t) in v.iter().enumerate() {
            out.push((format!("adam.{name}.v.{i:03}"), t.shallow_clone()));
        }
    }
    out
}

fn step_dir(dir: &Path, updates: u64) -> PathBuf {
    dir.join(deadend_common::net::checkpoint_store::step_name(updates))
}

fn fsync_dir(path: &Path) -> Result<(), CheckpointError> {
    fs::File::open(path)
        .and_then(|f| f.sync_all())
        .map_err(io(path))
}

/// Writes a checkpoint of `sac` into `dir`; returns its folder.
pub fn save(
    sac: &Sac,
    dir: &Path,
    policy_version: u64,
    eval_score: Option<f64>,
    metrics: BTreeMap<String, f64>,
) -> Result<PathBuf, CheckpointError> {
    save_with(sac, dir, policy_version, eval_score, metrics, None)
}

/// [`save`], recording what the run trained with in `meta.json`.
pub fn save_with(
    sac: &Sac,
    dir: &Path,
    policy_version: u64,
    eval_score: Option<f64>,
    metrics: BTreeMap<String, f64>,
    trained_with: Option<serde_json::Value>,
) -> Result<PathBuf, CheckpointError> {
    fs::create_dir_all(dir).map_err(io(dir))?;
    let final_dir = step_dir(dir, sac.updates);
    let tmp = dir.join(format!(".step-{:09}.partial", sac.updates));
    if tmp.exists() {
        fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
    }
    let written = write_partial(sac, &tmp, policy_version, eval_score, metrics, trained_with);
    if written.is_err() {
        // A full disk or an unwritable folder: leave no half-written folder behind;
        // the checkpoints before it stay as they were.
        let _ = fs::remove_dir_all(&tmp);
    }
    written?;
    if final_dir.exists() {
        fs::remove_dir_all(&final_dir).map_err(io(&final_dir))?;
    }
    fs::rename(&tmp, &final_dir).map_err(io(&final_dir))?;
    fsync_dir(dir)?;
    Ok(final_dir)
}

/// Writes the checkpoint's files into the hidden folder `tmp`, fsynced.
fn write_partial(
    sac: &Sac,
    tmp: &Path,
    policy_version: u64,
    eval_score: Option<f64>,
    metrics: BTreeMap<String, f64>,
    trained_with: Option<serde_json::Value>,
) -> Result<(), CheckpointError> {
    fs::create_dir_all(tmp).map_err(io(tmp))?;
    let tensors: Vec<(String, Tensor)> = named(sac)
        .into_iter()
        .map(|(n, t)| (n, t.detach().to_device(tch::Device::Cpu)))
        .collect();
    let model = tmp.join(MODEL);
    Tensor::write_safetensors(&tensors, &model)
        .map_err(|e| invalid(&model, format!("safetensors write failed: {e}")))?;
    let meta = CheckpointMeta {
        format: FORMAT.into(),
        config: sac.cfg.clone(),
        obs_dim: sac.obs_dim,
        act_dim: sac.act_dim,
        updates: sac.updates,
        policy_version,
        adam_steps: [sac.actor_opt.step, sac.critic_opt.step, sac.alpha_opt.step],
        eval_score,
        metrics,
        trained_with,
    };
    let meta_path = tmp.join(META);
    fs::write(
        &meta_path,
        serde_json::to_vec_pretty(&meta).expect("meta serialises"),
    )
    .map_err(io(&meta_path))?;
    for f in [&model, &meta_path] {
        fs::File::open(f)
            .and_then(|f| f.sync_all())
            .map_err(io(f))?;
    }
    fsync_dir(tmp)
}

/// Reads `meta.json` of a checkpoint folder.
pub fn read_meta(ckpt: &Path) -> Result<CheckpointMeta, CheckpointError> {
    let path = ckpt.join(META);
    let text = fs::read_to_string(&path).map_err(io(&path))?;
    let meta: CheckpointMeta =
        serde_json::from_str(&text).map_err(|e| invalid(&path, e.to_string()))?;
    if meta.format != FORMAT {
        return Err(invalid(
            &path,
            format!("format {:?}, expected {FORMAT:?}", meta.format),
        ));
    }
    Ok(meta)
}

/// Builds a `Sac` from a checkpoint folder, exactly as it was saved (weights, α,
/// optimizer moments and counters). `device` overrides where it runs.
pub fn load(
    ckpt: &Path,
    device: crate::sac::DeviceChoice,
) -> Result<(Sac, CheckpointMeta), CheckpointError> {
    let meta = read_meta(ckpt)?;
    let model = ckpt.join(MODEL);
    let data_bytes = check_safetensors(&model)?;
    // meta.json sizes the networks built below: they must fit in what the model file
    // holds, so a damaged meta.json cannot ask for gigabytes.
    let widths: Vec<i64> = std::iter::once(meta.obs_dim as i64)
        .chain(meta.config.hidden.iter().copied())
        .chain(std::iter::once(meta.act_dim as i64))
        .collect();
    let actor_weights = widths.windows(2).try_fold(0u64, |n, w| {
        let (a, b) = (u64::try_from(w[0]).ok()?, u64::try_from(w[1]).ok()?);
        n.checked_add(a.checked_mul(b)?)
    });
    if actor_weights.is_none_or(|n| n > data_bytes / 4) {
        return Err(invalid(
            &ckpt.join(META),
            format!(
                "its network ({widths:?}) is larger than {} holds",
                model.display()
            ),
        ));
    }
    let mut cfg = meta.config.clone();
    cfg.device = device;
    let mut sac = Sac::new(cfg, meta.obs_dim, meta.act_dim);
    let stored: BTreeMap<String, Tensor> = Tensor::read_safetensors(&model)
        .map_err(|e| invalid(&model, e.to_string()))?
        .into_iter()
        .collect();
    let targets = named(&sac);
    if stored.len() != targets.len() {
        return Err(invalid(
            &model,
            format!(
                "{} tensors, this configuration has {}",
                stored.len(),
                targets.len()
            ),
        ));
    }
    tch::no_grad(|| -> Result<(), CheckpointError> {
        for (name, mut dst) in targets {
            let src = stored
                .get(&name)
                .ok_or_else(|| invalid(&model, format!("tensor {name} is missing")))?;
            if src.size() != dst.size() {
                return Err(invalid(
                    &model,
                    format!("{name}: shape {:?}, expected {:?}", src.size(), dst.size()),
                ));
            }
            if src.isfinite().all().int64_value(&[]) == 0 {
                return Err(invalid(&model, format!("{name} holds NaN or ∞")));
            }
            dst.copy_(src);
        }
        Ok(())
    })?;
    sac.updates = meta.updates;
    sac.actor_opt.step = meta.adam_steps[0];
    sac.critic_opt.step = meta.adam_steps[1];
    sac.alpha_opt.step = meta.adam_steps[2];
    Ok((sac, meta))
}

/// Checks a safetensors file against its own size before libtorch copies from it: the
/// header's length inside the file, JSON that parses, every tensor `F32` with a shape
/// whose element count (multiplied with overflow checks) fills its byte range, and the
/// ranges tiling the data exactly. Lengths in the file size nothing until checked.
/// Returns the bytes of tensor data.
pub fn check_safetensors(path: &Path) -> Result<u64, CheckpointError> {
    let bytes = fs::read(path).map_err(io(path))?;
    let bad = |detail: String| invalid(path, detail);
    if bytes.len() < 8 {
        return Err(bad("shorter than a safetensors header".into()));
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
    if n > (bytes.len() - 8) as u64 {
        return Err(bad(format!(
            "header claims {n} bytes, the file holds {}",
            bytes.len()
        )));
    }
    let header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&bytes[8..8 + n as usize])
            .map_err(|e| bad(format!("header is not a JSON object: {e}")))?;
    let data = (bytes.len() - 8 - n as usize) as u64;
    let mut ranges = Vec::with_capacity(header.len());
    for (name, t) in &header {
        if name == "__metadata__" {
            continue;
        }
        let dtype = t.get("dtype").and_then(|d| d.as_str());
        if dtype != Some("F32") {
            return Err(bad(format!("{name}: dtype {dtype:?}, expected \"F32\"")));
        }
        let dims = t
            .get("shape")
            .and_then(|s| s.as_array())
            .ok_or_else(|| bad(format!("{name}: no shape")))?;
        let mut count = 1u64;
        for d in dims {
            count = d
                .as_u64()
                .and_then(|d| count.checked_mul(d))
                .ok_or_else(|| bad(format!("{name}: shape {dims:?} is not a size")))?;
        }
        let offsets: Vec<u64> = t
            .get("data_offsets")
            .and_then(|o| o.as_array())
            .map(|o| o.iter().filter_map(|x| x.as_u64()).collect())
            .unwrap_or_default();
        let [begin, end] = offsets[..] else {
            return Err(bad(format!("{name}: data_offsets is not two sizes")));
        };
        if begin > end || end > data || Some(end - begin) != count.checked_mul(4) {
            return Err(bad(format!(
                "{name}: bytes {begin}..{end} do not hold shape {dims:?} in {data} bytes of data"
            )));
        }
        ranges.push((begin, end));
    }
    ranges.sort_unstable();
    let mut at = 0;
    for (begin, end) in ranges {
        if begin != at {
            return Err(bad(format!(
                "tensor data overlaps or leaves a gap at byte {at}"
            )));
        }
        at = end;
    }
    if at != data {
        return Err(bad(format!(
            "{} bytes of data follow the last tensor",
            data - at
        )));
    }
    Ok(data)
}

/// The newest checkpoint in `dir` that loads. A damaged one is logged, naming its file,
/// and the one before it tried, so a corrupt or truncated newest checkpoint costs one
/// checkpoint interval instead of the run. `None`: the folder holds no checkpoint.
pub fn load_newest(
    dir: &Path,
    device: crate::sac::DeviceChoice,
) -> Result<Option<(PathBuf, Sac, CheckpointMeta)>, CheckpointError> {
    if !dir.exists() {
        return Ok(None);
    }
    let mut newest_error = None;
    for p in list(dir)?.into_iter().rev() {
        match load(&p, device) {
            Ok((sac, meta)) => return Ok(Some((p, sac, meta))),
            Err(e) => {
                tracing::error!(error = %e, "checkpoint unusable; trying the one before it");
                newest_error.get_or_insert(e);
            }
        }
    }
    newest_error.map_or(Ok(None), Err)
}

/// Writes the policy alone (the `actor.*` tensors, what evaluators and actors need) and
/// the checkpoint's meta.json into `out`: a few hundred kilobytes to ship, where the
/// whole checkpoint with critics and optimizer moments is several megabytes. Returns
/// the bytes of the policy file.
pub fn export_policy(ckpt: &Path, out: &Path) -> Result<u64, CheckpointError> {
    let model = ckpt.join(MODEL);
    let actor: Vec<(String, Tensor)> = Tensor::read_safetensors(&model)
        .map_err(|e| invalid(&model, e.to_string()))?
        .into_iter()
        .filter(|(n, _)| n.starts_with("actor."))
        .collect();
    if actor.is_empty() {
        return Err(invalid(&model, "holds no actor.* tensors"));
    }
    fs::create_dir_all(out).map_err(io(out))?;
    let dest = out.join(MODEL);
    Tensor::write_safetensors(&actor, &dest)
        .map_err(|e| invalid(&dest, format!("safetensors write failed: {e}")))?;
    let meta_dest = out.join(META);
    fs::copy(ckpt.join(META), &meta_dest).map_err(io(&meta_dest))?;
    Ok(fs::metadata(&dest).map_err(io(&dest))?.len())
}

pub use deadend_common::net::checkpoint_retention::{Retention, prune};
pub use deadend_common::net::checkpoint_store::{best, latest, list};
