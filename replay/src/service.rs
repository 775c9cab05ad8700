//! The `deadend-replay` process: one shard of the replay service. One thread runs a
//! loop that takes in transition batches, streams sample batches to the learner as far
//! as the learner's credit and the rate limiter allow, applies priority updates, and
//! checkpoints periodically and on shutdown.
//!
//! ```text
//!  actors ──transitions/I──▶ ┌──────────────┐ ──samples/I──▶ learner
//!         ◀──────acks/I───── │ ReplayShard I│ ◀─credits/I───
//!                            └──────────────┘ ◀─priorities/I─
//! ```
//!
//! `acks/I` says, per actor, the newest batch stored: over zenoh, actors keep only a
//! window of unacknowledged batches in flight, which is how the rate limiter reaches
//! them there (on iceoryx2 a full queue refuses their send).

use crate::durability::Durability;
use crate::metrics::{ShardMetrics, refusal_reason};
use crate::shard::{ReplayShard, shard_for_actor};
use anyhow::Context;
pub use deadend_common::config::replay::{CheckpointConfig, ServiceConfig};
use deadend_common::net::metrics_http::MetricsServer;
use deadend_common::net::transport::{GapCounter, Publisher, Subscriber, Topic, Transport};
use deadend_common::wire::credit::Credit;
use deadend_common::wire::insert_ack::{InsertAck, MAX_ACKED_SENDERS};
use deadend_common::wire::priority_update::PriorityUpdate;
use deadend_common::wire::sample_batch::{
    SampleBatchHeader, encode_sample_batch, sample_batch_len,
};
use deadend_common::wire::{HEADER_SIZE, RECORD_SIZE, parse_batch};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// What a finished run reports.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    pub size: usize,
    pub inserts: u64,
    pub samples: u64,
    pub checkpoints: u64,
    /// Transition batches taken in, and batches lost on the way (sequence gaps).
    pub batches: u64,
    pub dropped_batches: u64,
}

/// Called once the shard listens: the metrics address and the transitions restored.
pub type ReadyHook = Box<dyn FnOnce(std::net::SocketAddr, usize) + Send>;

struct Shard {
    cfg: ServiceConfig,
    store: ReplayShard,
    metrics: ShardMetrics,
    transitions: Subscriber,
    samples: Publisher,
    credits: Subscriber,
    priorities: Subscriber,
    acks: Publisher,
    /// Per actor, the sequence number of its newest batch stored (for `acks/I`).
    stored_through: std::collections::BTreeMap<u32, u32>,
    acks_due: bool,
    last_ack: Option<Instant>,
    /// The last turn read the transitions queue empty and holds no batch back.
    caught_up: bool,
    /// Transition batches that parsed (stored whole or in part).
    batches_in: u64,
    gaps: GapCounter,
    rng: Xoshiro256PlusPlus,
    epoch: u64,
    next_seq: u64,
    granted_until: u64,
    batch_size: usize,
    /// A batch the limiter held back, kept until it may go in.
    held: Option<Vec<u8>>,
    held_since: Option<Instant>,
    sample_blocked_since: Option<Instant>,
    last_status: Option<Instant>,
    /// The checkpoint and the write-ahead log.
    durability: Durability,
    sampled: Vec<crate::sampler::SampledItem>,
    keys: Vec<u64>,
    probs: Vec<f64>,
}

/// A non-zero number unlikely to repeat across restarts: this incarnation's epoch.
fn fresh_epoch() -> u64 {
    loop {
        let e = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(1)
            ^ ((std::process::id() as u64) << 32);
        if e != 0 {
            return e;
        }
    }
}

/// After `idle_turns` turns with nothing to do: from yielding to 200 µs naps, and to
/// 1 ms naps after a second of quiet, so an idle shard costs next to no CPU.
fn back_off(idle_turns: u32) {
    match idle_turns {
        0 => {}
        1..32 => std::thread::yield_now(),
        32..5000 => std::thread::sleep(Duration::from_micros(200)),
        _ => std::thread::sleep(Duration::from_millis(1)),
    }
}

/// Runs a shard until `stop` is set, then checkpoints and returns.
pub fn run(
    cfg: ServiceConfig,
    stop: Arc<AtomicBool>,
    ready: Option<ReadyHook>,
) -> anyhow::Result<RunSummary> {
    cfg.validate().context("invalid replay config")?;
    let mut store = ReplayShard::new(&cfg.storage).context("invalid replay config")?;
    let epoch = fresh_epoch();
    let (durability, restored) = Durability::open(&cfg, &mut store, epoch)?;
    let transport = Transport::open(&cfg.transport)?;
    let metrics = ShardMetrics::new(cfg.shard)?;
    metrics.capacity.set(cfg.storage.capacity as i64);
    metrics.size.set(store.len() as i64);
    let server = MetricsServer::start(&cfg.metrics_addr, metrics.registry.clone())?;
    let mut shard = Shard {
        transitions: transport.subscriber(Topic::Transitions(cfg.shard))?,
        samples: transport.publisher(Topic::Samples(cfg.shard))?,
        credits: transport.subscriber(Topic::Credits(cfg.shard))?,
        priorities: transport.subscriber(Topic::Priorities(cfg.shard))?,
        acks: transport.publisher(Topic::Acks(cfg.shard))?,
        stored_through: Default::default(),
        acks_due: false,
        last_ack: None,
        caught_up: false,
        batches_in: 0,
        rng: Xoshiro256PlusPlus::seed_from_u64(
            cfg.seed ^ (cfg.shard as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
        ),
        batch_size: cfg.storage.batch_size,
        cfg,
        store,
        metrics,
        gaps: GapCounter::default(),
        epoch,
        next_seq: 0,
        granted_until: 0,
        held: None,
        held_since: None,
        sample_blocked_since: None,
        last_status: None,
        durability,
        sampled: Vec::new(),
        keys: Vec::new(),
        probs: Vec::new(),
    };
    tracing::info!(
        shard = shard.cfg.shard,
        shards = shard.cfg.shards,
        backend = ?shard.cfg.transport.backend,
        metrics = %server.addr(),
        "replay shard up"
    );
    if let Some(hook) = ready {
        hook(server.addr(), restored);
    }
    let mut idle_turns = 0u32;
    while !stop.load(Ordering::Relaxed) {
        let busy = shard.turn()?;
        shard.durability.turn(&shard.store, &shard.metrics);
        idle_turns = if busy {
            0
        } else {
            idle_turns.saturating_add(1)
        };
        back_off(idle_turns);
    }
    shard
        .durability
        .finish(&shard.store, &shard.metrics)
        .with_context(|| format!("shard {}", shard.cfg.shard))?;
    tracing::info!(
        shard = shard.cfg.shard,
        size = shard.store.len(),
        "replay shard stopped"
    );
    Ok(RunSummary {
        size: shard.store.len(),
        inserts: shard.store.limiter().inserts(),
        samples: shard.store.limiter().samples(),
        checkpoints: shard.durability.checkpoints,
        batches: shard.batches_in,
        dropped_batches: shard.metrics.dropped_batches.get(),
    })
}

impl Shard {
    /// One pass over every input; returns whether anything happened.
    fn turn(&mut self) -> anyhow::Result<bool> {
        let mut busy = self.take_credits()?;
        busy |= self.take_priorities()?;
        busy |= self.take_transitions()?;
        busy |= self.serve_samples()?;
        self.report_status()?;
        self.send_acks()?;
        self.metrics.size.set(self.store.len() as i64);
        let overflowed = self.transitions.overflowed();
        self.metrics
            .queue_overflow
            .inc_by(overflowed.saturating_sub(self.metrics.queue_overflow.get()));
        Ok(busy)
    }

    /// The header of this shard's next sample batch of `count` items.
    fn batch_header(&self, count: u32) -> SampleBatchHeader {
        SampleBatchHeader {
            shard: self.cfg.shard,
            epoch: self.epoch,
            seq: self.next_seq,
            shard_size: self.store.len() as u64,
            count,
            beta: self.store.sampler().beta() as f32,
            prioritized: self.store.sampler().is_prioritized(),
        }
    }

    /// Every 50 ms, a sample batch of 0 items tells the learner this shard's size and
    /// epoch, credit or not, so that it mixes shards by their current sizes and notices
    /// a shard that went silent.
    fn report_status(&mut self) -> anyhow::Result<()> {
        if self
            .last_status
            .is_some_and(|t| t.elapsed() < Duration::from_millis(50))
        {
            return Ok(());
        }
        self.last_status = Some(Instant::now());
        let header = self.batch_header(0);
        self.samples.send_with(sample_batch_len(0), |buf| {
            encode_sample_batch(&header, &[], &[], std::iter::empty(), buf)
        })?;
        Ok(())
    }

    /// Sends `acks/I` when a batch went in since the last one (at most every 2 ms, so a
    /// busy shard sends a few hundred small messages a second), and every 100 ms anyway:
    /// the heartbeat tells actors this shard's epoch and that it is alive.
    fn send_acks(&mut self) -> anyhow::Result<()> {
        let since = self.last_ack.map_or(Duration::MAX, |t| t.elapsed());
        if !(self.acks_due && since >= Duration::from_millis(2))
            && since < Duration::from_millis(100)
        {
            return Ok(());
        }
        self.last_ack = Some(Instant::now());
        self.acks_due = false;
        let ack = InsertAck {
            shard: self.cfg.shard,
            epoch: self.epoch,
            stored_through: self.stored_through.iter().map(|(&a, &s)| (a, s)).collect(),
            caught_up: self.caught_up,
        };
        self.acks.send(&ack.to_bytes())?;
        Ok(())
    }

    fn take_credits(&mut self) -> anyhow::Result<bool> {
        let mut any = false;
        while let Some(msg) = self.credits.try_recv_with(Credit::from_bytes)? {
            any = true;
            match msg {
                Ok(c) if c.shard == self.cfg.shard => {
                    if c.epoch == self.epoch {
                        self.granted_until = self.granted_until.max(c.granted_until);
                    } else {
                        // The learner has not heard this run yet: open a fresh window.
                        self.granted_until = self.next_seq + c.window as u64;
                    }
                    let max_items = (self.cfg.transport.max_message_bytes
                        - deadend_common::wire::sample_batch::SAMPLE_HEADER_SIZE)
                        / (16 + RECORD_SIZE);
                    self.batch_size = (c.batch_size as usize).clamp(1, max_items);
                }
                Ok(_) => self
                    .metrics
                    .bad_messages
                    .with_label_values(&["credits", "wrong_shard"])
                    .inc(),
                Err(_) => self
                    .metrics
                    .bad_messages
                    .with_label_values(&["credits", "undecodable"])
                    .inc(),
            }
        }
        Ok(any)
    }

    fn take_priorities(&mut self) -> anyhow::Result<bool> {
        let mut any = false;
        let shard = self.cfg.shard;
        while let Some(msg) = self
            .priorities
            .try_recv_with(|b| PriorityUpdate::from_bytes(shard, b))?
        {
            any = true;
            match msg {
                Ok(u) => {
                    let n = self.store.update_priorities(&u.updates);
                    self.metrics.priority_updates.inc_by(n as u64);
                }
                Err(_) => self
                    .metrics
                    .bad_messages
                    .with_label_values(&["priorities", "undecodable"])
                    .inc(),
            }
        }
        Ok(any)
    }

    fn records_in(bytes: &[u8]) -> usize {
        bytes.len().saturating_sub(HEADER_SIZE) / RECORD_SIZE
    }

    fn take_transitions(&mut self) -> anyhow::Result<bool> {
        self.caught_up = false;
        if let Some(held) = self.held.take() {
            if !self.store.can_insert(Self::records_in(&held)) {
                self.held = Some(held);
                // Accounted as it accrues, so the metric grows while the block lasts.
                if let Some(t) = self.held_since.replace(Instant::now()) {
                    self.metrics
                        .blocked_seconds
                        .with_label_values(&["insert"])
                        .inc_by(t.elapsed().as_secs_f64());
                }
                return Ok(false);
            }
            let acked = &mut self.stored_through;
            if Self::insert_into(
                &mut self.store,
                &self.metrics,
                &mut self.gaps,
                acked,
                &mut self.durability,
                (self.cfg.shard, self.cfg.shards),
                &held,
            ) {
                self.batches_in += 1;
            }
            self.acks_due = true;
            if let Some(t) = self.held_since.take() {
                self.metrics
                    .blocked_seconds
                    .with_label_values(&["insert"])
                    .inc_by(t.elapsed().as_secs_f64());
            }
        }
        let mut any = false;
        for _ in 0..self.cfg.max_batches_per_turn {
            // The batch is read in place from shared memory on ipc; only one the limiter
            // holds back is copied out.
            let acked = &mut self.stored_through;
            let batches_in = &mut self.batches_in;
            let durability = &mut self.durability;
            let shard = (self.cfg.shard, self.cfg.shards);
            let got = self.transitions.try_recv_with(|bytes| {
                if self.store.can_insert(Self::records_in(bytes)) {
                    if Self::insert_into(
                        &mut self.store,
                        &self.metrics,
                        &mut self.gaps,
                        acked,
                        durability,
                        shard,
                        bytes,
                    ) {
                        *batches_in += 1;
                    }
                    None
                } else {
                    Some(bytes.to_vec())
                }
            })?;
            match got {
                None => {
                    self.caught_up = self.held.is_none();
                    break;
                }
                Some(None) => {
                    any = true;
                    self.acks_due = true;
                }
                Some(Some(held)) => {
                    any = true;
                    self.held = Some(held);
                    self.held_since = Some(Instant::now());
                    break;
                }
            }
        }
        Ok(any)
    }

    /// Stores one wire batch, counting refusals, rejects and gaps, and notes it for the
    /// sender's acknowledgement. An associated function so the receive closure can
    /// borrow these fields beside the subscriber.
    fn insert_into(
        store: &mut ReplayShard,
        metrics: &ShardMetrics,
        gaps: &mut GapCounter,
        stored_through: &mut std::collections::BTreeMap<u32, u32>,
        durability: &mut Durability,
        shard: (u32, u32),
        bytes: &[u8],
    ) -> bool {
        let mut sender = None;
        match parse_batch(bytes) {
            Ok((_, body))
                if body.chunks_exact(RECORD_SIZE).any(|r| {
                    let actor = u32::from_le_bytes(r[16..20].try_into().expect("4 bytes"));
                    shard_for_actor(actor, shard.1) != shard.0
                }) =>
            {
                // Records of an actor that writes to another shard: a misconfigured or
                // forged sender. Nothing of it is stored or acknowledged.
                metrics
                    .refused_batches
                    .with_label_values(&["wrong_shard"])
                    .inc();
                return false;
            }
            Ok((header, body)) => {
                if body.len() >= RECORD_SIZE {
                    let actor = u32::from_le_bytes(body[16..20].try_into().unwrap());
                    sender = Some((actor, header.seq));
                    let jumps = gaps.jumps();
                    metrics
                        .dropped_batches
                        .inc_by(gaps.observe(actor, header.seq));
                    metrics.sequence_jumps.inc_by(gaps.jumps() - jumps);
                }
            }
            Err(ref e) => {
                metrics
                    .refused_batches
                    .with_label_values(&[refusal_reason(e)])
                    .inc();
                return false;
            }
        }
        let first_key = store.ring().inserted();
        let out = store.insert_batch(bytes).expect("parsed above");
        // Logged (and in the ledger) before it is acknowledged; a batch the log refused
        // (a full disk) is kept in memory but not acknowledged, so its sender is not
        // told it is safe.
        let logged = out.accepted == 0
            || (durability.log(bytes, metrics)
                && sender.is_none_or(|s| {
                    durability.note_stored(store, s, first_key, out.accepted as u32, metrics)
                }));
        if let Some((actor, seq)) = sender
            && logged
            && (stored_through.len() < MAX_ACKED_SENDERS || stored_through.contains_key(&actor))
        {
            stored_through.insert(actor, seq);
        }
        metrics.inserts.inc_by(out.accepted as u64);
        for (why, n) in out.rejected {
            metrics
                .rejected_records
                .with_label_values(&[why.name()])
                .inc_by(n as u64);
        }
        true
    }

    fn serve_samples(&mut self) -> anyhow::Result<bool> {
        let mut any = false;
        while self.next_seq < self.granted_until {
            let n = self.batch_size;
            if !self.store.try_sample(n, &mut self.rng, &mut self.sampled) {
                if let Some(t) = self.sample_blocked_since.replace(Instant::now()) {
                    self.metrics
                        .blocked_seconds
                        .with_label_values(&["sample"])
                        .inc_by(t.elapsed().as_secs_f64());
                }
                break;
            }
            if let Some(t) = self.sample_blocked_since.take() {
                self.metrics
                    .blocked_seconds
                    .with_label_values(&["sample"])
                    .inc_by(t.elapsed().as_secs_f64());
            }
            let header = self.batch_header(n as u32);
            self.keys.clear();
            self.probs.clear();
            self.keys.extend(self.sampled.iter().map(|s| s.key));
            self.probs
                .extend(self.sampled.iter().map(|s| s.probability));
            let ring = self.store.ring();
            let sampled = &self.sampled;
            let (keys, probs) = (&self.keys, &self.probs);
            self.samples.send_with(sample_batch_len(n), |buf| {
                encode_sample_batch(
                    &header,
                    keys,
                    probs,
                    sampled.iter().map(|s| ring.get(s.slot)),
                    buf,
                )
            })?;
            self.next_seq += 1;
            self.metrics.samples.inc_by(n as u64);
            self.metrics.sample_batches.inc();
            any = true;
        }
        self.metrics
            .credit_window
            .set(self.granted_until.saturating_sub(self.next_seq) as i64);
        Ok(any)
    }
}
