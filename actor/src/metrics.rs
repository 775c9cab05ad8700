//! The actor's Prometheus metrics, all labelled with `actor`.

use deadend_common::net::metrics::RoleMetrics;
use prometheus::{CounterVec, Gauge, Histogram, IntCounter, IntCounterVec, IntGauge, Registry};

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
    pub policy_incarnation: IntGauge,
    pub acting_with_policy: IntGauge,
    pub weights_received: IntCounter,
    pub bad_messages: IntCounterVec,
    pub batches_sent: IntCounter,
    pub batches_undelivered: IntCounter,
    pub batches_lost: IntCounter,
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
        use deadend_common::net::metrics::names::actor as n;
        let r = RoleMetrics::new("actor", &[("actor", actor.to_string())])?;
        Ok(Self {
            env_steps: r.counter(n::ENV_STEPS)?,
            episodes: r.counter_vec(n::EPISODES, &["tier", "outcome"])?,
            episode_return: r.histogram(
                n::EPISODE_RETURN,
                vec![
                    -5000.0, -2000.0, -1000.0, -500.0, -200.0, 0.0, 200.0, 500.0, 1000.0,
                ],
            )?,
            episode_steps: r.histogram(
                n::EPISODE_STEPS,
                vec![25.0, 50.0, 100.0, 200.0, 300.0, 400.0, 499.0, 500.0],
            )?,
            episode_collisions: r
                .histogram(n::EPISODE_COLLISIONS, vec![0.0, 1.0, 2.0, 5.0, 9.0, 10.0])?,
            goal_rate: r.gauge(n::GOAL_RATE)?,
            tier: r.int_gauge(n::TIER)?,
            policy_version: r.int_gauge(n::POLICY_VERSION)?,
            policy_incarnation: r.int_gauge(n::POLICY_INCARNATION)?,
            acting_with_policy: r.int_gauge(n::ACTING_WITH_POLICY)?,
            weights_received: r.counter(n::WEIGHTS_RECEIVED)?,
            bad_messages: r.counter_vec(n::BAD_MESSAGES, &["topic"])?,
            batches_sent: r.counter(n::BATCHES_SENT)?,
            batches_undelivered: r.counter(n::BATCHES_UNDELIVERED)?,
            batches_lost: r.counter(n::BATCHES_LOST)?,
            transitions_sent: r.counter(n::TRANSITIONS_SENT)?,
            send_wait_seconds: r.float_counter(n::SEND_WAIT_SECONDS)?,
            recorded_episodes: r.counter(n::RECORDED_EPISODES)?,
            seconds: r.float_counter_vec(n::SECONDS, &["part"])?,
            pool_instances_drawn: r.int_gauge(n::POOL_INSTANCES_DRAWN)?,
            registry: r.registry,
        })
    }
}
