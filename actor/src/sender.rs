//! What leaves the actor: transitions batched for its shard, paced by the shard's rate
//! limiter ([`BatchSender`]), and where the acting loop's time goes ([`LoopCost`]).

use crate::metrics::ActorMetrics;
use anyhow::Context;
use deadend_common::net::transport::{Publisher, Subscriber};
use deadend_common::wire::insert_ack::InsertAck;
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

/// How long a shard may stay silent on `acks/I` before a batch goes out beyond the
/// window (and then one per this interval): it finds a restarted shard again.
const ACK_SILENCE: Duration = Duration::from_secs(1);

/// The batches this actor has in flight to its shard over zenoh, from the shard's
/// acknowledgements: at most `window` sent and not yet stored.
pub(crate) struct AckWindow {
    acks: Subscriber,
    actor: u32,
    shard: u32,
    window: u32,
    /// The shard epoch the acknowledgements came from (none heard yet).
    epoch: Option<u64>,
    /// The oldest batch number not acknowledged.
    start: u32,
    last_heard: Instant,
    last_probe: Option<Instant>,
    /// When the newest batch went out.
    last_sent: Option<Instant>,
    /// Acknowledgements that did not decode or named another shard.
    pub(crate) bad: u64,
    /// Batches given up as lost on the way: a caught-up shard never stored them.
    pub(crate) lost: u64,
}

impl AckWindow {
    pub(crate) fn new(acks: Subscriber, actor: u32, shard: u32, window: u32) -> Self {
        Self {
            acks,
            actor,
            shard,
            window,
            epoch: None,
            start: 0,
            last_heard: Instant::now(),
            last_probe: None,
            last_sent: None,
            bad: 0,
            lost: 0,
        }
    }

    /// Reads every waiting acknowledgement; `next` is the number of the next batch.
    fn drain(&mut self, next: u32) -> anyhow::Result<()> {
        while let Some(msg) = self.acks.try_recv_with(InsertAck::from_bytes)? {
            match msg {
                Ok(ack) if ack.shard == self.shard => self.observe(&ack, next),
                _ => self.bad += 1,
            }
        }
        Ok(())
    }

    fn observe(&mut self, ack: &InsertAck, next: u32) {
        self.last_heard = Instant::now();
        let stored = ack.for_actor(self.actor).map(|s| s.wrapping_add(1));
        if self.epoch != Some(ack.epoch) {
            // The first acknowledgement, or a shard process not heard before. Its entry
            // for our id counts only if it can be ours: a shard that outlived an earlier
            // process with our id names that one's numbers. What it has not stored of
            // ours by now is lost with its predecessor, or is acknowledged by number.
            self.epoch = Some(ack.epoch);
            self.start = stored
                .filter(|&s| next.wrapping_sub(s) <= self.window)
                .unwrap_or(next);
            return;
        }
        // Batch numbers wrap: `stored` counts only if it lies in (start, next].
        if let Some(s) = stored
            && s.wrapping_sub(self.start) <= next.wrapping_sub(self.start)
        {
            self.start = s;
        }
        // A shard that has read all it got, a second or more after our newest batch went
        // out, and still lacks batches of ours will never store them: they were lost
        // on the way (a partition, a full queue). Waiting on would shut the window for
        // good while the shard's heartbeats keep the probes away.
        if ack.caught_up
            && self.start != next
            && self.last_sent.is_some_and(|t| t.elapsed() >= ACK_SILENCE)
        {
            self.lost += u64::from(next.wrapping_sub(self.start));
            self.start = next;
        }
    }

    /// Whether batch `next` may go out now.
    fn admits(&mut self, next: u32) -> bool {
        if next.wrapping_sub(self.start) < self.window {
            return true;
        }
        let silent = self.last_heard.elapsed() >= ACK_SILENCE;
        if silent && self.last_probe.is_none_or(|t| t.elapsed() >= ACK_SILENCE) {
            self.last_probe = Some(Instant::now());
            return true;
        }
        false
    }
}

/// Transitions waiting to go out, and the sender's batch numbering.
pub(crate) struct BatchSender {
    pub(crate) out: Publisher,
    /// Over zenoh, the shard's acknowledgements pace the sends (on iceoryx2 a full
    /// queue does).
    pub(crate) acks: Option<AckWindow>,
    records: Vec<TransitionRecord>,
    size: usize,
    seq: u32,
    max_wait: Duration,
    /// Seconds spent in `flush` since the loop last took them.
    pub(crate) waited: f64,
}

impl BatchSender {
    pub(crate) fn new(
        out: Publisher,
        acks: Option<AckWindow>,
        size: usize,
        max_wait: Duration,
    ) -> Self {
        Self {
            out,
            acks,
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
    /// inserts back), or over zenoh a full window of unacknowledged batches, is waited
    /// out, up to `max_wait`, so that actors slow down to the pace the learner sets
    /// instead of producing transitions that would be dropped. A batch still without
    /// room after that is dropped here and counted, not sent.
    pub(crate) fn flush(&mut self, m: &ActorMetrics, stop: &AtomicBool) -> anyhow::Result<()> {
        if self.records.is_empty() {
            return Ok(());
        }
        let (records, seq) = (&self.records, self.seq);
        let started = Instant::now();
        let mut pause = Duration::from_micros(200);
        let mut held_back = false;
        let delivered = loop {
            if let Some(w) = self.acks.as_mut() {
                let (bad, lost) = (w.bad, w.lost);
                w.drain(seq)?;
                // Undecodable acknowledgements, or another shard's, counted by topic.
                m.bad_messages
                    .with_label_values(&["acks"])
                    .inc_by(w.bad - bad);
                m.batches_lost.inc_by(w.lost - lost);
                if !w.admits(seq) {
                    if started.elapsed() >= self.max_wait || stop.load(Ordering::Relaxed) {
                        held_back = true;
                        break false;
                    }
                    std::thread::sleep(pause);
                    pause = (pause * 2).min(Duration::from_millis(5));
                    continue;
                }
            }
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
        if held_back {
            // Never sent: the number stays for the next batch, so the shard's gap count
            // keeps meaning losses on the way.
            m.batches_undelivered.inc();
            self.records.clear();
            return Ok(());
        }
        self.seq = self.seq.wrapping_add(1);
        if let Some(w) = self.acks.as_mut() {
            w.last_sent = Some(Instant::now());
        }
        m.batches_sent.inc();
        m.transitions_sent.inc_by(records.len() as u64);
        if !delivered {
            m.batches_undelivered.inc();
        }
        self.records.clear();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ack(epoch: u64, entries: &[(u32, u32)]) -> InsertAck {
        InsertAck {
            shard: 0,
            epoch,
            stored_through: entries.to_vec(),
            caught_up: false,
        }
    }

    /// The window's arithmetic without a transport: `observe` and the room it leaves.
    fn window() -> AckWindow {
        let t = deadend_common::net::transport::Transport::open(
            &deadend_common::net::transport::TransportConfig {
                namespace: format!("ackwin-{}", std::process::id()),
                ..Default::default()
            },
        )
        .unwrap();
        AckWindow::new(
            t.subscriber(deadend_common::net::transport::Topic::Acks(0))
                .unwrap(),
            3,
            0,
            4,
        )
    }

    #[test]
    fn the_window_opens_as_batches_are_acknowledged_and_survives_restarts() {
        let mut w = window();
        // Four may go out before anything is heard, not a fifth.
        assert!((0..4).all(|n| w.admits(n)));
        assert!(!w.admits(4));
        // The shard stored 0 and 1: two more may go.
        w.observe(&ack(7, &[(3, 1)]), 4);
        assert!(w.admits(5) && !w.admits(6));
        // Another actor's entry, an older number and one from the future change nothing.
        w.observe(&ack(7, &[(2, 100), (3, 0)]), 4);
        w.observe(&ack(7, &[(3, 900)]), 4);
        assert!(w.admits(5) && !w.admits(6));
        // A restarted shard (new epoch) has stored nothing of ours: the window restarts.
        w.observe(&ack(8, &[]), 6);
        assert!(w.admits(9) && !w.admits(10));
        // A restarted actor (numbers from 0 again) meeting a shard that still names its
        // predecessor's 5,000: that entry is not ours, the window is open.
        let mut fresh = window();
        fresh.observe(&ack(8, &[(3, 5000)]), 0);
        assert!(fresh.admits(3) && !fresh.admits(4));
        // Batches 6..10 out and never stored: a caught-up shard gives them up only a
        // second after the newest went out (before that they may still be on the way).
        let caught_up = |entries: &[(u32, u32)]| InsertAck {
            caught_up: true,
            ..ack(8, entries)
        };
        w.last_sent = Some(Instant::now());
        w.observe(&caught_up(&[(3, 5)]), 10);
        assert!(!w.admits(10) && w.lost == 0);
        w.last_sent = Some(Instant::now() - ACK_SILENCE);
        w.observe(&ack(8, &[(3, 5)]), 10);
        assert!(!w.admits(10), "a shard still reading is waited for");
        w.observe(&caught_up(&[(3, 5)]), 10);
        assert_eq!(w.lost, 4);
        assert!(w.admits(13) && !w.admits(14));
        // Numbers wrap.
        let mut wrap = window();
        wrap.observe(&ack(1, &[(3, u32::MAX - 1)]), u32::MAX);
        assert!(wrap.admits(2) && !wrap.admits(3));
    }
}
