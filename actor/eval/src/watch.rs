//! The long-lived evaluator: watches the learner's checkpoint folder, evaluates each
//! new checkpoint's policy on a validation slice, writes the success rate into that
//! checkpoint's `meta.json` as `eval_score` (so the learner's retention keeps the best
//! and `best` resolves to it), and exports the score on `/metrics`.
//!
//! The slice comes from the *training* seed stream under its own master seed, laid out
//! like a benchmark generation (tiers × realizations, styles and exits alternating):
//! choosing checkpoints on the held-out benchmark would leak it into training.

use super::{Trial, run_all_until};
use crate::methods::Method;
use crate::methods::learned::{LearnedPolicy, LoadError, load_trained};
use deadend_common::net::checkpoint_store;
use deadend_common::net::metrics::RoleMetrics;
use deadend_common::net::metrics_http::MetricsServer;
use deadend_common::sim::conditions::RobotConditions;
use deadend_common::sim::env::EnvConfig;
use deadend_common::sim::observation::Variant;
use deadend_common::world::generator::{GeneratorConfig, InstanceSpec, generate_all};
use deadend_common::world::scenario::{Scenario, Tier};
use deadend_common::world::seeds::Stream;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// `count` instances laid out like benchmark generations (tiers easy through `last` ×
/// realizations, styles and exits alternating; a generation of the paper's three tiers
/// is 180), drawn from the training stream with master seed `seed`. A count that is not
/// a multiple of a generation takes the first `left / cells` of each cell of the last
/// generation, so every cell stays equal.
pub fn validation_scenarios(seed: u64, count: usize, last: Tier) -> anyhow::Result<Vec<Scenario>> {
    use deadend_common::world::generator::{BENCHMARK_PER_CELL, benchmark_specs_of};
    let tiers = &Tier::ALL[..=last.index() as usize];
    let cells = 2 * tiers.len();
    let per_generation = cells * BENCHMARK_PER_CELL;
    let mut specs: Vec<InstanceSpec> = Vec::with_capacity(count);
    for g in 0..count.div_ceil(per_generation) as u32 {
        let left = count - specs.len();
        let per_cell = (left / cells).clamp(1, BENCHMARK_PER_CELL);
        specs.extend(
            benchmark_specs_of(seed, g, tiers)
                .into_iter()
                .enumerate()
                .filter(|(k, _)| k % BENCHMARK_PER_CELL < per_cell)
                .map(|(_, s)| InstanceSpec {
                    stream: Stream::Training,
                    // Far above any actor's index range (actor A uses A·2⁴⁰ + k).
                    index: (1 << 62) | s.index,
                    ..s
                }),
        );
    }
    Ok(generate_all(&specs, &GeneratorConfig::default())?)
}

/// Writes `eval_score` into a checkpoint's meta.json, atomically.
pub use deadend_common::net::checkpoint_store::record_eval_score as record_score;
use deadend_common::net::checkpoint_store::{EvalScore, record_eval};
use deadend_common::wire::WireMessage;
use deadend_common::wire::validation_score::ValidationScore;

/// Settings of the watch loop.
#[derive(Debug, Clone)]
pub struct WatchConfig {
    pub dir: PathBuf,
    pub scenarios: Vec<Scenario>,
    pub interval: Duration,
    pub out: PathBuf,
    pub metrics_addr: String,
    /// Pull checkpoints from a learner over zenoh into `dir` (across hosts).
    pub pull: Option<deadend_common::net::transport::TransportConfig>,
    /// Select for a robot: score each checkpoint under these conditions too, and record
    /// the worse of the two scores.
    pub robot: Option<RobotConditions>,
    /// The slice and robot the scores are measured on ([`WatchSettings::slice`]), sent
    /// with each score of a pulled checkpoint.
    ///
    /// [`WatchSettings::slice`]: deadend_common::config::evaluator::WatchSettings::slice
    pub slice: serde_json::Value,
}

/// What the watcher did.
#[derive(Debug, Clone, Default)]
pub struct WatchSummary {
    pub evaluated: Vec<(PathBuf, f64)>,
}

/// Evaluates every new checkpoint in `cfg.dir` until `stop`.
pub fn run(
    cfg: WatchConfig,
    stop: Arc<AtomicBool>,
    ready: Option<Box<dyn FnOnce(std::net::SocketAddr) + Send>>,
) -> anyhow::Result<WatchSummary> {
    use deadend_common::net::metrics::names::eval as n;
    let metrics = RoleMetrics::new("evaluator", &[])?;
    let score = metrics.gauge(n::SUCCESS_RATE)?;
    let best = metrics.gauge(n::BEST_SUCCESS_RATE)?;
    let updates = metrics.int_gauge(n::CHECKPOINT_UPDATES)?;
    let version = metrics.int_gauge(n::POLICY_VERSION)?;
    let seconds = metrics.gauge(n::SECONDS)?;
    let count = metrics.counter(n::CHECKPOINTS)?;
    let server = MetricsServer::start(&cfg.metrics_addr, metrics.registry)?;
    std::fs::create_dir_all(&cfg.out)?;
    if let Some(hook) = ready {
        hook(server.addr());
    }
    let puller = match &cfg.pull {
        Some(t) => Some(deadend_common::net::transport::Transport::open(
            &deadend_common::net::transport::TransportConfig {
                backend: deadend_common::net::transport::Backend::Zenoh,
                ..t.clone()
            },
        )?),
        None => None,
    };
    // A pulled checkpoint's score goes home too: the learner records it into its own.
    let mut scores_out = puller
        .as_ref()
        .map(|t| t.publisher(deadend_common::net::transport::Topic::Scores))
        .transpose()?;
    let mut last: Option<PathBuf> = None;
    let mut out = WatchSummary::default();
    let mut best_so_far = f64::NEG_INFINITY;
    // `stop` ends the loop within a trial's time, also in the middle of scoring (that
    // checkpoint stays unscored). The fleet has the learner's final checkpoint scored
    // before it stops the evaluator: it waits for that checkpoint's `eval_score`.
    while !stop.load(Ordering::Relaxed) {
        if let Some(t) = &puller {
            match checkpoint_store::pull_newest(t, &cfg.dir, Duration::from_secs(10)) {
                Ok(Some(p)) => tracing::info!(path = %p.display(), "checkpoint pulled"),
                Ok(None) => {}
                Err(e) => tracing::warn!(error = %e, "cannot pull the newest checkpoint"),
            }
        }
        let newest = checkpoint_store::latest(&cfg.dir).ok();
        let Some(ckpt) = newest.filter(|n| last.as_ref() != Some(n)) else {
            sleep_until(&stop, cfg.interval);
            continue;
        };
        last = Some(ckpt.clone());
        // The learner's retention keeps a claimed checkpoint until its score is in.
        if let Err(e) = checkpoint_store::claim_scoring(&ckpt) {
            tracing::warn!(path = %ckpt.display(), error = %e, "cannot claim the checkpoint for scoring (pruned?)");
            continue;
        }
        let t0 = Instant::now();
        let scored = match score_for_robot_until(&ckpt, &cfg.scenarios, cfg.robot.as_ref(), &stop) {
            Ok(Some(s)) => s,
            Ok(None) => {
                tracing::info!(path = %ckpt.display(), "stopped while scoring; this checkpoint stays unscored");
                break;
            }
            Err(e) => {
                // Pruned under our feet, or half-written: the next one will do.
                tracing::warn!(path = %ckpt.display(), error = %e, "cannot load checkpoint");
                continue;
            }
        };
        let Scored {
            trials, version: v, ..
        } = scored.ideal;
        let measured = scored.worth();
        let rate = measured.success_rate;
        let secs = t0.elapsed().as_secs_f64();
        if let Err(e) = record_eval(&ckpt, &measured) {
            tracing::warn!(path = %ckpt.display(), error = %e, "cannot record the score");
        }
        let step = checkpoint_store::read_meta(&ckpt)
            .ok()
            .and_then(|m| m["updates"].as_u64())
            .unwrap_or(0);
        if let Some(p) = &mut scores_out {
            let report = ValidationScore {
                updates: step,
                policy_version: v,
                success_rate: measured.success_rate,
                mean_collisions: measured.mean_collisions,
                mean_steps: measured.mean_steps,
                slice: cfg.slice.to_string(),
            };
            if let Err(e) = p.send(&report.encode()) {
                tracing::warn!(error = %e, "cannot send the score to the learner");
            }
        }
        best_so_far = best_so_far.max(rate);
        score.set(rate);
        best.set(best_so_far);
        updates.set(step as i64);
        version.set(v as i64);
        seconds.set(secs);
        count.inc();
        let line = serde_json::json!({"checkpoint": ckpt, "updates": step, "policy_version": v,
            "success_rate": rate, "mean_collisions": measured.mean_collisions,
            "mean_steps": measured.mean_steps, "trials": trials, "seconds": secs,
            "ideal_success_rate": scored.ideal.score.success_rate,
            "robot_success_rate": scored.robot.map(|r| r.success_rate)});
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(cfg.out.join("history.jsonl"))?;
        writeln!(f, "{line}")?;
        tracing::info!(path = %ckpt.display(), success_rate = rate, secs, "checkpoint evaluated");
        out.evaluated.push((ckpt, rate));
    }
    Ok(out)
}

/// A checkpoint's policy scored on some instances.
#[derive(Debug, Clone, Copy)]
pub struct Scored {
    pub score: EvalScore,
    pub trials: usize,
    pub version: u64,
    /// The observation fed it, the one its checkpoint names.
    pub observation: Variant,
}

/// Runs a checkpoint's policy on `scenarios` in today's environment (with the
/// observation it was trained on), across the current thread pool.
pub fn score_checkpoint(ckpt: &Path, scenarios: &[Scenario]) -> Result<Scored, LoadError> {
    score_checkpoint_under(ckpt, scenarios, &RobotConditions::default())
}

/// A checkpoint scored on the ideal robot and, when selecting for a robot, under its
/// conditions too.
#[derive(Debug, Clone, Copy)]
pub struct ScoredForRobot {
    pub ideal: Scored,
    pub robot: Option<EvalScore>,
}

impl ScoredForRobot {
    /// What it is worth: the worse of the two (the ideal robot's alone without a robot).
    pub fn worth(&self) -> EvalScore {
        self.robot
            .map_or(self.ideal.score, |r| self.ideal.score.worse(r))
    }
}

/// [`score_checkpoint`], and with `robot` [`score_checkpoint_under`] those conditions.
pub fn score_for_robot(
    ckpt: &Path,
    scenarios: &[Scenario],
    robot: Option<&RobotConditions>,
) -> Result<ScoredForRobot, LoadError> {
    let never = AtomicBool::new(false);
    Ok(score_for_robot_until(ckpt, scenarios, robot, &never)?.expect("never stopped"))
}

/// [`score_for_robot`] that gives up once `stop` is set (`None`).
pub fn score_for_robot_until(
    ckpt: &Path,
    scenarios: &[Scenario],
    robot: Option<&RobotConditions>,
    stop: &AtomicBool,
) -> Result<Option<ScoredForRobot>, LoadError> {
    let Some(ideal) = score_under(ckpt, scenarios, &RobotConditions::default(), stop)? else {
        return Ok(None);
    };
    let robot = match robot {
        Some(c) => match score_under(ckpt, scenarios, c, stop)? {
            Some(s) => Some(s.score),
            None => return Ok(None),
        },
        None => None,
    };
    Ok(Some(ScoredForRobot { ideal, robot }))
}

/// [`score_checkpoint`] under `conditions` (every method's environment, the policy fed
/// the observation its checkpoint names).
pub fn score_checkpoint_under(
    ckpt: &Path,
    scenarios: &[Scenario],
    conditions: &RobotConditions,
) -> Result<Scored, LoadError> {
    let never = AtomicBool::new(false);
    Ok(score_under(ckpt, scenarios, conditions, &never)?.expect("never stopped"))
}

fn score_under(
    ckpt: &Path,
    scenarios: &[Scenario],
    conditions: &RobotConditions,
    stop: &AtomicBool,
) -> Result<Option<Scored>, LoadError> {
    let trained = load_trained(ckpt)?;
    let (weights, observation) = (trained.weights, trained.observation);
    let version = weights.version;
    let make = move || -> Box<dyn Method> {
        Box::new(LearnedPolicy::new(weights.clone()).expect("validated weights"))
    };
    let env = EnvConfig {
        observation,
        conditions: *conditions,
        ..EnvConfig::default()
    };
    let Some(trials): Option<Vec<Trial>> = run_all_until("sac", &make, scenarios, &env, stop)
    else {
        return Ok(None);
    };
    let n = trials.len().max(1) as f64;
    Ok(Some(Scored {
        score: EvalScore {
            success_rate: trials.iter().filter(|t| t.success).count() as f64 / n,
            mean_collisions: trials.iter().map(|t| t.collisions as f64).sum::<f64>() / n,
            mean_steps: trials.iter().map(|t| t.steps as f64).sum::<f64>() / n,
        },
        trials: trials.len(),
        version,
        observation,
    }))
}

fn sleep_until(stop: &AtomicBool, d: Duration) {
    let end = Instant::now() + d;
    while !stop.load(Ordering::Relaxed) && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(50));
    }
}
