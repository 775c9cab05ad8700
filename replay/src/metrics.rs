//! The shard's Prometheus metrics, all labelled with `shard`.

use deadend_common::net::metrics::RoleMetrics;
use deadend_common::wire::{RejectReason, WireError};
use prometheus::{Gauge, Histogram, IntCounter, IntCounterVec, IntGauge, Registry};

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
    pub queue_overflow: IntCounter,
    pub sequence_jumps: IntCounter,
    pub bad_messages: IntCounterVec,
    pub priority_updates: IntCounter,
    pub blocked_seconds: prometheus::CounterVec,
    pub checkpoint_seconds: Histogram,
    pub last_checkpoint_seconds: Gauge,
    pub checkpoint_pause_seconds: Gauge,
    pub checkpoint_failures: IntCounter,
    pub wal_failures: IntCounter,
    pub ledger_failures: IntCounter,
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
        use deadend_common::net::metrics::names::replay as n;
        let r = RoleMetrics::new("replay", &[("shard", shard.to_string())])?;
        let m = Self {
            size: r.int_gauge(n::SIZE)?,
            capacity: r.int_gauge(n::CAPACITY)?,
            inserts: r.counter(n::INSERTS)?,
            samples: r.counter(n::SAMPLES)?,
            sample_batches: r.counter(n::SAMPLE_BATCHES)?,
            rejected_records: r.counter_vec(n::REJECTED_RECORDS, &["reason"])?,
            refused_batches: r.counter_vec(n::REFUSED_BATCHES, &["reason"])?,
            dropped_batches: r.counter(n::DROPPED_BATCHES)?,
            queue_overflow: r.counter(n::QUEUE_OVERFLOW)?,
            sequence_jumps: r.counter(n::SEQUENCE_JUMPS)?,
            bad_messages: r.counter_vec(n::BAD_MESSAGES, &["topic", "reason"])?,
            priority_updates: r.counter(n::PRIORITY_UPDATES)?,
            blocked_seconds: r.float_counter_vec(n::BLOCKED_SECONDS, &["side"])?,
            checkpoint_seconds: r.histogram(
                n::CHECKPOINT_SECONDS,
                vec![0.01, 0.05, 0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0],
            )?,
            last_checkpoint_seconds: r.gauge(n::LAST_CHECKPOINT_SECONDS)?,
            checkpoint_pause_seconds: r.gauge(n::CHECKPOINT_PAUSE_SECONDS)?,
            checkpoint_failures: r.counter(n::CHECKPOINT_FAILURES)?,
            wal_failures: r.counter(n::WAL_FAILURES)?,
            ledger_failures: r.counter(n::LEDGER_FAILURES)?,
            credit_window: r.int_gauge(n::CREDIT_OUTSTANDING)?,
            registry: r.registry,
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
            "wrong_shard",
        ] {
            m.refused_batches.with_label_values(&[r]);
        }
        for labels in [
            ["credits", "undecodable"],
            ["credits", "wrong_shard"],
            ["priorities", "undecodable"],
        ] {
            m.bad_messages.with_label_values(&labels);
        }
        for s in ["insert", "sample"] {
            m.blocked_seconds.with_label_values(&[s]);
        }
        Ok(m)
    }
}
