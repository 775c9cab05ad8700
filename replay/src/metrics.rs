//! The shard's Prometheus metrics, all labelled with `shard`.

use deadend_common::wire::{RejectReason, WireError};
use prometheus::{
    Gauge, Histogram, HistogramOpts, IntCounter, IntCounterVec, IntGauge, Opts, Registry,
};

pub struct ShardMetrics {
    pub registry: Registry,
    pub size: IntGauge,
    pub capacity: IntGauge,
    pub inserts: IntCounter,
    pub samples: IntCounter,
    pub sample_batches: IntCounter,
    pub rejected_records: IntCounterVec,
    pub refused_batches: IntCounterVec,
    pub dropped_batches: IntCounter,
    pub bad_messages: IntCounterVec,
    pub priority_updates: IntCounter,
    pub blocked_seconds: prometheus::CounterVec,
    pub checkpoint_seconds: Histogram,
    pub last_checkpoint_seconds: Gauge,
    pub credit_window: IntGauge,
}

/// The label value of a whole-batch refusal.
pub fn refusal_reason(e: &WireError) -> &'static str {
    match e {
        WireError::Truncated(_) => "truncated",
        WireError::BadMagic(_) => "bad_magic",
        WireError::SchemaVersion { .. } => "schema_version",
        WireError::Layout { .. } => "layout",
        WireError::Length { .. } => "length",
    }
}

impl ShardMetrics {
    pub fn new(shard: u32) -> prometheus::Result<Self> {
        let registry = Registry::new_custom(
            None,
            Some([("shard".to_string(), shard.to_string())].into()),
        )?;
        let counter = |name: &str, help: &str| -> prometheus::Result<IntCounter> {
            let c = IntCounter::new(name, help)?;
            registry.register(Box::new(c.clone()))?;
            Ok(c)
        };
        let gauge = |name: &str, help: &str| -> prometheus::Result<IntGauge> {
            let g = IntGauge::new(name, help)?;
            registry.register(Box::new(g.clone()))?;
            Ok(g)
        };
        let vec = |name: &str, help: &str, label: &str| -> prometheus::Result<IntCounterVec> {
            let v = IntCounterVec::new(Opts::new(name, help), &[label])?;
            registry.register(Box::new(v.clone()))?;
            Ok(v)
        };
        let m = Self {
            size: gauge("replay_size", "Transitions stored")?,
            capacity: gauge("replay_capacity", "Transitions the shard can hold")?,
            inserts: counter("replay_inserts_total", "Transitions stored since start")?,
            samples: counter(
                "replay_samples_total",
                "Transitions sampled for the learner",
            )?,
            sample_batches: counter("replay_sample_batches_total", "Sample batches sent")?,
            rejected_records: vec(
                "replay_rejected_records_total",
                "Records refused by validation, by reason",
                "reason",
            )?,
            refused_batches: vec(
                "replay_refused_batches_total",
                "Whole transition batches refused (header, layout, length), by reason",
                "reason",
            )?,
            dropped_batches: counter(
                "replay_dropped_batches_total",
                "Transition batches lost between actors and the shard (sequence gaps)",
            )?,
            bad_messages: vec(
                "replay_bad_messages_total",
                "Undecodable credit or priority messages, by topic",
                "topic",
            )?,
            priority_updates: counter(
                "replay_priority_updates_total",
                "Priorities updated from the learner",
            )?,
            blocked_seconds: {
                let v = prometheus::CounterVec::new(
                    Opts::new(
                        "replay_rate_limiter_blocked_seconds_total",
                        "Seconds the rate limiter held inserts back, or refused samples the learner had credit for",
                    ),
                    &["side"],
                )?;
                registry.register(Box::new(v.clone()))?;
                v
            },
            checkpoint_seconds: {
                let h = Histogram::with_opts(
                    HistogramOpts::new("replay_checkpoint_seconds", "Checkpoint write time")
                        .buckets(vec![0.01, 0.05, 0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0]),
                )?;
                registry.register(Box::new(h.clone()))?;
                h
            },
            last_checkpoint_seconds: {
                let g = Gauge::new(
                    "replay_last_checkpoint_seconds",
                    "Duration of the latest checkpoint",
                )?;
                registry.register(Box::new(g.clone()))?;
                g
            },
            credit_window: gauge(
                "replay_credit_outstanding_batches",
                "Sample batches the learner has granted and the shard has not sent yet",
            )?,
            registry,
        };
        // Every reason appears from the start, at 0, so dashboards show flat lines.
        for r in RejectReason::ALL {
            m.rejected_records.with_label_values(&[r.name()]);
        }
        for r in [
            "truncated",
            "bad_magic",
            "schema_version",
            "layout",
            "length",
        ] {
            m.refused_batches.with_label_values(&[r]);
        }
        for t in ["credits", "priorities"] {
            m.bad_messages.with_label_values(&[t]);
        }
        for s in ["insert", "sample"] {
            m.blocked_seconds.with_label_values(&[s]);
        }
        Ok(m)
    }
}
