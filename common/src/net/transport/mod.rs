//! One message transport, two backends: `ipc` (iceoryx2 publish-subscribe over shared
//! memory, one host, zero-copy loans) and `zenoh` (TCP, across hosts). Actors, shards
//! and the learner talk only through [`Transport`], [`Publisher`] and [`Subscriber`], so
//! the same code runs on either backend; the backend is a config value.
//!
//! Messages are byte strings (the layouts in `docs/wire.md`). Sending never blocks: when
//! a receiver's queue is full the message is dropped, and the receiver counts the gap
//! from the senders' sequence numbers ([`GapCounter`]), so memory stays bounded and
//! every loss is counted.

mod iceoryx;
mod zenoh_session;

use std::collections::HashMap;
use std::time::{Duration, Instant};

pub use crate::config::transport::{Backend, TransportConfig, ZenohConfig, ZenohMode};

/// The topics of the system; [`Topic::key`] gives the name on either backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    /// Transition batches from actors into shard `i`.
    Transitions(u32),
    /// Sample batches streamed from shard `i` to the learner.
    Samples(u32),
    /// Credits from the learner to shard `i` (how many sample batches it may send).
    Credits(u32),
    /// Priority updates from the learner to shard `i`.
    Priorities(u32),
    /// Insert acknowledgements from shard `i` to its actors.
    Acks(u32),
    /// Policy weights from the learner to actors and evaluators.
    Weights,
    /// Finished-episode reports from actors to the curriculum coordinator.
    Episodes,
    /// The training tier, from the coordinator to every actor.
    Curriculum,
    /// Validation scores of pulled checkpoints, from evaluators on other hosts to the
    /// learner.
    Scores,
}

impl Topic {
    /// `NAMESPACE/transitions/3`, `NAMESPACE/weights`, ...
    pub fn key(&self, namespace: &str) -> String {
        match self {
            Topic::Transitions(i) => format!("{namespace}/transitions/{i}"),
            Topic::Samples(i) => format!("{namespace}/samples/{i}"),
            Topic::Credits(i) => format!("{namespace}/credits/{i}"),
            Topic::Priorities(i) => format!("{namespace}/priorities/{i}"),
            Topic::Acks(i) => format!("{namespace}/acks/{i}"),
            Topic::Weights => format!("{namespace}/weights"),
            Topic::Episodes => format!("{namespace}/episodes"),
            Topic::Curriculum => format!("{namespace}/curriculum"),
            Topic::Scores => format!("{namespace}/scores"),
        }
    }

    /// Topics where a reader wants the latest message, not every one: a full queue drops
    /// its oldest (acknowledgements carry cumulative counts; weights and tiers replace
    /// what came before).
    fn newest_only(&self) -> bool {
        matches!(self, Topic::Acks(_) | Topic::Weights | Topic::Curriculum)
    }

    /// Largest message and queue depth on this topic. Weights are big and only the
    /// newest matters; control messages are small.
    fn limits(&self, cfg: &TransportConfig) -> PortLimits {
        match self {
            Topic::Transitions(_) | Topic::Samples(_) => PortLimits {
                max_message_bytes: cfg.max_message_bytes,
                queue_depth: cfg.queue_depth,
            },
            Topic::Credits(_) | Topic::Priorities(_) | Topic::Acks(_) => PortLimits {
                max_message_bytes: 1 << 20,
                queue_depth: cfg.queue_depth.max(16),
            },
            // 2×1024 actor: about 1.1 M f32 parameters.
            Topic::Weights => PortLimits {
                max_message_bytes: 16 << 20,
                queue_depth: 2,
            },
            // Every actor reports each episode; the coordinator drains them often.
            Topic::Episodes => PortLimits {
                max_message_bytes: 256,
                queue_depth: 1024,
            },
            Topic::Curriculum => PortLimits {
                max_message_bytes: 256,
                queue_depth: 4,
            },
            // One a checkpoint scored, a minute or so apart.
            Topic::Scores => PortLimits {
                max_message_bytes: 8 << 10,
                queue_depth: 16,
            },
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct PortLimits {
    max_message_bytes: usize,
    queue_depth: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("ipc (iceoryx2) {what}: {detail}")]
    Ipc { what: &'static str, detail: String },
    #[error("zenoh {what}: {detail}")]
    Zenoh { what: &'static str, detail: String },
    #[error("message of {len} bytes is larger than this topic's limit of {max} bytes")]
    TooLarge { len: usize, max: usize },
    #[error("invalid transport config: {0}")]
    Config(String),
}

/// An open transport: an iceoryx2 node or a zenoh session.
pub struct Transport {
    cfg: TransportConfig,
    inner: Inner,
}

enum Inner {
    Ipc(iceoryx::IpcNode),
    Zenoh(zenoh_session::ZenohNode),
}

impl Transport {
    pub fn open(cfg: &TransportConfig) -> Result<Self, TransportError> {
        if cfg.namespace.is_empty() || cfg.namespace.contains(['*', '$', '?', '#']) {
            return Err(TransportError::Config(format!(
                "namespace {:?} must be non-empty and free of * $ ? #",
                cfg.namespace
            )));
        }
        if cfg.queue_depth == 0 || cfg.max_message_bytes < 64 {
            return Err(TransportError::Config(
                "queue_depth must be ≥ 1 and max_message_bytes ≥ 64".into(),
            ));
        }
        let inner = match cfg.backend {
            Backend::Ipc => Inner::Ipc(iceoryx::IpcNode::open()?),
            Backend::Zenoh => {
                Inner::Zenoh(zenoh_session::ZenohNode::open(&cfg.zenoh, &cfg.namespace)?)
            }
        };
        Ok(Self {
            cfg: cfg.clone(),
            inner,
        })
    }

    pub fn config(&self) -> &TransportConfig {
        &self.cfg
    }

    pub fn publisher(&self, topic: Topic) -> Result<Publisher, TransportError> {
        let key = topic.key(&self.cfg.namespace);
        let limits = topic.limits(&self.cfg);
        let inner = match &self.inner {
            Inner::Ipc(n) => PubInner::Ipc(n.publisher(&key, limits)?),
            Inner::Zenoh(n) => PubInner::Zenoh(n.publisher(&key)?),
        };
        Ok(Publisher {
            inner,
            max_message_bytes: limits.max_message_bytes,
            sent: 0,
            undelivered: 0,
        })
    }

    pub fn subscriber(&self, topic: Topic) -> Result<Subscriber, TransportError> {
        let key = topic.key(&self.cfg.namespace);
        let limits = topic.limits(&self.cfg);
        let inner = match &self.inner {
            Inner::Ipc(n) => SubInner::Ipc(n.subscriber(&key, limits)?),
            Inner::Zenoh(n) => {
                SubInner::Zenoh(n.subscriber(&key, limits.queue_depth, topic.newest_only())?)
            }
        };
        Ok(Subscriber { inner, received: 0 })
    }
}

/// Answers queries while it lives (see [`Transport::serve_queries`]).
pub struct QueryServer {
    _inner: zenoh_session::ZenohQueryServer,
}

impl Transport {
    /// Answers queries on `NAMESPACE/path/**` with `handler(rest of the key)`; `None`
    /// replies "nothing here". zenoh only: request-reply across hosts is what zenoh is
    /// for, and on one host a file path does the same job.
    pub fn serve_queries(
        &self,
        path: &str,
        handler: impl Fn(&str) -> Option<Vec<u8>> + Send + Sync + 'static,
    ) -> Result<QueryServer, TransportError> {
        match &self.inner {
            Inner::Zenoh(n) => Ok(QueryServer {
                _inner: n.serve(
                    &format!("{}/{path}", self.cfg.namespace),
                    std::sync::Arc::new(handler),
                )?,
            }),
            Inner::Ipc(_) => Err(TransportError::Config(
                "queries need the zenoh backend".into(),
            )),
        }
    }

    /// Asks `NAMESPACE/path/what` and returns the reply, or `None` when the answer is
    /// "nothing here" or no answer came within `timeout`.
    pub fn query(
        &self,
        path: &str,
        what: &str,
        timeout: Duration,
    ) -> Result<Option<Vec<u8>>, TransportError> {
        match &self.inner {
            Inner::Zenoh(n) => n.query(&format!("{}/{path}/{what}", self.cfg.namespace), timeout),
            Inner::Ipc(_) => Err(TransportError::Config(
                "queries need the zenoh backend".into(),
            )),
        }
    }
}

/// Sends messages on one topic.
pub struct Publisher {
    inner: PubInner,
    max_message_bytes: usize,
    sent: u64,
    undelivered: u64,
}

enum PubInner {
    Ipc(iceoryx::IpcPublisher),
    Zenoh(zenoh_session::ZenohPublisher),
}

impl Publisher {
    /// Builds a message of `len` bytes in place with `fill` and sends it: straight into
    /// shared memory on `ipc`, into one buffer handed to the socket on `zenoh`. Never
    /// blocks; returns whether any receiver took it (on `zenoh` a drop under congestion
    /// is only seen by the receiver).
    pub fn send_with(
        &mut self,
        len: usize,
        fill: impl FnOnce(&mut [u8]),
    ) -> Result<bool, TransportError> {
        if len > self.max_message_bytes {
            return Err(TransportError::TooLarge {
                len,
                max: self.max_message_bytes,
            });
        }
        let delivered = match &mut self.inner {
            PubInner::Ipc(p) => p.send_with(len, fill)?,
            PubInner::Zenoh(p) => p.send_with(len, fill)?,
        };
        self.sent += 1;
        if !delivered {
            self.undelivered += 1;
        }
        Ok(delivered)
    }

    /// Whether at least one subscriber is connected to this topic now.
    pub fn has_receivers(&self) -> Result<bool, TransportError> {
        match &self.inner {
            PubInner::Ipc(p) => Ok(p.has_receivers()),
            PubInner::Zenoh(p) => p.has_receivers(),
        }
    }

    /// Waits up to `timeout` for a subscriber to appear; returns whether one did. Senders
    /// call it at start so their first messages do not go to nobody.
    pub fn wait_for_receivers(&self, timeout: Duration) -> Result<bool, TransportError> {
        let deadline = Instant::now() + timeout;
        loop {
            if self.has_receivers()? {
                return Ok(true);
            }
            if Instant::now() >= deadline {
                return Ok(false);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Sends a copy of `bytes`.
    pub fn send(&mut self, bytes: &[u8]) -> Result<bool, TransportError> {
        self.send_with(bytes.len(), |buf| buf.copy_from_slice(bytes))
    }

    /// Messages sent.
    pub fn sent(&self) -> u64 {
        self.sent
    }
    /// Messages that reached no receiver as far as this side can tell (none connected, or
    /// every receiver's queue full).
    pub fn undelivered(&self) -> u64 {
        self.undelivered
    }
}

/// Receives messages on one topic.
pub struct Subscriber {
    inner: SubInner,
    received: u64,
}

enum SubInner {
    Ipc(iceoryx::IpcSubscriber),
    Zenoh(zenoh_session::ZenohSubscriber),
}

impl Subscriber {
    /// Messages this side dropped on arrival because its queue was full (zenoh FIFO
    /// topics; on `ipc` the sender sees a full queue and counts it there).
    pub fn overflowed(&self) -> u64 {
        match &self.inner {
            SubInner::Ipc(_) => 0,
            SubInner::Zenoh(s) => s.overflowed(),
        }
    }

    /// Hands the next queued message, if any, to `f` without copying it on `ipc`.
    pub fn try_recv_with<R>(
        &mut self,
        f: impl FnOnce(&[u8]) -> R,
    ) -> Result<Option<R>, TransportError> {
        let r = match &mut self.inner {
            SubInner::Ipc(s) => s.try_recv_with(f)?,
            SubInner::Zenoh(s) => s.try_recv_with(f)?,
        };
        if r.is_some() {
            self.received += 1;
        }
        Ok(r)
    }

    /// Like [`Self::try_recv_with`], waiting up to `timeout` for a message.
    pub fn recv_timeout_with<R>(
        &mut self,
        timeout: Duration,
        f: impl FnOnce(&[u8]) -> R,
    ) -> Result<Option<R>, TransportError> {
        if let SubInner::Zenoh(s) = &mut self.inner {
            let r = s.recv_timeout_with(timeout, f)?;
            if r.is_some() {
                self.received += 1;
            }
            return Ok(r);
        }
        // iceoryx2 delivers into shared memory without waking anyone; poll with a short
        // back-off (a spin of yields first, then 50 µs naps).
        let deadline = Instant::now() + timeout;
        let mut f = Some(f);
        let mut idle = 0u32;
        loop {
            let SubInner::Ipc(s) = &mut self.inner else {
                unreachable!()
            };
            if s.has_message()? {
                return self.try_recv_with(f.take().expect("called once"));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            idle += 1;
            if idle < 64 {
                std::thread::yield_now();
            } else {
                std::thread::sleep(Duration::from_micros(50));
            }
        }
    }

    /// Messages received.
    pub fn received(&self) -> u64 {
        self.received
    }
}

/// Counts messages lost between senders and this receiver from the senders' sequence
/// numbers. A sender's number only vouches for itself, so what one message can add is
/// capped: a jump above [`GapCounter::MAX_PLAUSIBLE_GAP`] (a restarted sender, or a
/// forged number) is counted as a jump and resynchronises instead of counting as losses,
/// and at most [`GapCounter::MAX_SENDERS`] senders are tracked.
#[derive(Debug, Default)]
pub struct GapCounter {
    next: HashMap<u32, u32>,
    lost: u64,
    jumps: u64,
}

impl GapCounter {
    /// Larger than any loss a receiver can plausibly see between two messages of one
    /// sender (a minute of a stalled receiver at a thousand messages a second).
    pub const MAX_PLAUSIBLE_GAP: u64 = 1 << 16;
    /// Senders tracked; messages of further ones count nothing (bounded memory under a
    /// flood of forged sender ids).
    pub const MAX_SENDERS: usize = 4096;

    /// Records message `seq` from `sender`; returns how many were lost just before it.
    pub fn observe(&mut self, sender: u32, seq: u32) -> u64 {
        let gap = match self.next.get(&sender) {
            None if self.next.len() >= Self::MAX_SENDERS => return 0,
            None => 0,
            Some(&expected) if seq == 0 && expected != 0 => 0, // restart
            Some(&expected) => {
                let d = seq.wrapping_sub(expected);
                // A message older than expected (reordered or duplicated) is no loss.
                if d > u32::MAX / 2 { 0 } else { d as u64 }
            }
        };
        self.next.insert(sender, seq.wrapping_add(1));
        if gap > Self::MAX_PLAUSIBLE_GAP {
            self.jumps += 1;
            return 0;
        }
        self.lost += gap;
        gap
    }

    /// Messages lost so far.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// Jumps too large to be losses so far.
    pub fn jumps(&self) -> u64 {
        self.jumps
    }

    /// Senders seen.
    pub fn senders(&self) -> usize {
        self.next.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gap_counter_counts_losses_not_restarts_or_reorders() {
        let mut g = GapCounter::default();
        assert_eq!(g.observe(1, 5), 0); // first contact
        assert_eq!(g.observe(1, 6), 0);
        assert_eq!(g.observe(1, 9), 2); // 7, 8 lost
        assert_eq!(g.observe(2, 0), 0);
        assert_eq!(g.observe(1, 8), 0); // late duplicate
        assert_eq!(g.observe(1, 0), 0); // sender restarted
        assert_eq!(g.observe(1, 1), 0);
        assert_eq!(g.lost(), 2);
        let mut w = GapCounter::default();
        w.observe(3, u32::MAX);
        assert_eq!(w.observe(3, 1), 1); // wrapped past 0, lost 0
        assert_eq!(g.senders(), 2);
        // A forged sequence number cannot claim a million lost batches.
        assert_eq!(g.observe(1, 1_000_000), 0);
        assert_eq!((g.lost(), g.jumps()), (2, 1));
        assert_eq!(g.observe(1, 1_000_003), 2, "resynchronised after the jump");
        // Forged sender ids stop being tracked at the cap.
        let mut f = GapCounter::default();
        for id in 0..GapCounter::MAX_SENDERS as u32 + 100 {
            f.observe(id, 5);
        }
        assert_eq!(f.senders(), GapCounter::MAX_SENDERS);
    }

    #[test]
    fn topic_keys() {
        assert_eq!(Topic::Transitions(3).key("run7"), "run7/transitions/3");
        assert_eq!(Topic::Weights.key("deadend"), "deadend/weights");
    }

    #[test]
    fn bad_configs_are_named() {
        let mut cfg = TransportConfig {
            namespace: "a/*".into(),
            ..Default::default()
        };
        let e = Transport::open(&cfg).err().unwrap().to_string();
        assert!(e.contains("namespace"), "{e}");
        cfg.namespace = "ok".into();
        cfg.queue_depth = 0;
        let e = Transport::open(&cfg).err().unwrap().to_string();
        assert!(e.contains("queue_depth"), "{e}");
    }
}
