//! Which learner checkpoints stay on disk (issue 39): a bound on the disk that keeps
//! what others read. With `keep_last` N > 0 a checkpoint folder keeps
//!
//! ```text
//!  the newest N                          what a restart resumes from
//!  the `keep_top` best by validation     what the final selection rescores (its top five)
//!  every one that was ever the best      what `best` named to a reader at some moment
//!  one a minute of the first `curve_s`   the time-to-target curve's points
//!  seconds of training
//! ```
//!
//! and removes the rest, so a run of any length holds at most N + `keep_top` +
//! `curve_s`/60 + the best's changes. `keep_last` 0 keeps everything (the default: a
//! 19-minute run writes about 20 checkpoints of 4 MB).

pub use super::checkpoint_store::WAS_BEST;
use super::checkpoint_store::{StoreError, best, eval_record, list, read_meta};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The key in `meta.json` `metrics` with the seconds of training it had when written.
pub const TRAINED_S: &str = "trained_s";

/// The retention rule (the learner's `checkpoint.keep_last`, `keep_top`, `keep_curve_s`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Retention {
    /// The newest kept (0: keep every checkpoint, the rest of the rule unused).
    pub keep_last: usize,
    /// The best kept by validation score.
    pub keep_top: usize,
    /// Seconds of training whose checkpoints are thinned to one a minute and kept.
    pub curve_s: f64,
}

/// The checkpoints `rule` keeps among `all` (oldest first), given each one's validation
/// score, whether it was ever the best, and its seconds of training.
fn kept(all: &[PathBuf], rule: &Retention) -> Result<BTreeSet<PathBuf>, StoreError> {
    let mut keep: BTreeSet<PathBuf> = all
        .iter()
        .skip(all.len().saturating_sub(rule.keep_last))
        .cloned()
        .collect();
    let mut scored = Vec::new();
    let mut next_minute = 0.0;
    for p in all {
        let meta = read_meta(p)?;
        if meta[WAS_BEST].as_bool() == Some(true) {
            keep.insert(p.clone());
        }
        if let Some(s) = eval_record(p)? {
            scored.push((s, p));
        }
        // The first checkpoint at or past each whole minute of training.
        if let Some(t) = meta["metrics"][TRAINED_S].as_f64()
            && t < rule.curve_s
            && t >= next_minute
        {
            keep.insert(p.clone());
            next_minute = (t / 60.0).floor() * 60.0 + 60.0;
        }
    }
    // Best first; among equals the newest, as `best` picks.
    scored.sort_by(|(a, pa), (b, pb)| {
        if a.at_least(b) && b.at_least(a) {
            pb.cmp(pa)
        } else if a.at_least(b) {
            std::cmp::Ordering::Less
        } else {
            std::cmp::Ordering::Greater
        }
    });
    keep.extend(scored.iter().take(rule.keep_top).map(|(_, p)| (*p).clone()));
    Ok(keep)
}

/// Removes the checkpoints of `dir` that `rule` does not keep; returns them. The best
/// by validation is never removed.
pub fn prune(dir: &Path, rule: &Retention) -> Result<Vec<PathBuf>, StoreError> {
    if rule.keep_last == 0 {
        return Ok(Vec::new());
    }
    let all = list(dir)?;
    let mut keep = kept(&all, rule)?;
    if let Ok(b) = best(dir) {
        keep.insert(b);
    }
    let mut removed = Vec::new();
    for p in all.into_iter().filter(|p| !keep.contains(p)) {
        std::fs::remove_dir_all(&p).map_err(|source| StoreError::Io {
            path: p.clone(),
            source,
        })?;
        removed.push(p);
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::checkpoint_store::{EvalScore, record_eval, step_name};

    /// A checkpoint folder with only its meta.json: `trained_s` of training.
    fn checkpoint(dir: &Path, step: u64, trained_s: f64) -> PathBuf {
        let p = dir.join(step_name(step));
        std::fs::create_dir_all(&p).unwrap();
        let meta = serde_json::json!({"updates": step, "metrics": {TRAINED_S: trained_s}});
        std::fs::write(p.join("meta.json"), meta.to_string()).unwrap();
        p
    }

    fn names(ps: &[PathBuf]) -> Vec<u64> {
        ps.iter()
            .map(|p| {
                p.file_name().unwrap().to_str().unwrap()[5..]
                    .parse()
                    .unwrap()
            })
            .collect()
    }

    #[test]
    fn the_rule_keeps_the_newest_the_top_the_ever_best_and_a_curve_point_a_minute() {
        let dir = tempfile::tempdir().unwrap();
        // A checkpoint every 20 s for 10 minutes: steps 1..=30.
        let all: Vec<PathBuf> = (1..=30)
            .map(|k| checkpoint(dir.path(), k, 20.0 * k as f64))
            .collect();
        // Scored in order: 5 the best first (ever best), then 12, then 20 best overall;
        // 25 and 26 second and third.
        for (k, s) in [
            (5, 0.5),
            (8, 0.3),
            (12, 0.7),
            (20, 0.9),
            (25, 0.85),
            (26, 0.8),
        ] {
            record_eval(
                &all[k - 1],
                &EvalScore {
                    success_rate: s,
                    ..Default::default()
                },
            )
            .unwrap();
        }
        let rule = Retention {
            keep_last: 2,
            keep_top: 3,
            curve_s: 240.0,
        };
        let removed = prune(dir.path(), &rule).unwrap();
        let left = names(&list(dir.path()).unwrap());
        // Curve: 20 s (the first, minute 0), 60, 120, 180 s (steps 1, 3, 6, 9); the
        // ever-best 5, 12 and 20; the top three 20, 25, 26; the newest 29, 30.
        assert_eq!(left, [1, 3, 5, 6, 9, 12, 20, 25, 26, 29, 30]);
        assert_eq!(removed.len(), 30 - left.len());
        // Pruning again removes nothing; keep_last 0 keeps all.
        assert!(prune(dir.path(), &rule).unwrap().is_empty());
        let off = Retention {
            keep_last: 0,
            ..rule
        };
        assert!(prune(dir.path(), &off).unwrap().is_empty());
    }
}
