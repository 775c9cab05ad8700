//! The learner process: samples from every replay shard through the [`ReplayClient`]
//! (streamed ahead under credit), runs SAC updates, sends priorities back when the
//! shards sample by priority, broadcasts the actor's weights with a rising policy
//! version every `publish_every` updates, exports metrics and checkpoints.

use crate::checkpoint;
use crate::sac::{Sac, SacBatch, SacConfig};
use anyhow::Context;
use deadend_common::OBS_DIM;
use deadend_common::net::metrics::RoleMetrics;
use deadend_common::net::metrics_http::{DEFAULT_METRICS_ADDR, MetricsServer};
use deadend_common::net::replay_client::{LearnerBatch, ReplayClient, ReplayClientConfig};
use deadend_common::net::transport::{Topic, Transport, TransportConfig};
use deadend_common::wire::ACTION_DIM;
use prometheus::{Gauge, IntCounter, IntGauge, Registry};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Checkpoint settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerCheckpointConfig {
    /// Folder of `step-N/` checkpoints (none: no checkpoints).
    pub dir: Option<PathBuf>,
    /// Updates between checkpoints (10,000; 0: only on shutdown).
    pub every_updates: u64,
    /// Seconds between checkpoints besides `every_updates` (0: off).
    pub every_seconds: f64,
    /// Checkpoints kept besides the best (3; 0: all).
    pub keep_last: usize,
    /// Serve the checkpoints on a zenoh queryable (`NAMESPACE/checkpoints/latest`,
    /// `.../best`, `.../step/N`) with these endpoints, e.g. listen on
    /// `tcp/127.0.0.1:7448` (none: not served).
    pub serve: Option<deadend_common::net::transport::ZenohConfig>,
}

impl Default for LearnerCheckpointConfig {
    fn default() -> Self {
        Self {
            dir: None,
            every_updates: 10_000,
            every_seconds: 0.0,
            keep_last: 3,
            serve: None,
        }
    }
}

/// Everything the learner process needs; every default is the value shown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerConfig {
    pub sac: SacConfig,
    /// Replay shards to sample from (1).
    pub shards: u32,
    /// Sample batches each shard streams ahead (4).
    pub window: u32,
    pub transport: TransportConfig,
    pub checkpoint: LearnerCheckpointConfig,
    /// Continue from this checkpoint folder, or from the newest in this checkpoint dir.
    pub resume: Option<PathBuf>,
    /// Stop after this many updates (none: run until SIGTERM).
    pub max_updates: Option<u64>,
    /// `/metrics` address ("127.0.0.1:0").
    pub metrics_addr: String,
    /// What this run trains with (observation layout, reward, commit, ...), copied into
    /// every checkpoint's meta.json as `trained_with` (empty; `deadend-fleet` fills it).
    pub trained_with: toml::Table,
}

impl Default for LearnerConfig {
    fn default() -> Self {
        Self {
            sac: SacConfig::default(),
            shards: 1,
            window: 4,
            transport: TransportConfig::default(),
            checkpoint: LearnerCheckpointConfig::default(),
            resume: None,
            max_updates: None,
            metrics_addr: DEFAULT_METRICS_ADDR.into(),
            trained_with: toml::Table::new(),
        }
    }
}

struct LearnerMetrics {
    registry: Registry,
    updates: IntCounter,
    updates_per_second: Gauge,
    critic_loss: Gauge,
    actor_loss: Gauge,
    alpha: Gauge,
    entropy: Gauge,
    mean_q: Gauge,
    sample_wait_fraction: Gauge,
    policy_version: IntGauge,
    lag_min: Gauge,
    lag_avg: Gauge,
    lag_max: Gauge,
    checkpoint_seconds: Gauge,
    nonfinite_weights: IntCounter,
}

impl LearnerMetrics {
    fn new() -> prometheus::Result<Self> {
        use deadend_common::net::metrics::names::learner as n;
        let r = RoleMetrics::new(&[])?;
        Ok(Self {
            updates_per_second: r.gauge(n::UPDATES_PER_SECOND)?,
            critic_loss: r.gauge(n::CRITIC_LOSS)?,
            actor_loss: r.gauge(n::ACTOR_LOSS)?,
            alpha: r.gauge(n::ALPHA)?,
            entropy: r.gauge(n::ENTROPY)?,
            mean_q: r.gauge(n::MEAN_Q)?,
            sample_wait_fraction: r.gauge(n::SAMPLE_WAIT_FRACTION)?,
            lag_min: r.gauge(n::LAG_MIN)?,
            lag_avg: r.gauge(n::LAG_AVG)?,
            lag_max: r.gauge(n::LAG_MAX)?,
            checkpoint_seconds: r.gauge(n::CHECKPOINT_SECONDS)?,
            updates: r.counter(n::UPDATES)?,
            policy_version: r.int_gauge(n::POLICY_VERSION)?,
            nonfinite_weights: r.counter(n::NONFINITE_WEIGHTS)?,
            registry: r.registry,
        })
    }
}

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnerSummary {
    pub updates: u64,
    pub policy_version: u64,
    pub checkpoint: Option<PathBuf>,
}

/// Called when the learner is up: the metrics address and the update count it starts at.
pub type ReadyHook = Box<dyn FnOnce(std::net::SocketAddr, u64) + Send>;

fn to_sac_batch(b: &LearnerBatch, prioritized: bool, device: tch::Device) -> SacBatch {
    let n = b.records.len();
    let mut obs = Vec::with_capacity(n * OBS_DIM);
    let mut next = Vec::with_capacity(n * OBS_DIM);
    let mut act = Vec::with_capacity(n * ACTION_DIM);
    let mut rew = Vec::with_capacity(n);
    let mut term = Vec::with_capacity(n);
    for r in &b.records {
        obs.extend_from_slice(&r.obs);
        next.extend_from_slice(&r.next_obs);
        act.extend_from_slice(&r.action);
        rew.push(r.reward);
        // Truncated episodes still bootstrap; only real ends stop the return.
        term.push(r.terminated as f32);
    }
    let weights = prioritized.then_some(&b.weights[..]);
    SacBatch::from_slices(n, &obs, &act, &rew, &next, &term, weights, device)
}

/// Trains until `stop` is set or `max_updates` is reached, then checkpoints.
pub fn run(
    cfg: LearnerConfig,
    stop: Arc<AtomicBool>,
    ready: Option<ReadyHook>,
) -> anyhow::Result<LearnerSummary> {
    let resume_from = match &cfg.resume {
        Some(p) if p.join("meta.json").exists() => Some(p.clone()),
        Some(p) => {
            Some(checkpoint::latest(p).with_context(|| format!("--resume {}", p.display()))?)
        }
        None => None,
    };
    let (mut sac, mut version) = match &resume_from {
        Some(p) => {
            let (sac, meta) = checkpoint::load(p, cfg.sac.device)
                .with_context(|| format!("cannot resume from {}", p.display()))?;
            tracing::info!(path = %p.display(), updates = meta.updates, "resumed");
            (sac, meta.policy_version)
        }
        None => (Sac::new(cfg.sac.clone(), OBS_DIM, ACTION_DIM), 0),
    };
    let transport = Transport::open(&cfg.transport)?;
    let mut client = ReplayClient::new(
        &transport,
        ReplayClientConfig {
            shards: cfg.shards,
            batch_size: sac.cfg.batch_size,
            window: cfg.window,
            seed: sac.cfg.seed,
            ..Default::default()
        },
    )?;
    let mut weights_out = transport.publisher(Topic::Weights)?;
    // A separate zenoh session for checkpoint pulls, whatever carries the data.
    let _checkpoint_server = match (&cfg.checkpoint.serve, &cfg.checkpoint.dir) {
        (Some(z), Some(dir)) => {
            let t = Transport::open(&TransportConfig {
                backend: deadend_common::net::transport::Backend::Zenoh,
                zenoh: z.clone(),
                ..cfg.transport.clone()
            })?;
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let server = deadend_common::net::checkpoint_store::serve(&t, dir.clone())?;
            Some((t, server))
        }
        (Some(_), None) => anyhow::bail!("checkpoint.serve needs checkpoint.dir"),
        _ => None,
    };
    let metrics = LearnerMetrics::new()?;
    let server = MetricsServer::start(&cfg.metrics_addr, metrics.registry.clone())?;
    tracing::info!(device = ?sac.device, threads = sac.cfg.threads, metrics = %server.addr(), "learner up");
    if let Some(hook) = ready {
        hook(server.addr(), sac.updates);
    }
    // This process's incarnation: its start time, so it exceeds every earlier learner's
    // of this run and actors take its weights although its version restarts lower.
    let incarnation = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64);
    // Weights that hold NaN or ∞ are never broadcast: actors keep the last good ones.
    let publish = |sac: &Sac,
                   version: u64,
                   out: &mut deadend_common::net::transport::Publisher,
                   metrics: &LearnerMetrics|
     -> anyhow::Result<()> {
        let mut w = sac.policy_weights(version);
        w.incarnation = incarnation;
        if let Err(e) = w.validate() {
            metrics.nonfinite_weights.inc();
            tracing::error!(version, error = %e, "weights not broadcast");
            return Ok(());
        }
        out.send(&w.to_bytes())?;
        Ok(())
    };
    publish(&sac, version, &mut weights_out, &metrics)?;
    metrics.policy_version.set(version as i64);
    let started = Instant::now();
    let mut window_start = (Instant::now(), sac.updates);
    let mut last_checkpoint = None;
    let trained_with = (!cfg.trained_with.is_empty())
        .then(|| serde_json::to_value(&cfg.trained_with))
        .transpose()?;
    let mut checkpointed_at = Instant::now();
    let save =
        |sac: &Sac, version: u64, metrics: &LearnerMetrics| -> anyhow::Result<Option<PathBuf>> {
            let Some(dir) = &cfg.checkpoint.dir else {
                return Ok(None);
            };
            let t0 = Instant::now();
            let m = BTreeMap::from([("alpha".to_string(), sac.alpha())]);
            let p = checkpoint::save_with(sac, dir, version, None, m, trained_with.clone())?;
            checkpoint::prune(dir, cfg.checkpoint.keep_last)?;
            metrics.checkpoint_seconds.set(t0.elapsed().as_secs_f64());
            tracing::info!(path = %p.display(), "checkpoint written");
            Ok(Some(p))
        };
    while !stop.load(Ordering::Relaxed) && cfg.max_updates.is_none_or(|m| sac.updates < m) {
        let Some(batch) = client.next_batch(Duration::from_millis(100))? else {
            continue;
        };
        let prioritized = batch.prioritized;
        let stats = sac.update(&to_sac_batch(&batch, prioritized, sac.device));
        if prioritized {
            let p: Vec<f64> = stats.td_abs.iter().map(|&x| x as f64).collect();
            client.send_priorities(&batch, &p)?;
        }
        // Policy lag: how many versions behind the acting policy was (Sample Factory's
        // version_diff), from the versions the actors stamped on their transitions.
        let lags: Vec<f64> = batch
            .records
            .iter()
            .map(|r| version.saturating_sub(r.policy_version) as f64)
            .collect();
        metrics
            .lag_min
            .set(lags.iter().cloned().fold(f64::INFINITY, f64::min));
        metrics
            .lag_max
            .set(lags.iter().cloned().fold(0.0, f64::max));
        metrics
            .lag_avg
            .set(lags.iter().sum::<f64>() / lags.len().max(1) as f64);
        metrics.updates.inc();
        metrics.critic_loss.set(stats.critic_loss);
        metrics.alpha.set(stats.alpha);
        metrics.mean_q.set(stats.mean_q);
        if stats.actor_loss != 0.0 {
            metrics.actor_loss.set(stats.actor_loss);
            metrics.entropy.set(stats.entropy);
        }
        metrics
            .sample_wait_fraction
            .set(client.stats().wait_seconds / started.elapsed().as_secs_f64().max(1e-9));
        if window_start.0.elapsed() >= Duration::from_secs(10) {
            let rate =
                (sac.updates - window_start.1) as f64 / window_start.0.elapsed().as_secs_f64();
            metrics.updates_per_second.set(rate);
            window_start = (Instant::now(), sac.updates);
        }
        if sac.updates.is_multiple_of(sac.cfg.publish_every) {
            version += 1;
            publish(&sac, version, &mut weights_out, &metrics)?;
            metrics.policy_version.set(version as i64);
        }
        let by_count = cfg.checkpoint.every_updates > 0
            && sac.updates.is_multiple_of(cfg.checkpoint.every_updates);
        let by_time = cfg.checkpoint.every_seconds > 0.0
            && checkpointed_at.elapsed().as_secs_f64() >= cfg.checkpoint.every_seconds;
        if by_count || by_time {
            last_checkpoint = save(&sac, version, &metrics)?;
            checkpointed_at = Instant::now();
        }
    }
    if let Some(p) = save(&sac, version, &metrics)? {
        last_checkpoint = Some(p);
    }
    Ok(LearnerSummary {
        updates: sac.updates,
        policy_version: version,
        checkpoint: last_checkpoint,
    })
}
