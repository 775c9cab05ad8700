//! What a finished run reports: `summary.json` and the table `deadend-fleet` prints.

use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Where an actor's time per env step goes, µs (summed over actors, divided by their
/// env steps).
#[derive(Debug, Clone, Default, Serialize)]
pub struct StepCost {
    pub sim_us: f64,
    pub policy_us: f64,
    pub scenarios_us: f64,
    pub send_us: f64,
    pub other_us: f64,
}

/// What a finished run reports (also written to `summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct FleetSummary {
    pub seconds: f64,
    pub env_steps: u64,
    pub env_steps_per_second: f64,
    /// Transitions the shards stored.
    pub stored: u64,
    pub updates: u64,
    pub updates_per_second: f64,
    /// The learner's libtorch threads at its end (the start-up trial's choice under
    /// `threads = 0`); none when it did not report.
    pub learner_threads: Option<i32>,
    pub policy_version: u64,
    /// Newest version any actor acted with, and the oldest among the actors.
    pub actor_versions: (u64, u64),
    pub episodes: u64,
    pub goals: u64,
    pub recent_goal_rate: f64,
    pub tier: String,
    pub tier_changes: Vec<(String, u64)>,
    pub restarts: BTreeMap<String, u32>,
    /// Actor time per env step, from the actors' last scrape.
    pub step_cost: StepCost,
    pub learner_checkpoint: Option<String>,
    /// Checkpoints the evaluator scored and the best validation success rate.
    pub evaluated: u64,
    pub eval_best: f64,
    /// Every process exited 0 after SIGTERM.
    pub clean_shutdown: bool,
    /// Seconds from each role's SIGTERM to its exit at the fleet's stop.
    pub stop_seconds: BTreeMap<String, f64>,
    pub stop_reason: String,
    pub run_dir: PathBuf,
}

/// The summary as a Markdown table.
pub fn summary_table(s: &FleetSummary) -> String {
    let restarts: u32 = s.restarts.values().sum();
    let rows = [
        (
            "wall time",
            format!("{:.1} s ({})", s.seconds, s.stop_reason),
        ),
        (
            "env steps",
            format!("{} ({:.0}/s)", s.env_steps, s.env_steps_per_second),
        ),
        ("transitions stored by the shards", s.stored.to_string()),
        (
            "learner updates",
            match s.learner_threads {
                Some(t) => format!("{} ({:.1}/s, {t} threads)", s.updates, s.updates_per_second),
                None => format!("{} ({:.1}/s)", s.updates, s.updates_per_second),
            },
        ),
        (
            "policy version (learner / actors newest–oldest)",
            format!(
                "{} / {}–{}",
                s.policy_version, s.actor_versions.0, s.actor_versions.1
            ),
        ),
        (
            "training episodes (goals)",
            format!("{} ({})", s.episodes, s.goals),
        ),
        (
            "goal rate, last 200 episodes",
            format!("{:.1} %", 100.0 * s.recent_goal_rate),
        ),
        (
            "tier (changes at episode)",
            format!("{} {:?}", s.tier, s.tier_changes),
        ),
        ("restarts", restarts.to_string()),
        (
            "actor time per env step: sim / policy / scenario generation / send (incl. rate-limit waits) / other",
            format!(
                "{:.1} / {:.1} / {:.1} / {:.1} / {:.1} µs",
                s.step_cost.sim_us,
                s.step_cost.policy_us,
                s.step_cost.scenarios_us,
                s.step_cost.send_us,
                s.step_cost.other_us
            ),
        ),
        (
            "learner checkpoint",
            s.learner_checkpoint
                .clone()
                .unwrap_or_else(|| "none".into()),
        ),
        (
            "checkpoints scored by the evaluator (best validation success)",
            format!("{} ({:.1} %)", s.evaluated, 100.0 * s.eval_best),
        ),
        ("clean shutdown", s.clean_shutdown.to_string()),
        (
            "slowest stop after SIGTERM",
            s.stop_seconds
                .iter()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map_or("–".into(), |(role, t)| format!("{role}, {t:.2} s")),
        ),
    ];
    let mut out = String::from("| | |\n|---|---|\n");
    for (k, v) in rows {
        out.push_str(&format!("| {k} | {v} |\n"));
    }
    out
}
