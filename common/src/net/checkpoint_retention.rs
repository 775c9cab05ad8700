//! Which learner checkpoints stay on disk (issue 39): a bound on the disk that keeps
//! what others read. With `keep_last` N > 0 a checkpoint folder keeps
//!
//! ```text
//!  the newest N                          what a restart resumes from
//!  the `keep_top` best by validation     what the final selection rescores (its top five)
//!  every one that set a record           what `best` named to a reader at some moment
//!    success rate when scored            (a tie or a win on collisions alone: top N)
//!  one a minute of the first `curve_s`   the time-to-target curve's points
//!  seconds of training
//!  every one an evaluator is scoring     its score is recorded into it
//! ```
//!
//! and removes the rest, so a run of any length holds at most N + `keep_top` +
//! `curve_s`/60 + the record's rises (at most one per distinct rate of the validation
//! slice; 23 of the 30-minute soak's 263 scores, the last at minute 15, when the rate
//! reached 100 %) + those being scored. `keep_last` 0 keeps everything (the default: a
//! 19-minute run writes about 20 checkpoints of 4 MB).

pub use super::checkpoint_store::WAS_BEST;
use super::checkpoint_store::{
    SCORING_CLAIM_TTL, StoreError, best, eval_record, list, read_meta, scoring_claimed,
};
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
        match eval_record(p)? {
            Some(s) => scored.push((s, p)),
            None if scoring_claimed(p, SCORING_CLAIM_TTL) => {
                keep.insert(p.clone());
            }
            None => {}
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
    use crate::net::checkpoint_store::{
        EvalScore, SCORING_FILE, claim_scoring, record_eval, step_name,
    };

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
    fn the_rule_keeps_the_newest_the_top_the_records_and_a_curve_point_a_minute() {
        let dir = tempfile::tempdir().unwrap();
        // A checkpoint every 20 s for 10 minutes: steps 1..=30.
        let all: Vec<PathBuf> = (1..=30)
            .map(|k| checkpoint(dir.path(), k, 20.0 * k as f64))
            .collect();
        // Scored in order: 5 the first record, then 12, then 20 best overall;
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
        // records 5, 12 and 20; the top three 20, 25, 26; the newest 29, 30.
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

    /// Near 100 % most checkpoints tie the record or win on collisions alone (the soak:
    /// 20 of 28 kept were marked): only a rise of the record marks one. A checkpoint an
    /// evaluator has begun to score stays until its score is in (the soak lost six
    /// mid-scoring), or until the claim is too old to be a live evaluator's.
    #[test]
    fn only_records_are_marked_and_a_claimed_checkpoint_waits_for_its_score() {
        let dir = tempfile::tempdir().unwrap();
        let all: Vec<PathBuf> = (1..=9)
            .map(|k| checkpoint(dir.path(), k, 1000.0 + k as f64))
            .collect();
        let score = |k: usize, success_rate: f64, mean_collisions: f64| {
            let s = EvalScore {
                success_rate,
                mean_collisions,
                ..Default::default()
            };
            record_eval(&all[k - 1], &s).unwrap();
        };
        // Rates as an evaluator computes them, k of 900: some do not survive the trip
        // through meta.json to the last bit (serde_json reads them one ULP off).
        let (a, b) = (894.0 / 900.0, 899.0 / 900.0);
        score(1, a, 0.5); // a record
        score(2, a, 0.1); // a tie with fewer collisions: best, not a record
        score(3, b, 0.2); // a record
        score(4, b, 0.0); // a tie: best, not a record
        let marked = |k: usize| read_meta(&all[k - 1]).unwrap()[WAS_BEST].as_bool() == Some(true);
        assert_eq!(
            (1..=4).map(marked).collect::<Vec<_>>(),
            [true, false, true, false]
        );
        assert_eq!(best(dir.path()).unwrap(), all[3]);
        // 6 is being scored; 5 was claimed and then scored; 7's claim is 31 minutes old.
        for k in [5, 6, 7] {
            claim_scoring(&all[k - 1]).unwrap();
        }
        let old = std::time::SystemTime::now() - std::time::Duration::from_secs(31 * 60);
        std::fs::File::options()
            .write(true)
            .open(all[6].join(SCORING_FILE))
            .unwrap()
            .set_modified(old)
            .unwrap();
        score(5, 0.5, 0.0);
        let rule = Retention {
            keep_last: 2,
            keep_top: 1,
            curve_s: 0.0,
        };
        prune(dir.path(), &rule).unwrap();
        // The records 1 and 3, the best 4 (the top one), the claimed 6, the newest 8, 9.
        assert_eq!(names(&list(dir.path()).unwrap()), [1, 3, 4, 6, 8, 9]);
        // Once 6 is scored, its claim no longer holds it.
        score(6, 0.6, 0.0);
        prune(dir.path(), &rule).unwrap();
        assert_eq!(names(&list(dir.path()).unwrap()), [1, 3, 4, 8, 9]);
    }
}
