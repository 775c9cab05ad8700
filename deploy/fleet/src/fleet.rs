//! Brings a local fleet up (shards, then the learner, the curriculum coordinator, then
//! the actors), supervises it (a process that dies is restarted, the learner from its
//! newest checkpoint, and the restart counted), shows progress, and stops it in order
//! when the budget is spent or Ctrl-C comes: actors first, then the learner and the
//! shards, which checkpoint on the way out.
//!
//! ```text
//! RUN_DIR/config.toml        the resolved fleet config
//!        /logs/NAME.log      each process's output
//!        /learner/step-N/    learner checkpoints       /shard-I/  shard checkpoints
//!        /episodes/*.mcap    recorded episodes         /progress.jsonl, /summary.json
//! ```

use crate::config::FleetConfig;
use crate::coordinator::{Coordinator, FleetEpisodes};
use crate::process::{RoleSpec, Supervised};
use anyhow::{Context, bail};
use deadend_common::metrics_http::{metric_sum, scrape};
use deadend_common::transport::TransportConfig;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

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
    pub stop_reason: String,
    pub run_dir: PathBuf,
}

/// One progress sample, a line of `progress.jsonl`.
#[derive(Debug, Clone, Default, Serialize)]
struct Progress {
    t: f64,
    env_steps: u64,
    env_steps_per_second: f64,
    stored: u64,
    updates: u64,
    updates_per_second: f64,
    policy_version: u64,
    actor_version_min: u64,
    actor_version_max: u64,
    episodes: u64,
    /// Over the fleet's last 200 training episodes: outcome rates, mean return and
    /// collisions.
    recent_goal_rate: f64,
    recent_crash_rate: f64,
    recent_timeout_rate: f64,
    recent_return: f64,
    recent_collisions: f64,
    tier: String,
    restarts: u32,
    /// Checkpoints the evaluator scored, the newest one's validation success rate and
    /// the best so far.
    evaluated: u64,
    eval_score: f64,
    eval_best: f64,
    /// The learner's last update: temperature, mean Q, critic and actor loss.
    alpha: f64,
    mean_q: f64,
    critic_loss: f64,
    actor_loss: f64,
    /// Actor seconds by part (sim, policy, scenarios, send, other), summed over live actors.
    actor_seconds: [f64; 5],
    actor_steps_live: u64,
}

fn binary(dir: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let p = dir.join(name);
    if !p.exists() {
        bail!(
            "{} not found: build the workspace first (cargo build --release) or set bin_dir",
            p.display()
        );
    }
    Ok(p)
}

struct Roles {
    shards: Vec<Supervised>,
    learner: Supervised,
    evaluator: Option<Supervised>,
    actors: Vec<Supervised>,
}

impl Roles {
    fn all_mut(&mut self) -> impl Iterator<Item = &mut Supervised> {
        self.shards
            .iter_mut()
            .chain(std::iter::once(&mut self.learner))
            .chain(self.evaluator.iter_mut())
            .chain(self.actors.iter_mut())
    }
}

/// The tier a resumed run's curriculum starts at (`RUN_DIR/curriculum.json`).
fn saved_tier(run_dir: &Path) -> anyhow::Result<Option<deadend_common::scenario::Tier>> {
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
            deadend_common::scenario::Tier::ALL
                .into_iter()
                .find(|x| x.name() == t)
        })
        .with_context(|| format!("{}: no valid \"tier\"", path.display()))?;
    Ok(Some(tier))
}

fn save_tier(run_dir: &Path, tier: &str) -> anyhow::Result<()> {
    let body = serde_json::json!({ "tier": tier });
    deadend_common::atomic_file::write_atomic(
        &run_dir.join("curriculum.json"),
        serde_json::to_string_pretty(&body)?.as_bytes(),
    )?;
    Ok(())
}

/// Wall time and env steps of the last sample in `progress.jsonl` (zeros if none).
fn last_progress(path: &Path) -> (f64, u64) {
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
fn write_role_configs(cfg: &FleetConfig, actor: &Path, learner: &Path) -> anyhow::Result<()> {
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
        deadend_common::observation::LAYOUT.into(),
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
fn write_targets(roles: &mut Roles, path: &Path) -> anyhow::Result<()> {
    let targets: Vec<serde_json::Value> = roles
        .all_mut()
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

/// Runs the fleet until its budget is spent or `stop` is set.
pub fn run(
    mut cfg: FleetConfig,
    stop: Arc<AtomicBool>,
    show_progress: bool,
) -> anyhow::Result<FleetSummary> {
    cfg.validate()?;
    cfg.derive_seeds();
    let run_dir = cfg.run_dir.clone();
    let logs = run_dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let namespace = cfg.namespace();
    let mut resolved = cfg.clone();
    resolved.namespace = Some(namespace.clone());
    std::fs::write(
        run_dir.join("config.toml"),
        toml::to_string_pretty(&resolved)?,
    )?;
    // A run folder that already holds learner checkpoints is a resume: the learner
    // continues from its newest, the curriculum from its saved tier, and the actors act
    // with the policy at once instead of repeating the random warm-up.
    let learner_dir = run_dir.join("learner");
    let resuming = deadend_common::checkpoint_store::latest(&learner_dir).is_ok();
    let mut curriculum = cfg.curriculum;
    if let Some(t) = saved_tier(&run_dir)? {
        tracing::info!(tier = t.name(), "curriculum resumes at its saved tier");
        curriculum.start = t;
    }
    let roles_dir = run_dir.join("roles");
    std::fs::create_dir_all(&roles_dir)?;
    let actor_toml = roles_dir.join("actor.toml");
    let learner_toml = roles_dir.join("learner.toml");
    write_role_configs(&resolved, &actor_toml, &learner_toml)?;
    let bin_dir = match &cfg.bin_dir {
        Some(d) => d.clone(),
        None => std::env::current_exe()?
            .parent()
            .context("launcher has no folder")?
            .to_path_buf(),
    };
    let (replay_bin, learner_bin, actor_bin) = (
        binary(&bin_dir, "deadend-replay")?,
        binary(&bin_dir, "deadend-learner")?,
        binary(&bin_dir, "deadend-actor")?,
    );
    let eval_bin = if cfg.evaluator.enabled {
        Some(binary(&bin_dir, "deadend-eval")?)
    } else {
        None
    };
    let s = &cfg.shards;
    let shard_spec = |i: u32| RoleSpec {
        name: format!("shard-{i}"),
        program: replay_bin.clone(),
        args: [
            "--shard",
            &i.to_string(),
            "--shards",
            &s.count.to_string(),
            "--namespace",
            &namespace,
            "--capacity",
            &s.capacity.to_string(),
            "--sampler",
            &s.sampler,
            "--min-size",
            &s.min_size.to_string(),
            "--samples-per-insert",
            &s.samples_per_insert.to_string(),
            "--error-buffer",
            &s.error_buffer.to_string(),
            "--checkpoint-dir",
            &run_dir.join(format!("shard-{i}")).to_string_lossy(),
            "--checkpoint-interval",
            &s.checkpoint_interval_s.to_string(),
            "--seed",
            &s.seed.wrapping_add(i as u64).to_string(),
        ]
        .map(String::from)
        .to_vec(),
    };
    let l = &cfg.learner;
    let learner_spec = || {
        let mut args: Vec<String> = [
            "train",
            "--config",
            &learner_toml.to_string_lossy(),
            "--shards",
            &s.count.to_string(),
            "--namespace",
            &namespace,
            "--preset",
            &l.preset,
            "--threads",
            &l.threads.to_string(),
            "--device",
            &l.device,
            "--publish-every",
            &l.publish_every.to_string(),
            "--checkpoint-dir",
            &learner_dir.to_string_lossy(),
            "--checkpoint-every",
            &l.checkpoint_every.to_string(),
            "--seed",
            &l.seed.to_string(),
        ]
        .map(String::from)
        .to_vec();
        if deadend_common::checkpoint_store::latest(&learner_dir).is_ok() {
            args.extend([
                "--resume".into(),
                learner_dir.to_string_lossy().into_owned(),
            ]);
        }
        RoleSpec {
            name: "learner".into(),
            program: learner_bin.clone(),
            args,
        }
    };
    let a = &cfg.actors;
    let episodes_dir = run_dir.join("episodes");
    // `warm`: a policy already exists (a resume, or an actor restarted mid-run).
    let actor_spec = |i: u32, tier: &str, warm: bool| {
        let warmup = if warm { 0 } else { a.warmup_steps };
        let mut args: Vec<String> = [
            "--config",
            &actor_toml.to_string_lossy(),
            "--actor-id",
            &i.to_string(),
            "--shards",
            &s.count.to_string(),
            "--envs",
            &a.envs.to_string(),
            "--seed",
            &a.seed.to_string(),
            "--warmup-steps",
            &warmup.to_string(),
            "--namespace",
            &namespace,
            "--tier",
            tier,
        ]
        .map(String::from)
        .to_vec();
        if a.record_every > 0 {
            args.extend([
                "--record-dir".into(),
                episodes_dir.to_string_lossy().into_owned(),
                "--record-every".into(),
                a.record_every.to_string(),
            ]);
        }
        RoleSpec {
            name: format!("actor-{i}"),
            program: actor_bin.clone(),
            args,
        }
    };

    let ready = Duration::from_secs_f64(cfg.supervise.ready_timeout_s);
    let started = |spec: RoleSpec| -> anyhow::Result<Supervised> {
        let mut p = Supervised::start(spec, &logs)?;
        p.wait_ready(ready)?;
        tracing::info!(role = %p.spec.name, metrics = ?p.metrics, "up");
        Ok(p)
    };
    let shards = (0..s.count)
        .map(|i| started(shard_spec(i)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let learner = started(learner_spec())?;
    let evaluator = match &eval_bin {
        Some(program) => Some(started(RoleSpec {
            name: "evaluator".into(),
            program: program.clone(),
            args: vec![
                "--watch".into(),
                learner_dir.to_string_lossy().into_owned(),
                "--out".into(),
                run_dir.join("eval").to_string_lossy().into_owned(),
                "--validation-seed".into(),
                cfg.evaluator.validation_seed.to_string(),
                "--validation-instances".into(),
                cfg.evaluator.instances.to_string(),
                "--watch-interval".into(),
                cfg.evaluator.interval_s.to_string(),
            ],
        })?),
        None => None,
    };
    let coordinator_stop = Arc::new(AtomicBool::new(false));
    let transport = TransportConfig {
        namespace: namespace.clone(),
        ..Default::default()
    };
    let coordinator = Coordinator::start(&transport, curriculum, coordinator_stop.clone())?;
    let start_tier = curriculum.start.name();
    let mut saved_tier = start_tier.to_string();
    let actors = (0..a.count)
        .map(|i| started(actor_spec(i, start_tier, resuming)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let targets_path = run_dir.join("prometheus-targets.json");
    let mut roles = Roles {
        shards,
        learner,
        evaluator,
        actors,
    };
    write_targets(&mut roles, &targets_path)?;

    let bar = if show_progress {
        let b = match cfg.budget.env_steps {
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
    } else {
        indicatif::ProgressBar::hidden()
    };
    // A resumed run continues its curves: wall time and env steps go on from the last
    // sample of the previous invocation (the budget counts this invocation's).
    let progress_path = run_dir.join("progress.jsonl");
    let (t_off, steps_off) = if resuming {
        last_progress(&progress_path)
    } else {
        (0.0, 0)
    };
    let mut progress_log = std::fs::OpenOptions::new()
        .create(true)
        .write(true)
        .append(resuming)
        .truncate(!resuming)
        .open(&progress_path)?;
    let t0 = Instant::now();
    // Env steps of earlier incarnations of each actor (their counters restart at 0).
    let mut steps_base = vec![0u64; roles.actors.len()];
    let mut steps_last = vec![0u64; roles.actors.len()];
    let mut prev = (Instant::now(), 0u64, 0u64);
    let mut p = Progress::default();
    let interval = Duration::from_secs_f64(cfg.progress_interval_s);
    let stop_reason = loop {
        if stop.load(Ordering::Relaxed) {
            break "interrupted".to_string();
        }
        std::thread::sleep(interval.min(Duration::from_millis(200)));
        // Supervision: restart what died.
        let tier = coordinator.stats().tier;
        let n_shards = roles.shards.len();
        for k in 0..n_shards + 2 + roles.actors.len() {
            // Shards and the evaluator restart as they were; the learner resumes from
            // its newest checkpoint, an actor starts at the current tier.
            let (proc_ref, respawn): (&mut Supervised, Option<RoleSpec>) = if k < n_shards {
                (&mut roles.shards[k], None)
            } else if k == n_shards {
                (&mut roles.learner, Some(learner_spec()))
            } else if k == n_shards + 1 {
                match roles.evaluator.as_mut() {
                    Some(e) => (e, None),
                    None => continue,
                }
            } else {
                let i = k - n_shards - 2;
                (
                    &mut roles.actors[i],
                    Some(actor_spec(i as u32, tier.name(), true)),
                )
            };
            if let Some(status) = proc_ref.exited()? {
                if proc_ref.restarts >= cfg.supervise.max_restarts {
                    bail!(
                        "{} died ({status}) after {} restarts; giving up (logs in {})",
                        proc_ref.spec.name,
                        proc_ref.restarts,
                        logs.display()
                    );
                }
                tracing::warn!(role = %proc_ref.spec.name, %status, "died; restarting");
                if let Some(spec) = respawn {
                    proc_ref.spec = spec;
                }
                proc_ref.restart(&logs)?;
                proc_ref.wait_ready(ready)?;
                write_targets(&mut roles, &targets_path)?;
            }
        }
        if prev.0.elapsed() < interval {
            continue;
        }
        // Progress from everyone's /metrics.
        let mut versions = Vec::new();
        let mut actor_seconds = [0.0; 5];
        for (i, actor) in roles.actors.iter().enumerate() {
            let Some(text) = actor.metrics.and_then(|m| scrape(m).ok()) else {
                continue;
            };
            for (k, part) in ["sim", "policy", "scenarios", "send", "other"]
                .iter()
                .enumerate()
            {
                actor_seconds[k] +=
                    metric_sum(&text, "actor_seconds_total", &format!("part=\"{part}\""));
            }
            let steps = metric_sum(&text, "actor_env_steps_total", "") as u64;
            if steps < steps_last[i] {
                steps_base[i] += steps_last[i];
            }
            steps_last[i] = steps;
            versions.push(metric_sum(&text, "actor_policy_version", "") as u64);
        }
        let env_steps: u64 = steps_base.iter().zip(&steps_last).map(|(b, l)| b + l).sum();
        let stored: u64 = roles
            .shards
            .iter()
            .filter_map(|s| s.metrics.and_then(|m| scrape(m).ok()))
            .map(|t| metric_sum(&t, "replay_inserts_total", "") as u64)
            .sum();
        let lt = roles
            .learner
            .metrics
            .and_then(|m| scrape(m).ok())
            .unwrap_or_default();
        let updates = metric_sum(&lt, "learner_updates_total", "") as u64;
        let et = roles
            .evaluator
            .as_ref()
            .and_then(|e| e.metrics)
            .and_then(|m| scrape(m).ok())
            .unwrap_or_default();
        let dt = prev.0.elapsed().as_secs_f64();
        let ep: FleetEpisodes = coordinator.stats();
        p = Progress {
            t: t_off + t0.elapsed().as_secs_f64(),
            env_steps: steps_off + env_steps,
            env_steps_per_second: env_steps.saturating_sub(prev.1) as f64 / dt,
            stored,
            updates,
            updates_per_second: updates.saturating_sub(prev.2) as f64 / dt,
            policy_version: metric_sum(&lt, "learner_policy_version", "") as u64,
            actor_version_min: versions.iter().copied().min().unwrap_or(0),
            actor_version_max: versions.iter().copied().max().unwrap_or(0),
            episodes: ep.episodes,
            recent_goal_rate: ep.recent_goal_rate,
            recent_crash_rate: ep.recent_crash_rate,
            recent_timeout_rate: ep.recent_timeout_rate,
            recent_return: ep.mean_return_recent,
            recent_collisions: ep.recent_collisions,
            tier: ep.tier.name().into(),
            restarts: roles.all_mut().map(|r| r.restarts).sum(),
            evaluated: metric_sum(&et, "eval_checkpoints_total", "") as u64,
            eval_score: metric_sum(&et, "eval_success_rate", ""),
            eval_best: metric_sum(&et, "eval_best_success_rate", ""),
            alpha: metric_sum(&lt, "learner_alpha", ""),
            mean_q: metric_sum(&lt, "learner_mean_q", ""),
            critic_loss: metric_sum(&lt, "learner_critic_loss", ""),
            actor_loss: metric_sum(&lt, "learner_actor_loss", ""),
            actor_seconds,
            actor_steps_live: steps_last.iter().sum(),
        };
        prev = (Instant::now(), env_steps, updates);
        writeln!(progress_log, "{}", serde_json::to_string(&p)?)?;
        bar.set_position(env_steps);
        bar.set_message(format!(
            "{:.0} steps/s | {} updates ({:.0}/s) | goal {:.0}% crash {:.0}% timeout {:.0}% return {:.1} | tier {} | val {:.1}% (best {:.1}%) | α {:.3} Q {:.1} | v{} (actors {}–{}) | restarts {}",
            p.env_steps_per_second, p.updates, p.updates_per_second, 100.0 * p.recent_goal_rate,
            100.0 * p.recent_crash_rate, 100.0 * p.recent_timeout_rate, p.recent_return,
            p.tier, 100.0 * p.eval_score, 100.0 * p.eval_best, p.alpha, p.mean_q,
            p.policy_version, p.actor_version_min, p.actor_version_max, p.restarts
        ));
        if p.tier != saved_tier {
            save_tier(&run_dir, &p.tier)?;
            saved_tier = p.tier.clone();
        }
        if !show_progress {
            tracing::info!(steps = p.env_steps, steps_per_s = p.env_steps_per_second as u64, updates = p.updates, version = p.policy_version, goal_rate = p.recent_goal_rate, tier = %p.tier, "progress");
        }
        let b = &cfg.budget;
        if b.env_steps.is_some_and(|n| env_steps >= n) {
            break "env-step budget".into();
        }
        if b.updates.is_some_and(|n| updates >= n) {
            break "update budget".into();
        }
        if b.seconds.is_some_and(|s| t0.elapsed().as_secs_f64() >= s) {
            break "time budget".into();
        }
    };
    bar.finish_and_clear();
    tracing::info!(reason = %stop_reason, "stopping the fleet");
    let seconds = t0.elapsed().as_secs_f64();

    // Stop order: actors (no more data), learner (its final checkpoint), evaluator
    // (scores that checkpoint before it exits), shards (checkpoint).
    let timeout = Duration::from_secs_f64(cfg.supervise.stop_timeout_s);
    let mut clean = true;
    for r in roles
        .actors
        .iter_mut()
        .chain(std::iter::once(&mut roles.learner))
        .chain(roles.evaluator.iter_mut())
        .chain(roles.shards.iter_mut())
    {
        let status = r.stop(timeout)?;
        if !status.success() {
            tracing::warn!(role = %r.spec.name, %status, "unclean exit");
            clean = false;
        }
    }
    coordinator_stop.store(true, Ordering::Relaxed);
    let ep = coordinator.join()?;
    let learner_line = roles.learner.stopped_line().unwrap_or_default();
    let evaluator_line = roles
        .evaluator
        .as_ref()
        .and_then(|e| e.stopped_line())
        .unwrap_or_default();
    let versions: Vec<u64> = roles
        .actors
        .iter()
        .filter_map(|a| a.stopped_line().and_then(|v| v["policy_version"].as_u64()))
        .collect();
    let run_steps = p.env_steps.saturating_sub(steps_off);
    let summary = FleetSummary {
        seconds,
        env_steps: run_steps,
        env_steps_per_second: run_steps as f64 / seconds.max(1e-9),
        stored: p.stored,
        updates: learner_line["updates"].as_u64().unwrap_or(p.updates),
        updates_per_second: p.updates as f64 / seconds.max(1e-9),
        policy_version: learner_line["policy_version"]
            .as_u64()
            .unwrap_or(p.policy_version),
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
            .all_mut()
            .map(|r| (r.spec.name.clone(), r.restarts))
            .collect(),
        learner_checkpoint: learner_line["checkpoint"].as_str().map(String::from),
        // The evaluator's own count, which includes the learner's final checkpoint.
        evaluated: evaluator_line["evaluated"].as_u64().unwrap_or(p.evaluated),
        eval_best: evaluator_line["best"].as_f64().unwrap_or(p.eval_best),
        clean_shutdown: clean,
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
            format!("{} ({:.1}/s)", s.updates, s.updates_per_second),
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
    ];
    let mut out = String::from("| | |\n|---|---|\n");
    for (k, v) in rows {
        out.push_str(&format!("| {k} | {v} |\n"));
    }
    out
}
