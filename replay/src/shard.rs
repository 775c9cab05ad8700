//! One replay shard: ring storage, sampler, rate limiter and the counters a service
//! exports. Batches arrive as wire bytes; a malformed batch is refused whole, a bad
//! record is counted by reason and dropped, and nothing else is disturbed.

use crate::rate_limiter::{LimiterConfigError, SampleToInsertLimiter};
use crate::ring::ReplayRing;
use crate::sampler::{SampledItem, Sampler};
use deadend_common::wire::{RECORD_SIZE, RejectReason, TransitionRecord, WireError, parse_batch};
use rand::Rng;
use std::collections::BTreeMap;

pub use deadend_common::config::replay::ShardConfig;

/// What happened to one incoming batch.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct InsertOutcome {
    pub accepted: usize,
    pub rejected: BTreeMap<RejectReason, usize>,
}

/// The shard an actor's transitions go to: actor_id mod shards.
pub fn shard_for_actor(actor_id: u32, shards: u32) -> u32 {
    actor_id % shards.max(1)
}

pub struct ReplayShard {
    ring: ReplayRing,
    sampler: Sampler,
    limiter: SampleToInsertLimiter,
    rejected: BTreeMap<RejectReason, u64>,
    refused_batches: u64,
}

impl ReplayShard {
    pub fn new(cfg: &ShardConfig) -> Result<Self, LimiterConfigError> {
        Ok(Self {
            ring: ReplayRing::new(cfg.capacity),
            sampler: Sampler::new(cfg.sampler, cfg.capacity),
            limiter: SampleToInsertLimiter::new(cfg.rate_limiter, cfg.batch_size, cfg.capacity)?,
            rejected: BTreeMap::new(),
            refused_batches: 0,
        })
    }

    pub fn ring(&self) -> &ReplayRing {
        &self.ring
    }
    pub fn sampler(&self) -> &Sampler {
        &self.sampler
    }
    pub fn limiter(&self) -> &SampleToInsertLimiter {
        &self.limiter
    }
    pub fn len(&self) -> usize {
        self.ring.len()
    }
    pub fn is_empty(&self) -> bool {
        self.ring.is_empty()
    }
    /// Records rejected so far, by reason.
    pub fn rejected(&self) -> &BTreeMap<RejectReason, u64> {
        &self.rejected
    }
    /// Whole batches refused (bad header, layout or length).
    pub fn refused_batches(&self) -> u64 {
        self.refused_batches
    }

    /// Whether the limiter lets `n` more transitions in now.
    pub fn can_insert(&self, n: usize) -> bool {
        self.limiter.can_insert(n as u64)
    }

    /// Inserts the valid records of a wire batch. The caller checks `can_insert` first
    /// (a service holds the batch back while the limiter says no).
    pub fn insert_batch(&mut self, bytes: &[u8]) -> Result<InsertOutcome, WireError> {
        let (_, body) = parse_batch(bytes).inspect_err(|_| self.refused_batches += 1)?;
        let mut out = InsertOutcome::default();
        for chunk in body.chunks_exact(RECORD_SIZE) {
            match TransitionRecord::read_checked(chunk) {
                Ok(r) => {
                    self.insert(r);
                    out.accepted += 1;
                }
                Err(why) => {
                    *self.rejected.entry(why).or_default() += 1;
                    *out.rejected.entry(why).or_default() += 1;
                }
            }
        }
        Ok(out)
    }

    /// Inserts one record that has already been validated.
    pub fn insert(&mut self, r: TransitionRecord) {
        let (slot, _) = self.ring.push(r);
        self.sampler.on_insert(slot);
        self.limiter.record_insert(1);
    }

    /// Draws a batch if the limiter allows it; `None` means "wait".
    pub fn try_sample<R: Rng>(
        &mut self,
        n: usize,
        rng: &mut R,
        out: &mut Vec<SampledItem>,
    ) -> bool {
        if self.ring.is_empty() || !self.limiter.can_sample(n as u64) {
            return false;
        }
        self.sampler.sample(&self.ring, n, rng, out);
        self.limiter.record_sample(n as u64);
        true
    }

    /// Applies priority updates (insert key, |TD error|) from the learner.
    pub fn update_priorities(&mut self, updates: &[(u64, f64)]) -> usize {
        self.sampler.update(&self.ring, updates)
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn restore_parts(
        &mut self,
        records: Vec<TransitionRecord>,
        keys: Vec<u64>,
        next_slot: usize,
        inserted: u64,
        priorities: &[f64],
        max_priority: f64,
        limiter_inserts: u64,
        limiter_samples: u64,
    ) {
        let capacity = self.ring.capacity();
        self.ring = ReplayRing::from_parts(capacity, records, keys, next_slot, inserted);
        self.sampler.restore_priorities(priorities, max_priority);
        self.limiter
            .restore_counts(limiter_inserts, limiter_samples);
    }
}
