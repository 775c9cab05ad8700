//! Three processes over each backend: an actor-like publisher → a `deadend-replay` shard
//! → a learner-like sampler. The shard stores what the publisher sends (bad batches and
//! bad records refused and counted), streams samples under credit to the sampler,
//! exports it all on /metrics, checkpoints on SIGTERM and restores on restart.
//!
//! The publisher and sampler are this test binary re-run with an ignored child test.

use deadend_common::metrics_http::{metric_value, scrape};
use deadend_common::replay_client::{ReplayClient, ReplayClientConfig};
use deadend_common::transport::{Backend, Topic, Transport, TransportConfig, ZenohConfig};
use deadend_common::wire::{TransitionRecord, encode_batch};
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const ACTOR: u32 = 3;
const BATCHES: u32 = 60;
const PER_BATCH: u32 = 10;
const LEARNER_BATCHES: usize = 30;
const LEARNER_BATCH: usize = 32;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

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
    let mut r = TransitionRecord::zeroed();
    r.actor_id = ACTOR;
    r.episode_id = (i / 50) as u64;
    r.step = i % 50;
    r.obs[0] = i as f32;
    r.next_obs[0] = i as f32 + 0.5;
    r.action = [0.5, -0.25];
    r.reward = -1.0;
    r
}

/// Actor-like child: BATCHES good batches of PER_BATCH records (one record NaN), one
/// batch with a foreign magic, one with a wrong layout.
#[test]
#[ignore = "child process of the service tests"]
fn child_publisher() {
    if std::env::var("DEADEND_TEST_NS").is_err() {
        return;
    }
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
    if std::env::var("DEADEND_TEST_NS").is_err() {
        return;
    }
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
            let i = r.obs[0] as u32;
            assert!(i < BATCHES * PER_BATCH && r.obs[0].fract() == 0.0);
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

struct Shard {
    child: Child,
    metrics: SocketAddr,
    restored: usize,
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
    .args(["--checkpoint-interval", "0", "--checkpoint-dir"])
    .arg(ckpt)
    .env("RUST_LOG", "warn")
    .stdout(Stdio::piped())
    .stderr(Stdio::inherit());
    if let Some(l) = listen {
        cmd.args(["--listen", l]);
    }
    let mut child = cmd.spawn().unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&line).unwrap_or_else(|e| panic!("ready line {line:?}: {e}"));
    assert_eq!(v["event"], "ready");
    // Keep draining stdout so the final line never blocks the shard.
    std::thread::spawn(move || for _ in out.lines() {});
    Shard {
        child,
        metrics: v["metrics"].as_str().unwrap().parse().unwrap(),
        restored: v["restored"].as_u64().unwrap() as usize,
    }
}

fn child(test: &str, backend: &str, ns: &str, connect: &str) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            test,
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
    let dropped = metric(m, "replay_dropped_batches_total", "");
    assert_eq!(dropped, 0.0, "paced publisher lost batches");
    let good = (BATCHES * PER_BATCH - 1) as f64;
    assert_eq!(metric(m, "replay_inserts_total", ""), good);
    assert_eq!(metric(m, "replay_size", ""), good);
    assert_eq!(
        metric(m, "replay_rejected_records_total", "reason=\"non_finite\""),
        1.0
    );
    assert_eq!(
        metric(m, "replay_rejected_records_total", "reason=\"bad_flags\""),
        0.0
    );
    assert_eq!(
        metric(m, "replay_refused_batches_total", "reason=\"bad_magic\""),
        1.0
    );
    assert_eq!(
        metric(m, "replay_refused_batches_total", "reason=\"layout\""),
        1.0
    );
    assert!(metric(m, "replay_samples_total", "") >= (LEARNER_BATCHES * LEARNER_BATCH) as f64);
    assert_eq!(metric(m, "replay_capacity", "shard=\"0\""), 5000.0);

    let status = sigterm(&mut shard.child);
    assert!(status.success(), "shard exit {status}");
    assert!(dir.path().join("shard-0.ckpt").exists());
    let mut again = start_shard(backend, &ns, listen.as_deref(), dir.path());
    assert_eq!(
        again.restored, good as usize,
        "restart restores the checkpoint"
    );
    assert_eq!(metric(again.metrics, "replay_size", ""), good);
    assert!(sigterm(&mut again.child).success());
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
    let (code, err) = run(&["--capacity", "10", "--batch-size", "64"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("batch_size"), "{err}");
}
