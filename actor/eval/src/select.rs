//! The run's final choice of checkpoint. While a run trains, the evaluator scores each
//! checkpoint on its validation slice (900 training-stream instances); above 99 % that
//! separates checkpoints by a trial or two. So once training is over, the `top` best by
//! that score are scored again on a larger slice of the training stream under another
//! master seed, and that score (`final_score` in `meta.json`) decides which checkpoint
//! `best` names. The benchmark never chooses.
//!
//! Across runs, [`rank`] scores checkpoints that each run's selection already chose (or
//! an exported policy) on a third, larger slice under a master seed of its own: every
//! candidate was chosen on the first two, so those would flatter the luckiest.

use super::watch::score_for_robot;
use deadend_common::net::checkpoint_store::{self, EvalScore, eval_record, record_final};
use deadend_common::sim::conditions::RobotConditions;
use deadend_common::world::scenario::Scenario;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Defaults of `deadend-eval --select`.
pub const DEFAULT_TOP: usize = 5;
pub const DEFAULT_INSTANCES: usize = 5_400;
/// The selection slice's master seed: not the watch slice's 7777, so the two slices
/// hold different instances.
pub const DEFAULT_SEED: u64 = 8_888;

/// Defaults of `deadend-eval rank`: 18,000 instances (the 95 % interval of a success
/// rate near 99.8 % is about ±0.07 points, against ±0.12 on the selection's 5,400),
/// under a master seed neither the watch slice (7777) nor the selection (8888) uses.
pub const RANK_INSTANCES: usize = 18_000;
pub const RANK_SEED: u64 = 9_999;

/// One candidate of the selection.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub checkpoint: PathBuf,
    pub updates: u64,
    /// The evaluator's score during the run (validation slice).
    pub validation: ScoreRow,
    /// The selection slice's (for a robot: the worse of the two below).
    pub selection: ScoreRow,
    /// For a robot: the ideal robot's score on the selection slice (none otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ideal: Option<ScoreRow>,
    /// For a robot: its score on the selection slice (none otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot: Option<ScoreRow>,
    pub chosen: bool,
}

/// An [`EvalScore`] as written out.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ScoreRow {
    pub success_rate: f64,
    pub mean_collisions: f64,
    pub mean_steps: f64,
}

impl From<EvalScore> for ScoreRow {
    fn from(s: EvalScore) -> Self {
        Self {
            success_rate: s.success_rate,
            mean_collisions: s.mean_collisions,
            mean_steps: s.mean_steps,
        }
    }
}

/// Scores the `top` checkpoints of `dir` by their validation score on `scenarios`
/// (with `robot`, the worse of the ideal robot's and that robot's score),
/// records each one's score as its `final_score` (and clears any older final score of
/// the others), writes `dir/selection.json`, and returns the candidates, best first.
pub fn select(
    dir: &Path,
    top: usize,
    scenarios: &[Scenario],
    robot: Option<&RobotConditions>,
) -> anyhow::Result<Vec<Candidate>> {
    anyhow::ensure!(top >= 1, "select --top must be at least 1");
    let mut ranked: Vec<(PathBuf, EvalScore)> = Vec::new();
    for p in checkpoint_store::list(dir)? {
        if let Some(s) = eval_record(&p)? {
            ranked.push((p, s));
        }
    }
    anyhow::ensure!(
        !ranked.is_empty(),
        "no checkpoint in {} has a validation score (the fleet's evaluator writes one \
         into each checkpoint's meta.json as eval_score)",
        dir.display()
    );
    // Best first; among equals the newest first, as `best` breaks ties.
    ranked.reverse();
    ranked.sort_by(|a, b| better_first(&a.1, &b.1));
    // record_final(None) leaves a meta.json without a final score untouched.
    for (p, _) in &ranked[top.min(ranked.len())..] {
        record_final(p, None)?;
    }
    ranked.truncate(top);
    let mut out = Vec::with_capacity(ranked.len());
    for (p, validation) in ranked {
        let scored = score_for_robot(&p, scenarios, robot)?;
        let score = scored.worth();
        record_final(&p, Some(&score))?;
        tracing::info!(checkpoint = %p.display(), validation = validation.success_rate,
            selection = score.success_rate, "scored for the selection");
        let updates = updates_of(&p)?;
        out.push((
            score,
            Candidate {
                checkpoint: p,
                updates,
                validation: validation.into(),
                selection: score.into(),
                ideal: scored.robot.map(|_| scored.ideal.score.into()),
                robot: scored.robot.map(Into::into),
                chosen: false,
            },
        ));
    }
    let chosen = checkpoint_store::best(dir)?;
    out.sort_by(|a, b| better_first(&a.0, &b.0));
    let mut out: Vec<Candidate> = out.into_iter().map(|(_, c)| c).collect();
    for c in &mut out {
        c.chosen = c.checkpoint == chosen;
    }
    let path = dir.join("selection.json");
    std::fs::write(&path, serde_json::to_vec_pretty(&out)?)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    Ok(out)
}

/// One checkpoint of a ranking across runs.
#[derive(Debug, Clone, Serialize)]
pub struct Ranked {
    pub checkpoint: PathBuf,
    pub updates: u64,
    /// The observation layout its checkpoint names (and the slice fed it).
    pub observation: &'static str,
    /// What the ranking orders by: the ideal robot's score, or with a robot's
    /// conditions the worse of that and theirs.
    pub score: ScoreRow,
    /// The ideal robot's and, when ranked for a robot, that robot's.
    pub ideal: ScoreRow,
    pub robot: Option<ScoreRow>,
}

/// Scores each checkpoint on `scenarios` (on the ideal robot and, with `robot`, under
/// those conditions too, keeping the worse) and returns them best first (success, then
/// fewer collisions, then fewer steps; equals keep the order given). Unlike [`select`],
/// it writes nothing into the checkpoints: they belong to other runs.
pub fn rank(
    checkpoints: &[PathBuf],
    scenarios: &[Scenario],
    robot: Option<&RobotConditions>,
) -> anyhow::Result<Vec<Ranked>> {
    anyhow::ensure!(
        !checkpoints.is_empty(),
        "rank needs at least one checkpoint"
    );
    let mut out = Vec::with_capacity(checkpoints.len());
    for p in checkpoints {
        let scored = score_for_robot(p, scenarios, robot)?;
        let score = scored.worth();
        let updates = updates_of(p)?;
        tracing::info!(checkpoint = %p.display(), success = score.success_rate,
            collisions = score.mean_collisions, "scored for the ranking");
        out.push((
            score,
            Ranked {
                checkpoint: p.clone(),
                updates,
                observation: scored.ideal.observation.layout(),
                score: score.into(),
                ideal: scored.ideal.score.into(),
                robot: scored.robot.map(Into::into),
            },
        ));
    }
    out.sort_by(|a, b| better_first(&a.0, &b.0));
    Ok(out.into_iter().map(|(_, r)| r).collect())
}

/// The ranking as a Markdown table, best first.
pub fn rank_table(ranked: &[Ranked], instances: usize) -> String {
    let for_robot = ranked.iter().any(|r| r.robot.is_some());
    let mut s = format!(
        "| rank | checkpoint | observation | updates | {instances} instances: success % | collisions | steps |{}\n|---|---|---|---|---|---|---|{}\n",
        if for_robot {
            " ideal % | robot % |"
        } else {
            ""
        },
        if for_robot { "---|---|" } else { "" }
    );
    for (i, r) in ranked.iter().enumerate() {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {:.3} | {:.1} |",
            i + 1,
            r.checkpoint.display(),
            r.observation,
            r.updates,
            100.0 * r.score.success_rate,
            r.score.mean_collisions,
            r.score.mean_steps,
        ));
        if let Some(robot) = &r.robot {
            s.push_str(&format!(
                " {:.2} | {:.2} |",
                100.0 * r.ideal.success_rate,
                100.0 * robot.success_rate
            ));
        }
        s.push('\n');
    }
    s
}

/// The learner updates a checkpoint's `meta.json` records (0 where it has none).
fn updates_of(ckpt: &Path) -> anyhow::Result<u64> {
    Ok(checkpoint_store::read_meta(ckpt)?["updates"]
        .as_u64()
        .unwrap_or(0))
}

/// Orders the better score first ([`EvalScore::at_least`]), equals as equal.
fn better_first(a: &EvalScore, b: &EvalScore) -> std::cmp::Ordering {
    match (a.at_least(b), b.at_least(a)) {
        (true, false) => std::cmp::Ordering::Less,
        (false, true) => std::cmp::Ordering::Greater,
        _ => std::cmp::Ordering::Equal,
    }
}

/// The candidates as a Markdown table.
/// Selected for a robot, the ideal robot's and the robot's scores stand beside the worse.
pub fn table(candidates: &[Candidate], instances: usize) -> String {
    let for_robot = candidates.iter().any(|c| c.robot.is_some());
    let mut s = format!(
        "| checkpoint | updates | validation % (collisions) | selection, {instances} instances % (collisions) |{} chosen |\n|---|---|---|---|{}---|\n",
        if for_robot {
            " ideal % (collisions) | robot % (collisions) |"
        } else {
            ""
        },
        if for_robot { "---|---|" } else { "" },
    );
    let cell = |r: &ScoreRow| format!("{:.2} ({:.3})", 100.0 * r.success_rate, r.mean_collisions);
    for c in candidates {
        let both = match (&c.ideal, &c.robot) {
            (Some(i), Some(r)) => format!(" {} | {} |", cell(i), cell(r)),
            _ if for_robot => " | |".to_string(),
            _ => String::new(),
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} |{both} {} |\n",
            c.checkpoint
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
            c.updates,
            cell(&c.validation),
            cell(&c.selection),
            if c.chosen { "**yes**" } else { "" }
        ));
    }
    s
}
