//! The learner's side of the replay service: it keeps every shard streaming sample
//! batches ahead of need under credit-based flow control, mixes shards in proportion to
//! their sizes, turns in-shard draw probabilities into importance weights over the
//! whole replay, sends priority updates back, and measures how long the learner waited.
//!
//! A stream survives its shard's faults: a restarted shard's new run is taken from its
//! first batch (the old run's queued batches are dropped), batches lost on the way are
//! found from the shard's status reports and take no room in the credit window, and a
//! batch whose mix counted on a shard that fell silent is drawn again among the live.
//!
//! Mixing: a learner batch of B takes n_s items from shard s with
//! (n_s) ~ Multinomial(B, |s| / Σ|s|); importance weights use the global draw
//! probability P(i) = (|s| / N) · p_s(i), w_i = (N · P(i))^−β / max_j w_j.

use crate::net::log_every::LogEvery;
use crate::net::transport::{Publisher, Subscriber, Topic, Transport, TransportError};
use crate::wire::TransitionRecord;
use crate::wire::credit::Credit;
use crate::wire::priority_update::PriorityUpdate;
use crate::wire::sample_batch::{SampleBatch, decode_sample_batch};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Client settings; every default is the value shown.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayClientConfig {
    /// Number of shards S; the client reads shards 0..S.
    pub shards: u32,
    /// Items per learner batch (256).
    pub batch_size: usize,
    /// Sample batches each shard may have in flight ahead of use (4).
    pub window: u32,
    /// Credits are re-sent at least this often, so a lost credit or a restarted shard
    /// never stalls the stream (50 ms).
    pub credit_interval: Duration,
    /// Seed of the shard-mixing draw.
    pub seed: u64,
    /// A shard not heard from for this long (shards report their size every 50 ms) is
    /// left out of the mix until it is heard again; at start the client waits this
    /// long for every shard before mixing without the silent ones (2 s).
    pub shard_timeout: Duration,
}

impl Default for ReplayClientConfig {
    fn default() -> Self {
        Self {
            shards: 1,
            batch_size: 256,
            window: 4,
            credit_interval: Duration::from_millis(50),
            seed: 0,
            shard_timeout: Duration::from_secs(2),
        }
    }
}

/// One learner batch assembled from the shards.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LearnerBatch {
    pub records: Vec<TransitionRecord>,
    /// Shard each item came from.
    pub shards: Vec<u32>,
    /// Insert key of each item within its shard (for priority updates).
    pub keys: Vec<u64>,
    /// Importance-sampling weights (all 1 for uniform replay).
    pub weights: Vec<f32>,
    /// Some item came from a shard that samples by priority: send priority updates
    /// (the weights alone cannot tell: with equal priorities they are all 1).
    pub prioritized: bool,
}

struct ShardStream {
    id: u32,
    samples: Subscriber,
    credits: Publisher,
    priorities: Publisher,
    /// Epoch of the shard run we hear (0: none yet).
    epoch: u64,
    /// One past the last batch we have used up or skipped.
    consumed_until: u64,
    last_credit: Option<Instant>,
    last_granted: u64,
    queue: VecDeque<SampleBatch>,
    /// Items of the front batch already handed out.
    cursor: usize,
    size: u64,
    beta: f32,
    prioritized: bool,
    /// Batch numbers `[start, end)` the shard sent that never arrived and that the
    /// stream has not moved past yet: they take no room in the credit window.
    lost_ahead: VecDeque<(u64, u64)>,
    /// When the shard last reported (a batch or a status message).
    heard: Option<Instant>,
    /// A lossy route loses batch after batch: one line per period.
    lost_log: LogEvery,
}

impl ShardStream {
    fn queued_items(&self) -> usize {
        self.queue.iter().map(|b| b.records.len()).sum::<usize>() - self.cursor
    }

    /// Counts batches `[from, to)` as lost.
    fn lose(&mut self, from: u64, to: u64, stats: &mut ReplayClientStats) {
        if to > from {
            if let Some(held) = self.lost_log.admit(Instant::now()) {
                tracing::info!(
                    shard = self.id,
                    from,
                    to,
                    earlier_losses_not_logged = held,
                    "replay sample batches lost on the way"
                );
            }
            stats.batches_lost += to - from;
            self.lost_ahead.push_back((from, to));
        }
    }

    /// One past the last batch the shard may send: `window` batches beyond the first
    /// one not used, not counting lost ones, which would otherwise hold the window
    /// shut for ever once every batch in flight was lost.
    fn granted_until(&mut self, window: u32) -> u64 {
        let from = self.consumed_until;
        self.lost_ahead.retain(|&(_, end)| end > from);
        let lost: u64 = self.lost_ahead.iter().map(|&(a, b)| b - a.max(from)).sum();
        from + window as u64 + lost
    }
}

/// Counters of the client.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReplayClientStats {
    pub batches_received: u64,
    /// Sample batches the shards sent that never arrived (sequence gaps).
    pub batches_lost: u64,
    /// Messages that were not valid sample batches (counted, skipped).
    pub bad_messages: u64,
    /// Sample batches naming another shard than their topic's (counted, skipped).
    pub wrong_shard: u64,
    /// Queued sample batches of a shard run that ended (the shard restarted), dropped
    /// unused.
    pub batches_discarded: u64,
    /// Learner batches whose shard mix was drawn again because a shard it counted on
    /// went silent before delivering its share.
    pub redraws: u64,
    pub learner_batches: u64,
    /// Seconds spent inside [`ReplayClient::next_batch`] waiting for data.
    pub wait_seconds: f64,
}

pub struct ReplayClient {
    cfg: ReplayClientConfig,
    streams: Vec<ShardStream>,
    rng: Xoshiro256PlusPlus,
    pending_counts: Option<Vec<usize>>,
    stats: ReplayClientStats,
    started: Instant,
    /// A shard that stays silent has every batch redrawn: one line per period.
    silent_log: LogEvery,
}

impl ReplayClient {
    pub fn new(transport: &Transport, cfg: ReplayClientConfig) -> Result<Self, TransportError> {
        if cfg.shards == 0 || cfg.batch_size == 0 || cfg.window == 0 {
            return Err(TransportError::Config(
                "replay client needs shards, batch_size and window ≥ 1".into(),
            ));
        }
        let mut streams = Vec::new();
        for id in 0..cfg.shards {
            streams.push(ShardStream {
                id,
                samples: transport.subscriber(Topic::Samples(id))?,
                credits: transport.publisher(Topic::Credits(id))?,
                priorities: transport.publisher(Topic::Priorities(id))?,
                epoch: 0,
                consumed_until: 0,
                last_credit: None,
                last_granted: 0,
                queue: VecDeque::new(),
                cursor: 0,
                size: 0,
                beta: 0.0,
                prioritized: false,
                lost_ahead: VecDeque::new(),
                heard: None,
                lost_log: LogEvery::default(),
            });
        }
        Ok(Self {
            rng: Xoshiro256PlusPlus::seed_from_u64(cfg.seed),
            cfg,
            streams,
            pending_counts: None,
            stats: ReplayClientStats::default(),
            started: Instant::now(),
            silent_log: LogEvery::default(),
        })
    }

    pub fn stats(&self) -> ReplayClientStats {
        self.stats
    }

    /// Transitions each shard reported holding, by shard.
    pub fn shard_sizes(&self) -> Vec<u64> {
        self.streams.iter().map(|s| s.size).collect()
    }

    /// Takes in whatever the shards have sent and refreshes credits. Cheap; call it
    /// often (every [`Self::next_batch`] does).
    pub fn poll(&mut self) -> Result<(), TransportError> {
        let now = Instant::now();
        for s in &mut self.streams {
            loop {
                let got = s.samples.try_recv_with(decode_sample_batch)?;
                let Some(decoded) = got else { break };
                let Ok(batch) = decoded else {
                    self.stats.bad_messages += 1;
                    continue;
                };
                if batch.header.shard != s.id {
                    self.stats.wrong_shard += 1;
                    continue;
                }
                let h = batch.header;
                if h.epoch != s.epoch {
                    // A new shard run: its numbering starts afresh. The old run's
                    // batches still queued go too: used up, they would raise
                    // `consumed_until` to the old numbering, and every batch of the new
                    // run below it would be dropped as stale while still costing the
                    // shard's rate limiter, which stalled training after a shard restart.
                    if s.epoch != 0 {
                        tracing::info!(
                            shard = s.id,
                            discarded = s.queue.len(),
                            "replay shard restarted: its new run is streaming"
                        );
                    }
                    s.epoch = h.epoch;
                    s.consumed_until = h.seq;
                    s.last_credit = None;
                    self.stats.batches_discarded += s.queue.len() as u64;
                    s.queue.clear();
                    s.cursor = 0;
                    s.lost_ahead.clear();
                } else if h.seq < s.consumed_until && h.count > 0 {
                    continue; // stale
                }
                s.heard = Some(now);
                s.size = h.shard_size;
                s.beta = h.beta;
                s.prioritized = h.prioritized;
                let expected = s
                    .queue
                    .back()
                    .map_or(s.consumed_until, |b| b.header.seq + 1)
                    .max(s.lost_ahead.back().map_or(0, |&(_, end)| end));
                // A status report names the shard's next batch: every one below it was
                // sent before it on this ordered stream, so those not here were lost.
                s.lose(expected, h.seq, &mut self.stats);
                if h.count == 0 {
                    continue; // a status report: sizes and numbering only
                }
                self.stats.batches_received += 1;
                s.queue.push_back(batch);
            }
            let granted = s.granted_until(self.cfg.window);
            let due = s
                .last_credit
                .is_none_or(|t| now.duration_since(t) >= self.cfg.credit_interval);
            if granted != s.last_granted || due {
                let credit = Credit {
                    shard: s.id,
                    epoch: s.epoch,
                    granted_until: granted,
                    window: self.cfg.window,
                    batch_size: self.cfg.batch_size as u32,
                };
                s.credits.send(&credit.to_bytes())?;
                s.last_granted = granted;
                s.last_credit = Some(now);
            }
        }
        Ok(())
    }

    /// Draws how many items each shard contributes, in proportion to shard sizes,
    /// once every shard has reported (or the start-up grace is over).
    fn draw_counts(&mut self) -> Option<Vec<usize>> {
        let now = Instant::now();
        let timeout = self.cfg.shard_timeout;
        let live: Vec<u64> = self
            .streams
            .iter()
            .map(|s| match s.heard {
                Some(t) if now.duration_since(t) < timeout => s.size,
                _ => 0,
            })
            .collect();
        let all_heard = self.streams.iter().all(|s| s.heard.is_some());
        if !all_heard && now.duration_since(self.started) < timeout {
            return None;
        }
        let total: u64 = live.iter().sum();
        if total == 0 {
            return None;
        }
        let mut counts = vec![0usize; self.streams.len()];
        for _ in 0..self.cfg.batch_size {
            let mut u = self.rng.random_range(0..total);
            for (c, &size) in counts.iter_mut().zip(&live) {
                if u < size {
                    *c += 1;
                    break;
                }
                u -= size;
            }
        }
        Some(counts)
    }

    /// A learner batch if the shards' streams hold enough items now.
    pub fn try_next_batch(&mut self) -> Result<Option<LearnerBatch>, TransportError> {
        self.poll()?;
        if let Some(counts) = &self.pending_counts {
            // A shard that went silent since the draw would hold this batch until it
            // came back (a killed shard, a broken route): draw again among the live.
            let now = Instant::now();
            let waits_on_silent = counts.iter().zip(&self.streams).any(|(&c, s)| {
                s.queued_items() < c
                    && s.heard
                        .is_none_or(|t| now.duration_since(t) >= self.cfg.shard_timeout)
            });
            if waits_on_silent {
                if let Some(held) = self.silent_log.admit(now) {
                    tracing::info!(
                        shard_sizes = ?self.shard_sizes(),
                        earlier_redraws_not_logged = held,
                        "a replay shard fell silent: this batch is drawn again among the live"
                    );
                }
                self.pending_counts = None;
                self.stats.redraws += 1;
            }
        }
        if self.pending_counts.is_none() {
            self.pending_counts = self.draw_counts();
        }
        let Some(counts) = self.pending_counts.clone() else {
            return Ok(None);
        };
        if counts
            .iter()
            .zip(&self.streams)
            .any(|(&c, s)| s.queued_items() < c)
        {
            return Ok(None);
        }
        self.pending_counts = None;
        let mut out = LearnerBatch::default();
        let mut raw = Vec::with_capacity(self.cfg.batch_size);
        let mut beta = 0.0f32;
        for (&c, s) in counts.iter().zip(&mut self.streams) {
            beta = beta.max(s.beta);
            out.prioritized |= c > 0 && s.prioritized;
            for _ in 0..c {
                let front = s.queue.front().expect("counted items");
                let i = s.cursor;
                out.records.push(front.records[i]);
                out.keys.push(front.keys[i]);
                out.shards.push(s.id);
                // N · P(i) = N · (|s| / N) · p_s(i) = |s| · p_s(i)
                raw.push(s.size as f64 * front.probabilities[i]);
                s.cursor += 1;
                if s.cursor == front.records.len() {
                    let done = s.queue.pop_front().expect("front");
                    s.consumed_until = s.consumed_until.max(done.header.seq + 1);
                    s.cursor = 0;
                }
            }
        }
        // w_i = (N·P(i))^−β / max_j w_j
        let w: Vec<f64> = raw.iter().map(|&np| np.powf(-(beta as f64))).collect();
        let max_w = w.iter().cloned().fold(f64::MIN_POSITIVE, f64::max);
        out.weights = w.iter().map(|&x| (x / max_w) as f32).collect();
        self.stats.learner_batches += 1;
        self.poll()?; // hand fresh credit back at once
        Ok(Some(out))
    }

    /// Waits up to `timeout` for a learner batch; the time spent waiting is counted.
    pub fn next_batch(
        &mut self,
        timeout: Duration,
    ) -> Result<Option<LearnerBatch>, TransportError> {
        if let Some(b) = self.try_next_batch()? {
            return Ok(Some(b));
        }
        let start = Instant::now();
        let deadline = start + timeout;
        let result = loop {
            if let Some(b) = self.try_next_batch()? {
                break Some(b);
            }
            if Instant::now() >= deadline {
                break None;
            }
            std::thread::sleep(Duration::from_micros(100));
        };
        self.stats.wait_seconds += start.elapsed().as_secs_f64();
        Ok(result)
    }

    /// Sends new priorities (|TD error| per item of `batch`) back to the shards.
    pub fn send_priorities(
        &mut self,
        batch: &LearnerBatch,
        priorities: &[f64],
    ) -> Result<(), TransportError> {
        assert_eq!(priorities.len(), batch.keys.len(), "one priority per item");
        for s in &mut self.streams {
            let updates: Vec<(u64, f64)> = batch
                .shards
                .iter()
                .zip(batch.keys.iter().zip(priorities))
                .filter(|(shard, _)| **shard == s.id)
                .map(|(_, (&k, &p))| (k, p))
                .collect();
            if !updates.is_empty() {
                let msg = PriorityUpdate {
                    shard: s.id,
                    updates,
                };
                s.priorities.send(&msg.to_bytes())?;
            }
        }
        Ok(())
    }
}
