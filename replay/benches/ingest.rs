//! Transport throughput into one shard: actor-like publishers in this process send
//! batches of transitions as fast as they can to a `deadend-replay` process over `ipc`
//! (iceoryx2) or `zenoh` (TCP over loopback); the rate is what the shard stores per
//! second, read from its /metrics. The rate limiter is set wide open so it measures the
//! transport and the shard's insert path, not the limiter.
//!
//! `cargo bench -p deadend-replay --bench ingest [-- ipc|zenoh] [--batch N] [--actors N] [--seconds S] [--wal]`
//!
//! `--wal` turns on the shard's write-ahead log (every stored batch appended before it
//! is acknowledged, fsync every second), to measure what durability costs.

use deadend_common::net::lifecycle::ShardReady;
use deadend_common::net::metrics_http::{metric_value, scrape};
use deadend_common::net::transport::{Backend, Topic, Transport, TransportConfig, ZenohConfig};
use deadend_common::testkit::{RoleProcess, spawn_role};
use deadend_common::wire::{TransitionRecord, batch_len, encode_batch_into};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

struct Args {
    backends: Vec<Backend>,
    batch: usize,
    actors: u32,
    seconds: f64,
    wal: bool,
}

fn parse_args() -> Args {
    let mut a = Args {
        backends: vec![],
        batch: 256,
        actors: 1,
        seconds: 3.0,
        wal: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(x) = it.next() {
        match x.as_str() {
            "ipc" => a.backends.push(Backend::Ipc),
            "zenoh" => a.backends.push(Backend::Zenoh),
            "--batch" => a.batch = it.next().unwrap().parse().unwrap(),
            "--actors" => a.actors = it.next().unwrap().parse().unwrap(),
            "--seconds" => a.seconds = it.next().unwrap().parse().unwrap(),
            "--wal" => a.wal = true,
            _ => {} // cargo bench passes --bench
        }
    }
    if a.backends.is_empty() {
        a.backends = vec![Backend::Ipc, Backend::Zenoh];
    }
    a
}

fn record(i: u32, actor: u32) -> TransitionRecord {
    TransitionRecord {
        actor_id: actor,
        ..deadend_common::testkit::record(i)
    }
}

fn run(backend: Backend, args: &Args) -> f64 {
    let name = match backend {
        Backend::Ipc => "ipc",
        Backend::Zenoh => "zenoh",
    };
    let ns = format!("bench-ingest-{name}-{}", std::process::id());
    let endpoint = deadend_common::testkit::free_endpoint();
    let max_bytes = (batch_len(args.batch) + 4096)
        .next_power_of_two()
        .max(1 << 20);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_deadend-replay"));
    cmd.args(["--capacity", "1000000", "--batch-size", "256"])
        .args(["--min-size", "1000", "--samples-per-insert", "0.000001"])
        .args([
            "--error-buffer",
            "1000000",
            "--backend",
            name,
            "--namespace",
            &ns,
        ]);
    if backend == Backend::Zenoh {
        cmd.args(["--listen", &endpoint]);
    }
    let wal_dir = tempfile::tempdir().unwrap();
    // Without a checkpoint folder a shard has nothing to log beside.
    if args.wal {
        cmd.args(["--write-ahead-log", "true", "--checkpoint-interval", "0"])
            .arg("--checkpoint-dir")
            .arg(wal_dir.path());
    }
    let mut shard: RoleProcess<ShardReady> = spawn_role(&mut cmd).drain_stdout();
    let metrics = shard.ready.metrics;

    let cfg = TransportConfig {
        backend,
        namespace: ns,
        max_message_bytes: max_bytes,
        zenoh: ZenohConfig {
            connect: if backend == Backend::Zenoh {
                vec![endpoint]
            } else {
                vec![]
            },
            ..Default::default()
        },
        ..Default::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    let mut threads = Vec::new();
    for actor in 0..args.actors {
        let (cfg, stop, batch) = (cfg.clone(), Arc::clone(&stop), args.batch);
        threads.push(std::thread::spawn(move || {
            let t = Transport::open(&cfg).unwrap();
            let mut p = t.publisher(Topic::Transitions(0)).unwrap();
            assert!(p.wait_for_receivers(Duration::from_secs(20)).unwrap());
            let records: Vec<_> = (0..batch as u32).map(|i| record(i, actor)).collect();
            let mut seq = 0u32;
            while !stop.load(Ordering::Relaxed) {
                // Records are written straight into the loaned message, as an actor does.
                p.send_with(batch_len(batch), |buf| {
                    encode_batch_into(&records, seq, buf)
                })
                .unwrap();
                seq = seq.wrapping_add(1);
            }
            (p.sent(), p.undelivered())
        }));
    }
    let inserts = || {
        let text = scrape(metrics).unwrap();
        metric_value(&text, "deadend_replay_inserts_total", "").unwrap()
    };
    // Warm up, then measure what the shard stores over the window.
    std::thread::sleep(Duration::from_millis(500));
    let (n0, t0) = (inserts(), Instant::now());
    std::thread::sleep(Duration::from_secs_f64(args.seconds));
    let (n1, dt) = (inserts(), t0.elapsed().as_secs_f64());
    stop.store(true, Ordering::Relaxed);
    let mut sent = 0;
    let mut undelivered = 0;
    for t in threads {
        let (s, u) = t.join().unwrap();
        sent += s;
        undelivered += u;
    }
    let text = scrape(metrics).unwrap();
    let dropped = metric_value(&text, "deadend_replay_dropped_batches_total", "").unwrap();
    let _ = Command::new("kill")
        .args(["-TERM", &shard.child.id().to_string()])
        .status();
    let _ = shard.child.wait();
    let rate = (n1 - n0) / dt;
    println!(
        "{name:>5}: {:>10.0} transitions/s stored ({:.2} GB/s), batch {}, {} actor(s), write-ahead log {}; \
         batches sent {sent}, undelivered at sender {undelivered}, lost on the way {dropped}",
        rate,
        rate * deadend_common::wire::RECORD_SIZE as f64 / 1e9,
        args.batch,
        args.actors,
        if args.wal { "on" } else { "off" }
    );
    rate
}

fn main() {
    let args = parse_args();
    for &b in &args.backends {
        run(b, &args);
    }
}
