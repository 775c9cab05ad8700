//! Where an actor's time per env step goes: the simulator, the batched policy forward
//! pass (one GEMM per layer over the actor's envs) and everything else (records,
//! transport, bookkeeping, metrics), for the 2×256 (`default`) and 2×1024 (`paper`)
//! actor networks. The actor runs its real loop over ipc into a draining fake shard,
//! acting with broadcast weights from the first step.
//! Run: `cargo bench -p deadend-actor --bench actor_loop [-- --envs 16 --steps 200000]`

use deadend_actor::config::ActorConfig;
use deadend_actor::service;
use deadend_common::net::transport::{Topic, Transport, TransportConfig};
use deadend_common::policy::{Dense, PolicyWeights};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn dense(i: usize, o: usize, k: &mut u64) -> Dense {
    let mut next = || {
        *k = k
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*k >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 2.0 / (i as f32).sqrt()
    };
    Dense {
        inputs: i,
        outputs: o,
        weight: (0..i * o).map(|_| next()).collect(),
        bias: vec![0.0; o],
    }
}

fn weights(hidden: usize, version: u64) -> PolicyWeights {
    let mut k = 7;
    PolicyWeights {
        incarnation: 0,
        version,
        obs_dim: 45,
        act_dim: 2,
        hidden: vec![dense(45, hidden, &mut k), dense(hidden, hidden, &mut k)],
        mean: dense(hidden, 2, &mut k),
        log_std: dense(hidden, 2, &mut k),
    }
}

fn arg(name: &str, default: u64) -> u64 {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let envs = arg("--envs", 16) as usize;
    let steps = arg("--steps", 200_000);
    println!("actor loop, {envs} envs, {steps} env steps per run (µs per env step)");
    println!(
        "| actor network | sim | policy | scenario generation | send | other | send + other | env steps/s |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (name, hidden) in [("2×256 (default)", 256), ("2×1024 (paper)", 1024)] {
        let transport = TransportConfig {
            namespace: format!("actor-bench-{}-{hidden}", std::process::id()),
            ..Default::default()
        };
        let done = Arc::new(AtomicBool::new(false));
        // The fake shard drains batches; the fake learner re-broadcasts the weights at 10 Hz
        // (the learner: every 10 updates at about 100 updates/s).
        let helper = std::thread::spawn({
            let transport = transport.clone();
            let done = done.clone();
            move || {
                let t = Transport::open(&transport).unwrap();
                let mut shard = t.subscriber(Topic::Transitions(0)).unwrap();
                let mut out = t.publisher(Topic::Weights).unwrap();
                let bytes = weights(hidden, 1).to_bytes();
                let mut last = Instant::now() - Duration::from_secs(1);
                let mut got = 0u64;
                while !done.load(Ordering::Relaxed) {
                    if last.elapsed() > Duration::from_millis(100) {
                        out.send(&bytes).unwrap();
                        last = Instant::now();
                    }
                    match shard.try_recv_with(|b| b.len()).unwrap() {
                        Some(_) => got += 1,
                        None => std::thread::sleep(Duration::from_micros(200)),
                    }
                }
                got
            }
        });
        let cfg = ActorConfig {
            envs,
            warmup_steps: 0,
            max_steps: Some(steps),
            transport,
            ..Default::default()
        };
        let t0 = Instant::now();
        let s = service::run(cfg, Arc::new(AtomicBool::new(false)), None).expect("actor run");
        let wall = t0.elapsed().as_secs_f64();
        done.store(true, Ordering::Relaxed);
        let batches = helper.join().unwrap();
        let us = |x: f64| 1e6 * x / s.env_steps as f64;
        let c = s.cost;
        let total = c.sim + c.policy + c.scenarios + c.send + c.other;
        println!(
            "| {name} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} % | {:.0} |",
            us(c.sim),
            us(c.policy),
            us(c.scenarios),
            us(c.send),
            us(c.other),
            100.0 * (c.send + c.other) / total,
            s.env_steps as f64 / total
        );
        eprintln!(
            "  ({name}: {batches} batches drained, wall {wall:.1} s incl. the scenario pool, acted with policy version {})",
            s.policy_version
        );
    }
}
