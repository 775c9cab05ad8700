//! Three processes over each backend: an actor-like publisher → a `deadend-replay` shard
//! → a learner-like sampler. The shard stores what the publisher sends (bad batches and
//! bad records refused and counted), streams samples under credit to the sampler,
//! exports it all on /metrics, checkpoints on SIGTERM and restores on restart.
//!
//! The publisher and sampler are this test binary re-run with an ignored child test.

use deadend_common::net::lifecycle::ShardReady;
use deadend_common::net::metrics_http::{metric_value, scrape};
use deadend_common::net::replay_client::{ReplayClient, ReplayClientConfig};
use deadend_common::net::transport::{Backend, Topic, Transport, TransportConfig, ZenohConfig};
use deadend_common::wire::{TransitionRecord, encode_batch};
use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const ACTOR: u32 = 3;
const BATCHES: u32 = 60;
const PER_BATCH: u32 = 10;
const LEARNER_BATCHES: usize = 30;
const LEARNER_BATCH: usize = 32;

use deadend_common::testkit::{RoleProcess, free_port, record_index, spawn_role};

/// The transport config a child rebuilds from the environment.
fn child_transport() -> TransportConfig {
    let backend = match std::env::var("DEADEND_TEST_BACKEND").unwrap().as_str() {
        "ipc" => Backend::Ipc,
        _ => Backend::Zenoh,
    };
    let connect = std::env::var("DEADEND_TEST_CONNECT")
        .ok()
        .filter(|s| !s.is_empty())
        .into_iter()
        .collect();
    TransportConfig {
        backend,
        namespace: std::env::var("DEADEND_TEST_NS").unwrap(),
        zenoh: ZenohConfig {
            connect,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn record(i: u32) -> TransitionRecord {
    TransitionRecord {
        actor_id: ACTOR,
        ..deadend_common::testkit::record(i)
    }
}

/// The children below are halves of the service tests, not tests: run on their own
/// (`cargo test -- --ignored`) they fail instead of passing without doing anything.
fn require_parent() {
    assert!(
        std::env::var("DEADEND_TEST_NS").is_ok(),
        "not a test: a child process that the service tests start with DEADEND_TEST_NS set"
    );
}

/// Actor-like child: BATCHES good batches of PER_BATCH records (one record NaN), one
/// batch with a foreign magic, one with a wrong layout.
#[test]
#[ignore = "child process of the service tests"]
fn child_publisher() {
    require_parent();
    let t = Transport::open(&child_transport()).unwrap();
    let mut p = t.publisher(Topic::Transitions(0)).unwrap();
    assert!(p.wait_for_receivers(Duration::from_secs(20)).unwrap());
    let mut bad_magic = encode_batch(&[record(0)], 0);
    bad_magic[..8].copy_from_slice(b"NOTDEADX");
    p.send(&bad_magic).unwrap();
    let mut bad_layout = encode_batch(&[record(0)], 0);
    bad_layout[10] = 44;
    p.send(&bad_layout).unwrap();
    for b in 0..BATCHES {
        let mut recs: Vec<_> = (0..PER_BATCH).map(|k| record(b * PER_BATCH + k)).collect();
        if b == 7 {
            recs[3].obs[5] = f32::NAN;
        }
        p.send(&encode_batch(&recs, b)).unwrap();
        // Paced well inside the shard's speed: this test is about correctness.
        std::thread::sleep(Duration::from_millis(2));
    }
    println!("published {}", p.sent());
}

/// Learner-like child: LEARNER_BATCHES batches through the replay client, checking
/// every record came from the publisher and was valid.
#[test]
#[ignore = "child process of the service tests"]
fn child_sampler() {
    require_parent();
    let t = Transport::open(&child_transport()).unwrap();
    let mut client = ReplayClient::new(
        &t,
        ReplayClientConfig {
            shards: 1,
            batch_size: LEARNER_BATCH,
            window: 2,
            ..Default::default()
        },
    )
    .unwrap();
    let mut seen = std::collections::BTreeSet::new();
    for n in 0..LEARNER_BATCHES {
        let batch = client
            .next_batch(Duration::from_secs(30))
            .unwrap()
            .unwrap_or_else(|| panic!("learner batch {n} did not arrive"));
        assert_eq!(batch.records.len(), LEARNER_BATCH);
        for (r, w) in batch.records.iter().zip(&batch.weights) {
            assert_eq!(r.validate(), Ok(()), "an invalid record was stored");
            assert_eq!(r.actor_id, ACTOR);
            let i = record_index(r);
            assert!(i < BATCHES * PER_BATCH);
            assert_eq!(*r, record(i), "record {i} changed on the way");
            assert_eq!(*w, 1.0, "uniform replay has unit weights");
            seen.insert(i);
        }
        assert!(batch.shards.iter().all(|&s| s == 0));
    }
    let stats = client.stats();
    println!(
        "sampled {} distinct {} lost {} bad {}",
        stats.learner_batches,
        seen.len(),
        stats.batches_lost,
        stats.bad_messages
    );
    assert_eq!(stats.bad_messages, 0);
}

/// A shard process; a failing test leaves none behind (killed on drop).
struct Shard {
    process: RoleProcess<ShardReady>,
    metrics: SocketAddr,
    restored: usize,
}

impl Shard {
    fn start(cmd: &mut Command) -> Self {
        let process: RoleProcess<ShardReady> = spawn_role(cmd).drain_stdout();
        Shard {
            metrics: process.ready.metrics,
            restored: process.ready.restored,
            process,
        }
    }
}

fn start_shard(backend: &str, ns: &str, listen: Option<&str>, ckpt: &std::path::Path) -> Shard {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_deadend-replay"));
    cmd.args([
        "--shard",
        "0",
        "--shards",
        "1",
        "--capacity",
        "5000",
        "--batch-size",
        "32",
    ])
    .args([
        "--min-size",
        "100",
        "--samples-per-insert",
        "4",
        "--error-buffer",
        "100000",
    ])
    .args(["--backend", backend, "--namespace", ns])
    // Without the log, so that SIGTERM writes the checkpoint this file's tests restore.
    .args(["--write-ahead-log", "false"])
    .args(["--checkpoint-interval", "0", "--checkpoint-dir"])
    .arg(ckpt)
    .stderr(Stdio::inherit());
    if let Some(l) = listen {
        cmd.args(["--listen", l]);
    }
    Shard::start(&mut cmd)
}

fn child(test: &str, backend: &str, ns: &str, connect: &str) -> Child {
    // The test's name in this binary: its module's path less the crate's.
    let name = format!("{}::{test}", module_path!().split_once("::").unwrap().1);
    Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            &name,
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env("DEADEND_TEST_BACKEND", backend)
        .env("DEADEND_TEST_NS", ns)
        .env("DEADEND_TEST_CONNECT", connect)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap()
}

fn wait_ok(mut c: Child, what: &str, limit: Duration) -> String {
    let start = Instant::now();
    loop {
        if let Some(status) = c.try_wait().unwrap() {
            let mut out = String::new();
            std::io::Read::read_to_string(&mut c.stdout.take().unwrap(), &mut out).unwrap();
            assert!(status.success(), "{what} failed: {out}");
            return out;
        }
        if start.elapsed() > limit {
            let _ = c.kill();
            panic!("{what} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn metric(addr: SocketAddr, name: &str, labels: &str) -> f64 {
    let text = scrape(addr).unwrap();
    metric_value(&text, name, labels).unwrap_or_else(|| panic!("{name}{{{labels}}} missing"))
}

fn sigterm(child: &mut Child) -> std::process::ExitStatus {
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success()
    );
    let start = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "shard ignored SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn pipeline(backend: &str) {
    let ns = format!("svc-{backend}-{}", std::process::id());
    let dir = tempfile::tempdir().unwrap();
    let (listen, connect) = if backend == "zenoh" {
        let e = format!("tcp/127.0.0.1:{}", free_port());
        (Some(e.clone()), e)
    } else {
        (None, String::new())
    };
    let mut shard = start_shard(backend, &ns, listen.as_deref(), dir.path());
    assert_eq!(shard.restored, 0);
    let sampler = child("child_sampler", backend, &ns, &connect);
    let publisher = child("child_publisher", backend, &ns, &connect);
    let pub_out = wait_ok(publisher, "publisher", Duration::from_secs(60));
    assert!(
        pub_out.contains(&format!("published {}", BATCHES + 2)),
        "{pub_out}"
    );
    let sam_out = wait_ok(sampler, "sampler", Duration::from_secs(60));
    assert!(
        sam_out.contains(&format!("sampled {LEARNER_BATCHES}")),
        "{sam_out}"
    );

    let m = shard.metrics;
    let dropped = metric(m, "deadend_replay_dropped_batches_total", "");
    assert_eq!(dropped, 0.0, "paced publisher lost batches");
    let good = (BATCHES * PER_BATCH - 1) as f64;
    assert_eq!(metric(m, "deadend_replay_inserts_total", ""), good);
    assert_eq!(metric(m, "deadend_replay_size", ""), good);
    assert_eq!(
        metric(
            m,
            "deadend_replay_rejected_records_total",
            "reason=\"non_finite\""
        ),
        1.0
    );
    assert_eq!(
        metric(
            m,
            "deadend_replay_rejected_records_total",
            "reason=\"bad_flags\""
        ),
        0.0
    );
    assert_eq!(
        metric(
            m,
            "deadend_replay_refused_batches_total",
            "reason=\"bad_magic\""
        ),
        1.0
    );
    assert_eq!(
        metric(
            m,
            "deadend_replay_refused_batches_total",
            "reason=\"layout\""
        ),
        1.0
    );
    assert!(
        metric(m, "deadend_replay_samples_total", "") >= (LEARNER_BATCHES * LEARNER_BATCH) as f64
    );
    assert_eq!(metric(m, "deadend_replay_capacity", "shard=\"0\""), 5000.0);

    let status = sigterm(&mut shard.process.child);
    assert!(status.success(), "shard exit {status}");
    assert!(dir.path().join("shard-0.ckpt").exists());
    let mut again = start_shard(backend, &ns, listen.as_deref(), dir.path());
    assert_eq!(
        again.restored, good as usize,
        "restart restores the checkpoint"
    );
    assert_eq!(metric(again.metrics, "deadend_replay_size", ""), good);
    assert!(sigterm(&mut again.process.child).success());
}

#[test]
fn publisher_shard_sampler_over_ipc() {
    pipeline("ipc");
}

#[test]
fn publisher_shard_sampler_over_zenoh() {
    pipeline("zenoh");
}

#[test]
fn configs_that_could_deadlock_or_do_not_fit_are_refused_at_start() {
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_deadend-replay"))
            .args(args)
            .args(["--namespace", &format!("bad-{}", std::process::id())])
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let (code, err) = run(&["--samples-per-insert", "8", "--error-buffer", "10"]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("error_buffer") && err.contains("block each other"),
        "{err}"
    );
    let (code, err) = run(&["--shard", "2", "--shards", "2"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("shard 2 is out of range"), "{err}");
    let (code, err) = run(&["--capacity", "10", "--batch-size", "64", "--min-size", "5"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("batch_size"), "{err}");
}

fn start_shard_with(args: &[&str], ns: &str, ckpt: &std::path::Path) -> Shard {
    Shard::start(
        Command::new(env!("CARGO_BIN_EXE_deadend-replay"))
            .args(args)
            .args(["--backend", "ipc", "--namespace", ns, "--checkpoint-dir"])
            .arg(ckpt),
    )
}

fn ipc(ns: &str) -> TransportConfig {
    TransportConfig {
        backend: Backend::Ipc,
        namespace: ns.into(),
        ..Default::default()
    }
}

fn publish(t: &Transport, shard: u32, actor: u32, records: u32) {
    let mut p = t.publisher(Topic::Transitions(shard)).unwrap();
    assert!(p.wait_for_receivers(Duration::from_secs(20)).unwrap());
    for b in 0..records / 50 {
        let recs: Vec<_> = (0..50)
            .map(|k| {
                let mut r = record(b * 50 + k);
                r.actor_id = actor;
                r
            })
            .collect();
        p.send(&encode_batch(&recs, b)).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn wait_for_size(addr: SocketAddr, n: f64) {
    let start = Instant::now();
    while metric(addr, "deadend_replay_size", "") < n {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "shard never reached {n}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn the_learner_mixes_shards_in_proportion_to_their_sizes() {
    let ns = format!("mix-{}", std::process::id());
    let dir = tempfile::tempdir().unwrap();
    let common = [
        "--shards",
        "2",
        "--capacity",
        "10000",
        "--batch-size",
        "64",
        "--min-size",
        "100",
    ];
    let mut s0 = start_shard_with(&[&common[..], &["--shard", "0"]].concat(), &ns, dir.path());
    let mut s1 = start_shard_with(&[&common[..], &["--shard", "1"]].concat(), &ns, dir.path());
    let t = Transport::open(&ipc(&ns)).unwrap();
    // A learner asking while the shards are empty is held back, and that is measured.
    let mut early = ReplayClient::new(
        &t,
        ReplayClientConfig {
            shards: 2,
            batch_size: 64,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        early
            .next_batch(Duration::from_millis(300))
            .unwrap()
            .is_none()
    );
    assert!(early.stats().wait_seconds >= 0.3);
    assert!(
        metric(
            s0.metrics,
            "deadend_replay_rate_limiter_blocked_seconds_total",
            "side=\"sample\""
        ) > 0.1
    );
    drop(early);
    // Actor 0 → shard 0 with 3000 transitions, actor 1 → shard 1 with 1000.
    publish(&t, 0, 0, 3000);
    publish(&t, 1, 1, 1000);
    wait_for_size(s0.metrics, 3000.0);
    wait_for_size(s1.metrics, 1000.0);
    let mut client = ReplayClient::new(
        &t,
        ReplayClientConfig {
            shards: 2,
            batch_size: 64,
            seed: 7,
            ..Default::default()
        },
    )
    .unwrap();
    let (mut from0, mut total) = (0usize, 0usize);
    for _ in 0..40 {
        let b = client
            .next_batch(Duration::from_secs(20))
            .unwrap()
            .expect("batch");
        for (r, &s) in b.records.iter().zip(&b.shards) {
            assert_eq!(r.actor_id, s, "item labelled with the wrong shard");
        }
        from0 += b.shards.iter().filter(|&&s| s == 0).count();
        total += b.shards.len();
    }
    let share = from0 as f64 / total as f64;
    // Expected 0.75; 2560 draws give a standard error of 0.009.
    assert!((share - 0.75).abs() < 0.04, "shard 0 share {share}");
    assert_eq!(client.shard_sizes(), vec![3000, 1000]);
    assert!(sigterm(&mut s0.process.child).success() && sigterm(&mut s1.process.child).success());
}

#[test]
fn priority_updates_from_the_learner_steer_prioritized_sampling() {
    let ns = format!("prio-{}", std::process::id());
    let dir = tempfile::tempdir().unwrap();
    let mut s = start_shard_with(
        &[
            "--capacity",
            "4000",
            "--batch-size",
            "64",
            "--min-size",
            "100",
            "--sampler",
            "prioritized",
        ],
        &ns,
        dir.path(),
    );
    let t = Transport::open(&ipc(&ns)).unwrap();
    publish(&t, 0, 0, 1000);
    wait_for_size(s.metrics, 1000.0);
    let mut client = ReplayClient::new(
        &t,
        ReplayClientConfig {
            batch_size: 64,
            window: 1,
            ..Default::default()
        },
    )
    .unwrap();
    // Every sampled item whose index is a multiple of 10 gets priority 100, the rest
    // 0.001: after enough updates those items should dominate the draws.
    let mut late_hits = 0usize;
    let mut late_total = 0usize;
    let mut low_weight_seen = false;
    for round in 0..300 {
        let b = client
            .next_batch(Duration::from_secs(20))
            .unwrap()
            .expect("batch");
        let prios: Vec<f64> = b
            .records
            .iter()
            .map(|r| {
                if record_index(r).is_multiple_of(10) {
                    100.0
                } else {
                    0.001
                }
            })
            .collect();
        client.send_priorities(&b, &prios).unwrap();
        if round >= 250 {
            for (r, w) in b.records.iter().zip(&b.weights) {
                late_total += 1;
                if record_index(r).is_multiple_of(10) {
                    late_hits += 1;
                    low_weight_seen |= *w < 0.5;
                }
                assert!(*w > 0.0 && *w <= 1.0);
            }
        }
    }
    let share = late_hits as f64 / late_total as f64;
    assert!(
        share > 0.5,
        "high-priority share {share} (a tenth of the items)"
    );
    assert!(
        low_weight_seen,
        "frequent items must get importance weights below 1"
    );
    assert!(metric(s.metrics, "deadend_replay_priority_updates_total", "") > 1000.0);
    assert!(sigterm(&mut s.process.child).success());
}

#[test]
fn a_bad_config_file_is_named_and_nothing_starts() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("shard.toml");
    std::fs::write(&path, "shard = 0\n[storage]\ncapacity = 100\nbogus = 1\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_deadend-replay"))
        .arg("--config")
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("shard.toml") && err.contains("bogus"), "{err}");
    std::fs::write(
        &path,
        "[storage]\ncapacity = 500\nbatch_size = 16\n[transport]\nnamespace = \"cfg\"\n",
    )
    .unwrap();
    let cli = <deadend_replay::cli::Cli as clap::Parser>::try_parse_from([
        "deadend-replay",
        "--config",
        path.to_str().unwrap(),
        "--capacity",
        "600",
        "--min-size",
        "100",
    ])
    .unwrap();
    let cfg = cli.config().unwrap();
    assert_eq!(cfg.storage.capacity, 600, "flags override the file");
    assert_eq!(cfg.storage.batch_size, 16);
    assert_eq!(cfg.transport.namespace, "cfg");
}

#[test]
fn periodic_checkpoints_are_written_while_the_shard_runs() {
    let ns = format!("periodic-{}", std::process::id());
    let dir = tempfile::tempdir().unwrap();
    let mut s = start_shard_with(
        &[
            "--checkpoint-interval",
            "0.2",
            "--capacity",
            "1000",
            "--min-size",
            "100",
        ],
        &ns,
        dir.path(),
    );
    let t = Transport::open(&ipc(&ns)).unwrap();
    publish(&t, 0, 0, 200);
    wait_for_size(s.metrics, 200.0);
    let start = Instant::now();
    while metric(s.metrics, "deadend_replay_checkpoint_seconds_count", "") < 2.0 {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no periodic checkpoints"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // Read while the shard keeps running: a complete, restorable checkpoint.
    let mut copy = deadend_replay::ReplayShard::new(&deadend_replay::ShardConfig {
        capacity: 1000,
        rate_limiter: deadend_common::config::replay::RateLimiterConfig {
            min_size_to_sample: 100,
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
    deadend_replay::checkpoint::restore(&mut copy, &dir.path().join("shard-0.ckpt")).unwrap();
    assert_eq!(copy.len(), 200);
    assert!(sigterm(&mut s.process.child).success());
}
