//! Durable replay (issue 15): an actor-like sender stores batches in a `deadend-replay`
//! shard and notes what the shard acknowledged (`acks/I`); the shard is killed with
//! SIGKILL and started again on the same folder. With the write-ahead log, everything
//! acknowledged comes back; without it, everything since the last checkpoint is gone
//! (here no periodic checkpoint ran, so all of it). The restarted shard's check of its
//! predecessor's acknowledged-transition ledger says the same, record by record. The
//! figures are printed (`--nocapture`).

use deadend_common::net::lifecycle::ShardReady;
use deadend_common::net::transport::{Backend, Topic, Transport, TransportConfig};
use deadend_common::testkit::{RoleProcess, spawn_role};
use deadend_common::wire::WireMessage;
use deadend_common::wire::insert_ack::InsertAck;
use deadend_common::wire::{TransitionRecord, encode_batch};
use deadend_replay::ledger::{Verdict, ledger_dir};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const ACTOR: u32 = 5;
const BATCHES: u32 = 40;
const PER_BATCH: u32 = 50;

fn shard_command(ns: &str, dir: &Path, wal: bool, checkpoint_interval: &str) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_deadend-replay"));
    cmd.args(["--capacity", "100000", "--min-size", "100"])
        .args(["--backend", "ipc", "--namespace", ns])
        .args([
            "--checkpoint-interval",
            checkpoint_interval,
            "--checkpoint-dir",
        ])
        .arg(dir)
        .arg("--ledger");
    cmd.args(["--write-ahead-log", if wal { "true" } else { "false" }]);
    cmd
}

/// Sends SIGTERM to a shard process (the stop a supervisor sends).
fn sigterm(child: &std::process::Child) {
    let sent = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
}

fn start(ns: &str, dir: &Path, wal: bool) -> RoleProcess<ShardReady> {
    spawn_role::<ShardReady>(&mut shard_command(ns, dir, wal, "0")).drain_stdout()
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

/// The verdict the restarted shard wrote on its predecessor's ledger.
fn verdict_in(dir: &Path) -> Verdict {
    let ledgers = ledger_dir(dir, 0);
    let found: Vec<_> = std::fs::read_dir(&ledgers)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_str()
                .unwrap()
                .starts_with("verdict-")
        })
        .collect();
    assert_eq!(found.len(), 1, "one restart, one verdict: {found:?}");
    serde_json::from_slice(&std::fs::read(&found[0]).unwrap()).unwrap()
}

/// How the shard is stopped before its restart.
#[derive(Clone, Copy, PartialEq)]
enum Stop {
    Kill,
    Term,
}

/// Transitions the shard holds after `stop` and a restart, what it acknowledged, and
/// the restarted shard's verdict on its ledger.
fn kill_and_restart(wal: bool) -> (u32, usize, Verdict) {
    let dir = tempfile::tempdir().unwrap();
    stop_and_restart(wal, Stop::Kill, dir.path())
}

fn stop_and_restart(wal: bool, stop: Stop, dir: &Path) -> (u32, usize, Verdict) {
    let ns = format!(
        "durable-{wal}-{}-{}",
        stop == Stop::Kill,
        std::process::id()
    );
    std::fs::create_dir_all(dir).unwrap();
    let mut shard = start(&ns, dir, wal);
    let acked = send_and_collect_acks(&ns).expect("the shard acknowledged the batches");
    match stop {
        Stop::Kill => shard.child.kill().unwrap(),
        Stop::Term => sigterm(&shard.child),
    }
    let status = shard.child.wait().unwrap();
    if stop == Stop::Term {
        assert!(status.success(), "SIGTERM: {status}");
    }
    let again = start(&ns, dir, wal);
    let restored = again.ready.restored;
    let mut again = again;
    let _ = again.child.kill();
    let _ = again.child.wait();
    let verdict = verdict_in(dir);
    let acknowledged = (acked + 1) * PER_BATCH;
    eprintln!(
        "write-ahead log {}: {acknowledged} transitions acknowledged, {restored} back after {}, {} lost",
        if wal { "on" } else { "off" },
        if stop == Stop::Kill {
            "kill -9"
        } else {
            "SIGTERM"
        },
        acknowledged as usize - restored.min(acknowledged as usize)
    );
    eprintln!("ledger verdict: {verdict:?}");
    (acknowledged, restored, verdict)
}

/// SIGTERM with the log: the shard fsyncs the log and exits 0 without a checkpoint (a
/// full ring's takes seconds, past the 2 s a role has to stop), and the next start
/// replays the log: everything acknowledged is back, none twice. Without the log the
/// stop writes its checkpoint, and everything is back from that.
#[test]
fn sigterm_stops_on_the_log_when_there_is_one_and_on_a_checkpoint_when_not() {
    for wal in [true, false] {
        let dir = tempfile::tempdir().unwrap();
        let (acknowledged, restored, verdict) = stop_and_restart(wal, Stop::Term, dir.path());
        assert_eq!(acknowledged, BATCHES * PER_BATCH, "wal {wal}");
        assert_eq!(restored, acknowledged as usize, "wal {wal}");
        assert!(verdict.clean(), "wal {wal}: {verdict:?}");
        // The restarted shard was killed: only the stop could have written a checkpoint.
        assert_eq!(
            dir.path().join("shard-0.ckpt").exists(),
            !wal,
            "a checkpoint on stop with the log {wal}"
        );
    }
}

#[test]
fn acknowledged_batches_survive_kill_9_with_the_write_ahead_log() {
    let (acknowledged, restored, verdict) = kill_and_restart(true);
    assert_eq!(
        acknowledged,
        BATCHES * PER_BATCH,
        "every batch was acknowledged"
    );
    assert!(
        restored >= acknowledged as usize,
        "{restored} restored of {acknowledged} acknowledged"
    );
    // The ledger holds each batch stored before it was acknowledged; all are back, byte
    // for byte, none twice.
    assert_eq!(verdict.acked_records, acknowledged as u64);
    assert_eq!(verdict.present, acknowledged as u64);
    assert!(verdict.clean(), "{verdict:?}");
}

#[test]
fn without_the_log_kill_9_loses_what_came_after_the_last_checkpoint() {
    let (acknowledged, restored, verdict) = kill_and_restart(false);
    assert_eq!(acknowledged, BATCHES * PER_BATCH);
    assert_eq!(restored, 0, "no checkpoint was written before the kill");
    // The negative control of the ledger's check: it sees the loss.
    assert_eq!(verdict.lost, acknowledged as u64, "{verdict:?}");
    assert!(!verdict.clean());
}

/// A disk that fills up under a running shard's checkpoints: the periodic checkpoint
/// that does not fit fails with the file named, is counted, and leaves the previous
/// checkpoint as it was; the shard goes on storing; the one on shutdown fails too, so
/// the shard exits non-zero naming the file (its supervisor then knows).
#[test]
fn a_full_disk_fails_checkpoints_cleanly_and_the_last_good_one_stays() {
    let dir = tempfile::tempdir().unwrap();
    let disk = dir.path().join("disk");
    std::fs::create_dir(&disk).unwrap();
    // 1,000 transitions make a 416 kB checkpoint: room for it, not for one of 2,000
    // (832 kB) written beside it.
    let Some(_disk) = deadend_common::testkit::SmallDisk::mount(&disk, 1000) else {
        return;
    };
    let ns = format!("full-{}", std::process::id());
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_deadend-replay"));
    cmd.args(["--capacity", "2000", "--min-size", "100"])
        .args(["--backend", "ipc", "--namespace", &ns])
        // Each batch of 1,000 goes in well within one interval. Without the log: the
        // checkpoints are what this test fills the disk with.
        .args(["--write-ahead-log", "false"])
        .args(["--checkpoint-interval", "1.0", "--checkpoint-dir"])
        .arg(&disk)
        .stderr(std::process::Stdio::piped());
    let mut shard = spawn_role::<ShardReady>(&mut cmd);
    let addr = shard.ready.metrics;
    let t = Transport::open(&TransportConfig {
        backend: Backend::Ipc,
        namespace: ns.clone(),
        ..Default::default()
    })
    .unwrap();
    let mut out = t.publisher(Topic::Transitions(0)).unwrap();
    assert!(out.wait_for_receivers(Duration::from_secs(20)).unwrap());
    let metric = |name: &str| {
        deadend_common::net::metrics_http::scrape(addr)
            .ok()
            .and_then(|t| deadend_common::net::metrics_http::metric_value(&t, name, ""))
            .unwrap_or(0.0)
    };
    let send = |out: &mut deadend_common::net::transport::Publisher, from: u32| {
        for b in from..from + 20 {
            let records: Vec<TransitionRecord> = (0..PER_BATCH)
                .map(|k| TransitionRecord {
                    actor_id: ACTOR,
                    ..deadend_common::testkit::record(b * PER_BATCH + k)
                })
                .collect();
            assert!(out.send(&encode_batch(&records, b)).unwrap());
            std::thread::sleep(Duration::from_millis(2));
        }
    };
    let wait = |what: &str, ok: &dyn Fn() -> bool| {
        let t0 = Instant::now();
        while !ok() {
            assert!(t0.elapsed() < Duration::from_secs(20), "{what}");
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    send(&mut out, 0);
    wait("1,000 stored and checkpointed", &|| {
        metric("deadend_replay_checkpoint_seconds_count") >= 1.0
    });
    assert_eq!(metric("deadend_replay_size"), 1000.0);
    let good = std::fs::read(disk.join("shard-0.ckpt")).unwrap();
    send(&mut out, 20);
    wait("a failed checkpoint counted", &|| {
        metric("deadend_replay_checkpoint_failures_total") >= 1.0
    });
    assert_eq!(metric("deadend_replay_size"), 2000.0, "the shard stored on");
    assert!(shard.child.try_wait().unwrap().is_none(), "the shard died");
    assert_eq!(
        std::fs::read(disk.join("shard-0.ckpt")).unwrap(),
        good,
        "the last good checkpoint is untouched"
    );
    // SIGTERM: the checkpoint on shutdown does not fit either.
    sigterm(&shard.child);
    let status = shard.child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut shard.child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(
        !status.success(),
        "a shard that could not save must say so: {err}"
    );
    assert!(
        err.contains("shard-0.ckpt") && err.contains("space"),
        "{err}"
    );
    let mut back = deadend_replay::ReplayShard::new(&deadend_replay::ShardConfig {
        capacity: 2000,
        rate_limiter: deadend_common::config::replay::RateLimiterConfig {
            min_size_to_sample: 100,
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
    deadend_replay::checkpoint::restore(&mut back, &disk.join("shard-0.ckpt")).unwrap();
    assert_eq!(back.len(), 1000, "the last good checkpoint restores");
}

/// The crash window between a checkpoint and the removal of the log segments it holds:
/// a failpoint aborts the shard just after its first periodic checkpoint is in place,
/// before it removes a segment. On the restart the checkpoint says which segments it
/// holds, so they are not replayed on top of it: every acknowledged transition is back
/// exactly once (before the checkpoint recorded it, they all came back twice).
#[test]
fn a_crash_between_the_checkpoint_and_the_log_removal_replays_nothing_twice() {
    let ns = format!("durable-window-{}", std::process::id());
    let dir = tempfile::tempdir().unwrap();
    // Its first periodic checkpoint comes 3 s after the start, after the batches.
    let mut cmd = shard_command(&ns, dir.path(), true, "3");
    cmd.env(deadend_common::failpoint::ENV, "replay.before-wal-drop");
    let mut shard = spawn_role::<ShardReady>(&mut cmd).drain_stdout();
    let acked = send_and_collect_acks(&ns).expect("the shard acknowledged the batches");
    let acknowledged = (acked + 1) * PER_BATCH;
    assert_eq!(
        acknowledged,
        BATCHES * PER_BATCH,
        "every batch was acknowledged"
    );
    let mut status = None;
    let stopped = deadend_common::testkit::wait_until(
        Duration::from_secs(20),
        Duration::from_millis(50),
        || {
            status = shard.child.try_wait().unwrap();
            status.is_some()
        },
    );
    assert!(stopped, "the failpoint did not stop the shard within 20 s");
    assert!(
        !status.unwrap().success(),
        "the shard aborted at the failpoint"
    );
    let ckpt = dir.path().join("shard-0.ckpt");
    assert!(
        ckpt.exists(),
        "the checkpoint was in place before the abort"
    );
    let wal = dir.path().join("wal-0");
    let segments = || {
        let mut names: Vec<_> = std::fs::read_dir(&wal)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        names.sort();
        names
    };
    let before = segments();
    assert!(
        before.len() >= 2,
        "the segments the checkpoint holds are still there"
    );
    let mut again = start(&ns, dir.path(), true);
    let restored = again.ready.restored;
    let _ = again.child.kill();
    let _ = again.child.wait();
    eprintln!(
        "crash after the checkpoint, before the log's removal: {acknowledged} acknowledged, {restored} back"
    );
    assert_eq!(
        restored, acknowledged as usize,
        "no transition lost, none twice"
    );
    assert!(
        !segments().contains(&before[0]),
        "the segment the checkpoint holds was removed on the restart: {:?}",
        segments()
    );
}
