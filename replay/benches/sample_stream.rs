//! The learner's side of the stream: how many sample batches per second one shard
//! streams to a `ReplayClient` over `ipc`, and what fraction of its time a learner that
//! spends W ms per update waits for data (the credit window is what keeps it near 0).
//!
//! `cargo bench -p deadend-replay --bench sample_stream [-- --work-ms W] [--window N]`

use deadend_common::net::lifecycle::ShardReady;
use deadend_common::net::metrics_http::{metric_value, scrape};
use deadend_common::net::replay_client::{ReplayClient, ReplayClientConfig};
use deadend_common::net::transport::{Backend, Topic, Transport, TransportConfig};
use deadend_common::testkit::{RoleProcess, spawn_role};
use deadend_common::wire::{TransitionRecord, encode_batch};
use std::process::Command;
use std::time::{Duration, Instant};

fn main() {
    let mut work_ms = vec![0.0, 2.0, 6.7];
    let mut window = 4u32;
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--work-ms" => work_ms = vec![it.next().unwrap().parse().unwrap()],
            "--window" => window = it.next().unwrap().parse().unwrap(),
            _ => {}
        }
    }
    let ns = format!("bench-stream-{}", std::process::id());
    let mut shard = Command::new(env!("CARGO_BIN_EXE_deadend-replay"));
    shard
        .args([
            "--capacity",
            "1000000",
            "--batch-size",
            "256",
            "--min-size",
            "1000",
        ])
        // Wide open: this measures the stream, not the limiter.
        .args(["--samples-per-insert", "1000000", "--error-buffer", "1e15"])
        .args(["--backend", "ipc", "--namespace", &ns]);
    let mut shard: RoleProcess<ShardReady> = spawn_role(&mut shard).drain_stdout();
    let metrics = shard.ready.metrics;

    let cfg = TransportConfig {
        backend: Backend::Ipc,
        namespace: ns,
        ..Default::default()
    };
    let t = Transport::open(&cfg).unwrap();
    // Fill the shard to 1,000,000 transitions.
    let mut p = t.publisher(Topic::Transitions(0)).unwrap();
    assert!(p.wait_for_receivers(Duration::from_secs(20)).unwrap());
    let mut r = TransitionRecord::zeroed();
    r.obs[0] = 1.0;
    let batch = encode_batch(&vec![r; 1000], 0);
    let mut seq = 0u32;
    loop {
        let n = metric_value(&scrape(metrics).unwrap(), "deadend_replay_size", "").unwrap();
        if n >= 1_000_000.0 {
            break;
        }
        for _ in 0..20 {
            let mut b = batch.clone();
            b[20..24].copy_from_slice(&seq.to_le_bytes());
            seq += 1;
            p.send(&b).unwrap();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let mut client = ReplayClient::new(
        &t,
        ReplayClientConfig {
            batch_size: 256,
            window,
            ..Default::default()
        },
    )
    .unwrap();
    for _ in 0..50 {
        client
            .next_batch(Duration::from_secs(10))
            .unwrap()
            .expect("warm-up batch");
    }
    for &w in &work_ms {
        let before = client.stats().wait_seconds;
        let start = Instant::now();
        let mut batches = 0u64;
        while start.elapsed() < Duration::from_secs(3) {
            let b = client
                .next_batch(Duration::from_secs(10))
                .unwrap()
                .expect("batch");
            std::hint::black_box(&b);
            batches += 1;
            // The learner's update: busy, as a CPU SAC step would be.
            let until = Instant::now() + Duration::from_secs_f64(w / 1000.0);
            while Instant::now() < until {
                std::hint::spin_loop();
            }
        }
        let total = start.elapsed().as_secs_f64();
        let waited = client.stats().wait_seconds - before;
        println!(
            "work {w:>4.1} ms/update, window {window}: {:>7.0} batches/s of 256 ({:>9.0} transitions/s), learner waiting {:.1} % of its time",
            batches as f64 / total,
            batches as f64 * 256.0 / total,
            100.0 * waited / total
        );
    }
    let _ = Command::new("kill")
        .args(["-TERM", &shard.child.id().to_string()])
        .status();
    let _ = shard.child.wait();
}
