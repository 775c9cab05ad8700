//! A folder of learner checkpoints, `DIR/step-000012000/{model.safetensors, meta.json}`,
//! as every role sees it without libtorch: listing, `latest`/`best`, retention, and
//! moving one checkpoint as a single message (a bundle) so evaluators on other hosts
//! can pull it from the learner's zenoh queryable.

use crate::wire::WireMessage;
use crate::wire::checkpoint_bundle::CheckpointBundle;
use std::fs;
use std::path::{Path, PathBuf};

pub const MODEL_FILE: &str = "model.safetensors";
pub const META_FILE: &str = "meta.json";
/// The query path under the namespace: `NAMESPACE/checkpoints/{latest,best,step/N}`.
pub const QUERY_PATH: &str = "checkpoints";
/// The key in `meta.json` that says a checkpoint, when it was scored, set its folder's
/// record success rate (the retention rule keeps every such one).
pub const WAS_BEST: &str = "was_best";
/// The file an evaluator writes into a checkpoint as it begins to score it: the
/// retention rule keeps the checkpoint until the score is in, or until the claim is
/// [`SCORING_CLAIM_TTL`] old (its evaluator died).
pub const SCORING_FILE: &str = "scoring";
/// How long a claim without a score holds a checkpoint (scoring one takes 20–120 s).
pub const SCORING_CLAIM_TTL: std::time::Duration = std::time::Duration::from_secs(1800);

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {detail}")]
    Invalid { path: PathBuf, detail: String },
    #[error("no checkpoint {what:?} in {dir}")]
    Missing { dir: PathBuf, what: String },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The folder name of the checkpoint after `updates` updates.
pub fn step_name(updates: u64) -> String {
    format!("step-{updates:09}")
}

/// Checkpoint folders in `dir` (complete ones: with `meta.json`), oldest first.
pub fn list(dir: &Path) -> Result<Vec<PathBuf>, StoreError> {
    let mut out: Vec<PathBuf> = fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("step-"))
                && p.join(META_FILE).exists()
        })
        .collect();
    out.sort();
    Ok(out)
}

fn missing(dir: &Path, what: &str) -> StoreError {
    StoreError::Missing {
        dir: dir.to_path_buf(),
        what: what.into(),
    }
}

/// The newest checkpoint.
pub fn latest(dir: &Path) -> Result<PathBuf, StoreError> {
    list(dir)?.pop().ok_or_else(|| missing(dir, "latest"))
}

/// Notes that an evaluator begins scoring `ckpt` (see [`SCORING_FILE`]).
pub fn claim_scoring(ckpt: &Path) -> Result<(), StoreError> {
    let path = ckpt.join(SCORING_FILE);
    fs::write(&path, std::process::id().to_string()).map_err(io(&path))
}

/// Whether an evaluator claimed `ckpt` for scoring less than `ttl` ago.
pub fn scoring_claimed(ckpt: &Path, ttl: std::time::Duration) -> bool {
    fs::metadata(ckpt.join(SCORING_FILE))
        .and_then(|m| m.modified())
        .is_ok_and(|t| t.elapsed().is_ok_and(|age| age < ttl))
}

/// A checkpoint's `meta.json` as JSON (config, counters, metrics, eval score).
pub fn read_meta(ckpt: &Path) -> Result<serde_json::Value, StoreError> {
    let path = ckpt.join(META_FILE);
    let text = fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| StoreError::Invalid {
        path: path.clone(),
        detail: e.to_string(),
    })
}

/// What an evaluator measured on a checkpoint: success rate first, then, to tell
/// equal rates apart, fewer collisions and fewer steps (means over the trials).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EvalScore {
    pub success_rate: f64,
    pub mean_collisions: f64,
    pub mean_steps: f64,
}

impl EvalScore {
    /// Whether `self` is at least as good as `other`: higher success, then fewer
    /// collisions, then fewer steps.
    pub fn at_least(&self, other: &EvalScore) -> bool {
        let key = |s: &EvalScore| (s.success_rate, -s.mean_collisions, -s.mean_steps);
        key(self).partial_cmp(&key(other)) != Some(std::cmp::Ordering::Less)
    }

    /// The worse of two scores (`self` among equals): what a checkpoint scored on two
    /// robots is worth to a user who puts it on either.
    pub fn worse(self, other: EvalScore) -> EvalScore {
        if other.at_least(&self) { self } else { other }
    }
}

/// The `eval_score` in a checkpoint's `meta.json`, if it has one.
pub fn eval_score(ckpt: &Path) -> Result<Option<f64>, StoreError> {
    Ok(eval_record(ckpt)?.map(|s| s.success_rate))
}

/// The full evaluation of a checkpoint (`eval_score`, `eval_collisions`, `eval_steps`
/// in meta.json; the last two count as 0 when absent).
pub fn eval_record(ckpt: &Path) -> Result<Option<EvalScore>, StoreError> {
    record_under(ckpt, "eval")
}

/// The final selection's evaluation of a checkpoint (`final_score`, `final_collisions`,
/// `final_steps`: `deadend-eval --select`), if it has one.
pub fn final_record(ckpt: &Path) -> Result<Option<EvalScore>, StoreError> {
    record_under(ckpt, "final")
}

fn record_under(ckpt: &Path, prefix: &str) -> Result<Option<EvalScore>, StoreError> {
    let m = read_meta(ckpt)?;
    let f = |k: &str| m.get(format!("{prefix}_{k}")).and_then(|s| s.as_f64());
    Ok(f("score").map(|success_rate| EvalScore {
        success_rate,
        mean_collisions: f("collisions").unwrap_or(0.0),
        mean_steps: f("steps").unwrap_or(0.0),
    }))
}

/// Writes the final selection's evaluation into a checkpoint's `meta.json` (or, with
/// `None`, removes an earlier one), atomically, the rest kept.
pub fn record_final(ckpt: &Path, score: Option<&EvalScore>) -> Result<(), StoreError> {
    let mut v = read_meta(ckpt)?;
    let keys = ["final_score", "final_collisions", "final_steps"];
    match (score, v.as_object_mut()) {
        (Some(s), _) => {
            v["final_score"] = serde_json::json!(s.success_rate);
            v["final_collisions"] = serde_json::json!(s.mean_collisions);
            v["final_steps"] = serde_json::json!(s.mean_steps);
        }
        (None, Some(map)) => {
            if keys.iter().all(|k| !map.contains_key(*k)) {
                return Ok(());
            }
            for k in keys {
                map.remove(k);
            }
        }
        (None, None) => return Ok(()),
    }
    let path = ckpt.join(META_FILE);
    let bytes = serde_json::to_vec_pretty(&v).expect("JSON value serialises");
    crate::atomic_file::write_atomic(&path, &bytes).map_err(io(&path))
}

/// Writes `eval_score` into a checkpoint's `meta.json` (atomically, the rest kept):
/// what an evaluator reports, so that [`best`] and [`prune`] go by it.
pub fn record_eval_score(ckpt: &Path, score: f64) -> Result<(), StoreError> {
    record_eval(
        ckpt,
        &EvalScore {
            success_rate: score,
            ..Default::default()
        },
    )
}

/// Writes a whole [`EvalScore`] into a checkpoint's `meta.json`, atomically; when its
/// success rate is above every other score in its folder, marks it (`was_best`), which
/// retention keeps. A checkpoint that only ties the record, or beats it on collisions
/// or steps, becomes [`best`] but is not marked: near 100 % that happened at most
/// checkpoints of a soak, and every one kept grew the disk without bound.
pub fn record_eval(ckpt: &Path, score: &EvalScore) -> Result<(), StoreError> {
    record_eval_and(ckpt, score, |_| {})
}

/// [`record_eval`] that also sets what `more` writes into the meta, in the same write.
fn record_eval_and(
    ckpt: &Path,
    score: &EvalScore,
    more: impl FnOnce(&mut serde_json::Value),
) -> Result<(), StoreError> {
    let folder = ckpt.parent().unwrap_or(Path::new("."));
    let mut record = f64::NEG_INFINITY;
    for p in list(folder)?
        .iter()
        .filter(|p| p.file_name() != ckpt.file_name())
    {
        if let Some(s) = eval_record(p)? {
            record = record.max(s.success_rate);
        }
    }
    let mut v = read_meta(ckpt)?;
    v["eval_score"] = serde_json::json!(score.success_rate);
    v["eval_collisions"] = serde_json::json!(score.mean_collisions);
    v["eval_steps"] = serde_json::json!(score.mean_steps);
    // A rate read back from meta.json can be one ULP off the one computed (serde_json's
    // float parsing): a tie must not read as a rise. Rates are k of n trials, n ≪ 10⁹.
    if score.success_rate > record + 1e-9 {
        v[WAS_BEST] = serde_json::json!(true);
    }
    more(&mut v);
    write_meta(ckpt, &v)
}

/// Records a score an evaluator on another host measured on checkpoint `step-N` of
/// `dir` (`N`: the score's updates): as its `eval_*`, which `best` ranks, when it was
/// measured on `run_slice` (the run's own evaluator settings) or when none is given;
/// else under `other_evals`, kept but never ranked, since scores on different slices do
/// not compare. Returns whether it became the checkpoint's score.
pub fn record_remote_eval(
    dir: &Path,
    score: &crate::wire::validation_score::ValidationScore,
    run_slice: Option<&serde_json::Value>,
) -> Result<bool, StoreError> {
    let ckpt = dir.join(step_name(score.updates));
    let slice: serde_json::Value =
        serde_json::from_str(&score.slice).map_err(|e| StoreError::Invalid {
            path: ckpt.clone(),
            detail: format!("a score whose slice is not JSON: {e}"),
        })?;
    if !ckpt.join(META_FILE).exists() {
        return Err(missing(dir, &format!("step/{}", score.updates)));
    }
    let measured = EvalScore {
        success_rate: score.success_rate,
        mean_collisions: score.mean_collisions,
        mean_steps: score.mean_steps,
    };
    if run_slice.is_none_or(|s| *s == slice) {
        record_eval_and(&ckpt, &measured, |v| v["eval_slice"] = slice)?;
        return Ok(true);
    }
    let mut v = read_meta(&ckpt)?;
    let entry = serde_json::json!({"slice": slice, "success_rate": measured.success_rate,
        "mean_collisions": measured.mean_collisions, "mean_steps": measured.mean_steps});
    match v["other_evals"].as_array_mut() {
        Some(list) => list.push(entry),
        None => v["other_evals"] = serde_json::json!([entry]),
    }
    write_meta(&ckpt, &v)?;
    Ok(false)
}

fn write_meta(ckpt: &Path, v: &serde_json::Value) -> Result<(), StoreError> {
    let path = ckpt.join(META_FILE);
    let bytes = serde_json::to_vec_pretty(v).expect("JSON value serialises");
    crate::atomic_file::write_atomic(&path, &bytes).map_err(io(&path))
}

/// The checkpoint with the best evaluation ([`EvalScore::at_least`]; the newest among
/// equals): by the final selection's scores when the folder has any, else by the
/// evaluator's.
pub fn best(dir: &Path) -> Result<PathBuf, StoreError> {
    let all = list(dir)?;
    for record in [final_record, eval_record] {
        let mut best: Option<(EvalScore, &PathBuf)> = None;
        for p in &all {
            if let Some(s) = record(p)?
                && best.as_ref().is_none_or(|(b, _)| s.at_least(b))
            {
                best = Some((s, p));
            }
        }
        if let Some((_, p)) = best {
            return Ok(p.clone());
        }
    }
    Err(missing(dir, "best"))
}

/// `latest`, `best` or `step/N`.
pub fn resolve(dir: &Path, what: &str) -> Result<PathBuf, StoreError> {
    match what {
        "latest" => latest(dir),
        "best" => best(dir),
        _ => {
            let n: u64 = what
                .strip_prefix("step/")
                .and_then(|n| n.parse().ok())
                .ok_or_else(|| missing(dir, what))?;
            let p = dir.join(step_name(n));
            if p.join(META_FILE).exists() {
                Ok(p)
            } else {
                Err(missing(dir, what))
            }
        }
    }
}

/// One checkpoint as one message ([`CheckpointBundle`]).
pub fn bundle(ckpt: &Path) -> Result<Vec<u8>, StoreError> {
    let meta_path = ckpt.join(META_FILE);
    let model_path = ckpt.join(MODEL_FILE);
    let meta = fs::read(&meta_path).map_err(io(&meta_path))?;
    let model = fs::read(&model_path).map_err(io(&model_path))?;
    Ok(CheckpointBundle { meta, model }.encode())
}

/// Writes a bundle into `dest/NAME/` (through a hidden `.partial` folder and a rename)
/// and returns that folder.
pub fn unbundle(bytes: &[u8], dest: &Path, name: &str) -> Result<PathBuf, StoreError> {
    let bad = |detail: &str| StoreError::Invalid {
        path: dest.join(name),
        detail: detail.into(),
    };
    let CheckpointBundle { meta, model } =
        CheckpointBundle::decode(bytes).map_err(|e| bad(&e.to_string()))?;
    serde_json::from_slice::<serde_json::Value>(&meta).map_err(|e| bad(&e.to_string()))?;
    fs::create_dir_all(dest).map_err(io(dest))?;
    let tmp = dest.join(format!(".{name}.partial"));
    let out = dest.join(name);
    let _ = fs::remove_dir_all(&tmp);
    fs::create_dir_all(&tmp).map_err(io(&tmp))?;
    fs::write(tmp.join(MODEL_FILE), model).map_err(io(&tmp))?;
    fs::write(tmp.join(META_FILE), meta).map_err(io(&tmp))?;
    if out.exists() {
        fs::remove_dir_all(&out).map_err(io(&out))?;
    }
    fs::rename(&tmp, &out).map_err(io(&out))?;
    Ok(out)
}

/// Serves `dir` on the learner's zenoh queryable `NAMESPACE/checkpoints/**`.
#[cfg(feature = "net")]
pub fn serve(
    transport: &crate::net::transport::Transport,
    dir: PathBuf,
) -> Result<crate::net::transport::QueryServer, crate::net::transport::TransportError> {
    transport.serve_queries(QUERY_PATH, move |what| match what.strip_prefix("name/") {
        // `name/latest`: just the folder's name, so a puller fetches only what is new.
        Some(rest) => resolve(&dir, rest)
            .ok()
            .and_then(|p| Some(p.file_name()?.to_string_lossy().as_bytes().to_vec())),
        None => resolve(&dir, what).ok().and_then(|p| bundle(&p).ok()),
    })
}

/// Pulls the learner's newest checkpoint into `dest/step-N/` unless `dest` has it
/// already; returns the folder when a new one arrived.
#[cfg(feature = "net")]
pub fn pull_newest(
    transport: &crate::net::transport::Transport,
    dest: &Path,
    timeout: std::time::Duration,
) -> Result<Option<PathBuf>, PullError> {
    let Some(name) = transport.query(QUERY_PATH, "name/latest", timeout)? else {
        return Ok(None);
    };
    let name = String::from_utf8_lossy(&name).into_owned();
    let Some(updates) = name
        .strip_prefix("step-")
        .and_then(|n| n.parse::<u64>().ok())
    else {
        return Err(StoreError::Invalid {
            path: dest.join(&name),
            detail: "the learner named a checkpoint that is not step-N".into(),
        }
        .into());
    };
    if dest.join(&name).join(META_FILE).exists() {
        return Ok(None);
    }
    let Some(bytes) = transport.query(QUERY_PATH, &format!("step/{updates}"), timeout)? else {
        return Ok(None);
    };
    Ok(Some(unbundle(&bytes, dest, &step_name(updates))?))
}

/// Why a pull failed.
#[cfg(feature = "net")]
#[derive(Debug, thiserror::Error)]
pub enum PullError {
    #[error(transparent)]
    Transport(#[from] crate::net::transport::TransportError),
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// Pulls checkpoint `what` (`latest`, `best`, `step/N`) from a learner into `dest`;
/// `None` when the learner has no such checkpoint or did not answer in `timeout`.
#[cfg(feature = "net")]
pub fn pull(
    transport: &crate::net::transport::Transport,
    what: &str,
    dest: &Path,
    timeout: std::time::Duration,
) -> Result<Option<PathBuf>, PullError> {
    let Some(bytes) = transport.query(QUERY_PATH, what, timeout)? else {
        return Ok(None);
    };
    let name = format!("pulled-{}", what.replace('/', "-"));
    Ok(Some(unbundle(&bytes, dest, &name)?))
}
