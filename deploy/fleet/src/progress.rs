//! The fleet's progress: one sample a `progress_interval_s` from every role's
//! `/metrics`, appended to `progress.jsonl` and shown on the live bar.

use crate::coordinator::FleetEpisodes;
use crate::roles::Roles;
use deadend_common::net::metrics::names::{actor, eval, learner, replay};
use deadend_common::net::metrics_http::{MetricsText, scrape};
use serde::Serialize;
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

/// One progress sample, a line of `progress.jsonl`.
#[derive(Debug, Clone, Default, Serialize)]
pub(crate) struct Progress {
    pub(crate) t: f64,
    pub(crate) env_steps: u64,
    pub(crate) env_steps_per_second: f64,
    pub(crate) stored: u64,
    pub(crate) updates: u64,
    pub(crate) updates_per_second: f64,
    pub(crate) policy_version: u64,
    pub(crate) actor_version_min: u64,
    pub(crate) actor_version_max: u64,
    pub(crate) episodes: u64,
    /// Over the fleet's last 200 training episodes: outcome rates, mean return and
    /// collisions.
    pub(crate) recent_goal_rate: f64,
    pub(crate) recent_crash_rate: f64,
    pub(crate) recent_timeout_rate: f64,
    pub(crate) recent_return: f64,
    pub(crate) recent_collisions: f64,
    pub(crate) tier: String,
    pub(crate) restarts: u32,
    /// Checkpoints the evaluator scored, the newest one's validation success rate and
    /// the best so far.
    pub(crate) evaluated: u64,
    pub(crate) eval_score: f64,
    pub(crate) eval_best: f64,
    /// The learner's last update: temperature, mean Q, critic and actor loss.
    pub(crate) alpha: f64,
    pub(crate) mean_q: f64,
    pub(crate) critic_loss: f64,
    pub(crate) actor_loss: f64,
    /// Actor seconds by part (sim, policy, scenarios, send, other), summed over live actors.
    pub(crate) actor_seconds: [f64; 5],
    pub(crate) actor_steps_live: u64,
}

/// Turns scrapes into [`Progress`] samples and appends them to `progress.jsonl`.
pub(crate) struct ProgressSampler {
    t0: Instant,
    /// Where a resumed run's curves go on from: wall time and env steps of the last
    /// sample of the previous invocation.
    t_off: f64,
    pub(crate) steps_off: u64,
    /// Env steps of earlier incarnations of each actor (their counters restart at 0).
    steps_base: Vec<u64>,
    steps_last: Vec<u64>,
    /// When the last sample was taken, its env steps (this invocation's) and the
    /// learner's update count.
    prev: (Instant, u64, u64),
    /// The learner's update count at this invocation's first sample: a resumed learner
    /// counts on from its checkpoint, and the budget counts this invocation's updates.
    updates_base: Option<u64>,
    log: std::fs::File,
    interval: Duration,
    /// The newest sample.
    pub(crate) last: Progress,
}

impl ProgressSampler {
    /// Opens `progress.jsonl` in `run_dir` (appending to it on a resume).
    pub(crate) fn open(
        run_dir: &Path,
        resuming: bool,
        actors: usize,
        interval: Duration,
    ) -> anyhow::Result<Self> {
        let path = run_dir.join("progress.jsonl");
        let (t_off, steps_off) = if resuming {
            crate::run_folder::last_progress(&path)
        } else {
            (0.0, 0)
        };
        let log = std::fs::OpenOptions::new()
            .create(true)
            .write(true)
            .append(resuming)
            .truncate(!resuming)
            .open(&path)?;
        Ok(Self {
            t0: Instant::now(),
            t_off,
            steps_off,
            steps_base: vec![0; actors],
            steps_last: vec![0; actors],
            prev: (Instant::now(), 0, 0),
            updates_base: None,
            log,
            interval,
            last: Progress::default(),
        })
    }

    /// Seconds since this invocation started.
    pub(crate) fn elapsed(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    /// The run's clock, the `t` of `progress.jsonl` (seconds, across resumes).
    pub(crate) fn clock(&self) -> f64 {
        self.t_off + self.elapsed()
    }

    /// Whether a sample is due.
    pub(crate) fn due(&self) -> bool {
        self.prev.0.elapsed() >= self.interval
    }

    /// Env steps and updates of this invocation at the last sample (the budget's count).
    pub(crate) fn this_run(&self) -> (u64, u64) {
        let base = self.updates_base.unwrap_or(0);
        (self.prev.1, self.prev.2.saturating_sub(base))
    }

    /// Scrapes every role, appends the sample to `progress.jsonl` and returns it.
    pub(crate) fn sample(
        &mut self,
        roles: &Roles,
        ep: FleetEpisodes,
        restarts: u32,
    ) -> anyhow::Result<&Progress> {
        let mut versions = Vec::new();
        let mut actor_seconds = [0.0; 5];
        for (i, actor) in roles.actors.iter().enumerate() {
            let Some(text) = actor.metrics.and_then(|m| scrape(m).ok()) else {
                continue;
            };
            let text = MetricsText::parse(&text);
            for (k, part) in ["sim", "policy", "scenarios", "send", "other"]
                .iter()
                .enumerate()
            {
                actor_seconds[k] += text.sum(actor::SECONDS.name, &format!("part=\"{part}\""));
            }
            let steps = text.sum(actor::ENV_STEPS.name, "") as u64;
            if steps < self.steps_last[i] {
                self.steps_base[i] += self.steps_last[i];
            }
            self.steps_last[i] = steps;
            versions.push(text.sum(actor::POLICY_VERSION.name, "") as u64);
        }
        let env_steps: u64 = self
            .steps_base
            .iter()
            .zip(&self.steps_last)
            .map(|(b, l)| b + l)
            .sum();
        let stored: u64 = roles
            .shards
            .iter()
            .filter_map(|s| s.metrics.and_then(|m| scrape(m).ok()))
            .map(|t| MetricsText::parse(&t).sum(replay::INSERTS.name, "") as u64)
            .sum();
        let lt = roles
            .learner
            .as_ref()
            .and_then(|l| l.metrics)
            .and_then(|m| scrape(m).ok())
            .unwrap_or_default();
        let scraped_learner = !lt.is_empty();
        let lt = MetricsText::parse(&lt);
        let updates = lt.sum(learner::UPDATES.name, "") as u64;
        if scraped_learner && self.updates_base.is_none() {
            self.updates_base = Some(updates);
        }
        let et = roles
            .evaluator
            .as_ref()
            .and_then(|e| e.metrics)
            .and_then(|m| scrape(m).ok())
            .unwrap_or_default();
        let et = MetricsText::parse(&et);
        let dt = self.prev.0.elapsed().as_secs_f64();
        self.last = Progress {
            t: self.t_off + self.elapsed(),
            env_steps: self.steps_off + env_steps,
            env_steps_per_second: env_steps.saturating_sub(self.prev.1) as f64 / dt,
            stored,
            updates,
            updates_per_second: updates.saturating_sub(self.prev.2) as f64 / dt,
            policy_version: lt.sum(learner::POLICY_VERSION.name, "") as u64,
            actor_version_min: versions.iter().copied().min().unwrap_or(0),
            actor_version_max: versions.iter().copied().max().unwrap_or(0),
            episodes: ep.episodes,
            recent_goal_rate: ep.recent_goal_rate,
            recent_crash_rate: ep.recent_crash_rate,
            recent_timeout_rate: ep.recent_timeout_rate,
            recent_return: ep.mean_return_recent,
            recent_collisions: ep.recent_collisions,
            tier: ep.tier.name().into(),
            restarts,
            evaluated: et.sum(eval::CHECKPOINTS.name, "") as u64,
            eval_score: et.sum(eval::SUCCESS_RATE.name, ""),
            eval_best: et.sum(eval::BEST_SUCCESS_RATE.name, ""),
            alpha: lt.sum(learner::ALPHA.name, ""),
            mean_q: lt.sum(learner::MEAN_Q.name, ""),
            critic_loss: lt.sum(learner::CRITIC_LOSS.name, ""),
            actor_loss: lt.sum(learner::ACTOR_LOSS.name, ""),
            actor_seconds,
            actor_steps_live: self.steps_last.iter().sum(),
        };
        self.prev = (Instant::now(), env_steps, updates);
        writeln!(self.log, "{}", serde_json::to_string(&self.last)?)?;
        Ok(&self.last)
    }
}

/// The live bar's line for a sample.
pub(crate) fn bar_message(p: &Progress) -> String {
    format!(
        "{:.0} steps/s | {} updates ({:.0}/s) | goal {:.0}% crash {:.0}% timeout {:.0}% return {:.1} | tier {} | val {:.1}% (best {:.1}%) | α {:.3} Q {:.1} | v{} (actors {}–{}) | restarts {}",
        p.env_steps_per_second,
        p.updates,
        p.updates_per_second,
        100.0 * p.recent_goal_rate,
        100.0 * p.recent_crash_rate,
        100.0 * p.recent_timeout_rate,
        p.recent_return,
        p.tier,
        100.0 * p.eval_score,
        100.0 * p.eval_best,
        p.alpha,
        p.mean_q,
        p.policy_version,
        p.actor_version_min,
        p.actor_version_max,
        p.restarts
    )
}
