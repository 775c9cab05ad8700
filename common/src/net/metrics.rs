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

/// The catalog, by role: each role's metrics and `ALL`, the list of them.
pub mod names {
    use super::Metric;

    /// `ID = "name", "help";` lines become `pub const ID: Metric` and `ALL`.
    macro_rules! catalog {
        ($($id:ident = $name:literal, $help:literal;)*) => {
            use super::Metric;
            $(pub const $id: Metric = Metric { name: concat!("deadend_", $name), help: $help };)*
            pub const ALL: &[Metric] = &[$($id),*];
        };
    }

    pub mod actor {
        catalog! {
            ENV_STEPS = "actor_env_steps_total", "Env steps (all envs)";
            EPISODES = "actor_episodes_total", "Finished episodes";
            EPISODE_RETURN = "actor_episode_return", "Undiscounted episode return";
            EPISODE_STEPS = "actor_episode_steps", "Steps per episode";
            EPISODE_COLLISIONS = "actor_episode_collisions", "Collisions per episode";
            GOAL_RATE = "actor_goal_rate", "Goal rate over this actor's last 100 episodes";
            TIER = "actor_tier", "Training tier: 0 easy, 1 medium, 2 hard";
            POLICY_VERSION = "actor_policy_version", "Version of the weights acting now (0: none yet)";
            POLICY_INCARNATION = "actor_policy_incarnation", "Start time (ms since 1970) of the learner whose weights act now (0: none yet)";
            ACTING_WITH_POLICY = "actor_acting_with_policy", "1 once warm-up is over and weights have arrived, else 0";
            WEIGHTS_RECEIVED = "actor_weights_received_total", "Weight messages taken";
            BAD_MESSAGES = "actor_bad_messages_total", "Messages refused, by topic";
            BATCHES_SENT = "actor_batches_sent_total", "Transition batches sent";
            BATCHES_UNDELIVERED = "actor_batches_undelivered_total", "Batches no shard took (none listening, or its queue full)";
            BATCHES_LOST = "actor_batches_lost_total", "Batches sent over zenoh that a caught-up shard never stored, given up a second after they went out (lost on the way)";
            TRANSITIONS_SENT = "actor_transitions_sent_total", "Transitions sent";
            SEND_WAIT_SECONDS = "actor_send_wait_seconds_total", "Seconds waiting for room in the shard's queue (its rate limiter holding inserts back)";
            RECORDED_EPISODES = "actor_recorded_episodes_total", "Episodes written to MCAP";
            SECONDS = "actor_seconds_total", "Loop time by part";
            POOL_INSTANCES_DRAWN = "actor_pool_instances_drawn", "Training instances generated so far";
        }
    }

    pub mod replay {
        catalog! {
            SIZE = "replay_size", "Transitions stored";
            CAPACITY = "replay_capacity", "Transitions the shard can hold";
            INSERTS = "replay_inserts_total", "Transitions stored since start";
            SAMPLES = "replay_samples_total", "Transitions sampled for the learner";
            SAMPLE_BATCHES = "replay_sample_batches_total", "Sample batches sent";
            REJECTED_RECORDS = "replay_rejected_records_total", "Records refused by validation, by reason";
            REFUSED_BATCHES = "replay_refused_batches_total", "Whole transition batches refused, by reason (truncated, bad_magic, schema_version, layout, length, wrong_shard: an actor of another shard)";
            DROPPED_BATCHES = "replay_dropped_batches_total", "Transition batches lost between actors and the shard (sequence gaps)";
            QUEUE_OVERFLOW = "replay_queue_overflow_batches_total", "Transition batches dropped on arrival because the shard's queue was full (a part of dropped_batches: they leave gaps)";
            SEQUENCE_JUMPS = "replay_sequence_jumps_total", "Sequence jumps too large to be losses (a restarted or forged sender), not counted as drops";
            BAD_MESSAGES = "replay_bad_messages_total", "Credit or priority messages refused, by topic and reason (undecodable, wrong_shard)";
            PRIORITY_UPDATES = "replay_priority_updates_total", "Priorities updated from the learner";
            BLOCKED_SECONDS = "replay_rate_limiter_blocked_seconds_total", "Seconds the rate limiter held inserts back, or refused samples the learner had credit for";
            CHECKPOINT_SECONDS = "replay_checkpoint_seconds", "Checkpoint write time";
            LAST_CHECKPOINT_SECONDS = "replay_last_checkpoint_seconds", "Duration of the latest checkpoint, begin to file in place";
            CHECKPOINT_PAUSE_SECONDS = "replay_checkpoint_pause_seconds", "Longest that one turn of the shard waited on the latest periodic checkpoint (inserts and samples wait that long)";
            CHECKPOINT_FAILURES = "replay_checkpoint_failures_total", "Periodic checkpoints that could not be written (the previous file stays)";
            WAL_FAILURES = "replay_wal_failures_total", "Write-ahead log appends or fsyncs that failed (those batches are not acknowledged)";
            LEDGER_FAILURES = "replay_ledger_failures_total", "Ledger lines that could not be written (those batches are not acknowledged)";
            CREDIT_OUTSTANDING = "replay_credit_outstanding_batches", "Sample batches the learner has granted and the shard has not sent yet";
        }
    }

    pub mod learner {
        catalog! {
            UPDATES = "learner_updates_total", "SAC updates done";
            POLICY_VERSION = "learner_policy_version", "Latest broadcast version";
            INCARNATION = "learner_incarnation", "This learner process's start time (ms since 1970), sent beside each version: a restarted learner's weights win although its versions start lower";
            NONFINITE_WEIGHTS = "learner_nonfinite_weights_total", "Broadcasts skipped because the actor's weights held NaN or ∞";
            BAD_MESSAGES = "learner_bad_messages_total", "Sample batches refused, by topic and reason (undecodable, wrong_shard)";
            SAMPLE_STREAM_EVENTS = "learner_sample_stream_events_total", "Sample-stream faults the replay client got past, by event (lost: batches a shard sent that never arrived; discarded: a restarted shard's queued batches of its old run; redrawn: learner batches whose shard mix was drawn again after a shard fell silent)";
            UPDATES_PER_SECOND = "learner_updates_per_second", "Updates per second, last 10 s";
            CRITIC_LOSS = "learner_critic_loss", "Critic loss of the last update";
            ACTOR_LOSS = "learner_actor_loss", "Actor loss of the last actor update";
            ALPHA = "learner_alpha", "Temperature α";
            ENTROPY = "learner_entropy", "−mean log π of the last batch";
            MEAN_Q = "learner_mean_q", "Mean Q(s, a) of the last batch";
            SAMPLE_WAIT_FRACTION = "learner_sample_wait_fraction", "Fraction of learner time spent waiting for sample batches";
            LAG_MIN = "learner_policy_lag_min", "Versions behind, newest transition of the last batch";
            LAG_AVG = "learner_policy_lag_avg", "Versions behind, mean over the last batch";
            LAG_MAX = "learner_policy_lag_max", "Versions behind, oldest transition of the last batch";
            CHECKPOINT_SECONDS = "learner_checkpoint_seconds", "Duration of the latest checkpoint";
            CHECKPOINT_FAILURES = "learner_checkpoint_failures_total", "Periodic checkpoints that could not be written (training goes on; the earlier ones stay)";
            THREADS = "learner_threads", "libtorch intra-op threads in use (threads = 0: the count being timed during a trial, else the latest trial's choice)";
        }
    }

    pub mod eval {
        catalog! {
            SUCCESS_RATE = "eval_success_rate", "Success rate of the newest evaluated checkpoint on the validation slice";
            BEST_SUCCESS_RATE = "eval_best_success_rate", "Best success rate so far";
            CHECKPOINT_UPDATES = "eval_checkpoint_updates", "Updates of the newest evaluated checkpoint";
            POLICY_VERSION = "eval_policy_version", "Policy version of the newest evaluated checkpoint";
            SECONDS = "eval_seconds", "Duration of the newest evaluation";
            CHECKPOINTS = "eval_checkpoints_total", "Checkpoints evaluated";
        }
    }

    pub mod router {
        catalog! {
            UP = "router_up", "1 while the zenoh router runs";
        }
    }

    pub mod curriculum {
        catalog! {
            TIER = "curriculum_tier", "Training tier the coordinator announces: 0 easy, 1 medium, 2 hard";
            EPISODES = "curriculum_episodes_total", "Episode reports taken from every actor";
            GOAL_RATE = "curriculum_recent_goal_rate", "Goal rate over the fleet's last 200 episodes";
            WINDOW_GOAL_RATE = "curriculum_window_goal_rate", "Goal rate in the curriculum's window at the current tier";
        }
    }

    /// Every metric any role exports.
    pub fn all() -> impl Iterator<Item = &'static Metric> {
        actor::ALL
            .iter()
            .chain(replay::ALL)
            .chain(learner::ALL)
            .chain(eval::ALL)
            .chain(router::ALL)
            .chain(curriculum::ALL)
    }
}

/// One role's registry: each metric is created from the catalog and registered in one
/// call, with the role's constant labels on every series: `role` (`actor`, `replay`,
/// `learner`, `evaluator`, `router`, `coordinator`) and its own (`actor="3"`,
/// `shard="0"`).
pub struct RoleMetrics {
    pub registry: Registry,
}

impl RoleMetrics {
    pub fn new(role: &str, labels: &[(&str, String)]) -> prometheus::Result<Self> {
        let labels = std::iter::once(("role".to_string(), role.to_string()))
            .chain(labels.iter().map(|(k, v)| (k.to_string(), v.clone())))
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
                [
                    "actor_",
                    "replay_",
                    "learner_",
                    "eval_",
                    "router_",
                    "curriculum_"
                ]
                .iter()
                .any(|p| m.name.starts_with(&format!("deadend_{p}"))),
                "{} has no role prefix",
                m.name
            );
        }
        let r = RoleMetrics::new("replay", &[("shard", "1".into())]).unwrap();
        r.counter(names::replay::INSERTS).unwrap().inc_by(3);
        let text = prometheus::TextEncoder::new()
            .encode_to_string(&r.registry.gather())
            .unwrap();
        // Constant labels come out in no fixed order: each must be on the series.
        let line = text
            .lines()
            .find(|l| l.starts_with("deadend_replay_inserts_total{"))
            .unwrap_or_else(|| panic!("{text}"));
        assert!(
            line.contains("role=\"replay\"")
                && line.contains("shard=\"1\"")
                && line.ends_with("} 3"),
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
            if metric.starts_with("deadend_") {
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
