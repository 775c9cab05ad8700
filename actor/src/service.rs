//! The actor process: M environments stepped together on training scenarios, actions
//! from the newest broadcast policy (uniformly random during warm-up), transitions
//! batched to shard `actor_id mod shards`, one report per finished episode to the
//! curriculum coordinator, and the tier it announces followed.
//!
//! ```text
//!  weights ─┐   tier ─┐
//!           ▼         ▼
//!   obs ─▶ policy ─▶ VecEnv.step ─▶ records ─▶ batch ─▶ shard
//!                        │
//!                        └─▶ finished episodes ─▶ metrics, episode reports, MCAP
//! ```

use crate::config::ActorConfig;
use crate::metrics::ActorMetrics;
use crate::pool::TrainingPool;
use crate::recorder::EpisodeRecorder;
use anyhow::Context;
use deadend_common::OBS_DIM;
use deadend_common::curriculum::{EpisodeReport, TierAnnouncement};
use deadend_common::metrics_http::MetricsServer;
use deadend_common::policy::{Policy, PolicyScratch, PolicyWeights};
use deadend_common::scenario::Tier;
use deadend_common::transport::{Publisher, Topic, Transport};
use deadend_common::vec_env::VecEnv;
use deadend_common::wire::{ACTION_DIM, TransitionRecord, batch_len, encode_batch_into};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Where actions come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionSource {
    /// Uniform on [−1, 1]² (warm-up, or no weights yet).
    Random,
    /// Sampled from the policy's squashed Gaussian, tanh(μ + σ·ε).
    Policy,
}

/// Random until `warmup_steps` env steps are done and a policy has arrived.
pub fn action_source(steps_done: u64, warmup_steps: u64, have_policy: bool) -> ActionSource {
    if steps_done >= warmup_steps && have_policy {
        ActionSource::Policy
    } else {
        ActionSource::Random
    }
}

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorSummary {
    pub env_steps: u64,
    pub episodes: u64,
    pub goals: u64,
    pub batches_sent: u64,
    pub batches_undelivered: u64,
    pub policy_version: u64,
    pub tier: Tier,
    pub recorded: Vec<std::path::PathBuf>,
    pub cost: LoopCost,
}

/// Seconds of the acting loop by part.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopCost {
    /// `VecEnv::step`: kinematics, collisions, LiDAR, observation, reward.
    pub sim: f64,
    /// Choosing actions: the batched policy forward pass and sampling (or random draws).
    pub policy: f64,
    /// Handing batches to the transport, waits for a full shard queue included.
    pub send: f64,
    /// Generating new training instances (pool refreshes and tier changes).
    pub scenarios: f64,
    /// Everything else: records, weights and tier polling, metrics, episode reports.
    pub other: f64,
}

impl LoopCost {
    fn add(&mut self, sim: f64, policy: f64, send: f64, scenarios: f64, total: f64) {
        self.sim += sim;
        self.policy += policy;
        self.send += send;
        self.scenarios += scenarios;
        self.other += (total - sim - policy - send - scenarios).max(0.0);
    }
}

/// Called when the actor is up, with its metrics address.
pub type ReadyHook = Box<dyn FnOnce(std::net::SocketAddr) + Send>;

/// Transitions waiting to go out, and the sender's batch numbering.
struct BatchSender {
    out: Publisher,
    records: Vec<TransitionRecord>,
    size: usize,
    seq: u32,
    max_wait: Duration,
    /// Seconds spent in `flush` since the loop last took them.
    waited: f64,
}

impl BatchSender {
    fn push(
        &mut self,
        r: TransitionRecord,
        m: &ActorMetrics,
        stop: &AtomicBool,
    ) -> anyhow::Result<()> {
        self.records.push(r);
        if self.records.len() >= self.size {
            self.flush(m, stop)?;
        }
        Ok(())
    }

    /// Sends the waiting records. A full shard queue (the shard's rate limiter holding
    /// inserts back) is waited out, up to `max_wait`, so that actors slow down to the
    /// pace the learner sets instead of producing transitions that would be dropped.
    fn flush(&mut self, m: &ActorMetrics, stop: &AtomicBool) -> anyhow::Result<()> {
        if self.records.is_empty() {
            return Ok(());
        }
        let (records, seq) = (&self.records, self.seq);
        let started = Instant::now();
        let mut pause = Duration::from_micros(200);
        let delivered = loop {
            let delivered = self
                .out
                .send_with(batch_len(records.len()), |buf| {
                    encode_batch_into(records, seq, buf)
                })
                .context("sending a transition batch")?;
            if delivered || started.elapsed() >= self.max_wait || stop.load(Ordering::Relaxed) {
                break delivered;
            }
            std::thread::sleep(pause);
            pause = (pause * 2).min(Duration::from_millis(5));
        };
        let waited = started.elapsed().as_secs_f64();
        m.send_wait_seconds.inc_by(waited);
        self.waited += waited;
        self.seq = self.seq.wrapping_add(1);
        m.batches_sent.inc();
        m.transitions_sent.inc_by(records.len() as u64);
        if !delivered {
            m.batches_undelivered.inc();
        }
        self.records.clear();
        Ok(())
    }
}

/// Runs until `stop` is set or `max_steps` env steps are done, then sends what is left.
pub fn run(
    cfg: ActorConfig,
    stop: Arc<AtomicBool>,
    ready: Option<ReadyHook>,
) -> anyhow::Result<ActorSummary> {
    cfg.validate()?;
    let id = cfg.actor_id;
    let n = cfg.envs;
    let metrics = ActorMetrics::new(id)?;
    let t0 = Instant::now();
    let mut pool = TrainingPool::new(cfg.seed, id, cfg.generator, cfg.tier, cfg.pool.size);
    tracing::info!(
        actor = id,
        instances = pool.len(),
        secs = t0.elapsed().as_secs_f64(),
        tier = pool.tier().name(),
        "training pool ready"
    );
    let transport = Transport::open(&cfg.transport)?;
    let shard = id % cfg.shards;
    let mut sender = BatchSender {
        out: transport.publisher(Topic::Transitions(shard))?,
        records: Vec::with_capacity(cfg.batch_size),
        size: cfg.batch_size,
        seq: 0,
        max_wait: Duration::from_secs_f64(cfg.send_wait_max_s.max(0.0)),
        waited: 0.0,
    };
    let mut weights_in = transport.subscriber(Topic::Weights)?;
    let mut tier_in = transport.subscriber(Topic::Curriculum)?;
    let mut episodes_out = transport.publisher(Topic::Episodes)?;
    if !sender.out.wait_for_receivers(Duration::from_secs(10))? {
        tracing::warn!(actor = id, shard, "no shard listening yet; sending anyway");
    }
    let server = MetricsServer::start(&cfg.metrics_addr, metrics.registry.clone())?;
    tracing::info!(actor = id, shard, envs = n, metrics = %server.addr(), "actor up");
    if let Some(hook) = ready {
        hook(server.addr());
    }

    let mut venv = VecEnv::new(pool.tasks(), n, cfg.env, cfg.seed ^ ((id as u64) << 32));
    let mut obs = venv.reset().to_vec();
    // The action noise: the same mix as the envs' LiDAR seeds, at an episode number no
    // env reaches, so the streams never coincide.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(deadend_common::vec_env::mix(
        cfg.seed,
        id as u64,
        u64::MAX,
    ));
    let mut policy: Option<Policy> = None;
    let mut scratch = PolicyScratch::default();
    let mut flat_actions = vec![0.0f32; n * ACTION_DIM];
    let mut actions = vec![[0.0f32; 2]; n];
    // Per env: episode number within this actor, the tier it started at, step within it.
    let mut next_episode = n as u64;
    let mut episode_of: Vec<u64> = (0..n as u64).collect();
    let mut tier_of = vec![pool.tier(); n];
    let mut tier_seq: Option<(u64, u64)> = None;
    let mut recent_goals: VecDeque<bool> = VecDeque::with_capacity(100);
    let (mut steps_done, mut episodes, mut goals) = (0u64, 0u64, 0u64);
    let mut recorder: Option<EpisodeRecorder> = None;
    let mut recorded = Vec::new();
    let record_due =
        |episode: u64| cfg.record.dir.is_some() && episode.is_multiple_of(cfg.record.every);
    let start_recording = |pool: &TrainingPool, venv: &VecEnv, episode: u64| {
        let dir = cfg.record.dir.as_ref()?;
        let path = dir.join(format!("actor-{id}-episode-{episode:08}.mcap"));
        let env0 = &venv.envs()[0];
        let scenario = pool.scenario(venv.task_index(0) % pool.len());
        let r = std::fs::create_dir_all(dir)
            .map_err(anyhow::Error::from)
            .and_then(|_| {
                let mut r = EpisodeRecorder::start(
                    &path,
                    scenario,
                    id,
                    episode,
                    cfg.env.robot.dt,
                    cfg.env.lidar,
                )?;
                r.pose(0, &env0.pose())?;
                r.scan(0, &env0.pose(), env0.ranges())?;
                Ok(r)
            });
        match r {
            Ok(r) => Some(r),
            Err(e) => {
                tracing::warn!(path = %path.display(), error = %e, "cannot record episode");
                None
            }
        }
    };
    if record_due(0) {
        recorder = start_recording(&pool, &venv, 0);
    }
    metrics.tier.set(pool.tier().index() as i64);
    let (mut sim_s, mut policy_s, mut loop_start) = (0.0f64, 0.0f64, Instant::now());
    let mut scenario_s = 0.0f64;
    let mut next_refresh = cfg.pool.refresh_every_steps;
    let mut cost = LoopCost::default();

    while !stop.load(Ordering::Relaxed) && cfg.max_steps.is_none_or(|m| steps_done < m) {
        // Newest weights win; a malformed message is counted and skipped.
        loop {
            match weights_in.try_recv_with(PolicyWeights::from_bytes)? {
                None => break,
                Some(Ok(w)) if w.obs_dim == OBS_DIM && w.act_dim == ACTION_DIM => {
                    if policy
                        .as_ref()
                        .is_none_or(|p| w.supersedes(p.incarnation(), p.version()))
                    {
                        policy = Some(Policy::new(w)?);
                        metrics.weights_received.inc();
                    }
                }
                Some(Ok(w)) => {
                    metrics.bad_messages.with_label_values(&["weights"]).inc();
                    tracing::warn!(
                        obs = w.obs_dim,
                        act = w.act_dim,
                        "weights for another observation/action size"
                    );
                }
                Some(Err(e)) => {
                    metrics.bad_messages.with_label_values(&["weights"]).inc();
                    tracing::warn!(error = %e, "bad weights message");
                }
            }
        }
        while let Some(msg) = tier_in.try_recv_with(TierAnnouncement::from_bytes)? {
            match msg {
                Ok(a) if tier_seq.is_none_or(|(inc, seq)| a.supersedes(inc, seq)) => {
                    tier_seq = Some((a.incarnation, a.seq));
                    if a.tier != pool.tier() {
                        tracing::info!(
                            actor = id,
                            from = pool.tier().name(),
                            to = a.tier.name(),
                            "tier change"
                        );
                        let t = Instant::now();
                        pool.switch_tier(a.tier);
                        scenario_s += t.elapsed().as_secs_f64();
                        venv.set_tasks(pool.tasks());
                        metrics.tier.set(a.tier.index() as i64);
                    }
                }
                Ok(_) => {}
                Err(e) => {
                    metrics
                        .bad_messages
                        .with_label_values(&["curriculum"])
                        .inc();
                    tracing::warn!(error = %e, "bad tier message");
                }
            }
        }
        let held = policy.as_ref().map_or(0, |p| p.version());
        metrics.policy_version.set(held as i64);

        let t_policy = Instant::now();
        let source = action_source(steps_done, cfg.warmup_steps, policy.is_some());
        match (source, &policy) {
            (ActionSource::Policy, Some(p)) => {
                p.sample_actions(&obs, n, &mut rng, &mut scratch, &mut flat_actions);
                for (a, f) in actions.iter_mut().zip(flat_actions.chunks_exact(2)) {
                    *a = [f[0], f[1]];
                }
            }
            _ => {
                for a in actions.iter_mut() {
                    *a = [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)];
                }
            }
        }
        metrics
            .acting_with_policy
            .set((source == ActionSource::Policy) as i64);
        // Random actions carry version 0: no policy chose them.
        let version = if source == ActionSource::Policy {
            held
        } else {
            0
        };
        let t_sim = Instant::now();
        policy_s += (t_sim - t_policy).as_secs_f64();
        let step = venv.step(&actions);
        sim_s += t_sim.elapsed().as_secs_f64();

        for i in 0..n {
            let next_obs: [f32; OBS_DIM] = match &step.final_obs[i] {
                Some(f) => *f,
                None => step.obs[i * OBS_DIM..(i + 1) * OBS_DIM].try_into().unwrap(),
            };
            sender.push(
                TransitionRecord {
                    episode_id: episode_of[i],
                    policy_version: version,
                    actor_id: id,
                    env_id: i as u32,
                    step: step.infos[i].steps - 1,
                    obs: obs[i * OBS_DIM..(i + 1) * OBS_DIM].try_into().unwrap(),
                    action: actions[i],
                    reward: step.rewards[i],
                    next_obs,
                    terminated: step.terminated[i] as u8,
                    truncated: step.truncated[i] as u8,
                    _pad: [0; 6],
                },
                &metrics,
                &stop,
            )?;
        }
        steps_done += n as u64;
        metrics.env_steps.inc_by(n as u64);
        let finished = step.finished.clone();
        let (info0, reward0) = (step.infos[0], step.rewards[0]);
        let ended = step.terminated[0] || step.truncated[0];
        obs.copy_from_slice(&step.obs);
        if let Some(r) = recorder.as_mut() {
            let info = &info0;
            let res = r
                .step(info.steps, actions[0], reward0, info.collided, version)
                .and_then(|_| r.pose(info.steps, &info.pose))
                .and_then(|_| {
                    if ended {
                        Ok(())
                    } else {
                        r.scan(info.steps, &info.pose, venv.envs()[0].ranges())
                    }
                });
            if let Err(e) = res {
                tracing::warn!(error = %e, "recording stopped");
                recorder = None;
            }
        }
        for f in &finished {
            let i = f.env;
            episodes += 1;
            goals += f.reached_goal as u64;
            let outcome = if f.reached_goal {
                "goal"
            } else if f.crashed {
                "crash"
            } else {
                "truncated"
            };
            let tier = tier_of[i];
            metrics
                .episodes
                .with_label_values(&[tier.name(), outcome])
                .inc();
            metrics.episode_return.observe(f.episode_return);
            metrics.episode_steps.observe(f.steps as f64);
            metrics.episode_collisions.observe(f.collisions as f64);
            if recent_goals.len() == 100 {
                recent_goals.pop_front();
            }
            recent_goals.push_back(f.reached_goal);
            metrics.goal_rate.set(
                recent_goals.iter().filter(|&&g| g).count() as f64 / recent_goals.len() as f64,
            );
            let report = EpisodeReport {
                actor_id: id,
                episode_id: episode_of[i],
                tier,
                reached_goal: f.reached_goal,
                crashed: f.crashed,
                truncated: f.truncated,
                steps: f.steps,
                collisions: f.collisions,
                episode_return: f.episode_return,
                policy_version: version,
            };
            episodes_out.send(&report.to_bytes())?;
            if i == 0
                && let Some(r) = recorder.take()
            {
                match r.finish() {
                    Ok(p) => {
                        metrics.recorded_episodes.inc();
                        recorded.push(p);
                    }
                    Err(e) => tracing::warn!(error = %e, "cannot finish recording"),
                }
            }
            episode_of[i] = next_episode;
            next_episode += 1;
            tier_of[i] = pool.tier();
            if i == 0 && record_due(episode_of[0]) {
                recorder = start_recording(&pool, &venv, episode_of[0]);
            }
        }
        if cfg.pool.refresh_every_steps > 0 && steps_done >= next_refresh {
            next_refresh += cfg.pool.refresh_every_steps;
            let t = Instant::now();
            pool.refresh_one();
            scenario_s += t.elapsed().as_secs_f64();
            venv.set_tasks(pool.tasks());
            metrics.pool_instances_drawn.set(pool.drawn() as i64);
        }
        // Flush the time counters now and then, not every step.
        if steps_done.is_multiple_of(64 * n as u64) {
            let total = loop_start.elapsed().as_secs_f64();
            metrics.seconds.with_label_values(&["sim"]).inc_by(sim_s);
            metrics
                .seconds
                .with_label_values(&["policy"])
                .inc_by(policy_s);
            let send = std::mem::take(&mut sender.waited);
            metrics.seconds.with_label_values(&["send"]).inc_by(send);
            metrics
                .seconds
                .with_label_values(&["other"])
                .inc_by((total - sim_s - policy_s - send - scenario_s).max(0.0));
            metrics
                .seconds
                .with_label_values(&["scenarios"])
                .inc_by(scenario_s);
            cost.add(sim_s, policy_s, send, scenario_s, total);
            (sim_s, policy_s, scenario_s, loop_start) = (0.0, 0.0, 0.0, Instant::now());
        }
    }
    let tail = loop_start.elapsed().as_secs_f64();
    let send = std::mem::take(&mut sender.waited);
    cost.add(sim_s, policy_s, send, scenario_s, tail);
    sender.flush(&metrics, &stop)?;
    if let Some(r) = recorder.take() {
        // An unfinished episode is still a readable file.
        if let Ok(p) = r.finish() {
            recorded.push(p);
        }
    }
    Ok(ActorSummary {
        env_steps: steps_done,
        episodes,
        goals,
        batches_sent: sender.out.sent(),
        batches_undelivered: sender.out.undelivered(),
        policy_version: policy.as_ref().map_or(0, |p| p.version()),
        tier: pool.tier(),
        recorded,
        cost,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exploration_switches_after_warmup_and_only_with_weights() {
        assert_eq!(action_source(0, 100, true), ActionSource::Random);
        assert_eq!(action_source(99, 100, true), ActionSource::Random);
        assert_eq!(action_source(100, 100, true), ActionSource::Policy);
        assert_eq!(action_source(10_000, 100, false), ActionSource::Random);
        assert_eq!(action_source(0, 0, true), ActionSource::Policy);
    }
}
