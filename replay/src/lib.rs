//! The sharded replay service's core (issue 3): a fixed-capacity ring per shard,
//! uniform and prioritized sampling, Reverb-style rate limiting, validation of incoming
//! wire batches, and crash-safe checkpoints. The transport (iceoryx2 / zenoh), the
//! `deadend-replay` process and its metrics build on these.

#![forbid(unsafe_code)]

pub mod checkpoint;
pub mod cli;
mod durability;
pub mod ledger;
pub mod metrics;
pub mod rate_limiter;
pub mod ring;
pub mod sampler;
pub mod service;
pub mod shard;
pub mod snapshot;
pub mod sum_tree;
pub mod wal;

pub use shard::{ReplayShard, ShardConfig, shard_for_actor};
