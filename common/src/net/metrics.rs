//! Every role's Prometheus metrics, named once: [`names`] is the catalog (the roles
//! register from it, the fleet reads from it, a test holds the dashboards to it), and
//! [`RoleMetrics`] is the one way a role registers them.

use prometheus::{
    Counter, CounterVec, Gauge, Histogram, HistogramOpts, IntCounter, IntCounterVec, IntGauge,
    Opts, Registry,
};

/// A metric's name and help text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Metric {
    pub name: &'static str,
    pub help: &'static str,
}

const fn m(name: &'static str, help: &'static str) -> Metric {
    Metric { name, help }
}

/// The catalog, by role.
pub mod names {
    use super::{Metric, m};

    pub mod actor {
        use super::{Metric, m};
        pub const ENV_STEPS: Metric = m("actor_env_steps_total", "Env steps (all envs)");
        pub const EPISODES: Metric = m("actor_episodes_total", "Finished episodes");
        pub const EPISODE_RETURN: Metric = m("actor_episode_return", "Undiscounted episode return");
        pub const EPISODE_STEPS: Metric = m("actor_episode_steps", "Steps per episode");
        pub const EPISODE_COLLISIONS: Metric =
            m("actor_episode_collisions", "Collisions per episode");
        pub const GOAL_RATE: Metric = m(
            "actor_goal_rate",
            "Goal rate over this actor's last 100 episodes",
        );
        pub const TIER: Metric = m("actor_tier", "Training tier: 0 easy, 1 medium, 2 hard");
        pub const POLICY_VERSION: Metric = m(
            "actor_policy_version",
            "Version of the weights acting now (0: none yet)",
        );
        pub const ACTING_WITH_POLICY: Metric = m(
            "actor_acting_with_policy",
            "1 once warm-up is over and weights have arrived, else 0",
        );
        pub const WEIGHTS_RECEIVED: Metric =
            m("actor_weights_received_total", "Weight messages taken");
        pub const BAD_MESSAGES: Metric =
            m("actor_bad_messages_total", "Messages refused, by topic");
        pub const BATCHES_SENT: Metric = m("actor_batches_sent_total", "Transition batches sent");
        pub const BATCHES_UNDELIVERED: Metric = m(
            "actor_batches_undelivered_total",
            "Batches no shard took (none listening, or its queue full)",
        );
        pub const TRANSITIONS_SENT: Metric = m("actor_transitions_sent_total", "Transitions sent");
        pub const SEND_WAIT_SECONDS: Metric = m(
            "actor_send_wait_seconds_total",
            "Seconds waiting for room in the shard's queue (its rate limiter holding inserts back)",
        );
        pub const RECORDED_EPISODES: Metric =
            m("actor_recorded_episodes_total", "Episodes written to MCAP");
        pub const SECONDS: Metric = m("actor_seconds_total", "Loop time by part");
        pub const POOL_INSTANCES_DRAWN: Metric = m(
            "actor_pool_instances_drawn",
            "Training instances generated so far",
        );
        pub const ALL: &[Metric] = &[
            ENV_STEPS,
            EPISODES,
            EPISODE_RETURN,
            EPISODE_STEPS,
            EPISODE_COLLISIONS,
            GOAL_RATE,
            TIER,
            POLICY_VERSION,
            ACTING_WITH_POLICY,
            WEIGHTS_RECEIVED,
            BAD_MESSAGES,
            BATCHES_SENT,
            BATCHES_UNDELIVERED,
            TRANSITIONS_SENT,
            SEND_WAIT_SECONDS,
            RECORDED_EPISODES,
            SECONDS,
            POOL_INSTANCES_DRAWN,
        ];
    }

    pub mod replay {
        use super::{Metric, m};
        pub const SIZE: Metric = m("replay_size", "Transitions stored");
        pub const CAPACITY: Metric = m("replay_capacity", "Transitions the shard can hold");
        pub const INSERTS: Metric = m("replay_inserts_total", "Transitions stored since start");
        pub const SAMPLES: Metric = m(
            "replay_samples_total",
            "Transitions sampled for the learner",
        );
        pub const SAMPLE_BATCHES: Metric = m("replay_sample_batches_total", "Sample batches sent");
        pub const REJECTED_RECORDS: Metric = m(
            "replay_rejected_records_total",
            "Records refused by validation, by reason",
        );
        pub const REFUSED_BATCHES: Metric = m(
            "replay_refused_batches_total",
            "Whole transition batches refused (header, layout, length), by reason",
        );
        pub const DROPPED_BATCHES: Metric = m(
            "replay_dropped_batches_total",
            "Transition batches lost between actors and the shard (sequence gaps)",
        );
        pub const BAD_MESSAGES: Metric = m(
            "replay_bad_messages_total",
            "Undecodable credit or priority messages, by topic",
        );
        pub const PRIORITY_UPDATES: Metric = m(
            "replay_priority_updates_total",
            "Priorities updated from the learner",
        );
        pub const BLOCKED_SECONDS: Metric = m(
            "replay_rate_limiter_blocked_seconds_total",
            "Seconds the rate limiter held inserts back, or refused samples the learner had credit for",
        );
        pub const CHECKPOINT_SECONDS: Metric =
            m("replay_checkpoint_seconds", "Checkpoint write time");
        pub const LAST_CHECKPOINT_SECONDS: Metric = m(
            "replay_last_checkpoint_seconds",
            "Duration of the latest checkpoint",
        );
        pub const CREDIT_OUTSTANDING: Metric = m(
            "replay_credit_outstanding_batches",
            "Sample batches the learner has granted and the shard has not sent yet",
        );
        pub const ALL: &[Metric] = &[
            SIZE,
            CAPACITY,
            INSERTS,
            SAMPLES,
            SAMPLE_BATCHES,
            REJECTED_RECORDS,
            REFUSED_BATCHES,
            DROPPED_BATCHES,
            BAD_MESSAGES,
            PRIORITY_UPDATES,
            BLOCKED_SECONDS,
            CHECKPOINT_SECONDS,
            LAST_CHECKPOINT_SECONDS,
            CREDIT_OUTSTANDING,
        ];
    }

    pub mod learner {
        use super::{Metric, m};
        pub const UPDATES: Metric = m("learner_updates_total", "SAC updates done");
        pub const POLICY_VERSION: Metric = m("learner_policy_version", "Latest broadcast version");
        pub const NONFINITE_WEIGHTS: Metric = m(
            "learner_nonfinite_weights_total",
            "Broadcasts skipped because the actor's weights held NaN or ∞",
        );
        pub const UPDATES_PER_SECOND: Metric = m(
            "learner_updates_per_second",
            "Updates per second, last 10 s",
        );
        pub const CRITIC_LOSS: Metric = m("learner_critic_loss", "Critic loss of the last update");
        pub const ACTOR_LOSS: Metric =
            m("learner_actor_loss", "Actor loss of the last actor update");
        pub const ALPHA: Metric = m("learner_alpha", "Temperature α");
        pub const ENTROPY: Metric = m("learner_entropy", "−mean log π of the last batch");
        pub const MEAN_Q: Metric = m("learner_mean_q", "Mean Q(s, a) of the last batch");
        pub const SAMPLE_WAIT_FRACTION: Metric = m(
            "learner_sample_wait_fraction",
            "Fraction of learner time spent waiting for sample batches",
        );
        pub const LAG_MIN: Metric = m(
            "learner_policy_lag_min",
            "Versions behind, newest transition of the last batch",
        );
        pub const LAG_AVG: Metric = m(
            "learner_policy_lag_avg",
            "Versions behind, mean over the last batch",
        );
        pub const LAG_MAX: Metric = m(
            "learner_policy_lag_max",
            "Versions behind, oldest transition of the last batch",
        );
        pub const CHECKPOINT_SECONDS: Metric = m(
            "learner_checkpoint_seconds",
            "Duration of the latest checkpoint",
        );
        pub const ALL: &[Metric] = &[
            UPDATES,
            POLICY_VERSION,
            NONFINITE_WEIGHTS,
            UPDATES_PER_SECOND,
            CRITIC_LOSS,
            ACTOR_LOSS,
            ALPHA,
            ENTROPY,
            MEAN_Q,
            SAMPLE_WAIT_FRACTION,
            LAG_MIN,
            LAG_AVG,
            LAG_MAX,
            CHECKPOINT_SECONDS,
        ];
    }

    pub mod eval {
        use super::{Metric, m};
        pub const SUCCESS_RATE: Metric = m(
            "eval_success_rate",
            "Success rate of the newest evaluated checkpoint on the validation slice",
        );
        pub const BEST_SUCCESS_RATE: Metric =
            m("eval_best_success_rate", "Best success rate so far");
        pub const CHECKPOINT_UPDATES: Metric = m(
            "eval_checkpoint_updates",
            "Updates of the newest evaluated checkpoint",
        );
        pub const POLICY_VERSION: Metric = m(
            "eval_policy_version",
            "Policy version of the newest evaluated checkpoint",
        );
        pub const SECONDS: Metric = m("eval_seconds", "Duration of the newest evaluation");
        pub const CHECKPOINTS: Metric = m("eval_checkpoints_total", "Checkpoints evaluated");
        pub const ALL: &[Metric] = &[
            SUCCESS_RATE,
            BEST_SUCCESS_RATE,
            CHECKPOINT_UPDATES,
            POLICY_VERSION,
            SECONDS,
            CHECKPOINTS,
        ];
    }

    /// Every metric any role exports.
    pub fn all() -> impl Iterator<Item = &'static Metric> {
        actor::ALL
            .iter()
            .chain(replay::ALL)
            .chain(learner::ALL)
            .chain(eval::ALL)
    }
}

/// One role's registry: each metric is created from the catalog and registered in one
/// call, with the role's constant labels (`actor="3"`, `shard="0"`) on every series.
pub struct RoleMetrics {
    pub registry: Registry,
}

impl RoleMetrics {
    pub fn new(labels: &[(&str, String)]) -> prometheus::Result<Self> {
        let labels = labels
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect();
        Ok(Self {
            registry: Registry::new_custom(None, Some(labels))?,
        })
    }

    fn register<T: prometheus::core::Collector + Clone + 'static>(
        &self,
        c: T,
    ) -> prometheus::Result<T> {
        self.registry.register(Box::new(c.clone()))?;
        Ok(c)
    }

    pub fn counter(&self, m: Metric) -> prometheus::Result<IntCounter> {
        self.register(IntCounter::new(m.name, m.help)?)
    }
    pub fn float_counter(&self, m: Metric) -> prometheus::Result<Counter> {
        self.register(Counter::new(m.name, m.help)?)
    }
    pub fn int_gauge(&self, m: Metric) -> prometheus::Result<IntGauge> {
        self.register(IntGauge::new(m.name, m.help)?)
    }
    pub fn gauge(&self, m: Metric) -> prometheus::Result<Gauge> {
        self.register(Gauge::new(m.name, m.help)?)
    }
    pub fn counter_vec(&self, m: Metric, labels: &[&str]) -> prometheus::Result<IntCounterVec> {
        self.register(IntCounterVec::new(Opts::new(m.name, m.help), labels)?)
    }
    pub fn float_counter_vec(&self, m: Metric, labels: &[&str]) -> prometheus::Result<CounterVec> {
        self.register(CounterVec::new(Opts::new(m.name, m.help), labels)?)
    }
    pub fn histogram(&self, m: Metric, buckets: Vec<f64>) -> prometheus::Result<Histogram> {
        self.register(Histogram::with_opts(
            HistogramOpts::new(m.name, m.help).buckets(buckets),
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_prefixed_by_role_and_registrable() {
        let all: Vec<_> = names::all().collect();
        let mut seen = std::collections::BTreeSet::new();
        for m in &all {
            assert!(seen.insert(m.name), "{} listed twice", m.name);
            assert!(
                ["actor_", "replay_", "learner_", "eval_"]
                    .iter()
                    .any(|p| m.name.starts_with(p)),
                "{} has no role prefix",
                m.name
            );
        }
        let r = RoleMetrics::new(&[("shard", "1".into())]).unwrap();
        r.counter(names::replay::INSERTS).unwrap().inc_by(3);
        let text = prometheus::TextEncoder::new()
            .encode_to_string(&r.registry.gather())
            .unwrap();
        assert!(
            text.contains("replay_inserts_total{shard=\"1\"} 3"),
            "{text}"
        );
        // A second registration of one name is refused, not silently doubled.
        assert!(r.counter(names::replay::INSERTS).is_err());
    }

    /// The Grafana dashboard reads only metrics that some role exports.
    #[test]
    fn the_dashboard_asks_only_for_exported_metrics() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../dashboards/deadend-fleet.json"
        );
        let text = std::fs::read_to_string(path).unwrap();
        let known: std::collections::BTreeSet<&str> = names::all().map(|m| m.name).collect();
        let mut asked = 0;
        for word in text.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')) {
            let metric = word
                .strip_suffix("_bucket")
                .or_else(|| word.strip_suffix("_sum"))
                .or_else(|| word.strip_suffix("_count"))
                .filter(|w| known.contains(w))
                .unwrap_or(word);
            if ["actor_", "replay_", "learner_", "eval_"]
                .iter()
                .any(|p| metric.starts_with(p))
            {
                asked += 1;
                assert!(
                    known.contains(metric),
                    "dashboard asks for {metric}, which no role exports"
                );
            }
        }
        assert!(
            asked >= 10,
            "only {asked} metric references found in {path}"
        );
    }
}
