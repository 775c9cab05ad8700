//! Brings a fleet up (on one host, or this host's part of a fleet across hosts: the
//! router, shards, then the learner, the evaluator, the curriculum coordinator, then
//! the actors; docs/hosts.md), supervises it (a process that dies is restarted by
//! its role's rule, and the restart counted), samples progress, and stops it in order
//! when the budget is spent or Ctrl-C comes: actors first, then the learner, the
//! evaluator and the shards, which checkpoint on the way out.
//!
//! ```text
//! start ─▶ ┌ supervise ─▶ sample progress ┐ ─▶ stop ─▶ summarise
//!          └──────── until the budget ◀───┘
//!
//! RUN_DIR/config.toml        the resolved fleet config     /roles/*.toml  role configs
//!        /commit.txt         the commit of each start      (re-run: --config RUN_DIR/config.toml)
//!        /logs/NAME.log      each process's output
//!        /learner/step-N/    learner checkpoints           /shard-I/  shard checkpoints
//!        /episodes/*.mcap    recorded episodes             /progress.jsonl, /summary.json
//! ```

use crate::config::FleetConfig;
use crate::coordinator::Coordinator;
use crate::process::{RoleSpec, Supervised};
use crate::progress::{ProgressSampler, bar_message};
use crate::role_specs::RoleSpecs;
use crate::roles::{Roles, Slot};
use crate::run_folder;
pub use crate::summary::{FleetSummary, StepCost, summary_table};
use anyhow::{Context, bail};
use deadend_common::net::lifecycle::{ActorStopped, EvaluatorStopped, LearnerStopped};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Runs the fleet until its budget is spent or `stop` is set.
pub fn run(
    cfg: FleetConfig,
    stop: Arc<AtomicBool>,
    show_progress: bool,
) -> anyhow::Result<FleetSummary> {
    let mut fleet = Fleet::start(cfg, show_progress)?;
    let stop_reason = loop {
        if stop.load(Ordering::Relaxed) {
            break "interrupted".to_string();
        }
        std::thread::sleep(fleet.interval.min(Duration::from_millis(200)));
        fleet.supervise()?;
        if let Some(chaos) = fleet.chaos.as_mut() {
            chaos.tick(&mut fleet.roles, fleet.progress.clock())?;
        }
        if let Some(reason) = fleet.sample_progress()? {
            break reason;
        }
    };
    let seconds = fleet.progress.elapsed();
    let clean = fleet.stop(&stop_reason)?;
    fleet.summarise(Outcome {
        seconds,
        stop_reason,
        clean,
    })
}

/// How the loop ended: training seconds (the stop not counted), why, and whether every
/// process exited 0.
struct Outcome {
    seconds: f64,
    stop_reason: String,
    clean: bool,
}

/// A running fleet between the steps of its loop.
struct Fleet {
    cfg: FleetConfig,
    specs: RoleSpecs,
    roles: Roles,
    /// The curriculum coordinator runs beside the learner.
    coordinator: Option<Coordinator>,
    coordinator_stop: Arc<AtomicBool>,
    logs: PathBuf,
    targets_path: PathBuf,
    ready_timeout: Duration,
    interval: Duration,
    progress: ProgressSampler,
    bar: indicatif::ProgressBar,
    show_progress: bool,
    /// The tier last written to `curriculum.json`.
    saved_tier: String,
    /// Kills on purpose (`--chaos SEED`).
    chaos: Option<crate::chaos::Chaos>,
}

/// The run folder's own files before anything starts: `logs/`, the resolved config
/// (`config.toml`, under this run's namespace) and the commit of this start; returns
/// that resolved config.
fn prepare_run_folder(cfg: &FleetConfig, namespace: &str) -> anyhow::Result<FleetConfig> {
    let run_dir = &cfg.run_dir;
    let logs = run_dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let mut resolved = cfg.resolved()?;
    resolved.namespace = Some(namespace.to_string());
    std::fs::write(
        run_dir.join("config.toml"),
        toml::to_string_pretty(&resolved)?,
    )?;
    run_folder::record_commit(run_dir)?;
    Ok(resolved)
}

/// The live progress bar over the env-step budget (a spinner without one), or a hidden
/// one with `--no-progress`.
fn progress_bar(show: bool, env_steps: Option<u64>) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let b = match env_steps {
        Some(n) => indicatif::ProgressBar::new(n),
        None => indicatif::ProgressBar::new_spinner(),
    };
    b.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} env steps  {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    b
}

impl Fleet {
    /// Prepares the run folder and starts every role in order, each once it is ready.
    fn start(mut cfg: FleetConfig, show_progress: bool) -> anyhow::Result<Self> {
        cfg.validate()?;
        cfg.derive_seeds();
        let run_dir = cfg.run_dir.clone();
        let logs = run_dir.join("logs");
        let namespace = cfg.namespace();
        let resolved = prepare_run_folder(&cfg, &namespace)?;
        // A run folder that already holds learner checkpoints is a resume: the learner
        // continues from its newest, the curriculum from its saved tier, and the actors
        // act with the policy at once instead of repeating the random warm-up.
        let resuming =
            deadend_common::net::checkpoint_store::latest(&run_dir.join("learner")).is_ok();
        let mut curriculum = cfg.curriculum;
        if let Some(t) = run_folder::saved_tier(&run_dir)? {
            tracing::info!(tier = t.name(), "curriculum resumes at its saved tier");
            curriculum.start = t;
        }
        let specs = RoleSpecs::new(&resolved, &namespace, run_dir.join("roles"))?;

        let ready_timeout = Duration::from_secs_f64(cfg.supervise.ready_timeout_s);
        let started = |spec: RoleSpec| -> anyhow::Result<Supervised> {
            let mut p = Supervised::start(spec, &logs)?;
            p.wait_ready(ready_timeout)?;
            tracing::info!(role = %p.spec.name, metrics = ?p.metrics, "up");
            Ok(p)
        };
        use crate::hosts::HostRole;
        // The router first, so that every zenoh session finds it.
        let router = specs.router()?.map(started).transpose()?;
        let shards = if cfg.runs(HostRole::Shards) {
            (0..cfg.shards.count)
                .map(|i| started(specs.shard(i)?))
                .collect::<anyhow::Result<Vec<_>>>()?
        } else {
            Vec::new()
        };
        let learner = if cfg.runs(HostRole::Learner) {
            Some(started(specs.learner()?)?)
        } else {
            None
        };
        let evaluator = if cfg.runs(HostRole::Evaluator) {
            specs.evaluator()?.map(started).transpose()?
        } else {
            None
        };
        let coordinator_stop = Arc::new(AtomicBool::new(false));
        let coordinator = if learner.is_some() {
            Some(Coordinator::start(
                &specs.transport("coordinator"),
                curriculum,
                coordinator_stop.clone(),
            )?)
        } else {
            None
        };
        let start_tier = curriculum.start;
        let actor_ids = cfg.actor_ids();
        let actors = actor_ids
            .iter()
            .map(|&i| started(specs.actor(i, start_tier, resuming)?))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let roles = Roles {
            router,
            shards,
            learner,
            evaluator,
            actors,
            actor_ids,
        };
        let targets_path = run_dir.join("prometheus-targets.json");
        run_folder::write_targets(roles.all(), &targets_path)?;

        let bar = progress_bar(show_progress, cfg.budget.env_steps);
        let interval = Duration::from_secs_f64(cfg.progress_interval_s);
        let progress = ProgressSampler::open(&run_dir, resuming, roles.actors.len(), interval)?;
        let chaos = crate::chaos::Chaos::new(&cfg.chaos, &run_dir, progress.clock());
        Ok(Self {
            specs,
            roles,
            coordinator,
            coordinator_stop,
            logs,
            targets_path,
            ready_timeout,
            interval,
            progress,
            bar,
            show_progress,
            saved_tier: start_tier.name().to_string(),
            chaos,
            cfg,
        })
    }

    /// Restarts what died, each role by its rule: shards and the evaluator as they were,
    /// the learner from its newest checkpoint, an actor at the current tier without the
    /// warm-up. A process restarted `max_restarts` times within `restart_window_s` that
    /// dies again ends the run with an error; deaths from chaos kills do not count. A
    /// restart is not waited for: the loop goes on sampling progress and restarting other
    /// roles, and notes the restart once its ready line has come (an evaluator takes
    /// about 25 s; waiting for it held up a learner killed beside it).
    fn supervise(&mut self) -> anyhow::Result<()> {
        let tier = self.tier();
        let mut ready_again = false;
        for slot in self.roles.slots() {
            let actor_id = match slot {
                Slot::Actor(i) => Some(self.roles.actor_ids[i]),
                _ => None,
            };
            let process = self.roles.get(slot);
            let Some(status) = process.exited()? else {
                if let Some(r) = process.restarting {
                    if process.ready_line().is_some() {
                        process.restarting = None;
                        ready_again = true;
                        // Seconds on the run's clock: when the death was seen, and until
                        // the role was ready again (what `deadend-fleet chaos-report` reads).
                        let line = serde_json::json!({"t_s": r.died_at, "role": process.spec.name,
                            "down_s": self.progress.clock() - r.died_at, "restarts": process.restarts,
                            "ready": true});
                        run_folder::append_line(&self.cfg.run_dir.join("restarts.jsonl"), &line)?;
                    } else if r.since.elapsed() >= self.ready_timeout {
                        bail!(
                            "{} not ready within {:?} of its restart (log {})",
                            process.spec.name,
                            self.ready_timeout,
                            process.log.display()
                        );
                    }
                }
                continue;
            };
            let s = &self.cfg.supervise;
            let window =
                (s.restart_window_s > 0.0).then(|| Duration::from_secs_f64(s.restart_window_s));
            let recent = process.restarts_within(window);
            if !process.killed_on_purpose() && recent >= s.max_restarts {
                let within = window.map_or("in this run".to_string(), |w| {
                    format!("within {} s", w.as_secs())
                });
                bail!(
                    "{} died ({status}) after {recent} restarts {within}; giving up. Its last error: {} (log {})",
                    process.spec.name,
                    process.last_error().unwrap_or_else(|| "none logged".into()),
                    process.log.display()
                );
            }
            tracing::warn!(role = %process.spec.name, %status, "died; restarting");
            let died_at = self.progress.clock();
            // Died again before its restart was ready: that outage ends here, unready,
            // and is written now, so that a kill during a restart keeps its own line.
            if let Some(r) = process.restarting.take() {
                let line = serde_json::json!({"t_s": r.died_at, "role": process.spec.name,
                    "down_s": died_at - r.died_at, "restarts": process.restarts, "ready": false});
                run_folder::append_line(&self.cfg.run_dir.join("restarts.jsonl"), &line)?;
            }
            // Shards, the router and the evaluator come back as they were; the learner
            // resumes from its newest checkpoint, an actor at the current tier without
            // the warm-up.
            match (slot, actor_id) {
                (Slot::Learner, _) => process.spec = self.specs.learner()?,
                (Slot::Actor(_), Some(id)) => process.spec = self.specs.actor(id, tier, true)?,
                _ => {}
            }
            process.restart(&self.logs)?;
            process.restarting = Some(crate::process::Restarting {
                died_at,
                since: std::time::Instant::now(),
            });
        }
        if ready_again {
            run_folder::write_targets(self.roles.all(), &self.targets_path)?;
        }
        Ok(())
    }

    /// The coordinator's view of the episodes; on a host without the learner, none
    /// (the tier as the file starts it).
    fn episodes(&self) -> crate::coordinator::FleetEpisodes {
        match &self.coordinator {
            Some(c) => c.stats(),
            None => crate::coordinator::FleetEpisodes::at(self.cfg.curriculum.start),
        }
    }

    fn tier(&self) -> deadend_common::world::scenario::Tier {
        self.episodes().tier
    }

    /// When a sample is due: scrapes every role, logs and shows the sample, saves a
    /// tier change, and says why to stop if a budget is spent.
    fn sample_progress(&mut self) -> anyhow::Result<Option<String>> {
        if !self.progress.due() {
            return Ok(None);
        }
        let restarts = self.roles.restarts();
        let p = self
            .progress
            .sample(&self.roles, self.episodes(), restarts)?
            .clone();
        let (env_steps, updates) = self.progress.this_run();
        self.bar.set_position(env_steps);
        self.bar.set_message(bar_message(&p));
        if p.tier != self.saved_tier {
            run_folder::save_tier(&self.cfg.run_dir, &p.tier)?;
            self.saved_tier = p.tier.clone();
        }
        if !self.show_progress {
            tracing::info!(steps = p.env_steps, steps_per_s = p.env_steps_per_second as u64, updates = p.updates, version = p.policy_version, goal_rate = p.recent_goal_rate, tier = %p.tier, "progress");
        }
        let b = &self.cfg.budget;
        Ok(if b.env_steps.is_some_and(|n| env_steps >= n) {
            Some("env-step budget".into())
        } else if b.updates.is_some_and(|n| updates >= n) {
            Some("update budget".into())
        } else if b.seconds.is_some_and(|s| self.progress.elapsed() >= s) {
            Some("time budget".into())
        } else {
            None
        })
    }

    /// Stops every role in order: actors (no more data), learner (its final checkpoint),
    /// evaluator (once it has scored that checkpoint), shards (checkpoint). Returns
    /// whether every process exited 0.
    fn stop(&mut self, reason: &str) -> anyhow::Result<bool> {
        self.bar.finish_and_clear();
        tracing::info!(%reason, "stopping the fleet");
        let timeout = Duration::from_secs_f64(self.cfg.supervise.stop_timeout_s);
        let r = &mut self.roles;
        let mut clean = stop_all(r.actors.iter_mut().chain(r.learner.iter_mut()), timeout)?;
        self.await_final_score();
        let r = &mut self.roles;
        let rest = r.evaluator.iter_mut().chain(r.shards.iter_mut());
        clean &= stop_all(rest.chain(r.router.iter_mut()), timeout)?;
        Ok(clean)
    }

    /// Between the learner's stop and the evaluator's: waits until the evaluator has
    /// scored the learner's final checkpoint (its `eval_score` in that checkpoint's
    /// `meta.json`), for `supervise.final_score_timeout_s` at most, so that checkpoint
    /// can be chosen too. The evaluator itself stops within a trial of SIGTERM, scored
    /// or not.
    fn await_final_score(&mut self) {
        use deadend_common::net::checkpoint_store::{eval_score, latest};
        let Some(evaluator) = self.roles.evaluator.as_mut() else {
            return;
        };
        let settings = self.specs.evaluator_config();
        let Some(last) = settings.dir.as_deref().and_then(|d| latest(d).ok()) else {
            return;
        };
        let scored = || matches!(eval_score(&last), Ok(Some(_)));
        let timeout = Duration::from_secs_f64(self.cfg.supervise.final_score_timeout_s);
        let t0 = std::time::Instant::now();
        while !scored() {
            if t0.elapsed() >= timeout || !matches!(evaluator.exited(), Ok(None)) {
                tracing::warn!(checkpoint = %last.display(), waited_s = t0.elapsed().as_secs_f64(), "the evaluator did not score the final checkpoint; stopping it");
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        tracing::info!(checkpoint = %last.display(), waited_s = t0.elapsed().as_secs_f64(), "the evaluator scored the final checkpoint");
    }

    /// Writes `summary.json` from the roles' stopped lines and the last sample, and
    /// draws the training curves.
    fn summarise(self, outcome: Outcome) -> anyhow::Result<FleetSummary> {
        let Outcome {
            seconds,
            stop_reason,
            clean,
        } = outcome;
        self.coordinator_stop.store(true, Ordering::Relaxed);
        let ep = match self.coordinator {
            Some(c) => c.join()?,
            None => crate::coordinator::FleetEpisodes::at(self.cfg.curriculum.start),
        };
        let roles = &self.roles;
        let learner_line = roles
            .learner
            .as_ref()
            .and_then(|l| l.stopped::<LearnerStopped>());
        let evaluator_line = roles
            .evaluator
            .as_ref()
            .and_then(|e| e.stopped::<EvaluatorStopped>());
        let versions: Vec<u64> = roles
            .actors
            .iter()
            .filter_map(|a| a.stopped::<ActorStopped>().map(|s| s.policy_version))
            .collect();
        let p = &self.progress.last;
        let run_steps = p.env_steps.saturating_sub(self.progress.steps_off);
        let run_dir = self.cfg.run_dir.clone();
        let summary = FleetSummary {
            seconds,
            env_steps: run_steps,
            env_steps_per_second: run_steps as f64 / seconds.max(1e-9),
            stored: p.stored,
            updates: learner_line.as_ref().map_or(p.updates, |l| l.updates),
            updates_per_second: self.progress.this_run().1 as f64 / seconds.max(1e-9),
            learner_threads: learner_line.as_ref().and_then(|l| l.threads),
            policy_version: learner_line
                .as_ref()
                .map_or(p.policy_version, |l| l.policy_version),
            actor_versions: (
                versions.iter().copied().max().unwrap_or(0),
                versions.iter().copied().min().unwrap_or(0),
            ),
            episodes: ep.episodes,
            goals: ep.goals,
            recent_goal_rate: ep.recent_goal_rate,
            tier: ep.tier.name().into(),
            tier_changes: ep
                .changes
                .iter()
                .map(|(t, n)| (t.name().to_string(), *n))
                .collect(),
            step_cost: {
                let per = |x: f64| 1e6 * x / p.actor_steps_live.max(1) as f64;
                let [sim, policy, scenarios, send, other] = p.actor_seconds;
                StepCost {
                    sim_us: per(sim),
                    policy_us: per(policy),
                    scenarios_us: per(scenarios),
                    send_us: per(send),
                    other_us: per(other),
                }
            },
            restarts: roles
                .all()
                .map(|r| (r.spec.name.clone(), r.restarts))
                .collect(),
            learner_checkpoint: learner_line
                .and_then(|l| l.checkpoint)
                .map(|c| c.to_string_lossy().into_owned()),
            // The evaluator's own count, which includes the learner's final checkpoint.
            evaluated: evaluator_line
                .as_ref()
                .map_or(p.evaluated, |e| e.evaluated as u64),
            eval_best: evaluator_line.map_or(p.eval_best, |e| e.best),
            clean_shutdown: clean,
            stop_seconds: roles
                .all()
                .filter_map(|r| Some((r.spec.name.clone(), r.stop_seconds?)))
                .collect(),
            stop_reason,
            run_dir: run_dir.clone(),
        };
        std::fs::write(
            run_dir.join("summary.json"),
            serde_json::to_string_pretty(&summary)?,
        )?;
        match crate::plot::plot_run(&run_dir) {
            Ok(paths) => tracing::info!(?paths, "training curves drawn"),
            Err(e) => tracing::warn!(error = %e, "cannot draw the training curves"),
        }
        Ok(summary)
    }
}

/// SIGTERM to each in turn, each waited for (`timeout`, then killed); whether every one
/// exited 0.
fn stop_all<'a>(
    processes: impl Iterator<Item = &'a mut Supervised>,
    timeout: Duration,
) -> anyhow::Result<bool> {
    let mut clean = true;
    for p in processes {
        let status = p.stop(timeout)?;
        if !status.success() {
            tracing::warn!(role = %p.spec.name, %status, "unclean exit");
            clean = false;
        }
    }
    Ok(clean)
}
