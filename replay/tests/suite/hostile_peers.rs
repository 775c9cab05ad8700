//! A running `deadend-replay` shard (shard 1 of 2) under a hostile peer (issue 15, "Bad
//! input"): a flood of tiny messages, batches with the wrong magic or schema version,
//! records with NaN, with an action outside [−1, 1] or with values no simulator
//! produces, a batch from an actor of the other shard, credits naming the other shard
//! and messages that do not decode. Each is refused and counted by reason on
//! `/metrics`, nothing of it is stored, and the shard goes on storing a good batch
//! afterwards.

use deadend_common::net::lifecycle::ShardReady;
use deadend_common::net::metrics_http::{metric_value, scrape};
use deadend_common::net::transport::{Backend, Publisher, Topic, Transport, TransportConfig};
use deadend_common::testkit::wait_until;
use deadend_common::testkit::{RoleProcess, spawn_role};
use deadend_common::wire::WireMessage;
use deadend_common::wire::credit::Credit;
use deadend_common::wire::{TransitionRecord, encode_batch};
use std::net::SocketAddr;
use std::process::Command;
use std::time::{Duration, Instant};

/// Actor 3 writes to shard 1 of 2.
fn record(i: u32) -> TransitionRecord {
    TransitionRecord {
        actor_id: 3,
        ..deadend_common::testkit::record(i)
    }
}

fn metric(addr: SocketAddr, name: &str, labels: &str) -> f64 {
    let text = scrape(addr).unwrap();
    metric_value(&text, name, labels).unwrap_or_else(|| panic!("{name}{{{labels}}} missing"))
}

/// Sends one message and waits until the metric counts it.
fn refused(out: &mut Publisher, bytes: &[u8], addr: SocketAddr, name: &str, labels: &str) {
    let before = metric(addr, name, labels);
    assert!(out.send(bytes).unwrap(), "the shard took no delivery");
    let t = Instant::now();
    while metric(addr, name, labels) < before + 1.0 {
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "{name}{{{labels}}} did not count the message"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_hostile_peer_is_refused_by_reason_and_the_shard_goes_on() {
    let ns = format!("hostile-{}", std::process::id());
    let mut shard: RoleProcess<ShardReady> = spawn_role::<ShardReady>(
        Command::new(env!("CARGO_BIN_EXE_deadend-replay"))
            .args(["--shard", "1", "--shards", "2", "--capacity", "10000"])
            .args(["--min-size", "100", "--backend", "ipc", "--namespace", &ns]),
    )
    .drain_stdout();
    let addr = shard.ready.metrics;
    let t = Transport::open(&TransportConfig {
        backend: Backend::Ipc,
        namespace: ns.clone(),
        ..Default::default()
    })
    .unwrap();
    let mut out = t.publisher(Topic::Transitions(1)).unwrap();
    assert!(out.wait_for_receivers(Duration::from_secs(20)).unwrap());
    let refused_batches = "deadend_replay_refused_batches_total";
    let rejected = "deadend_replay_rejected_records_total";

    // A flood of tiny messages, as fast as the sender can.
    let t0 = Instant::now();
    let mut delivered = 0u32;
    for i in 0..20_000u32 {
        delivered += out.send(&i.to_le_bytes()[..(i % 4) as usize + 1]).unwrap() as u32;
    }
    let flood_s = t0.elapsed().as_secs_f64();
    let truncated = |a| metric(a, refused_batches, "reason=\"truncated\"");
    wait_until(Duration::from_secs(10), Duration::from_millis(20), || {
        truncated(addr) >= delivered as f64
    });
    let counted = truncated(addr);
    eprintln!(
        "flood: 20000 tiny messages in {flood_s:.2} s, {delivered} delivered, {counted} refused as truncated"
    );
    assert!(counted >= 1.0 && counted <= delivered as f64, "{counted}");

    let good = encode_batch(&(0..50).map(record).collect::<Vec<_>>(), 0);
    let mut magic = good.clone();
    magic[0] ^= 0xff;
    refused(
        &mut out,
        &magic,
        addr,
        refused_batches,
        "reason=\"bad_magic\"",
    );
    let mut schema = good.clone();
    schema[8] = schema[8].wrapping_add(1);
    refused(
        &mut out,
        &schema,
        addr,
        refused_batches,
        "reason=\"schema_version\"",
    );
    let other_shard: Vec<_> = (0..50)
        .map(|i| TransitionRecord {
            actor_id: 2,
            ..record(i)
        })
        .collect();
    refused(
        &mut out,
        &encode_batch(&other_shard, 0),
        addr,
        refused_batches,
        "reason=\"wrong_shard\"",
    );
    let bad_record = |f: fn(&mut TransitionRecord), seq| {
        let mut r = record(7);
        f(&mut r);
        encode_batch(&[r], seq)
    };
    refused(
        &mut out,
        &bad_record(|r| r.obs[3] = f32::NAN, 1),
        addr,
        rejected,
        "reason=\"non_finite\"",
    );
    refused(
        &mut out,
        &bad_record(|r| r.action[0] = 1.5, 2),
        addr,
        rejected,
        "reason=\"action_out_of_bounds\"",
    );
    refused(
        &mut out,
        &bad_record(|r| r.reward = 3e7, 3),
        addr,
        rejected,
        "reason=\"out_of_range\"",
    );
    assert_eq!(
        metric(addr, "deadend_replay_size", ""),
        0.0,
        "nothing stored"
    );

    // Credits naming the other shard, and messages that do not decode, on the
    // learner's topics.
    let mut credits = t.publisher(Topic::Credits(1)).unwrap();
    assert!(credits.wait_for_receivers(Duration::from_secs(20)).unwrap());
    let wrong = Credit {
        shard: 0,
        epoch: 1,
        granted_until: 1_000_000,
        window: 4,
        batch_size: 32,
    }
    .encode();
    let bad = "deadend_replay_bad_messages_total";
    refused(
        &mut credits,
        &wrong,
        addr,
        bad,
        "topic=\"credits\",reason=\"wrong_shard\"",
    );
    refused(
        &mut credits,
        b"not a credit",
        addr,
        bad,
        "topic=\"credits\",reason=\"undecodable\"",
    );
    let mut priorities = t.publisher(Topic::Priorities(1)).unwrap();
    assert!(
        priorities
            .wait_for_receivers(Duration::from_secs(20))
            .unwrap()
    );
    refused(
        &mut priorities,
        &[0u8; 3],
        addr,
        bad,
        "topic=\"priorities\",reason=\"undecodable\"",
    );

    // Still alive, and a good batch goes in.
    assert!(shard.child.try_wait().unwrap().is_none(), "the shard died");
    assert!(
        out.send(&encode_batch(&(0..50).map(record).collect::<Vec<_>>(), 4))
            .unwrap()
    );
    let t2 = Instant::now();
    while metric(addr, "deadend_replay_size", "") < 50.0 {
        assert!(
            t2.elapsed() < Duration::from_secs(10),
            "the good batch was not stored"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = shard.child.kill();
    let _ = shard.child.wait();
}
