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
use crate::recorder::EnvZeroRecording;
pub use crate::sender::LoopCost;
use crate::sender::{AckWindow, BatchSender};
use deadend_common::OBS_DIM;
use deadend_common::net::log_every::LogEvery;
use deadend_common::net::metrics_http::MetricsServer;
use deadend_common::net::transport::{Backend, Publisher, Subscriber, Topic, Transport};
use deadend_common::policy::{Policy, PolicyScratch, PolicyWeights};
use deadend_common::sim::privileged::PRIVILEGED_BYTES;
use deadend_common::sim::vec_env::{EpisodeStats, VecEnv};
use deadend_common::wire::episode_report::EpisodeReport;
use deadend_common::wire::tier_announcement::TierAnnouncement;
use deadend_common::wire::{ACTION_DIM, TransitionRecord};
use deadend_common::world::scenario::Tier;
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

/// Called when the actor is up, with its metrics address.
pub type ReadyHook = Box<dyn FnOnce(std::net::SocketAddr) + Send>;

/// Runs until `stop` is set or `max_steps` env steps are done, then sends what is left.
pub fn run(
    cfg: ActorConfig,
    stop: Arc<AtomicBool>,
    ready: Option<ReadyHook>,
) -> anyhow::Result<ActorSummary> {
    let (rate, envs) = (cfg.max_steps_per_s, cfg.envs);
    let mut actor = Actor::start(cfg, ready)?;
    // After the start, which validated the rate.
    let mut pace = rate.map(|r| Pace::new(r, envs));
    while !stop.load(Ordering::Relaxed) && actor.wants_more() {
        if let Some(p) = pace.as_mut() {
            p.wait(&stop);
        }
        actor.poll_weights()?;
        actor.poll_tier()?;
        actor.choose_actions();
        actor.step_and_ship(&stop)?;
        actor.finish_episodes()?;
        actor.refresh_pool();
        actor.account_time();
    }
    actor.finish(&stop)
}

/// Holds the loop to `max_steps_per_s`: each turn of `envs` steps is due `envs / rate`
/// after the one before. A loop that fell more than a second behind starts afresh
/// instead of rushing to catch up.
struct Pace {
    period: Duration,
    due: Option<Instant>,
}

impl Pace {
    fn new(steps_per_s: f64, envs: usize) -> Self {
        Self {
            period: Duration::from_secs_f64(envs as f64 / steps_per_s),
            due: None,
        }
    }

    fn wait(&mut self, stop: &AtomicBool) {
        let now = Instant::now();
        let due = match self.due {
            Some(d) if now.saturating_duration_since(d) < Duration::from_secs(1) => d,
            _ => now,
        };
        // In slices, so that SIGTERM is heard within 100 ms even at a slow pace.
        while !stop.load(Ordering::Relaxed) {
            let left = due.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            std::thread::sleep(left.min(Duration::from_millis(100)));
        }
        self.due = Some(due + self.period);
    }
}

/// Episode ids: this process's incarnation (its start in ms, low 32 bits) above the
/// episode's number within it, so that a restarted actor's records never repeat an
/// earlier incarnation's (actor, episode, env, step): the shards' ledger counts any
/// record held twice.
fn first_episode_id() -> u64 {
    (deadend_common::net::lifecycle::incarnation_now() & 0xFFFF_FFFF) << 32
}

/// Who started each env's current episode, and the running episode totals.
struct EpisodeBook {
    /// Per env: episode id ([`first_episode_id`] and up), the tier it started at.
    episode_of: Vec<u64>,
    tier_of: Vec<Tier>,
    next_episode: u64,
    recent_goals: VecDeque<bool>,
    episodes: u64,
    goals: u64,
}

/// Where the loop's time went since the counters were last flushed.
struct LoopClock {
    sim: f64,
    policy: f64,
    scenarios: f64,
    since: Instant,
    cost: LoopCost,
}

impl LoopClock {
    fn starting_now() -> Self {
        Self {
            sim: 0.0,
            policy: 0.0,
            scenarios: 0.0,
            since: Instant::now(),
            cost: LoopCost::default(),
        }
    }
}

/// One actor's state between steps of its loop.
struct Actor {
    cfg: ActorConfig,
    metrics: ActorMetrics,
    pool: TrainingPool,
    venv: VecEnv,
    /// The observations the next actions answer (`envs × OBS_DIM`).
    obs: Vec<f32>,
    /// The action noise.
    rng: Xoshiro256PlusPlus,
    policy: Option<Policy>,
    scratch: PolicyScratch,
    flat_actions: Vec<f32>,
    actions: Vec<[f32; 2]>,
    /// Each env's episode conditions as a record's privileged bytes, read before the step
    /// (an env whose episode ends resets, and draws anew, inside it).
    privileged: Vec<[u8; PRIVILEGED_BYTES]>,
    /// The policy version that chose this step's actions (0: random).
    acting_version: u64,
    /// The newest tier announcement followed: (incarnation, sequence).
    tier_seq: Option<(u64, u64)>,
    /// A peer sending malformed messages sends them at its rate: one line per period,
    /// one limiter per kind (as `bad_messages{kind}`), so a flood of one kind does not
    /// hide the other's first line.
    bad_weights_log: LogEvery,
    bad_tier_log: LogEvery,
    steps_done: u64,
    next_refresh: u64,
    /// Episodes that ended in the last step.
    finished: Vec<EpisodeStats>,
    book: EpisodeBook,
    recording: EnvZeroRecording,
    clock: LoopClock,
    sender: BatchSender,
    weights_in: Subscriber,
    tier_in: Subscriber,
    episodes_out: Publisher,
    // Kept alive for the ports above and the /metrics endpoint; dropped last.
    _server: MetricsServer,
    _transport: Transport,
}

/// The actor's way to its shard: transition batches out, and over zenoh the shard's
/// acknowledgements back (its send window); iceoryx2 needs none.
fn batch_sender(
    cfg: &ActorConfig,
    transport: &Transport,
    shard: u32,
) -> anyhow::Result<BatchSender> {
    let acks = match cfg.transport.backend {
        Backend::Zenoh => Some(AckWindow::new(
            transport.subscriber(Topic::Acks(shard))?,
            cfg.actor_id,
            shard,
            cfg.ack_window,
        )),
        Backend::Ipc => None,
    };
    Ok(BatchSender::new(
        transport.publisher(Topic::Transitions(shard))?,
        acks,
        cfg.batch_size,
        Duration::from_secs_f64(cfg.send_wait_max_s.max(0.0)),
    ))
}

impl Actor {
    /// Draws the training pool, opens the ports, serves `/metrics` and resets the envs.
    fn start(cfg: ActorConfig, ready: Option<ReadyHook>) -> anyhow::Result<Self> {
        cfg.validate()?;
        let id = cfg.actor_id;
        let n = cfg.envs;
        let metrics = ActorMetrics::new(id)?;
        let t0 = Instant::now();
        let pool = TrainingPool::new(cfg.seed, id, cfg.generator, cfg.tier, &cfg.pool);
        tracing::info!(
            actor = id,
            instances = pool.len(),
            secs = t0.elapsed().as_secs_f64(),
            tier = pool.tier().name(),
            "training pool ready"
        );
        let transport = Transport::open(&cfg.transport)?;
        let shard = id % cfg.shards;
        let sender = batch_sender(&cfg, &transport, shard)?;
        let weights_in = transport.subscriber(Topic::Weights)?;
        let tier_in = transport.subscriber(Topic::Curriculum)?;
        let episodes_out = transport.publisher(Topic::Episodes)?;
        if !sender.out.wait_for_receivers(Duration::from_secs(10))? {
            tracing::warn!(actor = id, shard, "no shard listening yet; sending anyway");
        }
        let server = MetricsServer::start(&cfg.metrics_addr, metrics.registry.clone())?;
        tracing::info!(actor = id, shard, envs = n, metrics = %server.addr(), "actor up");
        if let Some(hook) = ready {
            hook(server.addr());
        }

        let mut venv = VecEnv::new(pool.tasks(), n, cfg.env, cfg.seed ^ ((id as u64) << 32));
        let c = &cfg.env.conditions;
        if c.ramps() {
            // The ramp starts at the ideal robot, from the first episode on.
            venv.set_randomise_scale(c.ramp_scale(0));
        }
        let obs = venv.reset().to_vec();
        // The action noise: the same mix as the envs' LiDAR seeds, at an episode number no
        // env reaches, so the streams never coincide.
        let rng = Xoshiro256PlusPlus::seed_from_u64(deadend_common::sim::vec_env::mix(
            cfg.seed,
            id as u64,
            u64::MAX,
        ));
        let first = first_episode_id();
        let book = EpisodeBook {
            episode_of: (0..n as u64).map(|i| first + i).collect(),
            tier_of: (0..n)
                .map(|i| pool.scenario(venv.task_index(i)).tier)
                .collect(),
            next_episode: first + n as u64,
            recent_goals: VecDeque::with_capacity(100),
            episodes: 0,
            goals: 0,
        };
        let mut recording = EnvZeroRecording {
            dir: cfg.record.dir.clone(),
            every: cfg.record.every,
            current: None,
            done: Vec::new(),
        };
        if recording.due(0) {
            recording.start(&cfg, &pool, &venv, 0);
        }
        metrics.tier.set(pool.tier().index() as i64);
        Ok(Self {
            next_refresh: cfg.pool.refresh_every_steps,
            metrics,
            pool,
            venv,
            obs,
            rng,
            policy: None,
            scratch: PolicyScratch::default(),
            flat_actions: vec![0.0f32; n * ACTION_DIM],
            actions: vec![[0.0f32; 2]; n],
            privileged: vec![[0; PRIVILEGED_BYTES]; n],
            acting_version: 0,
            tier_seq: None,
            bad_weights_log: LogEvery::default(),
            bad_tier_log: LogEvery::default(),
            steps_done: 0,
            finished: Vec::new(),
            book,
            recording,
            clock: LoopClock::starting_now(),
            sender,
            weights_in,
            tier_in,
            episodes_out,
            _server: server,
            _transport: transport,
            cfg,
        })
    }

    fn wants_more(&self) -> bool {
        self.cfg.max_steps.is_none_or(|m| self.steps_done < m)
    }

    /// Takes the newest broadcast weights (a restarted learner's too, by incarnation); a
    /// malformed message is counted and skipped.
    fn poll_weights(&mut self) -> anyhow::Result<()> {
        while let Some(msg) = self.weights_in.try_recv_with(PolicyWeights::from_bytes)? {
            match msg {
                Ok(w) if w.obs_dim == self.cfg.env.observation.dim() && w.act_dim == ACTION_DIM => {
                    if self
                        .policy
                        .as_ref()
                        .is_none_or(|p| w.supersedes(p.incarnation(), p.version()))
                    {
                        self.policy = Some(Policy::new(w)?);
                        self.metrics.weights_received.inc();
                    }
                }
                Ok(w) => {
                    self.metrics
                        .bad_messages
                        .with_label_values(&["weights"])
                        .inc();
                    if let Some(held) = self.bad_weights_log.admit(Instant::now()) {
                        tracing::warn!(
                            obs = w.obs_dim,
                            act = w.act_dim,
                            earlier_not_logged = held,
                            "weights for another observation/action size"
                        );
                    }
                }
                Err(e) => {
                    self.metrics
                        .bad_messages
                        .with_label_values(&["weights"])
                        .inc();
                    if let Some(held) = self.bad_weights_log.admit(Instant::now()) {
                        tracing::warn!(error = %e, earlier_not_logged = held, "bad weights message");
                    }
                }
            }
        }
        Ok(())
    }

    /// Follows the coordinator's newest tier announcement: a new tier redraws the pool.
    fn poll_tier(&mut self) -> anyhow::Result<()> {
        while let Some(msg) = self.tier_in.try_recv_with(TierAnnouncement::from_bytes)? {
            match msg {
                Ok(a)
                    if self
                        .tier_seq
                        .is_none_or(|(inc, seq)| a.supersedes(inc, seq)) =>
                {
                    self.tier_seq = Some((a.incarnation, a.seq));
                    if a.tier != self.pool.tier() {
                        tracing::info!(
                            actor = self.cfg.actor_id,
                            from = self.pool.tier().name(),
                            to = a.tier.name(),
                            "tier change"
                        );
                        let t = Instant::now();
                        self.pool.switch_tier(a.tier);
                        self.clock.scenarios += t.elapsed().as_secs_f64();
                        self.venv.set_tasks(self.pool.tasks());
                        self.metrics.tier.set(a.tier.index() as i64);
                    }
                }
                Ok(_) => {}
                Err(e) => {
                    self.metrics
                        .bad_messages
                        .with_label_values(&["curriculum"])
                        .inc();
                    if let Some(held) = self.bad_tier_log.admit(Instant::now()) {
                        tracing::warn!(error = %e, earlier_not_logged = held, "bad tier message");
                    }
                }
            }
        }
        let held = self.policy.as_ref().map_or(0, |p| p.version());
        self.metrics.policy_version.set(held as i64);
        let from = self.policy.as_ref().map_or(0, |p| p.incarnation());
        self.metrics.policy_incarnation.set(from as i64);
        Ok(())
    }

    /// This step's actions: policy samples (the first `deterministic_envs` envs take the
    /// mean action), or uniform draws during warm-up and before any weights.
    fn choose_actions(&mut self) {
        let t_policy = Instant::now();
        let n = self.cfg.envs;
        let source = action_source(
            self.steps_done,
            self.cfg.warmup_steps,
            self.policy.is_some(),
        );
        match (source, &self.policy) {
            (ActionSource::Policy, Some(p)) => {
                p.sample_actions(
                    &self.obs,
                    n,
                    &mut self.rng,
                    &mut self.scratch,
                    &mut self.flat_actions,
                );
                // The noise was drawn for every env, so the sampling envs' stream does
                // not depend on how many act deterministically.
                let k = self.cfg.deterministic_envs * ACTION_DIM;
                for (a, m) in self.flat_actions[..k].iter_mut().zip(self.scratch.mean()) {
                    *a = m.tanh();
                }
                for (a, f) in self
                    .actions
                    .iter_mut()
                    .zip(self.flat_actions.chunks_exact(2))
                {
                    *a = [f[0], f[1]];
                }
            }
            _ => {
                for a in self.actions.iter_mut() {
                    *a = [
                        self.rng.random_range(-1.0..=1.0),
                        self.rng.random_range(-1.0..=1.0),
                    ];
                }
            }
        }
        self.metrics
            .acting_with_policy
            .set((source == ActionSource::Policy) as i64);
        // Random actions carry version 0: no policy chose them.
        self.acting_version = match (source, &self.policy) {
            (ActionSource::Policy, Some(p)) => p.version(),
            _ => 0,
        };
        self.clock.policy += t_policy.elapsed().as_secs_f64();
    }

    /// Steps every env, ships one transition per env and records env 0's step.
    fn step_and_ship(&mut self, stop: &AtomicBool) -> anyhow::Result<()> {
        let n = self.cfg.envs;
        let t_sim = Instant::now();
        let c = &self.cfg.env.conditions;
        if c.ramps() {
            // Episodes that start in this step draw from the ramp's ranges so far.
            self.venv.set_randomise_scale(c.ramp_scale(self.steps_done));
        }
        for (p, env) in self.privileged.iter_mut().zip(self.venv.envs()) {
            *p = env.privileged_conditions();
        }
        let step = self.venv.step(&self.actions);
        self.clock.sim += t_sim.elapsed().as_secs_f64();
        for i in 0..n {
            let next_obs: [f32; OBS_DIM] = match &step.final_obs[i] {
                Some(f) => *f,
                None => step.obs[i * OBS_DIM..(i + 1) * OBS_DIM].try_into().unwrap(),
            };
            self.sender.push(
                TransitionRecord {
                    episode_id: self.book.episode_of[i],
                    policy_version: self.acting_version,
                    actor_id: self.cfg.actor_id,
                    env_id: i as u32,
                    step: step.infos[i].steps - 1,
                    obs: self.obs[i * OBS_DIM..(i + 1) * OBS_DIM].try_into().unwrap(),
                    action: self.actions[i],
                    reward: step.rewards[i],
                    next_obs,
                    terminated: step.terminated[i] as u8,
                    truncated: step.truncated[i] as u8,
                    privileged: self.privileged[i],
                },
                &self.metrics,
                stop,
            )?;
        }
        self.steps_done += n as u64;
        self.metrics.env_steps.inc_by(n as u64);
        self.finished.clone_from(&step.finished);
        let (info0, reward0) = (step.infos[0], step.rewards[0]);
        let ended = step.terminated[0] || step.truncated[0];
        self.obs.copy_from_slice(&step.obs);
        if let Some(r) = self.recording.current.as_mut() {
            let info = &info0;
            let res = r
                .step(
                    info.steps,
                    self.actions[0],
                    reward0,
                    info.collided,
                    self.acting_version,
                )
                .and_then(|_| r.pose(info.steps, &info.pose))
                .and_then(|_| {
                    if ended {
                        Ok(())
                    } else {
                        r.scan(info.steps, &info.pose, self.venv.envs()[0].ranges())
                    }
                });
            if let Err(e) = res {
                tracing::warn!(error = %e, "recording stopped");
                self.recording.current = None;
            }
        }
        Ok(())
    }

    /// Counts each finished episode, reports it to the coordinator, and starts the env's
    /// next episode's bookkeeping (and recording, for env 0).
    fn finish_episodes(&mut self) -> anyhow::Result<()> {
        let finished = std::mem::take(&mut self.finished);
        for f in &finished {
            let i = f.env;
            let book = &mut self.book;
            book.episodes += 1;
            book.goals += f.reached_goal as u64;
            let outcome = if f.reached_goal {
                "goal"
            } else if f.crashed {
                "crash"
            } else {
                "truncated"
            };
            let tier = book.tier_of[i];
            let m = &self.metrics;
            m.episodes.with_label_values(&[tier.name(), outcome]).inc();
            m.episode_return.observe(f.episode_return);
            m.episode_steps.observe(f.steps as f64);
            m.episode_collisions.observe(f.collisions as f64);
            if book.recent_goals.len() == 100 {
                book.recent_goals.pop_front();
            }
            book.recent_goals.push_back(f.reached_goal);
            m.goal_rate.set(
                book.recent_goals.iter().filter(|&&g| g).count() as f64
                    / book.recent_goals.len() as f64,
            );
            let report = EpisodeReport {
                actor_id: self.cfg.actor_id,
                episode_id: book.episode_of[i],
                tier,
                reached_goal: f.reached_goal,
                crashed: f.crashed,
                truncated: f.truncated,
                steps: f.steps,
                collisions: f.collisions,
                episode_return: f.episode_return,
                policy_version: self.acting_version,
            };
            self.episodes_out.send(&report.to_bytes())?;
            if i == 0
                && let Some(r) = self.recording.current.take()
            {
                match r.finish() {
                    Ok(p) => {
                        m.recorded_episodes.inc();
                        self.recording.done.push(p);
                    }
                    Err(e) => tracing::warn!(error = %e, "cannot finish recording"),
                }
            }
            book.episode_of[i] = book.next_episode;
            book.next_episode += 1;
            // The instance's own tier: with `pool.review` some are below the current.
            book.tier_of[i] = self.pool.scenario(self.venv.task_index(i)).tier;
            if i == 0 && self.recording.due(book.episode_of[0]) {
                let episode = book.episode_of[0];
                self.recording
                    .start(&self.cfg, &self.pool, &self.venv, episode);
            }
        }
        self.finished = finished;
        Ok(())
    }

    /// Replaces the pool's oldest instance every `refresh_every_steps` env steps.
    fn refresh_pool(&mut self) {
        let every = self.cfg.pool.refresh_every_steps;
        if every > 0 && self.steps_done >= self.next_refresh {
            self.next_refresh += every;
            let t = Instant::now();
            self.pool.refresh_one();
            self.clock.scenarios += t.elapsed().as_secs_f64();
            self.venv.set_tasks(self.pool.tasks());
            self.metrics
                .pool_instances_drawn
                .set(self.pool.drawn() as i64);
        }
    }

    /// Flushes the time counters into the metrics now and then, not every step.
    fn account_time(&mut self) {
        if !self.steps_done.is_multiple_of(64 * self.cfg.envs as u64) {
            return;
        }
        let c = &mut self.clock;
        let total = c.since.elapsed().as_secs_f64();
        let seconds = &self.metrics.seconds;
        seconds.with_label_values(&["sim"]).inc_by(c.sim);
        seconds.with_label_values(&["policy"]).inc_by(c.policy);
        let send = std::mem::take(&mut self.sender.waited);
        seconds.with_label_values(&["send"]).inc_by(send);
        seconds
            .with_label_values(&["other"])
            .inc_by((total - c.sim - c.policy - send - c.scenarios).max(0.0));
        seconds
            .with_label_values(&["scenarios"])
            .inc_by(c.scenarios);
        c.cost.add(c.sim, c.policy, send, c.scenarios, total);
        (c.sim, c.policy, c.scenarios, c.since) = (0.0, 0.0, 0.0, Instant::now());
    }

    /// Sends what is left, closes the recording and reports the totals.
    fn finish(mut self, stop: &AtomicBool) -> anyhow::Result<ActorSummary> {
        let c = &mut self.clock;
        let tail = c.since.elapsed().as_secs_f64();
        let send = std::mem::take(&mut self.sender.waited);
        c.cost.add(c.sim, c.policy, send, c.scenarios, tail);
        self.sender.flush(&self.metrics, stop)?;
        if let Some(r) = self.recording.current.take() {
            // An unfinished episode is still a readable file.
            if let Ok(p) = r.finish() {
                self.recording.done.push(p);
            }
        }
        Ok(ActorSummary {
            env_steps: self.steps_done,
            episodes: self.book.episodes,
            goals: self.book.goals,
            batches_sent: self.sender.out.sent(),
            batches_undelivered: self.sender.out.undelivered(),
            policy_version: self.policy.as_ref().map_or(0, |p| p.version()),
            tier: self.pool.tier(),
            recorded: std::mem::take(&mut self.recording.done),
            cost: self.clock.cost,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pace_holds_the_loop_to_its_rate_and_does_not_rush_to_catch_up() {
        let stop = AtomicBool::new(false);
        // 4 envs at 200 steps a second: a turn every 20 ms.
        let mut pace = Pace::new(200.0, 4);
        let t0 = Instant::now();
        for _ in 0..11 {
            pace.wait(&stop);
        }
        let took = t0.elapsed();
        assert!(
            took >= Duration::from_millis(200),
            "{took:?} for 10 periods of 20 ms"
        );
        // Far behind (a second and more), the next turn goes at once and the rate
        // holds from there.
        pace.due = Some(Instant::now() - Duration::from_secs(5));
        let t1 = Instant::now();
        pace.wait(&stop);
        pace.wait(&stop);
        let took = t1.elapsed();
        assert!(
            took >= Duration::from_millis(20) && took < Duration::from_secs(1),
            "{took:?}"
        );
        // A stop ends a long wait.
        let mut slow = Pace::new(0.5, 1);
        slow.wait(&stop);
        stop.store(true, Ordering::Relaxed);
        let t2 = Instant::now();
        slow.wait(&stop);
        assert!(t2.elapsed() < Duration::from_millis(500));
    }

    #[test]
    fn exploration_switches_after_warmup_and_only_with_weights() {
        assert_eq!(action_source(0, 100, true), ActionSource::Random);
        assert_eq!(action_source(99, 100, true), ActionSource::Random);
        assert_eq!(action_source(100, 100, true), ActionSource::Policy);
        assert_eq!(action_source(10_000, 100, false), ActionSource::Random);
        assert_eq!(action_source(0, 0, true), ActionSource::Policy);
    }
}
