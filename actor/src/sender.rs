//! What leaves the actor: transitions batched for its shard, paced by the shard's rate
//! limiter ([`BatchSender`]), and where the acting loop's time goes ([`LoopCost`]).

use crate::metrics::ActorMetrics;
use anyhow::Context;
use deadend_common::net::transport::Publisher;
use deadend_common::wire::{TransitionRecord, batch_len, encode_batch_into};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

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
    pub(crate) fn add(&mut self, sim: f64, policy: f64, send: f64, scenarios: f64, total: f64) {
        self.sim += sim;
        self.policy += policy;
        self.send += send;
        self.scenarios += scenarios;
        self.other += (total - sim - policy - send - scenarios).max(0.0);
    }
}

/// Transitions waiting to go out, and the sender's batch numbering.
pub(crate) struct BatchSender {
    pub(crate) out: Publisher,
    records: Vec<TransitionRecord>,
    size: usize,
    seq: u32,
    max_wait: Duration,
    /// Seconds spent in `flush` since the loop last took them.
    pub(crate) waited: f64,
}

impl BatchSender {
    pub(crate) fn new(out: Publisher, size: usize, max_wait: Duration) -> Self {
        Self {
            out,
            records: Vec::with_capacity(size),
            size,
            seq: 0,
            max_wait,
            waited: 0.0,
        }
    }

    pub(crate) fn push(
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
    pub(crate) fn flush(&mut self, m: &ActorMetrics, stop: &AtomicBool) -> anyhow::Result<()> {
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
