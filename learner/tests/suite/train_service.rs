//! The `deadend-learner train` process against a shard played by this test over the
//! wire (the learner crate knows shards only by their messages): it samples under
//! credit, updates, broadcasts weights with rising versions that decode into the
//! pure-Rust policy, exports metrics, checkpoints on exit and resumes from it.

use deadend_common::net::lifecycle::{self, LearnerReady, LearnerStopped};
use deadend_common::net::metrics_http::{metric_value, scrape};
use deadend_common::net::transport::{
    Backend, Publisher, Subscriber, Topic, Transport, TransportConfig,
};
use deadend_common::policy::{Policy, PolicyWeights};
use deadend_common::testkit::wait_until;
use deadend_common::testkit::{RoleProcess, spawn_role};
use deadend_common::wire::TransitionRecord;
use deadend_common::wire::credit::Credit;
use deadend_common::wire::priority_update::PriorityUpdate;
use deadend_common::wire::sample_batch::{
    SampleBatchHeader, encode_sample_batch, sample_batch_len,
};
use std::io::BufReader;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

struct FakeShard {
    credits: Subscriber,
    samples: Publisher,
    priorities: Subscriber,
    /// Announce prioritized sampling (with equal probabilities, so all weights are 1).
    prioritized: bool,
    /// Priority updates received: (items, all priorities finite and ≥ 0).
    priority_updates: Vec<(usize, bool)>,
    epoch: u64,
    next_seq: u64,
    granted: u64,
    batch: usize,
    acting_version: u64,
    /// A batch number never sent, as if lost on the way: the learner must get past it.
    lose: Option<u64>,
    /// Batches from this number on wait until it is cleared: the learner starves but
    /// stays up, so a scrape cannot meet it shutting down.
    hold_from: Option<u64>,
}

impl FakeShard {
    fn record(i: u64, version: u64) -> TransitionRecord {
        let mut r = TransitionRecord::zeroed();
        r.obs = std::array::from_fn(|k| ((i as usize * 7 + k) % 13) as f32 * 0.3);
        r.next_obs = std::array::from_fn(|k| ((i as usize * 5 + k) % 11) as f32 * 0.3);
        r.action = [((i % 7) as f32 / 3.5) - 0.9, 0.2];
        r.reward = -1.0 + (i % 3) as f32;
        r.policy_version = version;
        r
    }

    /// Answers credits with sample batches; returns whether it sent anything.
    fn serve(&mut self) -> bool {
        while let Some(p) = self
            .priorities
            .try_recv_with(|b| PriorityUpdate::from_bytes(0, b))
            .unwrap()
        {
            let p = p.expect("priority update decodes");
            let ok = p.updates.iter().all(|&(_, q)| q.is_finite() && q >= 0.0);
            self.priority_updates.push((p.updates.len(), ok));
        }
        while let Some(c) = self.credits.try_recv_with(Credit::from_bytes).unwrap() {
            let c = c.unwrap();
            self.batch = c.batch_size as usize;
            self.granted = if c.epoch == self.epoch {
                self.granted.max(c.granted_until)
            } else {
                self.next_seq + c.window as u64
            };
        }
        let mut sent = false;
        while self.next_seq < self.granted && self.hold_from.is_none_or(|h| self.next_seq < h) {
            if self.lose == Some(self.next_seq) {
                self.next_seq += 1;
                continue;
            }
            let n = self.batch;
            let recs: Vec<_> = (0..n as u64)
                .map(|k| Self::record(self.next_seq * 1000 + k, self.acting_version))
                .collect();
            let h = SampleBatchHeader {
                shard: 0,
                epoch: self.epoch,
                seq: self.next_seq,
                shard_size: 10_000,
                count: n as u32,
                beta: 0.0,
                prioritized: self.prioritized,
            };
            let keys: Vec<u64> = (0..n as u64).collect();
            let probs = vec![1.0 / 10_000.0; n];
            self.samples
                .send_with(sample_batch_len(n), |b| {
                    encode_sample_batch(&h, &keys, &probs, recs.iter(), b)
                })
                .unwrap();
            self.next_seq += 1;
            sent = true;
        }
        if !sent {
            // Status report, as a real shard sends every 50 ms.
            let h = SampleBatchHeader {
                shard: 0,
                epoch: self.epoch,
                seq: self.next_seq,
                shard_size: 10_000,
                count: 0,
                beta: 0.0,
                prioritized: self.prioritized,
            };
            self.samples
                .send_with(sample_batch_len(0), |b| {
                    encode_sample_batch(&h, &[], &[], std::iter::empty(), b)
                })
                .unwrap();
        }
        sent
    }
}

/// The test's end of the wire: the transport (kept alive by the caller), a shard of
/// epoch `epoch` and a weights subscriber.
fn open_shard(ns: &str, epoch: u64, prioritized: bool) -> (Transport, FakeShard, Subscriber) {
    let t = Transport::open(&TransportConfig {
        backend: Backend::Ipc,
        namespace: ns.to_string(),
        max_message_bytes: 1 << 20,
        ..Default::default()
    })
    .unwrap();
    let shard = FakeShard {
        credits: t.subscriber(Topic::Credits(0)).unwrap(),
        samples: t.publisher(Topic::Samples(0)).unwrap(),
        priorities: t.subscriber(Topic::Priorities(0)).unwrap(),
        prioritized,
        priority_updates: Vec::new(),
        epoch,
        next_seq: 0,
        granted: 0,
        batch: 256,
        acting_version: 0,
        lose: None,
        hold_from: None,
    };
    let weights = t.subscriber(Topic::Weights).unwrap();
    (t, shard, weights)
}

fn spawn_learner(
    ns: &str,
    dir: &std::path::Path,
    extra: &[&str],
) -> (
    RoleProcess<LearnerReady>,
    BufReader<std::process::ChildStdout>,
) {
    spawn_learner_with_threads(ns, dir, "1", extra)
}

fn spawn_learner_with_threads(
    ns: &str,
    dir: &std::path::Path,
    threads: &str,
    extra: &[&str],
) -> (
    RoleProcess<LearnerReady>,
    BufReader<std::process::ChildStdout>,
) {
    let mut learner: RoleProcess<LearnerReady> = spawn_role(
        Command::new(env!("CARGO_BIN_EXE_deadend-learner"))
            .args([
                "train",
                "--shards",
                "1",
                "--backend",
                "ipc",
                "--namespace",
                ns,
            ])
            .args([
                "--publish-every",
                "10",
                "--checkpoint-every",
                "0",
                "--threads",
                threads,
                "--device",
                "cpu",
            ])
            .arg("--checkpoint-dir")
            .arg(dir)
            .args(extra),
    );
    let out = learner.stdout.take().expect("stdout");
    (learner, out)
}

/// Serves the learner until it exits; returns the weight versions seen, its last line,
/// whether the metrics were checked, and the `learner_threads` values seen (scraped
/// every 20 ms), in order of first sight.
fn drive(
    child: &mut Child,
    out: BufReader<std::process::ChildStdout>,
    shard: &mut FakeShard,
    weights: &mut Subscriber,
    metrics: std::net::SocketAddr,
    obs_dim: usize,
) -> (Vec<u64>, LearnerStopped, bool, Vec<i32>) {
    let mut versions = Vec::new();
    let start = Instant::now();
    let mut scraped = false;
    let mut threads_seen = Vec::new();
    let mut last_scrape = Instant::now();
    // One version is published per 10 updates: holding the 16th batch until the metrics
    // are checked keeps the learner alive for the check (a learner already exiting
    // answers a scrape with 500).
    shard.hold_from = Some(shard.next_seq + 15);
    loop {
        shard.serve();
        if last_scrape.elapsed() >= Duration::from_millis(20) {
            last_scrape = Instant::now();
            // The learner may be gone between try_wait and here: a failed scrape is fine.
            if let Some(t) = scrape(metrics)
                .ok()
                .and_then(|text| metric_value(&text, "deadend_learner_threads", ""))
                && !threads_seen.contains(&(t as i32))
            {
                threads_seen.push(t as i32);
            }
        }
        while let Some(w) = weights.try_recv_with(PolicyWeights::from_bytes).unwrap() {
            let w = w.expect("weights decode");
            let p = Policy::new(w).expect("valid policy");
            assert_eq!((p.obs_dim(), p.act_dim()), (obs_dim, 2));
            versions.push(p.version());
            shard.acting_version = p.version();
        }
        if !scraped && versions.len() >= 2 {
            let text = scrape(metrics).unwrap();
            assert!(metric_value(&text, "deadend_learner_updates_total", "").unwrap() >= 10.0);
            assert!(metric_value(&text, "deadend_learner_policy_version", "").unwrap() >= 1.0);
            assert!(metric_value(&text, "deadend_learner_policy_lag_max", "").is_some());
            assert!(
                metric_value(&text, "deadend_learner_critic_loss", "")
                    .unwrap()
                    .is_finite()
            );
            let lost = metric_value(
                &text,
                "deadend_learner_sample_stream_events_total",
                "event=\"lost\"",
            );
            assert_eq!(lost, Some(shard.lose.map_or(0.0, |_| 1.0)), "{text}");
            // Held, the learner starves: its wait fraction goes on rising, not frozen at
            // its last update's value.
            let waiting = || {
                std::thread::sleep(Duration::from_millis(300));
                metric_value(
                    &scrape(metrics).unwrap(),
                    "deadend_learner_sample_wait_fraction",
                    "",
                )
                .unwrap()
            };
            let (before, after) = (waiting(), waiting());
            assert!(
                after > before,
                "wait fraction {before} then {after} while starved"
            );
            scraped = true;
            shard.hold_from = None;
        }
        if let Some(status) = child.try_wait().unwrap() {
            assert!(status.success(), "learner exit {status}");
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(90),
            "learner did not finish"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    let rest = std::io::read_to_string(out).unwrap();
    let last = lifecycle::stopped_in::<LearnerStopped>(&rest).expect("stopped line");
    (versions, last, scraped, threads_seen)
}

#[test]
fn learner_trains_from_the_wire_broadcasts_weights_checkpoints_and_resumes() {
    let ns = format!("learner-{}", std::process::id());
    let dir = tempfile::tempdir().unwrap();
    let (_t, mut shard, mut weights) = open_shard(&ns, 77, false);
    // Batch 3 never arrives: the learner counts it lost and trains on past it.
    shard.lose = Some(3);

    let (mut learner, out) = spawn_learner(&ns, dir.path(), &["--max-updates", "60"]);
    assert_eq!(learner.ready.updates, 0);
    let metrics = learner.ready.metrics;
    let (versions, last, scraped, _) = drive(
        &mut learner.child,
        out,
        &mut shard,
        &mut weights,
        metrics,
        46, // the default observation, clearance-contact
    );
    assert!(scraped, "metrics were never checked");
    assert_eq!(last.updates, 60);
    assert_eq!(last.policy_version, 6);
    assert_eq!(last.threads, Some(1), "--threads 1 is kept");
    // Version 0 at start, then one per 10 updates, strictly rising.
    assert!(versions.windows(2).all(|w| w[1] > w[0]), "{versions:?}");
    assert_eq!(*versions.last().unwrap(), 6);
    assert!(dir.path().join("step-000000060/model.safetensors").exists());
    shard.lose = None;

    let (mut learner, out) = spawn_learner(
        &ns,
        dir.path(),
        &["--max-updates", "80", "--resume"]
            .iter()
            .copied()
            .chain([dir.path().to_str().unwrap()])
            .collect::<Vec<_>>(),
    );
    assert_eq!(learner.ready.updates, 60, "resumed from the checkpoint");
    let metrics = learner.ready.metrics;
    let (versions, last, _, _) = drive(
        &mut learner.child,
        out,
        &mut shard,
        &mut weights,
        metrics,
        46, // the default observation, clearance-contact
    );
    assert_eq!(last.updates, 80);
    assert_eq!(last.policy_version, 8, "versions continue after resume");
    assert_eq!(versions.first(), Some(&6));
    assert!(dir.path().join("step-000000080").exists());
    assert!(
        shard.priority_updates.is_empty(),
        "uniform replay got priorities"
    );
    // Resuming the default layout's 46-input networks for the paper's 45-wide one is
    // refused, by name.
    let out = Command::new(env!("CARGO_BIN_EXE_deadend-learner"))
        .args([
            "train",
            "--backend",
            "ipc",
            "--namespace",
            &ns,
            "--observation",
        ])
        .args(["paper", "--resume"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("46 inputs") && err.contains("45"), "{err}");
}

#[test]
fn a_prioritized_shard_gets_priority_updates_even_with_equal_weights() {
    // New items enter a prioritized shard at equal priority, so every importance weight
    // is 1: the learner must still send |TD| back, or priorities never move.
    let ns = format!("learner-per-{}", std::process::id());
    let dir = tempfile::tempdir().unwrap();
    let (_t, mut shard, mut weights) = open_shard(&ns, 78, true);
    // And with the contact layout: its networks take all 46 stored numbers.
    let (mut learner, out) = spawn_learner(
        &ns,
        dir.path(),
        &["--max-updates", "20", "--observation", "contact"],
    );
    let metrics = learner.ready.metrics;
    drive(
        &mut learner.child,
        out,
        &mut shard,
        &mut weights,
        metrics,
        46,
    );
    // Drain what arrived after the last serve.
    wait_until(Duration::from_millis(500), Duration::from_millis(5), || {
        shard.priority_updates.len() >= 20 || {
            shard.serve();
            false
        }
    });
    let items: usize = shard.priority_updates.iter().map(|u| u.0).sum();
    assert_eq!(items, 20 * 256, "one priority per sampled item");
    assert!(shard.priority_updates.iter().all(|u| u.1), "bad priorities");
}

#[test]
fn threads_0_times_each_count_on_the_first_updates_and_keeps_one() {
    let ns = format!("learner-threads-{}", std::process::id());
    let dir = tempfile::tempdir().unwrap();
    let (_t, mut shard, mut weights) = open_shard(&ns, 79, false);
    // The default trial: 50 warm-up updates, then 3 blocks of 100 at each of 1 and 2
    // threads (1 alone on a one-core machine, which needs no trial).
    let (mut learner, out) =
        spawn_learner_with_threads(&ns, dir.path(), "0", &["--max-updates", "700"]);
    let metrics = learner.ready.metrics;
    let (_, last, _, seen) = drive(
        &mut learner.child,
        out,
        &mut shard,
        &mut weights,
        metrics,
        46, // the default observation, clearance-contact
    );
    assert_eq!(last.updates, 700);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let candidates = deadend_learner::thread_tuning::candidates(cores, 2);
    let chosen = last.threads.expect("the learner reports its threads");
    assert!(
        candidates.contains(&chosen),
        "{chosen} not in {candidates:?}"
    );
    if candidates.len() > 1 {
        // Blocks of 100 updates take ≥ 0.1 s, so a 20 ms scrape sees each count tried.
        let mut sorted = seen.clone();
        sorted.sort();
        assert_eq!(sorted, candidates, "counts seen during the trial: {seen:?}");
        assert_eq!(seen[0], 1, "the trial starts at one thread");
    }
}

#[test]
fn bad_train_flags_are_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_deadend-learner"))
        .args(["train", "--preset", "huge"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("huge") && err.contains("--preset"), "{err}");
}
