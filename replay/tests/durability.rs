//! Durable replay (issue 15): an actor-like sender stores batches in a `deadend-replay`
//! shard and notes what the shard acknowledged (`acks/I`); the shard is killed with
//! SIGKILL and started again on the same folder. With the write-ahead log, everything
//! acknowledged comes back; without it, everything since the last checkpoint is gone
//! (here no periodic checkpoint ran, so all of it). The figures are printed
//! (`--nocapture`).

use deadend_common::net::lifecycle::ShardReady;
use deadend_common::net::transport::{Backend, Topic, Transport, TransportConfig};
use deadend_common::testkit::{RoleProcess, spawn_role};
use deadend_common::wire::WireMessage;
use deadend_common::wire::insert_ack::InsertAck;
use deadend_common::wire::{TransitionRecord, encode_batch};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const ACTOR: u32 = 5;
const BATCHES: u32 = 40;
const PER_BATCH: u32 = 50;

fn start(ns: &str, dir: &Path, wal: bool) -> RoleProcess<ShardReady> {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_deadend-replay"));
    cmd.args(["--capacity", "100000", "--min-size", "100"])
        .args(["--backend", "ipc", "--namespace", ns])
        .args(["--checkpoint-interval", "0", "--checkpoint-dir"])
        .arg(dir);
    if wal {
        cmd.arg("--write-ahead-log");
    }
    spawn_role::<ShardReady>(&mut cmd).drain_stdout()
}

/// Sends the batches; returns the newest sequence number the shard acknowledged.
fn send_and_collect_acks(ns: &str) -> Option<u32> {
    let t = Transport::open(&TransportConfig {
        backend: Backend::Ipc,
        namespace: ns.into(),
        ..Default::default()
    })
    .unwrap();
    let mut acks = t.subscriber(Topic::Acks(0)).unwrap();
    let mut out = t.publisher(Topic::Transitions(0)).unwrap();
    assert!(out.wait_for_receivers(Duration::from_secs(20)).unwrap());
    for b in 0..BATCHES {
        let records: Vec<TransitionRecord> = (0..PER_BATCH)
            .map(|k| TransitionRecord {
                actor_id: ACTOR,
                ..deadend_common::testkit::record(b * PER_BATCH + k)
            })
            .collect();
        assert!(out.send(&encode_batch(&records, b)).unwrap());
        std::thread::sleep(Duration::from_millis(2));
    }
    let mut acked = None;
    let t0 = Instant::now();
    while acked != Some(BATCHES - 1) && t0.elapsed() < Duration::from_secs(10) {
        let got = acks
            .recv_timeout_with(Duration::from_millis(100), |b| InsertAck::decode(b).ok())
            .unwrap();
        if let Some(Some(ack)) = got
            && let Some(&(_, seq)) = ack.stored_through.iter().find(|(a, _)| *a == ACTOR)
        {
            acked = Some(seq);
        }
    }
    acked
}

/// Transitions the shard holds after kill -9 and a restart, and what it acknowledged.
fn kill_and_restart(wal: bool) -> (u32, usize) {
    let ns = format!("durable-{wal}-{}", std::process::id());
    let dir = tempfile::tempdir().unwrap();
    let mut shard = start(&ns, dir.path(), wal);
    let acked = send_and_collect_acks(&ns).expect("the shard acknowledged the batches");
    shard.child.kill().unwrap(); // SIGKILL
    shard.child.wait().unwrap();
    let again = start(&ns, dir.path(), wal);
    let restored = again.ready.restored;
    let mut again = again;
    let _ = again.child.kill();
    let _ = again.child.wait();
    let acknowledged = (acked + 1) * PER_BATCH;
    eprintln!(
        "write-ahead log {}: {acknowledged} transitions acknowledged, {restored} back after kill -9, {} lost",
        if wal { "on" } else { "off" },
        acknowledged as usize - restored.min(acknowledged as usize)
    );
    (acknowledged, restored)
}

#[test]
fn acknowledged_batches_survive_kill_9_with_the_write_ahead_log() {
    let (acknowledged, restored) = kill_and_restart(true);
    assert_eq!(
        acknowledged,
        BATCHES * PER_BATCH,
        "every batch was acknowledged"
    );
    assert!(
        restored >= acknowledged as usize,
        "{restored} restored of {acknowledged} acknowledged"
    );
}

#[test]
fn without_the_log_kill_9_loses_what_came_after_the_last_checkpoint() {
    let (acknowledged, restored) = kill_and_restart(false);
    assert_eq!(acknowledged, BATCHES * PER_BATCH);
    assert_eq!(restored, 0, "no checkpoint was written before the kill");
}
