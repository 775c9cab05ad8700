//! The actor's Prometheus metrics, all labelled with `actor`.

use prometheus::{
    CounterVec, Gauge, Histogram, HistogramOpts, IntCounter, IntCounterVec, IntGauge, Opts,
    Registry,
};

pub struct ActorMetrics {
    pub registry: Registry,
    pub env_steps: IntCounter,
    /// Finished episodes by tier and outcome (goal, crash, truncated).
    pub episodes: IntCounterVec,
    pub episode_return: Histogram,
    pub episode_steps: Histogram,
    pub episode_collisions: Histogram,
    /// Goal rate over the actor's last 100 episodes.
    pub goal_rate: Gauge,
    pub tier: IntGauge,
    pub policy_version: IntGauge,
    pub acting_with_policy: IntGauge,
    pub weights_received: IntCounter,
    pub bad_messages: IntCounterVec,
    pub batches_sent: IntCounter,
    pub batches_undelivered: IntCounter,
    pub transitions_sent: IntCounter,
    /// Seconds spent waiting for room in the shard's queue.
    pub send_wait_seconds: prometheus::Counter,
    pub recorded_episodes: IntCounter,
    /// Seconds spent per part of the loop: `sim`, `policy`, `send` (handing batches to
    /// the transport, waits for a full shard queue included), `scenarios` (generating
    /// training instances), `other`.
    pub seconds: CounterVec,
    pub pool_instances_drawn: IntGauge,
}

impl ActorMetrics {
    pub fn new(actor: u32) -> prometheus::Result<Self> {
        let registry = Registry::new_custom(
            None,
            Some([("actor".to_string(), actor.to_string())].into()),
        )?;
        macro_rules! reg {
            ($m:expr) => {{
                let m = $m;
                registry.register(Box::new(m.clone()))?;
                m
            }};
        }
        let hist = |name: &str, help: &str, buckets: Vec<f64>| {
            Histogram::with_opts(HistogramOpts::new(name, help).buckets(buckets))
        };
        Ok(Self {
            env_steps: reg!(IntCounter::new(
                "actor_env_steps_total",
                "Env steps (all envs)"
            )?),
            episodes: reg!(IntCounterVec::new(
                Opts::new("actor_episodes_total", "Finished episodes"),
                &["tier", "outcome"]
            )?),
            episode_return: reg!(hist(
                "actor_episode_return",
                "Undiscounted episode return",
                vec![
                    -5000.0, -2000.0, -1000.0, -500.0, -200.0, 0.0, 200.0, 500.0, 1000.0
                ]
            )?),
            episode_steps: reg!(hist(
                "actor_episode_steps",
                "Steps per episode",
                vec![25.0, 50.0, 100.0, 200.0, 300.0, 400.0, 499.0, 500.0]
            )?),
            episode_collisions: reg!(hist(
                "actor_episode_collisions",
                "Collisions per episode",
                vec![0.0, 1.0, 2.0, 5.0, 9.0, 10.0]
            )?),
            goal_rate: reg!(Gauge::new(
                "actor_goal_rate",
                "Goal rate over this actor's last 100 episodes"
            )?),
            tier: reg!(IntGauge::new(
                "actor_tier",
                "Training tier: 0 easy, 1 medium, 2 hard"
            )?),
            policy_version: reg!(IntGauge::new(
                "actor_policy_version",
                "Version of the weights acting now (0: none yet)"
            )?),
            acting_with_policy: reg!(IntGauge::new(
                "actor_acting_with_policy",
                "1 once warm-up is over and weights have arrived, else 0"
            )?),
            weights_received: reg!(IntCounter::new(
                "actor_weights_received_total",
                "Weight messages taken"
            )?),
            bad_messages: reg!(IntCounterVec::new(
                Opts::new("actor_bad_messages_total", "Messages refused, by topic"),
                &["topic"]
            )?),
            batches_sent: reg!(IntCounter::new(
                "actor_batches_sent_total",
                "Transition batches sent"
            )?),
            batches_undelivered: reg!(IntCounter::new(
                "actor_batches_undelivered_total",
                "Batches no shard took (none listening, or its queue full)"
            )?),
            transitions_sent: reg!(IntCounter::new(
                "actor_transitions_sent_total",
                "Transitions sent"
            )?),
            send_wait_seconds: reg!(prometheus::Counter::new(
                "actor_send_wait_seconds_total",
                "Seconds waiting for room in the shard's queue (its rate limiter holding inserts back)"
            )?),
            recorded_episodes: reg!(IntCounter::new(
                "actor_recorded_episodes_total",
                "Episodes written to MCAP"
            )?),
            seconds: reg!(CounterVec::new(
                Opts::new("actor_seconds_total", "Loop time by part"),
                &["part"]
            )?),
            pool_instances_drawn: reg!(IntGauge::new(
                "actor_pool_instances_drawn",
                "Training instances generated so far"
            )?),
            registry,
        })
    }
}
