//! The learner process: samples from every replay shard through the [`ReplayClient`]
//! (streamed ahead under credit), runs SAC updates, sends priorities back when the
//! shards sample by priority, broadcasts the actor's weights with a rising policy
//! version every `publish_every` updates, exports metrics and checkpoints.

use crate::batch::to_sac_batch;
use crate::checkpoint;
use crate::sac::{Sac, UpdateStats};
use crate::thread_tuning::{ThreadTrial, ThreadTuner};
use anyhow::Context;
use deadend_common::net::checkpoint_retention::{Retention, TRAINED_S};
use deadend_common::net::checkpoint_store;
use deadend_common::net::metrics::RoleMetrics;
use deadend_common::net::metrics_http::MetricsServer;
use deadend_common::net::replay_client::{LearnerBatch, ReplayClient, ReplayClientConfig};
use deadend_common::net::transport::{Publisher, Subscriber, Topic, Transport, TransportConfig};
use deadend_common::wire::ACTION_DIM;
use deadend_common::wire::WireMessage;
use deadend_common::wire::validation_score::ValidationScore;
use prometheus::{Gauge, IntCounter, IntCounterVec, IntGauge, Registry};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

pub use deadend_common::config::learner::{LearnerCheckpointConfig, LearnerConfig};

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
    incarnation: IntGauge,
    lag_min: Gauge,
    lag_avg: Gauge,
    lag_max: Gauge,
    checkpoint_seconds: Gauge,
    checkpoint_failures: IntCounter,
    nonfinite_weights: IntCounter,
    threads: IntGauge,
    bad_messages: IntCounterVec,
    sample_stream_events: IntCounterVec,
}

impl LearnerMetrics {
    fn new() -> prometheus::Result<Self> {
        use deadend_common::net::metrics::names::learner as n;
        let r = RoleMetrics::new("learner", &[])?;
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
            checkpoint_failures: r.counter(n::CHECKPOINT_FAILURES)?,
            updates: r.counter(n::UPDATES)?,
            policy_version: r.int_gauge(n::POLICY_VERSION)?,
            incarnation: r.int_gauge(n::INCARNATION)?,
            nonfinite_weights: r.counter(n::NONFINITE_WEIGHTS)?,
            threads: r.int_gauge(n::THREADS)?,
            bad_messages: {
                let v = r.counter_vec(n::BAD_MESSAGES, &["topic", "reason"])?;
                for reason in ["undecodable", "wrong_shard"] {
                    v.with_label_values(&["samples", reason]);
                }
                v.with_label_values(&["scores", "undecodable"]);
                v
            },
            sample_stream_events: {
                let v = r.counter_vec(n::SAMPLE_STREAM_EVENTS, &["event"])?;
                for event in ["lost", "discarded", "redrawn"] {
                    v.with_label_values(&[event]);
                }
                v
            },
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
    /// libtorch threads at the end (under `threads = 0`, the trial's choice, or the
    /// count it was on if the run ended first).
    pub threads: i32,
}

/// Called when the learner is up: the metrics address and the update count it starts at.
pub type ReadyHook = Box<dyn FnOnce(std::net::SocketAddr, u64) + Send>;

/// Trains until `stop` is set or `max_updates` is reached, then checkpoints.
pub fn run(
    cfg: LearnerConfig,
    stop: Arc<AtomicBool>,
    ready: Option<ReadyHook>,
) -> anyhow::Result<LearnerSummary> {
    let mut learner = Learner::start(cfg, ready)?;
    while !stop.load(Ordering::Relaxed) && learner.wants_more() {
        let Some(batch) = learner.client.next_batch(Duration::from_millis(100))? else {
            // Starved: the wait fraction and rate must show it, not freeze at their last.
            learner.record_stream();
            continue;
        };
        let stats = learner.train_on(&batch)?;
        learner.tune_threads();
        learner.record(&batch, &stats);
        learner.maybe_publish()?;
        learner.maybe_checkpoint()?;
        learner.take_scores()?;
    }
    learner.finish()
}

/// The learner between updates.
struct Learner {
    cfg: LearnerConfig,
    sac: Sac,
    /// The policy version last broadcast.
    version: u64,
    /// This process's incarnation, sent beside the version.
    incarnation: u64,
    client: ReplayClient,
    weights_out: Publisher,
    metrics: LearnerMetrics,
    /// What the checkpoints record they were trained with.
    trained_with: Option<serde_json::Value>,
    started: Instant,
    /// Seconds of training of the checkpoint this process resumed from (0: fresh).
    trained_before: f64,
    /// Start of the current 10-second rate window and the update count then.
    window_start: (Instant, u64),
    checkpointed_at: Instant,
    last_checkpoint: Option<PathBuf>,
    /// The trials of thread counts (`threads = 0`).
    tuner: Option<ThreadTuner>,
    /// Scores of pulled checkpoints from evaluators on other hosts (where checkpoints
    /// are served), and the run's slice they must be measured on to count.
    scores_in: Option<Subscriber>,
    scores_slice: Option<serde_json::Value>,
    // Kept alive for the ports and endpoints above; dropped last.
    _metrics_server: MetricsServer,
    _checkpoint_server: Option<(Transport, deadend_common::net::transport::QueryServer)>,
    _transport: Transport,
}

/// The SAC state, policy version and seconds of training to start from: `resume`'s
/// checkpoint (a folder, or the newest in it), after a restart the newest one that
/// loads, or fresh networks.
fn load_or_create(cfg: &LearnerConfig) -> anyhow::Result<(Sac, u64, f64)> {
    let resumed = match (&cfg.resume, &cfg.checkpoint.dir) {
        (Some(p), _) => {
            let p = if p.join("meta.json").exists() {
                p.clone()
            } else {
                checkpoint::latest(p).with_context(|| format!("--resume {}", p.display()))?
            };
            let (sac, meta) = checkpoint::load(&p, cfg.sac.device)
                .with_context(|| format!("cannot resume from {}", p.display()))?;
            Some((p, sac, meta))
        }
        // After a restart: the newest checkpoint that loads (a damaged one is
        // skipped and named in the log).
        (None, Some(dir)) if cfg.checkpoint.resume_newest => {
            checkpoint::load_newest(dir, cfg.sac.device)
                .with_context(|| format!("no checkpoint in {} loads", dir.display()))?
        }
        (None, _) => None,
    };
    Ok(match resumed {
        Some((p, sac, meta)) => {
            tracing::info!(path = %p.display(), updates = meta.updates, "resumed");
            let trained_s = meta.metrics.get(TRAINED_S).copied().unwrap_or(0.0);
            (sac, meta.policy_version, trained_s)
        }
        None => (
            Sac::new(cfg.sac.clone(), cfg.observation.dim(), ACTION_DIM),
            0,
            0.0,
        ),
    })
}

/// The checkpoint queryable (`checkpoint.serve`), on a zenoh session of its own whatever
/// carries the data.
fn serve_checkpoints(
    cfg: &LearnerConfig,
) -> anyhow::Result<Option<(Transport, deadend_common::net::transport::QueryServer)>> {
    // A separate zenoh session for checkpoint pulls, whatever carries the data.
    Ok(match (&cfg.checkpoint.serve, &cfg.checkpoint.dir) {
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
    })
}

impl Learner {
    /// Loads or creates the SAC state, opens the shards' streams and the weights topic,
    /// serves checkpoints and `/metrics`, and broadcasts the first weights.
    fn start(cfg: LearnerConfig, ready: Option<ReadyHook>) -> anyhow::Result<Self> {
        let (mut sac, version, trained_before) = load_or_create(&cfg)?;
        // The thread count belongs to the machine, not the run: a resumed learner takes
        // this config's, not its checkpoint's.
        sac.cfg.threads = cfg.sac.threads;
        let tuner = (sac.cfg.threads == 0).then(|| ThreadTuner::new(ThreadTrial::default()));
        let threads = tuner.as_ref().map_or(sac.cfg.threads, ThreadTuner::threads);
        tch::set_num_threads(threads);
        anyhow::ensure!(
            sac.obs_dim == cfg.observation.dim(),
            "the checkpoint's networks take {} inputs, but observation {:?} ({}) has {}",
            sac.obs_dim,
            cfg.observation,
            cfg.observation.layout(),
            cfg.observation.dim()
        );
        // What the critics take in beside the observation: the privileged flag and the
        // inputs hidden from them, compared as one.
        let critic_inputs = |c: &deadend_common::config::learner::SacConfig| {
            (c.privileged_critic, c.privileged_hidden.clone())
        };
        let (trained, asked) = (critic_inputs(&sac.cfg), critic_inputs(&cfg.sac));
        anyhow::ensure!(
            trained == asked,
            "the checkpoint's critics were trained with privileged_critic = {}, privileged_hidden = {:?}; \
             this config asks for {}, {:?}: their inputs differ, so start a new run folder",
            trained.0,
            trained.1,
            asked.0,
            asked.1
        );
        let transport = Transport::open(&cfg.transport)?;
        let client = ReplayClient::new(
            &transport,
            ReplayClientConfig {
                shards: cfg.shards,
                batch_size: sac.cfg.batch_size,
                window: cfg.window,
                seed: sac.cfg.seed,
                ..Default::default()
            },
        )?;
        let weights_out = transport.publisher(Topic::Weights)?;
        let checkpoint_server = serve_checkpoints(&cfg)?;
        // Evaluators that pull checkpoints reach the session that serves them.
        let scores_in = checkpoint_server
            .as_ref()
            .map(|(t, _)| t.subscriber(Topic::Scores))
            .transpose()?;
        let scores_slice = cfg
            .checkpoint
            .scores_slice
            .as_deref()
            .map(serde_json::from_str)
            .transpose()
            .context("checkpoint.scores_slice is not JSON")?;
        let metrics = LearnerMetrics::new()?;
        let server = MetricsServer::start(&cfg.metrics_addr, metrics.registry.clone())?;
        tracing::info!(device = ?sac.device, threads, trial = tuner.is_some(), metrics = %server.addr(), "learner up");
        if let Some(hook) = ready {
            hook(server.addr(), sac.updates);
        }
        let trained_with = (!cfg.trained_with.is_empty())
            .then(|| serde_json::to_value(&cfg.trained_with))
            .transpose()?;
        let updates = sac.updates;
        let mut learner = Self {
            cfg,
            sac,
            version,
            // Its start time: above every earlier learner's of this run, so actors take
            // its weights although its version restarts lower.
            incarnation: deadend_common::net::lifecycle::incarnation_now(),
            client,
            weights_out,
            metrics,
            trained_with,
            started: Instant::now(),
            trained_before,
            window_start: (Instant::now(), updates),
            checkpointed_at: Instant::now(),
            last_checkpoint: None,
            tuner,
            scores_in,
            scores_slice,
            _metrics_server: server,
            _checkpoint_server: checkpoint_server,
            _transport: transport,
        };
        // The counter goes on from the resumed run's total, as its checkpoints do.
        learner.metrics.updates.inc_by(updates);
        learner.metrics.incarnation.set(learner.incarnation as i64);
        learner.metrics.threads.set(threads as i64);
        learner.publish()?;
        learner.metrics.policy_version.set(learner.version as i64);
        Ok(learner)
    }

    fn wants_more(&self) -> bool {
        self.cfg.max_updates.is_none_or(|m| self.sac.updates < m)
    }

    /// One SAC update on `batch`; new priorities go back when the shard samples by them.
    fn train_on(&mut self, batch: &LearnerBatch) -> anyhow::Result<UpdateStats> {
        let prioritized = batch.prioritized;
        let stats = self.sac.update(&to_sac_batch(
            batch,
            self.sac.obs_dim,
            prioritized,
            self.sac
                .cfg
                .privileged_critic
                .then_some(&self.sac.cfg.privileged_hidden[..]),
            self.sac.device,
        ));
        if prioritized {
            let p: Vec<f64> = stats.td_abs.iter().map(|&x| x as f64).collect();
            self.client.send_priorities(batch, &p)?;
        }
        Ok(stats)
    }

    /// Under `threads = 0`: count the update, switch to the count the running trial
    /// asks for next, and log a trial's choice when it differs from the last one.
    fn tune_threads(&mut self) {
        let Some(tuner) = &mut self.tuner else {
            return;
        };
        let before = tuner.threads();
        let last = tuner.choice().map(|c| c.threads);
        if let Some(c) = tuner.update_done() {
            let rates: Vec<String> = c
                .rates
                .iter()
                .map(|(t, r)| format!("{t}: {r:.1}/s"))
                .collect();
            if last != Some(c.threads) {
                tracing::info!(
                    threads = c.threads,
                    rates = rates.join(", "),
                    "learner threads chosen by measurement"
                );
            } else {
                tracing::debug!(
                    threads = c.threads,
                    rates = rates.join(", "),
                    "learner threads kept"
                );
            }
        }
        let now = tuner.threads();
        if now != before {
            tch::set_num_threads(now);
            self.metrics.threads.set(now as i64);
        }
    }

    /// The update's figures, the batch's policy lag, then the stream's, into the metrics.
    fn record(&mut self, batch: &LearnerBatch, stats: &UpdateStats) {
        let m = &self.metrics;
        // Policy lag: how many versions behind the acting policy was (Sample Factory's
        // version_diff), from the versions the actors stamped on their transitions.
        let lags: Vec<f64> = batch
            .records
            .iter()
            .map(|r| self.version.saturating_sub(r.policy_version) as f64)
            .collect();
        m.lag_min
            .set(lags.iter().cloned().fold(f64::INFINITY, f64::min));
        m.lag_max.set(lags.iter().cloned().fold(0.0, f64::max));
        m.lag_avg
            .set(lags.iter().sum::<f64>() / lags.len().max(1) as f64);
        m.updates.inc();
        m.critic_loss.set(stats.critic_loss);
        m.alpha.set(stats.alpha);
        m.mean_q.set(stats.mean_q);
        if stats.actor_loss != 0.0 {
            m.actor_loss.set(stats.actor_loss);
            m.entropy.set(stats.entropy);
        }
        self.record_stream();
    }

    /// The sample stream's figures (wait fraction, lost and bad batches) and the update
    /// rate: after every update, and every 100 ms while no batch arrives.
    fn record_stream(&mut self) {
        let m = &self.metrics;
        let client = self.client.stats();
        m.sample_wait_fraction
            .set(client.wait_seconds / self.started.elapsed().as_secs_f64().max(1e-9));
        // The client keeps totals; each counter is raised to its total.
        let raise_to = |c: IntCounter, total: u64| c.inc_by(total.saturating_sub(c.get()));
        for (reason, total) in [
            ("undecodable", client.bad_messages),
            ("wrong_shard", client.wrong_shard),
        ] {
            raise_to(
                m.bad_messages.with_label_values(&["samples", reason]),
                total,
            );
        }
        for (event, total) in [
            ("lost", client.batches_lost),
            ("discarded", client.batches_discarded),
            ("redrawn", client.redraws),
        ] {
            raise_to(m.sample_stream_events.with_label_values(&[event]), total);
        }
        if self.window_start.0.elapsed() >= Duration::from_secs(10) {
            let rate = (self.sac.updates - self.window_start.1) as f64
                / self.window_start.0.elapsed().as_secs_f64();
            m.updates_per_second.set(rate);
            self.window_start = (Instant::now(), self.sac.updates);
        }
    }

    /// Every `publish_every` updates: the next version's weights to the actors.
    fn maybe_publish(&mut self) -> anyhow::Result<()> {
        if self.sac.updates.is_multiple_of(self.sac.cfg.publish_every) {
            self.version += 1;
            self.publish()?;
            self.metrics.policy_version.set(self.version as i64);
        }
        Ok(())
    }

    /// Broadcasts the current weights; weights that hold NaN or ∞ are never sent (the
    /// actors keep the last good ones) and are counted.
    fn publish(&mut self) -> anyhow::Result<()> {
        let mut w = self.sac.policy_weights(self.version);
        w.incarnation = self.incarnation;
        if let Err(e) = w.validate() {
            self.metrics.nonfinite_weights.inc();
            tracing::error!(version = self.version, error = %e, "weights not broadcast");
            return Ok(());
        }
        self.weights_out.send(&w.to_bytes())?;
        Ok(())
    }

    /// A checkpoint every `every_updates` updates or `every_seconds` seconds.
    fn maybe_checkpoint(&mut self) -> anyhow::Result<()> {
        let c = &self.cfg.checkpoint;
        let by_count = c.every_updates > 0 && self.sac.updates.is_multiple_of(c.every_updates);
        let by_time = c.every_seconds > 0.0
            && self.checkpointed_at.elapsed().as_secs_f64() >= c.every_seconds;
        if by_count || by_time {
            self.checkpointed_at = Instant::now();
            match self.save() {
                Ok(p) => self.last_checkpoint = p,
                // A full disk or an unwritable folder: the weights are still here and
                // the checkpoints before stay, so training goes on and the next
                // interval tries again. The last checkpoint on shutdown is not forgiven.
                Err(e) => {
                    self.metrics.checkpoint_failures.inc();
                    tracing::error!(error = format!("{e:#}"), "checkpoint failed; training on");
                }
            }
        }
        Ok(())
    }

    /// Records into its checkpoints the scores evaluators on other hosts sent for them.
    /// A score that does not decode, or names a checkpoint pruned since, is logged and
    /// skipped.
    fn take_scores(&mut self) -> anyhow::Result<()> {
        let (Some(sub), Some(dir)) = (self.scores_in.as_mut(), &self.cfg.checkpoint.dir) else {
            return Ok(());
        };
        while let Some(msg) = sub.try_recv_with(ValidationScore::decode)? {
            let score = match msg {
                Ok(s) => s,
                Err(e) => {
                    self.metrics
                        .bad_messages
                        .with_label_values(&["scores", "undecodable"])
                        .inc();
                    tracing::warn!(error = %e, "a score that does not decode, skipped");
                    continue;
                }
            };
            match checkpoint_store::record_remote_eval(dir, &score, self.scores_slice.as_ref()) {
                Ok(true) => tracing::info!(
                    updates = score.updates,
                    success_rate = score.success_rate,
                    "remote score recorded"
                ),
                Ok(false) => {
                    tracing::warn!(updates = score.updates, slice = %score.slice, "a score on another slice: kept under other_evals, not ranked")
                }
                Err(e) => tracing::warn!(error = %e, "cannot record a remote score"),
            }
        }
        Ok(())
    }

    /// Writes a checkpoint (none without a checkpoint folder) and prunes old ones.
    fn save(&self) -> anyhow::Result<Option<PathBuf>> {
        let Some(dir) = &self.cfg.checkpoint.dir else {
            return Ok(None);
        };
        let t0 = Instant::now();
        // The seconds of training so far, over restarts: where a checkpoint sits on the
        // time-to-target curve, which the retention rule keeps a point a minute of.
        let trained_s = self.trained_before + self.started.elapsed().as_secs_f64();
        let m = BTreeMap::from([
            ("alpha".to_string(), self.sac.alpha()),
            (TRAINED_S.to_string(), trained_s),
        ]);
        let p = checkpoint::save_with(
            &self.sac,
            dir,
            self.version,
            None,
            m,
            self.trained_with.clone(),
        )?;
        let c = &self.cfg.checkpoint;
        let rule = Retention {
            keep_last: c.keep_last,
            keep_top: c.keep_top,
            curve_s: c.keep_curve_s,
        };
        let removed = checkpoint::prune(dir, &rule)?;
        if !removed.is_empty() {
            tracing::info!(
                removed = removed.len(),
                "checkpoints pruned by the retention rule"
            );
        }
        self.metrics
            .checkpoint_seconds
            .set(t0.elapsed().as_secs_f64());
        tracing::info!(path = %p.display(), "checkpoint written");
        Ok(Some(p))
    }

    /// The last checkpoint, then the totals.
    fn finish(mut self) -> anyhow::Result<LearnerSummary> {
        if let Some(p) = self.save()? {
            self.last_checkpoint = Some(p);
        }
        Ok(LearnerSummary {
            updates: self.sac.updates,
            policy_version: self.version,
            checkpoint: self.last_checkpoint,
            threads: tch::get_num_threads(),
        })
    }
}
